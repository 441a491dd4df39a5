"""The struct fast paths of protocol/frames.py against the construct definitions, byte for byte.

Each fast path must give construct's answer for every well-formed frame and decline (None) every
frame construct rejects, so the public functions behave exactly as the construct path alone.
"""

from __future__ import annotations

from typing import Any

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol import frames as F
from protocol.errors import ProtocolError
from protocol.pec import pec

addrs = st.integers(F.USER_ADDR_MIN, F.USER_ADDR_MAX)
torques = st.one_of(
    st.sampled_from([0.0, -0.0, F.TORQUE.min, F.TORQUE.max, 1e9, -1e9, F.TORQUE.lsb, 3]),
    st.floats(-40.0, 40.0, allow_nan=False),
)
commands = st.builds(
    F.Command, seq=st.integers(0, 255), torque=torques, enable=st.booleans(),
    brake=st.booleans(), clear_fault=st.booleans(),
)


def _construct_command(addr: int, cmd: F.Command) -> bytes:
    value = {
        "address": {"addr": addr},
        "seq": cmd.seq,
        "flags": {"enable": cmd.enable, "brake": cmd.brake, "clear_fault": cmd.clear_fault},
        "torque": cmd.torque,
    }
    return F._build(F.CommandWire, "command", value)


def _construct_parse(fmt: Any, frame: str, wire: bytes) -> Any:
    try:
        return F._parse(fmt, frame, wire).covered.value
    except ProtocolError:
        return None


def _with_pec(body: bytes) -> bytes:
    return body + bytes((pec(body),))


@settings(max_examples=150, deadline=None)
@given(addrs, commands)
def test_command_image_any_command_equals_construct_build(addr: int, cmd: F.Command) -> None:
    assert F._command_image(addr, cmd) == _construct_command(addr, cmd)


def test_command_image_non_finite_or_bad_seq_declines() -> None:
    assert F._command_image(0x10, F.Command(seq=0, torque=float("nan"))) is None
    assert F._command_image(0x10, F.Command(seq=256, torque=0.0)) is None
    assert F._command_image(0x10, F.Command(seq=1.0, torque=0.0)) is None  # type: ignore[arg-type]


@settings(max_examples=200, deadline=None)
@given(st.binary(min_size=6, max_size=6), st.booleans())
def test_parse_command_image_any_wire_agrees_with_construct(body: bytes, good_pec: bool) -> None:
    wire = _with_pec(body) if good_pec else body + b"\x00"
    ref = _construct_parse(F.CommandWire, "command", wire)
    fast = F._parse_command_image(wire)
    if ref is None:
        assert fast is None
    else:
        f = ref.flags
        assert fast == (ref.address.addr, F.Command(ref.seq, ref.torque, f.enable, f.brake,
                                                    f.clear_fault))


@settings(max_examples=100, deadline=None)
@given(addrs, st.integers(0, 255), st.integers(0, 7), st.integers(-(2**15), 2**15 - 1))
def test_parse_command_image_valid_frames_equal_construct(
    addr: int, seq: int, flags: int, raw: int
) -> None:
    torque = raw.to_bytes(2, "little", signed=True)
    body = bytes([addr << 1, F.Register.COMMAND, seq, flags]) + torque
    wire = _with_pec(body)
    ref = _construct_parse(F.CommandWire, "command", wire)
    assert ref is not None
    assert F._parse_command_image(wire) == (
        addr, F.Command(ref.seq, ref.torque, ref.flags.enable, ref.flags.brake,
                        ref.flags.clear_fault))


def _status_from(ref: Any) -> F.Status:
    flags = {n: bool(ref.flags[n]) for n in F._STATUS_FLAG_NAMES}
    return F.Status(seq=ref.seq, encoder=ref.encoder, speed=ref.speed, duty=ref.duty, **flags)


@settings(max_examples=200, deadline=None)
@given(addrs, st.integers(0, 255), st.integers(0, 255), st.integers(-(2**31), 2**31 - 1),
       st.integers(-(2**15), 2**15 - 1), st.integers(-1100, 1100), st.booleans())
def test_parse_status_image_any_fields_agree_with_construct(
    addr: int, seq: int, flags: int, enc: int, speed: int, duty: int, good_pec: bool
) -> None:
    body = (bytes([addr << 1, F.Register.STATUS, (addr << 1) | 1, seq, flags])
            + enc.to_bytes(4, "little", signed=True) + speed.to_bytes(2, "little", signed=True)
            + duty.to_bytes(2, "little", signed=True))
    wire = _with_pec(body) if good_pec else body + bytes(((pec(body) + 1) & 0xFF,))
    ref = _construct_parse(F.StatusWire, "status", wire)
    fast = F._parse_status_image(wire)
    if ref is None:
        assert fast is None
    else:
        assert fast == (ref.address.addr, _status_from(ref))


@settings(max_examples=100, deadline=None)
@given(st.binary(min_size=13, max_size=13))
def test_parse_status_image_random_wire_agrees_with_construct(body: bytes) -> None:
    wire = _with_pec(body)
    ref = _construct_parse(F.StatusWire, "status", wire)
    fast = F._parse_status_image(wire)
    assert (fast is None) == (ref is None)
    if ref is not None:
        assert fast == (ref.address.addr, _status_from(ref))


def test_image_wrong_length_declines() -> None:
    assert F._parse_command_image(b"\x20\x01\x00\x00\x00\x00") is None
    assert F._parse_status_image(bytes(15)) is None


def test_build_latch_every_seq_equals_construct_build() -> None:
    for seq in range(256):
        assert F.build_latch(seq) == F._build(F.LatchWire, "latch", {"seq": seq})


def test_latch_transaction_cached_value_equals_fresh_build() -> None:
    fresh = F.i2c_rdwr(F.I2CMessage.write(F.GENERAL_CALL, F._build(F.LatchWire, "latch",
                                                                   {"seq": 7})[1:]))
    assert F.latch_transaction(7) == fresh


def test_status_request_same_address_same_value() -> None:
    assert F.status_request(0x10) is F.status_request(0x10)
    assert F.status_request(0x10) != F.status_request(0x11)
