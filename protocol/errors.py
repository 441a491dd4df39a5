"""Exceptions raised by protocol decoders.

Every decoder error names the field it failed on, so a user reading a bad capture knows which byte
to look at. All derive from :class:`ProtocolError`, itself a ``ValueError``.
"""

from __future__ import annotations


class ProtocolError(ValueError):
    """A byte string that is not a valid frame of this protocol."""

    def __init__(self, field: str, reason: str) -> None:
        super().__init__(f"{field}: {reason}")
        self.field = field
        self.reason = reason


class TruncatedError(ProtocolError):
    """Fewer bytes than the frame needs."""


class OverlongError(ProtocolError):
    """More bytes than the frame holds."""


class PecError(ProtocolError):
    """The SMBus PEC byte does not match the transaction's bytes."""


class UnknownCommandError(ProtocolError):
    """A command, register or opcode value that the protocol does not define."""


class FieldRangeError(ProtocolError):
    """A value outside the range its field can carry (raised when building)."""


class ReservedBitsError(ProtocolError):
    """A reserved bit or field that must be zero is not."""


class ReplyError(ProtocolError):
    """A peer (e.g. a Bus Pirate) answered with a byte the protocol does not allow there."""
