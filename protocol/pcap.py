"""pcap capture of I2C messages, LINKTYPE_I2C_LINUX (209), with virtual nanosecond timestamps.

One packet per message: the Linux I2C pseudo-header (bus number, 1 byte; flags, 4 bytes
big-endian, ``I2C_M_RD`` = 0x0001 for a read) followed by the address byte (``addr << 1 | R/W``)
and the data bytes that actually moved. The file uses the nanosecond pcap magic ``a1b23c4d``,
which Wireshark/tshark read natively, so the emulator's integer-ns clock is kept exactly.
ACK/NACK bits have no place in this format; the VCD trace shows them.
"""

from __future__ import annotations

import struct
from collections.abc import Iterator
from dataclasses import dataclass
from typing import BinaryIO

from construct import Bytes, Const, ConstructError, Int8ub, Int16ul, Int32sl, Int32ub, Int32ul
from construct import Struct as CStruct

from protocol.errors import FieldRangeError, TruncatedError, UnknownCommandError
from protocol.timing import BusTiming, StretchMap
from protocol.transaction import MessageResult, TransactionResult

LINKTYPE_I2C_LINUX = 209
PCAP_MAGIC_NS = 0xA1B23C4D
PCAP_VERSION = (2, 4)
SNAPLEN = 65535
NS_PER_S = 1_000_000_000
BUS_MAX = 0xFF
PSEUDO_HEADER_LEN = 5

GlobalHeader = CStruct(
    "magic" / Const(PCAP_MAGIC_NS, Int32ul),
    "version_major" / Const(PCAP_VERSION[0], Int16ul),
    "version_minor" / Const(PCAP_VERSION[1], Int16ul),
    "thiszone" / Const(0, Int32sl),
    "sigfigs" / Const(0, Int32ul),
    "snaplen" / Int32ul,
    "network" / Const(LINKTYPE_I2C_LINUX, Int32ul),
)

I2CPacket = CStruct(
    "bus" / Int8ub,
    "flags" / Int32ub,
    "wire" / Bytes(lambda ctx: ctx._.incl_len - PSEUDO_HEADER_LEN),
)

RecordHeader = CStruct(
    "ts_sec" / Int32ul,
    "ts_nsec" / Int32ul,
    "incl_len" / Int32ul,
    "orig_len" / Int32ul,
)
RECORD_HEADER_LEN = RecordHeader.sizeof()
Record = CStruct(*RecordHeader.subcons, "packet" / I2CPacket)
#: The same record head as struct images (construct stays the definition; tests/protocol/
#: test_pcap_fast.py checks the two agree): a construct build per message cost ~60 us.
_RECORD_HEAD_IMAGE = struct.Struct("<IIII")
_PSEUDO_HEADER_IMAGE = struct.Struct(">BI")


@dataclass(frozen=True, slots=True)
class PcapPacket:
    """One decoded packet: virtual time, bus, Linux flags, address byte + data."""

    t_ns: int
    bus: int
    flags: int
    wire: bytes


class PcapWriter:
    """Writes the global header at once, then one packet per :meth:`message`."""

    def __init__(self, fp: BinaryIO, *, bus: int = 0) -> None:
        if not 0 <= bus <= BUS_MAX:
            raise FieldRangeError("bus", f"{bus} not in 0..{BUS_MAX}")
        self._fp = fp
        self.bus = bus
        self._timing: BusTiming | None = None
        self._start_byte_ns = (0, 0)
        fp.write(GlobalHeader.build({"snaplen": SNAPLEN}))

    def message(self, t_ns: int, msg: MessageResult) -> None:
        """One packet for one message, stamped ``t_ns`` (virtual ns since the run began)."""
        self._fp.write(self._packet(t_ns, msg))

    def _packet(self, t_ns: int, msg: MessageResult) -> bytes:
        if t_ns < 0:
            raise FieldRangeError("t_ns", f"{t_ns} is negative")
        m = msg.message
        wire = bytes((m.address_byte,)) + msg.data
        n = PSEUDO_HEADER_LEN + len(wire)
        sec, nsec = divmod(t_ns, NS_PER_S)
        return record_image(sec, nsec, n, self.bus, m.flags, wire)

    def transaction(
        self,
        t_ns: int,
        result: TransactionResult,
        *,
        timing: BusTiming | None = None,
        stretch: StretchMap | None = None,
    ) -> None:
        """Every message of ``result``; with ``timing`` each is stamped at its own (repeated)
        START by the bus timing rule, otherwise all at ``t_ns``."""
        t = t_ns
        if timing is None:
            for m in result.messages:
                self.message(t, m)
            return
        if timing is not self._timing:  # BusTiming is frozen: its durations are read once
            self._timing, self._start_byte_ns = timing, (timing.start_ns, timing.byte_ns)
        start_ns, byte_ns = self._start_byte_ns
        per_message: dict[int, int] = {}
        for (mi, _), v in (stretch or {}).items():
            per_message[mi] = per_message.get(mi, 0) + v
        packets = []
        for i, m in enumerate(result.messages):
            packets.append(self._packet(t, m))
            t += start_ns + byte_ns * m.wire_bytes + per_message.get(i, 0)
        self._fp.write(b"".join(packets))  # one write per transaction: same bytes, fewer calls

    def flush(self) -> None:
        self._fp.flush()


def record_image(sec: int, nsec: int, n: int, bus: int, flags: int, wire: bytes) -> bytes:
    """``Record.build`` of one packet; fields outside the struct's range go to construct, which
    raises its own error."""
    try:
        head = _RECORD_HEAD_IMAGE.pack(sec, nsec, n, n)
        return head + _PSEUDO_HEADER_IMAGE.pack(bus, flags) + wire
    except struct.error:
        packet = {"bus": bus, "flags": flags, "wire": wire}
        return bytes(
            Record.build(
                {"ts_sec": sec, "ts_nsec": nsec, "incl_len": n, "orig_len": n, "packet": packet}
            )
        )


def read_pcap(data: bytes) -> Iterator[PcapPacket]:
    """Decode a capture written by :class:`PcapWriter` (nanosecond magic, linktype 209)."""
    data = bytes(data)
    try:
        GlobalHeader.parse(data)
    except ConstructError as e:
        raise UnknownCommandError("pcap.header", str(e).split("\n")[-1]) from None
    pos = GlobalHeader.sizeof()
    while pos < len(data):
        try:
            rec = Record.parse(data[pos:])
        except ConstructError as e:
            raise TruncatedError("pcap.record", str(e).split("\n")[-1]) from None
        if rec.incl_len < PSEUDO_HEADER_LEN:
            raise TruncatedError("pcap.record.incl_len", f"{rec.incl_len} < pseudo-header")
        pos += RECORD_HEADER_LEN + rec.incl_len
        p = rec.packet
        yield PcapPacket(rec.ts_sec * NS_PER_S + rec.ts_nsec, p.bus, p.flags, bytes(p.wire))
