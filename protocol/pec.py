"""SMBus Packet Error Code: CRC-8, polynomial x^8 + x^2 + x + 1 (0x07), init 0, no reflection.

SMBus computes the PEC over every byte of the transaction as it appears on the wire, each address
byte (``addr << 1 | R/W``) included — also the repeated-START address of a read. Both sides use the
same crcmod object: the master over whole frames (:func:`pec`), the slave byte by byte in its ISR
(:class:`Pec`), so the two cannot drift apart.
"""

from __future__ import annotations

from collections.abc import Iterable

import crcmod

#: crcmod spells the polynomial with its x^8 term.
PEC_POLY = 0x107
PEC_INIT = 0x00
PEC_XOR_OUT = 0x00
BYTE_MASK = 0xFF

_crc8 = crcmod.mkCrcFun(PEC_POLY, initCrc=PEC_INIT, rev=False, xorOut=PEC_XOR_OUT)
_CRC8_TEMPLATE = crcmod.Crc(PEC_POLY, initCrc=PEC_INIT, rev=False, xorOut=PEC_XOR_OUT)


def pec(data: bytes | bytearray | Iterable[int]) -> int:
    """PEC of ``data`` (all wire bytes of the transaction before the PEC byte)."""
    return _crc8(bytes(data))


class Pec:
    """Incremental PEC for a byte-at-a-time receiver (the slave's MSSP ISR).

    >>> p = Pec(); p.update(0x20); p.update(b"\\x01"); p.value == pec(b"\\x20\\x01")
    True
    """

    __slots__ = ("_crc",)

    def __init__(self, data: bytes | bytearray | Iterable[int] = b"") -> None:
        self._crc = _CRC8_TEMPLATE.new()
        self.update(data)

    def update(self, data: int | bytes | bytearray | Iterable[int]) -> Pec:
        """Fold in one byte (an int) or several; returns self so calls chain."""
        if isinstance(data, int):
            if not 0 <= data <= BYTE_MASK:
                raise ValueError(f"byte: {data!r} is not a byte (0..255)")
            data = bytes((data,))
        self._crc.update(bytes(data))
        return self

    @property
    def value(self) -> int:
        """The PEC of everything folded in so far."""
        return int(self._crc.crcValue)

    def matches(self, received: int) -> bool:
        """True when ``received`` is the PEC of the bytes folded in so far."""
        return self.value == received

    def reset(self) -> None:
        """Start a new transaction (on every START)."""
        self._crc = _CRC8_TEMPLATE.new()

    def copy(self) -> Pec:
        twin = Pec()
        twin._crc = self._crc.copy()
        return twin
