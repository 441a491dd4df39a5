"""Run-time faults of the plant model.

``hostplant`` imports nothing else of the project, so these derive from builtins only; the emulator
wraps them in its ``RigError`` tree at the boundary. Bad constructor arguments raise ``ValueError``
naming the argument.
"""

from __future__ import annotations


class PlantError(RuntimeError):
    """The plant cannot continue as asked."""


class ActuatorModeError(PlantError):
    """An input was given that the selected actuator does not take (torques vs duties)."""


class ContactLostError(PlantError):
    """The touch sensor's roller no longer meets the seam (no root of the contact condition)."""
