"""Shared test helper in the style of construct's ``declarativeunittest.common``.

One call checks build, parse and size, so each frame case is one line.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any


def common(
    build: Callable[[Any], bytes], parse: Callable[[bytes], Any], obj: Any, wire: bytes, size: int
) -> None:
    """``build(obj) == wire``, ``parse(wire) == obj`` and ``len(wire) == size``."""
    assert build(obj) == wire, f"build: {build(obj).hex(' ')} != {wire.hex(' ')}"
    assert parse(wire) == obj
    assert len(wire) == size


def hexbytes(text: str) -> bytes:
    """``"20 01 ff"`` -> ``b"\\x20\\x01\\xff"``."""
    return bytes.fromhex(text.replace(" ", ""))
