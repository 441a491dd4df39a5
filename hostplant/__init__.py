"""The robot as the MCUs' world sees it: dynamics, seam, actuators, sensors. Knows no firmware."""
