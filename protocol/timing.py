"""Bit timing of an I2C transaction, shared by the virtual bus and the VCD writer.

One rule, used everywhere a duration is charged or drawn (times in nanoseconds):

- START and repeated START each take one bit time;
- every byte takes nine bit times (eight data bits and the ACK/NACK bit);
- a slave may stretch SCL low after the ACK bit of a byte (``stretch`` below);
- STOP takes one bit time.

So a 6-byte write (address + 5 data bytes) at 100 kHz takes 1 + 6*9 + 1 = 56 bit times = 560 us.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

STANDARD_MODE_HZ = 100_000
FAST_MODE_HZ = 400_000

#: (message index, byte index) -> extra SCL-low time in ns after that byte's ACK bit.
#: Byte index 0 is the address byte of the message; data bytes follow from 1.
StretchMap = Mapping[tuple[int, int], int]


@dataclass(frozen=True, slots=True)
class BusTiming:
    """Durations of the bus conditions at one SCL rate."""

    bus_hz: int = STANDARD_MODE_HZ

    def __post_init__(self) -> None:
        if self.bus_hz <= 0 or 1_000_000_000 % self.bus_hz:
            raise ValueError(f"bus_hz: {self.bus_hz} must be a positive divisor of 1e9")

    @property
    def bit_ns(self) -> int:
        return 1_000_000_000 // self.bus_hz

    @property
    def start_ns(self) -> int:
        return self.bit_ns

    @property
    def restart_ns(self) -> int:
        return self.bit_ns

    @property
    def stop_ns(self) -> int:
        return self.bit_ns

    @property
    def byte_ns(self) -> int:
        return 9 * self.bit_ns

    def transaction_ns(
        self, bytes_per_message: list[int], stretch: StretchMap | None = None
    ) -> int:
        """Duration of a transaction whose messages moved these many bytes (address included)."""
        total = self.start_ns + self.stop_ns + self.restart_ns * (len(bytes_per_message) - 1)
        total += self.byte_ns * sum(bytes_per_message)
        if stretch:
            total += sum(stretch.values())
        return total
