"""The robot as the MCUs' world sees it: dynamics, seam, actuators and sensors. Knows no firmware."""
