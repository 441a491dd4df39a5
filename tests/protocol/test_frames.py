from __future__ import annotations

import math
from functools import partial

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import frames as F
from protocol.errors import (
    FieldRangeError,
    OverlongError,
    PecError,
    ProtocolError,
    ReservedBitsError,
    TruncatedError,
    UnknownCommandError,
)
from protocol.pec import pec
from protocol.transaction import I2CMessage, MessageResult, TransactionResult
from tests.protocol.helpers import common, hexbytes

R, L = F.RIGHT_WHEEL_ADDR, F.LEFT_WHEEL_ADDR


def _cmd_build(addr: int, c: F.Command) -> bytes:
    return F.build_command(addr, c)


def _cmd_parse(addr: int, wire: bytes) -> F.Command:
    got_addr, c = F.parse_command_wire(wire)
    assert got_addr == addr
    return c


def _st_parse(addr: int, wire: bytes) -> F.Status:
    got_addr, s = F.parse_status_wire(wire)
    assert got_addr == addr
    return s


def cmd_case(addr: int, c: F.Command, wire: str) -> None:
    common(partial(_cmd_build, addr), partial(_cmd_parse, addr), c, hexbytes(wire), 7)


def st_case(addr: int, s: F.Status, wire: str) -> None:
    common(partial(F.build_status_wire, addr), partial(_st_parse, addr), s, hexbytes(wire), 14)


def _pecd(hexs: str) -> str:
    return f"{hexs} {pec(hexbytes(hexs)):02x}"


# --- one-line cases ----------------------------------------------------------------------------


def test_command_frames_one_line_cases_build_parse_size() -> None:
    cmd_case(R, F.Command(seq=0, torque=0.0, enable=False), _pecd("20 01 00 00 00 00"))
    cmd_case(R, F.Command(seq=5, torque=1.5), _pecd("20 01 05 01 00 06"))
    cmd_case(L, F.Command(seq=255, torque=-32.0, brake=True), _pecd("22 01 ff 03 00 80"))
    cmd_case(L, F.Command(seq=1, torque=F.TORQUE.max, clear_fault=True), _pecd("22 01 01 05 ff 7f"))
    cmd_case(R, F.Command(seq=2, torque=1 / 1024, enable=False), _pecd("20 01 02 00 01 00"))


def test_status_frames_one_line_cases_build_parse_size() -> None:
    st_case(R, F.Status(seq=0, encoder=0, speed=0.0, duty=0), _pecd("20 02 21 00 00" + " 00" * 8))
    st_case(
        L,
        F.Status(seq=7, encoder=-1, speed=-32.0, duty=-1023, enabled=True, watchdog=True),
        _pecd("22 02 23 07 05 ff ff ff ff 00 80 01 fc"),
    )
    st_case(
        R,
        F.Status(
            seq=9,
            encoder=F.INT32_MAX,
            speed=F.SPEED.max,
            duty=1023,
            pec_error=True,
            overflow=True,
            saturated=True,
            brake=True,
        ),
        _pecd("20 02 21 09 3a ff ff ff 7f ff 7f ff 03"),
    )


def test_latch_frames_one_line_cases_build_parse_size() -> None:
    for seq in (0, 5, 255):
        wire = hexbytes(_pecd(f"00 4c {seq:02x}"))
        common(F.build_latch, lambda w: F.parse_latch(w[1:]), seq, wire, 4)


# --- transactions and lengths ------------------------------------------------------------------


def test_command_transaction_is_one_write_of_six_bytes() -> None:
    t = F.command_transaction(R, F.Command(seq=3, torque=0.5))
    (m,) = t.messages
    assert m.addr == R and not m.is_read and m.length == F.COMMAND_WRITE_LEN == 6
    assert F.parse_command(m.data, addr=R) == F.Command(seq=3, torque=0.5)


def test_status_request_is_pointer_write_then_eleven_byte_read() -> None:
    t = F.status_request(L)
    assert t.messages == (I2CMessage.write(L, b"\x02"), I2CMessage.read(L, F.STATUS_READ_LEN))
    assert F.STATUS_READ_LEN == 11


def test_latch_transaction_is_general_call_write_of_three_bytes() -> None:
    (m,) = F.latch_transaction(9).messages
    assert m.addr == 0 and m.length == F.LATCH_WRITE_LEN == 3 and F.parse_latch(m.data) == 9


def test_status_reply_pec_covers_both_address_bytes_and_pointer() -> None:
    s = F.Status(seq=1, encoder=100, speed=0.25, duty=10)
    reply = F.build_status_reply(R, s)
    assert reply[-1] == pec(bytes([0x20, 0x02, 0x21]) + reply[:-1])
    inc = F.status_reply_pec(R)
    inc.update(reply[:-1])
    assert inc.value == reply[-1]


def test_parse_status_result_complete_result_returns_status() -> None:
    s = F.Status(seq=4, encoder=-5, speed=1.0, duty=-3, enabled=True)
    t = F.status_request(R)
    reply = F.build_status_reply(R, s)
    res = TransactionResult(
        t,
        (
            MessageResult(t.messages[0], True, b"\x02", (True,)),
            MessageResult(t.messages[1], True, reply, (True,) * 10 + (False,)),
        ),
    )
    assert F.parse_status_result(res) == s


def test_parse_status_result_address_nack_raises_truncated_naming_address() -> None:
    t = F.status_request(R)
    res = TransactionResult(t, (MessageResult(t.messages[0], False),))
    with pytest.raises(TruncatedError, match=r"status\.address"):
        F.parse_status_result(res)


def test_write_length_per_register_and_unknown_raises() -> None:
    assert F.write_length(0x01) == 6 and F.write_length(0x02) == 1
    with pytest.raises(UnknownCommandError, match="register"):
        F.write_length(0x03)


def test_parse_slave_write_dispatches_on_register() -> None:
    data = F.build_command(L, F.Command(seq=1, torque=2.0))[1:]
    assert F.parse_slave_write(data, addr=L) == F.Command(seq=1, torque=2.0)
    assert F.parse_slave_write(b"\x02", addr=L) is F.Register.STATUS
    with pytest.raises(OverlongError, match="status"):
        F.parse_slave_write(b"\x02\x00", addr=L)
    with pytest.raises(UnknownCommandError, match="register"):
        F.parse_slave_write(b"\x7f", addr=L)


# --- scaling and config ------------------------------------------------------------------------


def test_torque_adapter_documented_scale_and_range() -> None:
    assert F.TORQUE.lsb == 1 / 1024 and F.TORQUE.min == -32.0 and F.TORQUE.max == 32767 / 1024


def test_speed_adapter_documented_scale_and_range() -> None:
    assert F.SPEED.lsb == 1 / 1024 and F.SPEED.min == -32.0


@pytest.mark.parametrize("value,raw", [(100.0, 32767), (-100.0, -32768), (32.0, 32767)])
def test_torque_beyond_range_saturates(value: float, raw: int) -> None:
    assert F.TORQUE.to_raw(value) == raw
    assert F.parse_command_wire(F.build_command(R, F.Command(0, value)))[1].torque == raw / 1024


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_torque_non_finite_raises_naming_torque(bad: float) -> None:
    with pytest.raises(FieldRangeError, match=r"command\.torque"):
        F.build_command(R, F.Command(0, bad))


def test_build_duty_out_of_range_raises_naming_duty() -> None:
    with pytest.raises(FieldRangeError, match=r"status\.duty"):
        F.build_status_wire(R, F.Status(seq=0, encoder=0, speed=0.0, duty=1024))


def test_build_seq_out_of_range_raises_naming_seq() -> None:
    with pytest.raises(FieldRangeError, match=r"command\.seq"):
        F.build_command(R, F.Command(seq=256, torque=0.0))


@pytest.mark.parametrize("addr", [0x00, 0x07, 0x78, 0x7F, -1])
def test_build_reserved_address_raises(addr: int) -> None:
    with pytest.raises(FieldRangeError, match="addr"):
        F.command_transaction(addr, F.Command(0, 0.0))


def test_protocol_config_defaults_and_wheel_lookup() -> None:
    c = F.ProtocolConfig()
    assert (c.addr(1), c.addr(2), c.timing.bus_hz) == (0x10, 0x11, 100_000)
    assert F.ProtocolConfig(bus_hz=400_000).timing.bit_ns == 2500


@pytest.mark.parametrize(
    "kwargs,field",
    [
        ({"bus_hz": 200_000}, "bus_hz"),
        ({"left_addr": 0x10}, "left_addr"),
        ({"right_addr": 0x00}, "right_addr"),
    ],
)
def test_protocol_config_invalid_raises_naming_key(kwargs: dict[str, int], field: str) -> None:
    with pytest.raises(FieldRangeError, match=field):
        F.ProtocolConfig(**kwargs)


def test_encoder_delta_across_wrap_is_small() -> None:
    assert F.encoder_delta(F.INT32_MIN + 4, F.INT32_MAX - 5) == 10
    assert F.encoder_delta(5, 10) == -5
    assert F.wrap_int32(F.INT32_MAX + 1) == F.INT32_MIN


# --- bad input ---------------------------------------------------------------------------------

GOOD = F.build_command(R, F.Command(seq=5, torque=1.5))
GOOD_ST = F.build_status_wire(R, F.Status(seq=1, encoder=2, speed=0.5, duty=4))


@pytest.mark.parametrize(
    "n,field",
    [(0, "address"), (1, "register"), (2, "seq"), (3, "flags"), (4, "torque"), (6, "pec")],
)
def test_command_truncated_raises_naming_missing_field(n: int, field: str) -> None:
    with pytest.raises(TruncatedError, match=rf"command\.{field}"):
        F.parse_command_wire(GOOD[:n])


def test_command_overlong_raises_overlong() -> None:
    with pytest.raises(OverlongError, match=r"command\.pec"):
        F.parse_command_wire(GOOD + b"\x00")


def test_command_wrong_pec_raises_pec_error_with_both_values() -> None:
    with pytest.raises(PecError, match=r"command\.pec: received 0x.., computed 0x.."):
        F.parse_command_wire(GOOD[:-1] + bytes([GOOD[-1] ^ 0x01]))


def test_command_unknown_register_raises_unknown_command() -> None:
    with pytest.raises(UnknownCommandError, match=r"command\.register"):
        F.parse_command_wire(GOOD[:1] + b"\x09" + GOOD[2:])


def test_command_reserved_flag_bits_raise_reserved() -> None:
    with pytest.raises(ReservedBitsError, match=r"command\.flags\.reserved"):
        F.parse_command_wire(GOOD[:3] + b"\x81" + GOOD[4:])


def test_command_read_bit_in_address_raises_unknown_command() -> None:
    with pytest.raises(UnknownCommandError, match=r"command\.address\.rw"):
        F.parse_command_wire(b"\x21" + GOOD[1:])


def test_status_mismatched_read_address_raises_naming_address_read() -> None:
    with pytest.raises(UnknownCommandError, match=r"status\.address_read"):
        F.parse_status_wire(GOOD_ST[:2] + b"\x23" + GOOD_ST[3:])


def test_status_duty_out_of_range_on_wire_raises_field_range() -> None:
    body = GOOD_ST[:11] + (2000).to_bytes(2, "little", signed=True)
    with pytest.raises(FieldRangeError, match=r"status\.duty"):
        F.parse_status_wire(body + bytes([pec(body)]))


def test_latch_wrong_opcode_raises_unknown_command() -> None:
    body = b"\x00\x4d\x01"
    with pytest.raises(UnknownCommandError, match=r"latch\.opcode"):
        F.parse_latch(body[1:] + bytes([pec(body)]))


# --- property-based round trips ----------------------------------------------------------------

EDGE_TORQUES = st.sampled_from([0.0, F.TORQUE.min, F.TORQUE.max, 1e9, -1e9, F.TORQUE.lsb, -0.0])
torques = st.one_of(EDGE_TORQUES, st.floats(-20.0, 20.0, allow_nan=False))
seqs = st.one_of(st.sampled_from([0, 255]), st.integers(0, 255))
addrs = st.integers(F.USER_ADDR_MIN, F.USER_ADDR_MAX)


@settings(max_examples=200, deadline=None)
@given(addrs, seqs, torques, st.booleans(), st.booleans(), st.booleans())
def test_command_build_parse_roundtrip_quantises_once(
    addr: int, seq: int, torque: float, en: bool, br: bool, cf: bool
) -> None:
    c = F.Command(seq, torque, en, br, cf)
    got_addr, got = F.parse_command_wire(F.build_command(addr, c))
    assert got_addr == addr
    assert got == F.Command(seq, F.TORQUE.from_raw(F.TORQUE.to_raw(torque)), en, br, cf)
    assert F.build_command(addr, got) == F.build_command(addr, c)  # idempotent after one pass


statuses = st.builds(
    F.Status,
    seq=seqs,
    encoder=st.one_of(
        st.sampled_from([0, F.INT32_MIN, F.INT32_MAX]), st.integers(F.INT32_MIN, F.INT32_MAX)
    ),
    speed=st.one_of(
        st.sampled_from([0.0, F.SPEED.min, F.SPEED.max, 1e6, -1e6]),
        st.integers(F.INT16_MIN, F.INT16_MAX).map(F.SPEED.from_raw),
    ),
    duty=st.one_of(
        st.sampled_from([0, F.DUTY_MIN, F.DUTY_MAX]), st.integers(F.DUTY_MIN, F.DUTY_MAX)
    ),
    enabled=st.booleans(),
    brake=st.booleans(),
    watchdog=st.booleans(),
    pec_error=st.booleans(),
    overflow=st.booleans(),
    saturated=st.booleans(),
)


@settings(max_examples=200, deadline=None)
@given(addrs, statuses)
def test_status_build_parse_roundtrip_at_edges(addr: int, s: F.Status) -> None:
    _, got = F.parse_status_wire(F.build_status_wire(addr, s))
    expected_speed = F.SPEED.from_raw(F.SPEED.to_raw(s.speed))
    assert got == F.Status(**{**{k: getattr(s, k) for k in s.__slots__}, "speed": expected_speed})
    assert F.parse_status(F.build_status_reply(addr, s), addr=addr) == got


@settings(max_examples=50, deadline=None)
@given(st.binary(min_size=7, max_size=7))
def test_command_parse_random_7_bytes_raises_only_protocol_errors(wire: bytes) -> None:
    try:
        F.parse_command_wire(wire)
    except ProtocolError:
        pass
