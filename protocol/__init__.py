"""The rig's I2C protocol: frames, SMBus PEC, the transaction model, Bus Pirate codec, traces.

Pure and declarative: no I/O except through file objects handed to the trace writers, and no
import from ``emulator``, ``firmware`` or ``hostplant``.
"""
