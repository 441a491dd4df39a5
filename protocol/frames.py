"""The rig's I2C frames, defined once with construct for both parse and build.

Each transaction is one construct ``Struct`` over *every wire byte* of the transaction — address
bytes included — so the SMBus PEC is a plain ``Checksum`` over ``RawCopy`` of the covered bytes and
the master (which builds commands and parses status) and the slave (which parses commands and builds
status) share one definition. docs/protocol.md lists the frames byte by byte.

=============  ===========================================================================
COMMAND        ``S [a<<1|0] 01 seq flags tq_lo tq_hi PEC P``
STATUS         ``S [a<<1|0] 02 Sr [a<<1|1] seq flags enc0..enc3 spd_lo spd_hi dty_lo dty_hi PEC P``
LATCH          ``S [00] 4C seq PEC P`` (general call: both slaves apply their pending command)
=============  ===========================================================================

Fixed-point scaling lives in exactly one adapter per quantity (:data:`TORQUE`, :data:`SPEED`);
code holding a raw count converts with ``TORQUE.from_raw(n)`` / ``TORQUE.to_raw(x)``.
Decode errors are :mod:`protocol.errors` exceptions whose field is ``<frame>.<field>``.
"""

from __future__ import annotations

import math
import struct
from collections.abc import Callable
from dataclasses import dataclass
from enum import IntEnum
from functools import lru_cache
from typing import Any, TypeVar

from construct import (
    Adapter,
    Bit,
    BitsInteger,
    BitStruct,
    Check,
    CheckError,
    Checksum,
    ChecksumError,
    Const,
    ConstError,
    Construct,
    ConstructError,
    Flag,
    FormatFieldError,
    Int8ub,
    Int16sl,
    Int32sl,
    IntegerError,
    RawCopy,
    StreamError,
    Struct,
    Terminated,
    TerminatedError,
    this,
)

from protocol.errors import (
    FieldRangeError,
    OverlongError,
    PecError,
    ProtocolError,
    ReservedBitsError,
    TruncatedError,
    UnknownCommandError,
)
from protocol.pec import Pec, pec
from protocol.timing import FAST_MODE_HZ, STANDARD_MODE_HZ, BusTiming
from protocol.transaction import (
    GENERAL_CALL,
    I2CMessage,
    Transaction,
    TransactionResult,
    i2c_rdwr,
)

# --- addresses and bus -------------------------------------------------------------------------

RIGHT_WHEEL_ADDR = 0x10
LEFT_WHEEL_ADDR = 0x11
#: 7-bit addresses outside this range are reserved by the I2C specification.
USER_ADDR_MIN = 0x08
USER_ADDR_MAX = 0x77
ADDR_BITS = 7
RW_BIT_READ = 1
SUPPORTED_BUS_HZ = (STANDARD_MODE_HZ, FAST_MODE_HZ)

WHEEL_RIGHT = 1
WHEEL_LEFT = 2


class Register(IntEnum):
    """First data byte of a write to a servo slave: what the rest of the message means."""

    COMMAND = 0x01
    STATUS = 0x02


#: Second byte of the general-call latch ('L'); not one of the general-call codes the I2C
#: specification reserves (0x04, 0x06, odd values).
LATCH_OPCODE = 0x4C

# --- widths, scales and limits -----------------------------------------------------------------

BYTE_MASK = 0xFF
SEQ_MASK = BYTE_MASK
INT16_MIN = -(1 << 15)
INT16_MAX = (1 << 15) - 1
INT32_MIN = -(1 << 31)
INT32_MAX = (1 << 31) - 1
INT32_MODULUS = 1 << 32

#: Torque: Q5.10, 1 LSB = 1/1024 N·m, range -32 .. +31.999 N·m at the wheel (the gearmotor's
#: stall torque is 32 N·m and the controller asks ~16 N·m in the first tick of the transient).
TORQUE_FRAC_BITS = 10
#: Wheel speed: Q5.10, 1 LSB = 1/1024 rad/s at the wheel, range -32 .. +31.999 rad/s.
SPEED_FRAC_BITS = 10
#: Applied PWM duty: 10-bit signed, -1023 .. +1023 (full scale = supply voltage).
DUTY_MAX = 1023
DUTY_MIN = -DUTY_MAX


def _field_of(path: str | None) -> str:
    """``'(parsing) -> covered -> flags -> reserved'`` -> ``'flags.reserved'``."""
    parts = [p.strip() for p in (path or "").split("->")]
    parts = [p for p in parts if p and not p.startswith("(") and p not in ("covered", "value")]
    return ".".join(parts)


class FixedPoint(Adapter):  # type: ignore[misc]
    """A signed fixed-point quantity: ``raw = round(value * 2**frac_bits)``, saturating.

    Saturation (not an error) because a controller output beyond the wire's range should reach
    the actuator as the largest value it can carry; NaN and infinities are errors.
    """

    def __init__(
        self, subcon: Construct, *, frac_bits: int, raw_min: int, raw_max: int, unit: str
    ) -> None:
        super().__init__(subcon)
        self.frac_bits = frac_bits
        self.raw_min = raw_min
        self.raw_max = raw_max
        self.unit = unit

    @property
    def lsb(self) -> float:
        return 1.0 / (1 << self.frac_bits)

    @property
    def min(self) -> float:
        return self.from_raw(self.raw_min)

    @property
    def max(self) -> float:
        return self.from_raw(self.raw_max)

    def to_raw(self, value: float, field: str = "value") -> int:
        """SI value -> wire count (round half to even, then saturate)."""
        if not isinstance(value, int | float) or not math.isfinite(value):
            raise FieldRangeError(field, f"{value!r} is not a finite number of {self.unit}")
        raw = round(value * (1 << self.frac_bits))
        return max(self.raw_min, min(self.raw_max, raw))

    def from_raw(self, raw: int) -> float:
        """Wire count -> SI value (exact: every count is a binary fraction)."""
        return raw / (1 << self.frac_bits)

    def _encode(self, obj: Any, context: Any, path: str) -> int:
        return self.to_raw(obj, _field_of(path))

    def _decode(self, obj: int, context: Any, path: str) -> float:
        return self.from_raw(obj)


class BoundedInt(Adapter):  # type: ignore[misc]
    """An integer that must stay inside [lo, hi] on the wire (both directions)."""

    def __init__(self, subcon: Construct, *, lo: int, hi: int) -> None:
        super().__init__(subcon)
        self.lo = lo
        self.hi = hi

    def _check(self, value: Any, path: str) -> int:
        if not isinstance(value, int) or isinstance(value, bool) or not self.lo <= value <= self.hi:
            raise FieldRangeError(_field_of(path), f"{value!r} outside {self.lo}..{self.hi}")
        return value

    def _encode(self, obj: Any, context: Any, path: str) -> int:
        return self._check(obj, path)

    def _decode(self, obj: int, context: Any, path: str) -> int:
        return self._check(obj, path)


TORQUE = FixedPoint(
    Int16sl, frac_bits=TORQUE_FRAC_BITS, raw_min=INT16_MIN, raw_max=INT16_MAX, unit="N·m"
)
SPEED = FixedPoint(
    Int16sl, frac_bits=SPEED_FRAC_BITS, raw_min=INT16_MIN, raw_max=INT16_MAX, unit="rad/s"
)
DUTY = BoundedInt(Int16sl, lo=DUTY_MIN, hi=DUTY_MAX)

# --- construct definitions ---------------------------------------------------------------------

AddressWrite = BitStruct("addr" / BitsInteger(ADDR_BITS), "rw" / Const(0, Bit))
AddressRead = BitStruct("addr" / BitsInteger(ADDR_BITS), "rw" / Const(RW_BIT_READ, Bit))

CommandFlags = BitStruct(
    "reserved" / Const(0, BitsInteger(5)),
    "clear_fault" / Flag,  # bit 2
    "brake" / Flag,  # bit 1: 1 = short the motor when torque is 0 or disabled, 0 = coast
    "enable" / Flag,  # bit 0
)

StatusFlags = BitStruct(
    "reserved" / Const(0, BitsInteger(2)),
    "saturated" / Flag,  # bit 5: duty was clamped to ±DUTY_MAX on the last tick
    "overflow" / Flag,  # bit 4: MSSP receive overflow (SSPOV) seen since the last clear
    "pec_error" / Flag,  # bit 3: a frame with a bad PEC was seen since the last clear
    "watchdog" / Flag,  # bit 2: no valid latch within the watchdog time; output disabled
    "brake" / Flag,  # bit 1
    "enabled" / Flag,  # bit 0
)


def _checksummed(*fields: Any) -> Struct:
    """Struct whose last byte is the SMBus PEC over all the bytes before it."""
    return Struct(
        "covered" / RawCopy(Struct(*fields)),
        "pec" / Checksum(Int8ub, pec, this.covered.data),
        Terminated,
    )


CommandWire = _checksummed(
    "address" / AddressWrite,
    "register" / Const(bytes([Register.COMMAND])),
    "seq" / Int8ub,
    "flags" / CommandFlags,
    "torque" / TORQUE,
)

StatusWire = _checksummed(
    "address" / AddressWrite,
    "register" / Const(bytes([Register.STATUS])),
    "address_read" / AddressRead,
    Check(this.address_read.addr == this.address.addr),
    "seq" / Int8ub,
    "flags" / StatusFlags,
    "encoder" / Int32sl,
    "speed" / SPEED,
    "duty" / DUTY,
)

LatchWire = _checksummed(
    "address" / Const(bytes([GENERAL_CALL << 1])),
    "opcode" / Const(bytes([LATCH_OPCODE])),
    "seq" / Int8ub,
)


def _wire_len(fmt: Struct) -> int:
    return int(fmt.subcons[0].sizeof() + fmt.subcons[1].sizeof())


COMMAND_WIRE_LEN = _wire_len(CommandWire)  # 7: address + 6 data bytes
STATUS_WIRE_LEN = _wire_len(StatusWire)  # 14: addr_w, 02, addr_r + 11 read bytes
LATCH_WIRE_LEN = _wire_len(LatchWire)  # 4: general-call address + 3 data bytes

#: Data bytes of each message (the address byte not counted): what a slave ISR expects.
COMMAND_WRITE_LEN = COMMAND_WIRE_LEN - 1
STATUS_POINTER_LEN = 1
STATUS_READ_LEN = STATUS_WIRE_LEN - 3
LATCH_WRITE_LEN = LATCH_WIRE_LEN - 1

_WRITE_LEN = {Register.COMMAND: COMMAND_WRITE_LEN, Register.STATUS: STATUS_POINTER_LEN}

# --- values ------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class Command:
    """Master -> slave set point. ``torque`` in N·m at the wheel (saturates at the wire range)."""

    seq: int
    torque: float
    enable: bool = True
    brake: bool = False
    clear_fault: bool = False


@dataclass(frozen=True, slots=True)
class Status:
    """Slave -> master report; ``seq`` echoes the last command the slave latched."""

    seq: int
    encoder: int
    speed: float
    duty: int
    enabled: bool = False
    brake: bool = False
    watchdog: bool = False
    pec_error: bool = False
    overflow: bool = False
    saturated: bool = False


_STATUS_FLAG_NAMES = ("enabled", "brake", "watchdog", "pec_error", "overflow", "saturated")


@dataclass(frozen=True, slots=True)
class ProtocolConfig:
    """Slave addresses and bus rate (defaults: 0x10 right, 0x11 left, 100 kHz)."""

    right_addr: int = RIGHT_WHEEL_ADDR
    left_addr: int = LEFT_WHEEL_ADDR
    bus_hz: int = STANDARD_MODE_HZ

    def __post_init__(self) -> None:
        for name in ("right_addr", "left_addr"):
            _check_slave_addr(getattr(self, name), name)
        if self.right_addr == self.left_addr:
            raise FieldRangeError("left_addr", "the two servo slaves need distinct addresses")
        if self.bus_hz not in SUPPORTED_BUS_HZ:
            raise FieldRangeError("bus_hz", f"{self.bus_hz} not one of {SUPPORTED_BUS_HZ}")

    @property
    def timing(self) -> BusTiming:
        return BusTiming(self.bus_hz)

    def addr(self, wheel: int) -> int:
        """Address of wheel 1 (right) or 2 (left), the project's wheel index."""
        if wheel == WHEEL_RIGHT:
            return self.right_addr
        if wheel == WHEEL_LEFT:
            return self.left_addr
        raise FieldRangeError("wheel", f"{wheel!r} is not 1 (right) or 2 (left)")


def _check_slave_addr(addr: Any, field: str = "addr") -> None:
    if not isinstance(addr, int) or not USER_ADDR_MIN <= addr <= USER_ADDR_MAX:
        raise FieldRangeError(field, f"{addr!r} is not a non-reserved 7-bit address (0x08..0x77)")


# --- error translation -------------------------------------------------------------------------

T = TypeVar("T")


def _translate(frame: str, action: Callable[[], T]) -> T:
    """Run a construct parse/build and re-raise its errors as :mod:`protocol.errors` ones."""
    try:
        return action()
    except ProtocolError as e:
        if e.field.startswith(frame + "."):
            raise
        raise type(e)(f"{frame}.{e.field}", e.reason) from None
    except ConstructError as e:
        field = f"{frame}.{_field_of(getattr(e, 'path', None))}".rstrip(".")
        detail = str(e).split("\n", 1)[-1]
        if isinstance(e, StreamError):
            raise TruncatedError(field, detail) from None
        if isinstance(e, ChecksumError):
            raise PecError(f"{frame}.pec", detail) from None
        if isinstance(e, ConstError):
            if field.endswith("reserved"):
                raise ReservedBitsError(field, detail) from None
            raise UnknownCommandError(field, detail) from None
        if isinstance(e, CheckError):
            raise UnknownCommandError(
                f"{frame}.address_read", "repeated-START address differs from the write address"
            ) from None
        if isinstance(e, TerminatedError):
            raise OverlongError(f"{frame}.pec", "bytes follow the PEC") from None
        if isinstance(e, FormatFieldError | IntegerError):
            raise FieldRangeError(field, detail) from None
        raise ProtocolError(field, detail) from None


def _parse(fmt: Struct, frame: str, wire: bytes) -> Any:
    wire = bytes(wire)
    expected = _wire_len(fmt)
    if len(wire) > expected:
        raise OverlongError(
            f"{frame}.pec", f"{len(wire) - expected} byte(s) after the PEC ({expected}-byte frame)"
        )
    try:
        return _translate(frame, lambda: fmt.parse(wire))
    except PecError:
        raise PecError(
            f"{frame}.pec", f"received 0x{wire[-1]:02x}, computed 0x{pec(wire[:-1]):02x}"
        ) from None


def _build(fmt: Struct, frame: str, value: dict[str, Any]) -> bytes:
    return bytes(_translate(frame, lambda: fmt.build({"covered": {"value": value}})))


# --- fast paths --------------------------------------------------------------------------------
# The construct definitions above stay the single definition. These struct images of the same
# bytes answer only the well-formed case (every field in range, PEC right) and return None
# otherwise, so the construct path runs and raises its own error; tests/protocol/
# test_frames_fast.py checks them against construct byte for byte. Why: one construct build or
# parse costs ~40-80 us, and the rig does five per tick on the master alone.

#: addr_w, register, seq, flags, torque (Int16sl), PEC.
_COMMAND_IMAGE = struct.Struct("<BBBBhB")
#: addr_w, register, addr_r, seq, flags, encoder (Int32sl), speed, duty (Int16sl), PEC.
_STATUS_IMAGE = struct.Struct("<BBBBBihhB")
_FLAG_ENABLE = 0x01  # CommandFlags bit 0 / StatusFlags "enabled"
_FLAG_BRAKE = 0x02  # bit 1 in both
_CMD_FLAG_CLEAR_FAULT = 0x04
_CMD_RESERVED_MASK = 0xF8  # CommandFlags "reserved": bits 7..3
_ST_FLAG_WATCHDOG = 0x04
_ST_FLAG_PEC_ERROR = 0x08
_ST_FLAG_OVERFLOW = 0x10
_ST_FLAG_SATURATED = 0x20
_ST_RESERVED_MASK = 0xC0  # StatusFlags "reserved": bits 7..6
_RW_MASK = 0x01


def _command_image(addr: int, cmd: Command) -> bytes | None:
    """COMMAND wire image of an in-range command (``addr`` already checked), else None."""
    seq, torque = cmd.seq, cmd.torque
    if type(seq) is not int or not 0 <= seq <= BYTE_MASK:
        return None
    if type(torque) not in (float, int) or not math.isfinite(torque):
        return None
    if not (type(cmd.enable) is type(cmd.brake) is type(cmd.clear_fault) is bool):
        return None
    flags = (
        (_CMD_FLAG_CLEAR_FAULT if cmd.clear_fault else 0)
        | (_FLAG_BRAKE if cmd.brake else 0)
        | (_FLAG_ENABLE if cmd.enable else 0)
    )
    body = _COMMAND_IMAGE.pack(addr << 1, Register.COMMAND, seq, flags, TORQUE.to_raw(torque), 0)
    return body[:-1] + bytes((pec(body[:-1]),))


def _parse_command_image(wire: bytes) -> tuple[int, Command] | None:
    """(address, command) of a well-formed 7-byte COMMAND image, else None."""
    if len(wire) != _COMMAND_IMAGE.size:
        return None
    addr_w, register, seq, flags, torque, crc = _COMMAND_IMAGE.unpack(wire)
    if addr_w & _RW_MASK or register != Register.COMMAND or flags & _CMD_RESERVED_MASK:
        return None
    if pec(wire[:-1]) != crc:
        return None
    return addr_w >> 1, Command(
        seq=seq,
        torque=TORQUE.from_raw(torque),
        enable=bool(flags & _FLAG_ENABLE),
        brake=bool(flags & _FLAG_BRAKE),
        clear_fault=bool(flags & _CMD_FLAG_CLEAR_FAULT),
    )


def _parse_status_image(wire: bytes) -> tuple[int, Status] | None:
    """(address, status) of a well-formed 14-byte STATUS image, else None."""
    if len(wire) != _STATUS_IMAGE.size:
        return None
    addr_w, register, addr_r, seq, flags, enc, speed, duty, crc = _STATUS_IMAGE.unpack(wire)
    if addr_w & _RW_MASK or register != Register.STATUS or addr_r != addr_w | RW_BIT_READ:
        return None
    if flags & _ST_RESERVED_MASK or not DUTY_MIN <= duty <= DUTY_MAX:
        return None
    if pec(wire[:-1]) != crc:
        return None
    return addr_w >> 1, Status(
        seq=seq,
        encoder=enc,
        speed=SPEED.from_raw(speed),
        duty=duty,
        enabled=bool(flags & _FLAG_ENABLE),
        brake=bool(flags & _FLAG_BRAKE),
        watchdog=bool(flags & _ST_FLAG_WATCHDOG),
        pec_error=bool(flags & _ST_FLAG_PEC_ERROR),
        overflow=bool(flags & _ST_FLAG_OVERFLOW),
        saturated=bool(flags & _ST_FLAG_SATURATED),
    )


# --- COMMAND -----------------------------------------------------------------------------------


def build_command(addr: int, cmd: Command) -> bytes:
    """Whole wire image of a COMMAND write: address byte, 5 data bytes, PEC (7 bytes)."""
    _check_slave_addr(addr)
    image = _command_image(addr, cmd)
    if image is not None:
        return image
    return _build(
        CommandWire,
        "command",
        {
            "address": {"addr": addr},
            "seq": cmd.seq,
            "flags": {"enable": cmd.enable, "brake": cmd.brake, "clear_fault": cmd.clear_fault},
            "torque": cmd.torque,
        },
    )


def parse_command_wire(wire: bytes) -> tuple[int, Command]:
    """Parse a whole COMMAND wire image; returns (7-bit address, command)."""
    fast = _parse_command_image(bytes(wire))
    if fast is not None:
        return fast
    c = _parse(CommandWire, "command", wire).covered.value
    f = c.flags
    return c.address.addr, Command(
        seq=c.seq, torque=c.torque, enable=f.enable, brake=f.brake, clear_fault=f.clear_fault
    )


def parse_command(data: bytes, *, addr: int) -> Command:
    """Slave side: the data bytes of a COMMAND write received at ``addr`` (register .. PEC)."""
    _check_slave_addr(addr)
    return parse_command_wire(bytes([addr << 1]) + bytes(data))[1]


def command_transaction(addr: int, cmd: Command) -> Transaction:
    """The master's COMMAND write as a one-message transaction."""
    return i2c_rdwr(I2CMessage.write(addr, build_command(addr, cmd)[1:]))


# --- STATUS ------------------------------------------------------------------------------------


def status_request(addr: int) -> Transaction:
    """Write the STATUS pointer, repeated START, read the 11-byte reply (PEC last)."""
    _check_slave_addr(addr)
    return _status_request(addr)


@lru_cache(maxsize=USER_ADDR_MAX + 1)
def _status_request(addr: int) -> Transaction:
    """One frozen value per address (the master asks for it twice per tick)."""
    return i2c_rdwr(
        I2CMessage.write(addr, bytes([Register.STATUS])),
        I2CMessage.read(addr, STATUS_READ_LEN),
    )


def _status_value(addr: int, st: Status) -> dict[str, Any]:
    return {
        "address": {"addr": addr},
        "address_read": {"addr": addr},
        "seq": st.seq,
        "flags": {name: getattr(st, name) for name in _STATUS_FLAG_NAMES},
        "encoder": st.encoder,
        "speed": st.speed,
        "duty": st.duty,
    }


def build_status_wire(addr: int, st: Status) -> bytes:
    """Whole wire image of a STATUS transaction (14 bytes: 3 from the master, 11 from the slave)."""
    _check_slave_addr(addr)
    return _build(StatusWire, "status", _status_value(addr, st))


def build_status_reply(addr: int, st: Status) -> bytes:
    """Slave side: the 11 bytes the slave clocks out after ``[addr<<1|1]`` (PEC last)."""
    return build_status_wire(addr, st)[3:]


def parse_status_wire(wire: bytes) -> tuple[int, Status]:
    """Parse a whole STATUS wire image; returns (7-bit address, status)."""
    fast = _parse_status_image(bytes(wire))
    if fast is not None:
        return fast
    c = _parse(StatusWire, "status", wire).covered.value
    flags = {name: bool(c.flags[name]) for name in _STATUS_FLAG_NAMES}
    return c.address.addr, Status(seq=c.seq, encoder=c.encoder, speed=c.speed, duty=c.duty, **flags)


def status_prefix(addr: int) -> bytes:
    """The three wire bytes the master sends before the slave's reply: addr_w, 0x02, addr_r."""
    _check_slave_addr(addr)
    return bytes([addr << 1, Register.STATUS, (addr << 1) | RW_BIT_READ])


def parse_status(data: bytes, *, addr: int) -> Status:
    """Master side: the 11 bytes read from ``addr`` after the STATUS pointer."""
    return parse_status_wire(status_prefix(addr) + bytes(data))[1]


def status_reply_pec(addr: int) -> Pec:
    """Slave side: a :class:`Pec` already fed the master's three bytes; add each byte sent."""
    return Pec(status_prefix(addr))


def parse_status_result(result: TransactionResult) -> Status:
    """Master side: check a STATUS transaction's outcome and parse the reply."""
    txn = result.transaction
    if txn != status_request(txn.messages[0].addr):
        raise UnknownCommandError("status", "transaction is not a STATUS request")
    nack = result.first_nack()
    if nack is not None:
        where = "address" if nack[1] == 0 else "register"
        where = "address_read" if nack[0] == 1 else where
        raise TruncatedError(f"status.{where}", f"NACK at message {nack[0]} byte {nack[1]}")
    if len(result.messages) < len(txn.messages):
        raise TruncatedError("status.seq", "the read message never ran")
    return parse_status(result.messages[1].data, addr=txn.messages[0].addr)


# --- LATCH -------------------------------------------------------------------------------------


def build_latch(seq: int) -> bytes:
    """Whole wire image of the general-call LATCH: 00 4C seq PEC."""
    if type(seq) is int and 0 <= seq <= BYTE_MASK:
        return _latch_image(seq)
    return _build(LatchWire, "latch", {"seq": seq})


def _latch_image(seq: int) -> bytes:
    """LatchWire's image of an in-range ``seq``: general-call address, opcode, seq, PEC."""
    body = bytes((GENERAL_CALL << 1, LATCH_OPCODE, seq))
    return body + bytes((pec(body),))


def parse_latch(data: bytes) -> int:
    """Slave side: data bytes of a general-call write (opcode, seq, PEC); returns ``seq``."""
    return int(
        _parse(LatchWire, "latch", bytes([GENERAL_CALL << 1]) + bytes(data)).covered.value.seq
    )


def latch_transaction(seq: int) -> Transaction:
    """General-call write telling every slave to apply its pending command now."""
    if type(seq) is int and 0 <= seq <= BYTE_MASK:
        return _latch_transaction(seq)
    return i2c_rdwr(I2CMessage.write(GENERAL_CALL, build_latch(seq)[1:]))


@lru_cache(maxsize=BYTE_MASK + 1)
def _latch_transaction(seq: int) -> Transaction:
    """One frozen value per sequence number."""
    return i2c_rdwr(I2CMessage.write(GENERAL_CALL, build_latch(seq)[1:]))


# --- slave-side dispatch -----------------------------------------------------------------------


def write_length(register: int) -> int:
    """Data bytes (register byte and PEC included) a write starting with ``register`` carries."""
    try:
        return _WRITE_LEN[Register(register)]
    except ValueError:
        raise UnknownCommandError("register", f"0x{register:02x} is not a register") from None


def parse_slave_write(data: bytes, *, addr: int) -> Command | Register:
    """Slave side: one complete write message to ``addr``: a :class:`Command`, or
    ``Register.STATUS`` when the master set the pointer for a STATUS read."""
    data = bytes(data)
    if not data:
        raise TruncatedError("register", "empty write")
    expected = write_length(data[0])
    if data[0] == Register.COMMAND:
        return parse_command(data, addr=addr)
    if len(data) > expected:
        raise OverlongError("status.register", f"{len(data) - 1} byte(s) after the pointer")
    return Register.STATUS


def encoder_delta(new: int, old: int) -> int:
    """Counts moved between two int32 encoder readings, across a wrap of the 32-bit counter."""
    d = (new - old) % INT32_MODULUS
    return d - INT32_MODULUS if d > INT32_MAX else d


def wrap_int32(count: int) -> int:
    """A cumulative count folded into the int32 the wire carries (the slave's counter wraps)."""
    return ((count - INT32_MIN) % INT32_MODULUS) + INT32_MIN
