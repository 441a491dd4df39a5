"""The full rig: master + two servo-slave PIC18F452 nodes and the plant node in lockstep."""

from __future__ import annotations

from typing import Any


def run_rig(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """Lazy entry point (keeps ``import emulator.rig`` light for node processes)."""
    from emulator.rig.runner import run_rig as _run

    return _run(*args, **kwargs)
