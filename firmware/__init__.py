"""Firmware of the rig's MCUs (integer-only, written like its C) and the float64 reference law."""
