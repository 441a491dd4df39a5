"""I2C messages and transactions in the vocabulary of smbus2 / Linux ``i2c_rdwr``.

A :class:`I2CMessage` is one address phase plus its data (a write carries bytes, a read asks for a
count). A :class:`Transaction` is messages joined by repeated START, ended by one STOP. The outcome
of running a transaction on a bus is a :class:`TransactionResult`: for every message whether the
address was ACKed, the bytes that actually moved and the ACK/NACK bit of each of them.

These are values: frozen, hashable, comparable. Timestamps travel beside them, never inside.
"""

from __future__ import annotations

from dataclasses import dataclass, field

I2C_M_RD = 0x0001
ADDR_MIN = 0x00
ADDR_MAX = 0x7F
GENERAL_CALL = 0x00


def _check_addr(addr: int) -> None:
    if not isinstance(addr, int) or not ADDR_MIN <= addr <= ADDR_MAX:
        raise ValueError(f"addr: {addr!r} is not a 7-bit I2C address (0x00..0x7f)")


@dataclass(frozen=True, slots=True)
class I2CMessage:
    """One message: ``write(addr, buf)`` or ``read(addr, n)``."""

    addr: int
    is_read: bool
    data: bytes = b""
    length: int = 0

    def __post_init__(self) -> None:
        _check_addr(self.addr)
        if self.is_read:
            if self.data:
                raise ValueError("data: a read message carries no data, only a length")
            if self.length < 1:
                raise ValueError(f"length: a read needs at least one byte, got {self.length}")
        else:
            object.__setattr__(self, "data", bytes(self.data))
            object.__setattr__(self, "length", len(self.data))

    @classmethod
    def write(cls, addr: int, buf: bytes | bytearray | list[int]) -> I2CMessage:
        return cls(addr, False, bytes(buf), len(buf))

    @classmethod
    def read(cls, addr: int, length: int) -> I2CMessage:
        return cls(addr, True, b"", length)

    @property
    def flags(self) -> int:
        """Linux ``i2c_msg.flags`` (``I2C_M_RD`` for a read)."""
        return I2C_M_RD if self.is_read else 0

    @property
    def address_byte(self) -> int:
        """The byte on the wire after START: 7-bit address then R/W (1 = read)."""
        return (self.addr << 1) | int(self.is_read)

    def __bytes__(self) -> bytes:
        return self.data


@dataclass(frozen=True, slots=True)
class Transaction:
    """Messages joined by repeated START; the bus ends it with STOP."""

    messages: tuple[I2CMessage, ...]

    def __post_init__(self) -> None:
        if not self.messages:
            raise ValueError("messages: a transaction needs at least one message")
        object.__setattr__(self, "messages", tuple(self.messages))

    def __iter__(self):  # type: ignore[no-untyped-def]
        return iter(self.messages)

    def __len__(self) -> int:
        return len(self.messages)


def i2c_rdwr(*msgs: I2CMessage) -> Transaction:
    """Join messages into one transaction, as smbus2's ``i2c_rdwr(*msgs)`` does."""
    return Transaction(tuple(msgs))


@dataclass(frozen=True, slots=True)
class MessageResult:
    """What happened to one message on the wire.

    ``address_ack`` is the slave's answer to the address byte. ``data`` holds the bytes that
    actually moved: for a write, the bytes sent up to and including the first NACKed one (the
    master stops there); for a read, the bytes received. ``acks`` has one entry per byte of
    ``data``: for a write the slave's ACK (True) or NACK (False); for a read the master's
    (True for every byte but the last, which a master NACKs).
    """

    message: I2CMessage
    address_ack: bool
    data: bytes = b""
    acks: tuple[bool, ...] = field(default=())

    @property
    def complete(self) -> bool:
        if not self.address_ack:
            return False
        if self.message.is_read:
            return len(self.data) == self.message.length
        return len(self.data) == self.message.length and all(self.acks)

    @property
    def wire_bytes(self) -> int:
        """Bytes clocked on the bus for this message, the address byte included."""
        return 1 + len(self.data)


@dataclass(frozen=True, slots=True)
class TransactionResult:
    """Outcome of a transaction: one :class:`MessageResult` per message that was started.

    A master abandons a transaction at the first NACK (address or data), so ``messages`` may be
    shorter than ``transaction.messages``.
    """

    transaction: Transaction
    messages: tuple[MessageResult, ...]

    @property
    def ok(self) -> bool:
        return len(self.messages) == len(self.transaction.messages) and all(
            m.complete for m in self.messages
        )

    @property
    def read_data(self) -> tuple[bytes, ...]:
        """Data of each read message, in order."""
        return tuple(m.data for m in self.messages if m.message.is_read)

    def first_nack(self) -> tuple[int, int] | None:
        """(message index, byte index) of the first NACK, byte 0 being the address; else None."""
        for i, m in enumerate(self.messages):
            if not m.address_ack:
                return (i, 0)
            if not m.message.is_read:
                for j, a in enumerate(m.acks):
                    if not a:
                        return (i, j + 1)
        return None
