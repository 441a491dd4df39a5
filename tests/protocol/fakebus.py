"""A byte-level fake I2C bus implementing ``protocol.buspirate.I2COps``, for back-to-back tests.

Slaves are simple: they ACK every byte (unless told to NACK one), record what they were written
and clock out a fixed reply on reads. Only the OS boundary is faked; the codec runs for real.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class FakeSlave:
    reply: bytes = b""
    nack_write_at: int | None = None  # index of the written data byte to NACK
    written: list[bytes] = field(default_factory=list)
    _cur: bytearray = field(default_factory=bytearray)
    _rd: int = 0

    def begin(self) -> None:
        self._cur = bytearray()
        self._rd = 0

    def write(self, byte: int) -> bool:
        if self.nack_write_at is not None and len(self._cur) == self.nack_write_at:
            return False
        self._cur.append(byte)
        return True

    def read(self) -> int:
        b = self.reply[self._rd] if self._rd < len(self.reply) else 0xFF
        self._rd += 1
        return b

    def end(self) -> None:
        if self._cur:
            self.written.append(bytes(self._cur))
        self._cur = bytearray()


@dataclass
class FakeBus:
    slaves: dict[int, FakeSlave]
    log: list[str] = field(default_factory=list)
    _target: FakeSlave | None = None
    _want_addr: bool = False

    def start(self) -> None:
        self.log.append("S")
        if self._target is not None:
            self._target.end()
        self._want_addr = True

    def stop(self) -> None:
        self.log.append("P")
        if self._target is not None:
            self._target.end()
        self._target = None

    def write_byte(self, byte: int) -> bool:
        if self._want_addr:
            self._want_addr = False
            self._target = self.slaves.get(byte >> 1)
            self.log.append(f"A{byte:02x}{'+' if self._target else '-'}")
            if self._target is not None:
                self._target.begin()
            return self._target is not None
        ack = self._target.write(byte) if self._target is not None else False
        self.log.append(f"W{byte:02x}{'+' if ack else '-'}")
        return ack

    def read_byte(self) -> int:
        b = self._target.read() if self._target is not None else 0xFF
        self.log.append(f"R{b:02x}")
        return b

    def master_ack(self, ack: bool) -> None:
        self.log.append("ack" if ack else "nack")
