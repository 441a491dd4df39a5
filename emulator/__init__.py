"""Emulator of the three-PIC18F452 rig: virtual clock, device models, I2C bus, lockstep, CLI."""
