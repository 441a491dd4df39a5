"""PIC18F452 device model: SFR framework, one module per peripheral, and the device wiring.

See docs/emulator.md for what is modelled and the firmware interface.
"""
