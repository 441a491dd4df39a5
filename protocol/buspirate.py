"""Bus Pirate v3/v4 binary I2C mode (BBIO1 / I2C1): both sides of the serial link, no I/O.

Host side: *plans* are generators that yield :class:`Step` (bytes to send, how many reply bytes
to read) and receive the reply bytes, so a caller can drive them over any port, one step at a
time, and a plan can stop early (a NACKed byte ends the transaction with STOP).
:func:`run_plan` drives a plan with an injected ``exchange`` callable.

Device side: :class:`BusPirateDevice` consumes host bytes and returns reply bytes, calling an
injected :class:`I2COps` object for the bus operations — enough to emulate a Bus Pirate on a pty.

Command set (dangerousprototypes "Bus Pirate binary I2C mode"; community firmware ``binI2C.c``):

=========  =====================================  ===========================================
byte       meaning                                reply
=========  =====================================  ===========================================
0x00       (terminal) x20 enter bitbang; (bitbang/I2C) reset to bitbang   ``BBIO1``
0x02       (bitbang) enter I2C mode               ``I2C1``
0x0F       (bitbang) reset to the user terminal   0x01
0x01       (I2C) mode id                          ``I2C1``
0x02/0x03  START (repeated START if the bus is busy) / STOP        0x01
0x04       read one byte                          the byte (then send 0x06 ACK / 0x07 NACK)
0x06/0x07  ACK / NACK the byte just read          0x01
0x08       write-then-read: 08 wlen_hi wlen_lo rlen_hi rlen_lo data...  0x01 + read bytes,
           (START, write, read, STOP; *no* repeated START)  0x00 on a NACK or a length > 4096
0x1x       bulk write of x+1 (1..16) bytes        0x01, then 0x00 ACK / 0x01 NACK per byte
0x4x       peripherals: 0100 power pullups aux cs 0x01
0x60-0x63  speed 5 kHz / 50 kHz / 100 kHz / 400 kHz   0x01
other      unknown                                0x00 (``strict=False``) or UnknownCommandError
=========  =====================================  ===========================================
"""

from __future__ import annotations

from collections.abc import Callable, Generator
from dataclasses import dataclass
from enum import Enum
from typing import Protocol, TypeVar

from construct import (
    BitStruct,
    Bytes,
    Const,
    ConstructError,
    Flag,
    Int16ub,
    Nibble,
    Rebuild,
    Struct,
    len_,
    this,
)

from protocol.errors import (
    FieldRangeError,
    OverlongError,
    ReplyError,
    TruncatedError,
    UnknownCommandError,
)
from protocol.transaction import MessageResult, Transaction, TransactionResult

BBIO_RESET = 0x00
BBIO_ENTER_I2C = 0x02
BBIO_HW_RESET = 0x0F
BBIO_ID = b"BBIO1"
I2C_ID = b"I2C1"
ENTER_TRIES = 20  # 0x00 bytes the terminal needs before it answers BBIO1

CMD_ID = 0x01
CMD_START = 0x02
CMD_STOP = 0x03
CMD_READ = 0x04
CMD_ACK = 0x06
CMD_NACK = 0x07
CMD_WRITE_THEN_READ = 0x08
OP_BULK_WRITE = 0x1
OP_PERIPHERALS = 0x4
OP_SPEED = 0x6
SPEED_CODE_MASK = 0x03
NIBBLE = 4
LOW_NIBBLE_MASK = 0x0F

REPLY_OK = 0x01
REPLY_FAIL = 0x00
BIT_ACK = 0x00
BIT_NACK = 0x01

BULK_MAX = 16
WRITE_THEN_READ_MAX = 4096

#: Bus Pirate speed codes (0x60 | code).
SPEED_CODES = {5_000: 0, 50_000: 1, 100_000: 2, 400_000: 3}
SPEED_HZ = {code: hz for hz, code in SPEED_CODES.items()}

# --- command encodings (construct) -------------------------------------------------------------

BulkWrite = Struct(
    "op" / BitStruct("code" / Const(OP_BULK_WRITE, Nibble), "count_m1" / Nibble),
    "data" / Bytes(this.op.count_m1 + 1),
)

Peripherals = BitStruct(
    "code" / Const(OP_PERIPHERALS, Nibble),
    "power" / Flag,
    "pullups" / Flag,
    "aux" / Flag,
    "cs" / Flag,
)

WriteThenReadLengths = Struct("wlen" / Int16ub, "rlen" / Int16ub)
WTR_HEADER_LEN = WriteThenReadLengths.sizeof()

WriteThenRead = Struct(
    "cmd" / Const(bytes([CMD_WRITE_THEN_READ])),
    "wlen" / Rebuild(Int16ub, len_(this.data)),
    "rlen" / Int16ub,
    "data" / Bytes(this.wlen),
)


def bulk_write(data: bytes) -> bytes:
    """``0x1x`` + 1..16 bytes."""
    data = bytes(data)
    if not 1 <= len(data) <= BULK_MAX:
        raise FieldRangeError("buspirate.bulk_write", f"{len(data)} bytes, need 1..{BULK_MAX}")
    # The image of BulkWrite, built by hand: construct's build leaves a reference cycle per
    # call (context <-> stream) for the collector, two per transaction on the serial path.
    # tests/protocol/test_buspirate.py checks it against BulkWrite.build for every length.
    return bytes((OP_BULK_WRITE << 4 | (len(data) - 1),)) + data


def speed(bus_hz: int) -> bytes:
    """``0x6x`` for one of the four Bus Pirate rates."""
    if bus_hz not in SPEED_CODES:
        raise FieldRangeError("buspirate.speed", f"{bus_hz} Hz not one of {sorted(SPEED_CODES)}")
    return bytes([(OP_SPEED << NIBBLE) | SPEED_CODES[bus_hz]])


def peripherals(*, power: bool, pullups: bool, aux: bool = False, cs: bool = False) -> bytes:
    """``0100wxyz``: power supplies, pull-up resistors, AUX pin, CS pin."""
    return bytes(Peripherals.build({"power": power, "pullups": pullups, "aux": aux, "cs": cs}))


def write_then_read(data: bytes, rlen: int) -> bytes:
    """``0x08``: START, write ``data`` (address byte first), read ``rlen`` bytes, STOP."""
    data = bytes(data)
    for name, n in (("wlen", len(data)), ("rlen", rlen)):
        if not 0 <= n <= WRITE_THEN_READ_MAX:
            raise FieldRangeError(f"buspirate.write_then_read.{name}", f"{n} > 4096")
    return bytes(WriteThenRead.build({"rlen": rlen, "data": data}))


def _check_len(reply: bytes, n: int, field: str) -> None:
    if len(reply) < n:
        raise TruncatedError(field, f"expected {n} reply byte(s), got {len(reply)}")
    if len(reply) > n:
        raise OverlongError(field, f"expected {n} reply byte(s), got {len(reply)}")


def expect_ok(reply: bytes, what: str) -> None:
    """A one-byte 0x01 reply (START, STOP, ACK, NACK, speed, peripherals)."""
    field = f"buspirate.{what}"
    _check_len(reply, 1, field)
    if reply[0] != REPLY_OK:
        raise ReplyError(field, f"expected 0x01, got 0x{reply[0]:02x}")


def decode_bulk_write_reply(reply: bytes, count: int) -> tuple[bool, ...]:
    """0x01 then one 0x00 (ACK) / 0x01 (NACK) per byte -> ACK flags."""
    field = "buspirate.bulk_write"
    _check_len(reply, 1 + count, field)
    if reply[0] != REPLY_OK:
        raise ReplyError(field, f"expected 0x01, got 0x{reply[0]:02x}")
    bad = [b for b in reply[1:] if b not in (BIT_ACK, BIT_NACK)]
    if bad:
        raise ReplyError(f"{field}.ack", f"0x{bad[0]:02x} is neither ACK 0x00 nor NACK 0x01")
    return tuple(b == BIT_ACK for b in reply[1:])


def decode_write_then_read_reply(reply: bytes, rlen: int) -> bytes | None:
    """0x01 + ``rlen`` bytes -> the bytes; a lone 0x00 (NACK or bad length) -> None."""
    field = "buspirate.write_then_read"
    if reply[:1] == bytes([REPLY_FAIL]):
        _check_len(reply, 1, field)
        return None
    _check_len(reply, 1 + rlen, field)
    if reply[0] != REPLY_OK:
        raise ReplyError(field, f"expected 0x01 or 0x00, got 0x{reply[0]:02x}")
    return bytes(reply[1:])


# --- host side: plans --------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Step:
    """Send ``send``, then read ``reply_len`` bytes (``exact=False``: up to that many — a short
    read after a timeout is an answer, not an error)."""

    send: bytes
    reply_len: int
    exact: bool = True
    what: str = ""


R = TypeVar("R")
Plan = Generator[Step, bytes, R]


def run_plan(plan: Plan[R], exchange: Callable[[Step], bytes]) -> R:
    """Drive a plan to its end: ``exchange(step)`` does the I/O and returns the reply."""
    try:
        step = next(plan)
        while True:
            step = plan.send(exchange(step))
    except StopIteration as done:
        return done.value  # type: ignore[no-any-return]


def enter_i2c_plan(
    *, bus_hz: int = 100_000, power: bool = False, pullups: bool = False
) -> Plan[None]:
    """Terminal or bitbang -> binary I2C mode at ``bus_hz`` with the given peripherals.

    Sends single 0x00 bytes until ``BBIO1`` (at most 20), tolerates extra ``BBIO1`` echoes before
    ``I2C1``, then sets speed and peripherals.
    """
    speed_cmd = speed(bus_hz)  # validate before touching the port
    buf = b""
    for _ in range(ENTER_TRIES):
        buf += yield Step(bytes([BBIO_RESET]), len(BBIO_ID), exact=False, what="enter bitbang")
        if BBIO_ID in buf:
            break
    else:
        raise ReplyError("buspirate.bbio", f"no BBIO1 after {ENTER_TRIES} 0x00 bytes: {buf!r}")
    buf = buf[buf.index(BBIO_ID) + len(BBIO_ID) :]
    buf += yield Step(bytes([BBIO_ENTER_I2C]), len(I2C_ID), exact=False, what="enter I2C")
    for _ in range(ENTER_TRIES):
        stripped = buf
        while stripped.startswith(BBIO_ID):
            stripped = stripped[len(BBIO_ID) :]
        if stripped.startswith(I2C_ID):
            if len(stripped) > len(I2C_ID):
                raise OverlongError("buspirate.i2c1", f"bytes after I2C1: {stripped!r}")
            break
        if not (BBIO_ID + I2C_ID).startswith(stripped) and not I2C_ID.startswith(stripped):
            raise ReplyError("buspirate.i2c1", f"expected I2C1, got {buf!r}")
        buf += yield Step(b"", len(I2C_ID), exact=False, what="enter I2C (more)")
    else:
        raise TruncatedError("buspirate.i2c1", f"no I2C1 reply: {buf!r}")
    expect_ok((yield Step(speed_cmd, 1, what="speed")), "speed")
    expect_ok(
        (yield Step(peripherals(power=power, pullups=pullups), 1, what="peripherals")),
        "peripherals",
    )


def exit_plan() -> Plan[None]:
    """Binary I2C -> bitbang -> user terminal (0x00, then 0x0F)."""
    reply = yield Step(bytes([BBIO_RESET]), len(BBIO_ID), what="exit to bitbang")
    if reply != BBIO_ID:
        raise ReplyError("buspirate.bbio", f"expected BBIO1, got {reply!r}")
    expect_ok((yield Step(bytes([BBIO_HW_RESET]), 1, what="reset")), "reset")


def _write_bytes(data: bytes, chunk: int) -> Plan[tuple[bytes, tuple[bool, ...]]]:
    """Bulk-write ``data``; stop after the chunk holding the first NACK."""
    moved = bytearray()
    acks: list[bool] = []
    for i in range(0, len(data), chunk):
        part = data[i : i + chunk]
        got = decode_bulk_write_reply(
            (yield Step(bulk_write(part), 1 + len(part), what="write")), len(part)
        )
        for byte, ack in zip(part, got, strict=True):
            moved.append(byte)
            acks.append(ack)
            if not ack:
                return bytes(moved), tuple(acks)
    return bytes(moved), tuple(acks)


def transaction_plan(txn: Transaction, *, chunk: int = BULK_MAX) -> Plan[TransactionResult]:
    """One :class:`Transaction` as Bus Pirate commands; returns its :class:`TransactionResult`.

    The address byte goes alone (an absent slave ends the transaction cleanly); data bytes go in
    bulk writes of ``chunk`` bytes. After a NACK the plan sends STOP and returns; bytes later in
    the same chunk were already clocked by the Bus Pirate and are left out of the result (pass
    ``chunk=1`` for byte-exact behaviour on a data NACK). Reads go byte by byte, ACKing all but
    the last.
    """
    if not 1 <= chunk <= BULK_MAX:
        raise FieldRangeError("buspirate.chunk", f"{chunk} not in 1..{BULK_MAX}")
    results: list[MessageResult] = []
    for i, msg in enumerate(txn.messages):
        expect_ok((yield Step(bytes([CMD_START]), 1, what="start")), "start")
        _, addr_acks = yield from _write_bytes(bytes([msg.address_byte]), 1)
        if not addr_acks[0]:
            results.append(MessageResult(msg, False))
            break
        if msg.is_read:
            data = bytearray()
            for j in range(msg.length):
                ack_cmd = CMD_NACK if j == msg.length - 1 else CMD_ACK
                reply = yield Step(bytes([CMD_READ, ack_cmd]), 2, what=f"read {i}.{j}")
                _check_len(reply, 2, "buspirate.read")
                expect_ok(reply[1:], "read.ack")
                data.append(reply[0])
            acks = (True,) * (msg.length - 1) + (False,)
            results.append(MessageResult(msg, True, bytes(data), acks))
        else:
            moved, wacks = yield from _write_bytes(msg.data, chunk)
            results.append(MessageResult(msg, True, moved, wacks))
            if not all(wacks):
                break
    expect_ok((yield Step(bytes([CMD_STOP]), 1, what="stop")), "stop")
    return TransactionResult(txn, tuple(results))


# --- device side -------------------------------------------------------------------------------


class I2COps(Protocol):
    """The bus operations a Bus Pirate performs for its host (the emulator implements them)."""

    def start(self) -> None: ...

    def stop(self) -> None: ...

    def write_byte(self, byte: int) -> bool:
        """Clock a byte out; True when the slave ACKed."""
        ...

    def read_byte(self) -> int: ...

    def master_ack(self, ack: bool) -> None: ...


class Mode(Enum):
    TERMINAL = "terminal"
    BITBANG = "bitbang"
    I2C = "i2c"


_Co = Generator[None, int, None]


class BusPirateDevice:
    """Pure state machine of a Bus Pirate in binary I2C mode: ``feed(host bytes) -> reply``.

    Starts in the user terminal (``mode=Mode.TERMINAL``), which needs 20 0x00 bytes. With
    ``strict=True`` (default) an unknown command raises :class:`UnknownCommandError`; with
    ``strict=False`` it is answered 0x00 as the firmware does. Unsupported modes (SPI, UART, ...),
    the sniffer and the extended AUX command count as unknown.
    """

    def __init__(self, ops: I2COps, *, strict: bool = True, mode: Mode = Mode.TERMINAL) -> None:
        self.ops = ops
        self.strict = strict
        self.mode = mode
        self.bus_hz = SPEED_HZ[SPEED_CODES[100_000]]
        self.power = self.pullups = self.aux = self.cs = False
        self._out = bytearray()
        self._co = self._new_co()

    def feed(self, data: bytes) -> bytes:
        """Consume host bytes; return every reply byte they caused, in order."""
        try:
            for byte in bytes(data):
                self._co.send(byte)
        except (UnknownCommandError, FieldRangeError) as e:
            # The offending byte is dropped, the mode kept; replies already due ride on the error.
            self._co = self._new_co()
            e.partial_reply = bytes(self._out)  # type: ignore[union-attr]
            self._out.clear()
            raise
        out = bytes(self._out)
        self._out.clear()
        return out

    def _new_co(self) -> _Co:
        co = self._run()
        next(co)
        return co

    def _unknown(self, byte: int) -> None:
        if self.strict:
            raise UnknownCommandError(
                f"buspirate.{self.mode.value}.command", f"0x{byte:02x} is not supported"
            )
        self._out.append(REPLY_FAIL)

    def _run(self) -> _Co:
        zeros = 0
        while True:
            byte = yield
            if self.mode is Mode.TERMINAL:
                zeros = zeros + 1 if byte == BBIO_RESET else 0
                if zeros >= ENTER_TRIES:
                    zeros = 0
                    self.mode = Mode.BITBANG
                    self._out += BBIO_ID
            elif self.mode is Mode.BITBANG:
                self._bitbang(byte)
            else:
                yield from self._i2c(byte)

    def _bitbang(self, byte: int) -> None:
        if byte == BBIO_RESET:
            self._out += BBIO_ID
        elif byte == BBIO_ENTER_I2C:
            self.mode = Mode.I2C
            self._out += I2C_ID
        elif byte == BBIO_HW_RESET:
            self.mode = Mode.TERMINAL
            self._out.append(REPLY_OK)
        else:
            self._unknown(byte)

    def _i2c(self, byte: int) -> _Co:
        op = byte >> NIBBLE
        if byte == BBIO_RESET:
            self.mode = Mode.BITBANG
            self._out += BBIO_ID
        elif byte == CMD_ID:
            self._out += I2C_ID
        elif byte == CMD_START:
            self.ops.start()
            self._out.append(REPLY_OK)
        elif byte == CMD_STOP:
            self.ops.stop()
            self._out.append(REPLY_OK)
        elif byte == CMD_READ:
            self._out.append(self.ops.read_byte())
        elif byte in (CMD_ACK, CMD_NACK):
            self.ops.master_ack(byte == CMD_ACK)
            self._out.append(REPLY_OK)
        elif byte == CMD_WRITE_THEN_READ:
            yield from self._write_then_read()
        elif op == OP_BULK_WRITE:
            self._out.append(REPLY_OK)
            for _ in range((byte & LOW_NIBBLE_MASK) + 1):
                data = yield
                self._out.append(BIT_ACK if self.ops.write_byte(data) else BIT_NACK)
        elif op == OP_PERIPHERALS:
            p = Peripherals.parse(bytes([byte]))
            self.power, self.pullups, self.aux, self.cs = p.power, p.pullups, p.aux, p.cs
            self._out.append(REPLY_OK)
        elif op == OP_SPEED and (not self.strict or byte & LOW_NIBBLE_MASK <= SPEED_CODE_MASK):
            self.bus_hz = SPEED_HZ[byte & SPEED_CODE_MASK]  # firmware masks the low two bits
            self._out.append(REPLY_OK)
        else:
            self._unknown(byte)

    def _write_then_read(self) -> _Co:
        header = bytearray()
        for _ in range(WTR_HEADER_LEN):
            header.append((yield))
        lengths = WriteThenReadLengths.parse(bytes(header))
        wlen, rlen = int(lengths.wlen), int(lengths.rlen)
        if wlen > WRITE_THEN_READ_MAX or rlen > WRITE_THEN_READ_MAX:
            if self.strict:
                raise FieldRangeError("buspirate.write_then_read", f"wlen {wlen} / rlen {rlen}")
            self._out.append(REPLY_FAIL)  # as the firmware: data bytes are then read as commands
            return
        data = bytearray()
        for _ in range(wlen):
            data.append((yield))
        self.ops.start()
        for b in data:
            if not self.ops.write_byte(b):
                self._out.append(REPLY_FAIL)  # firmware sends no STOP here; the host should
                return
        read = bytearray()
        for j in range(rlen):
            read.append(self.ops.read_byte())
            self.ops.master_ack(j < rlen - 1)
        self.ops.stop()
        self._out.append(REPLY_OK)
        self._out += read


def parse_write_then_read(command: bytes) -> tuple[bytes, int]:
    """Decode a whole 0x08 command (as a sniffer would) into (write bytes, read count)."""
    try:
        c = WriteThenRead.parse(bytes(command))
    except ConstructError as e:
        if "expected" in str(e) and "parsed" in str(e):
            raise UnknownCommandError("buspirate.write_then_read.cmd", "not 0x08") from None
        raise TruncatedError("buspirate.write_then_read.data", str(e).split("\n")[-1]) from None
    size = 1 + WTR_HEADER_LEN + c.wlen
    if len(command) > size:
        raise OverlongError("buspirate.write_then_read", f"{len(command) - size} extra byte(s)")
    return bytes(c.data), int(c.rlen)
