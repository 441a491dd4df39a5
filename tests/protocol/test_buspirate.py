from __future__ import annotations

import pytest

from protocol import buspirate as bp
from protocol import frames as F
from protocol.errors import (
    FieldRangeError,
    OverlongError,
    ReplyError,
    TruncatedError,
    UnknownCommandError,
)
from protocol.transaction import I2CMessage, i2c_rdwr
from tests.protocol.fakebus import FakeBus, FakeSlave

STATUS = F.Status(seq=3, encoder=-42, speed=0.5, duty=100, enabled=True)


def _device(slaves: dict[int, FakeSlave], **kw: object) -> tuple[bp.BusPirateDevice, FakeBus]:
    bus = FakeBus(slaves)
    return bp.BusPirateDevice(bus, **kw), bus  # type: ignore[arg-type]


def _exchange(dev: bp.BusPirateDevice, sent: list[bytes]):  # type: ignore[no-untyped-def]
    def exchange(step: bp.Step) -> bytes:
        sent.append(step.send)
        reply = dev.feed(step.send)
        if step.exact:
            assert len(reply) == step.reply_len, (step, reply)
        return reply

    return exchange


# --- encodings ---------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "data,wire",
    [(b"\x20", b"\x10\x20"), (bytes(range(16)), b"\x1f" + bytes(range(16)))],
)
def test_bulk_write_encoding_count_minus_one_in_low_nibble(data: bytes, wire: bytes) -> None:
    assert bp.bulk_write(data) == wire
    assert bp.BulkWrite.parse(wire).data == data


@pytest.mark.parametrize("n", range(1, bp.BULK_MAX + 1))
def test_bulk_write_image_equals_construct_build(n: int) -> None:
    data = bytes(range(0xF0, 0xF0 + n))
    built = bp.BulkWrite.build({"op": {"count_m1": n - 1}, "data": data})
    assert bp.bulk_write(data) == built
    assert bp.BulkWrite.parse(bp.bulk_write(data)).data == data


@pytest.mark.parametrize("n", [0, 17, 40])
def test_bulk_write_bad_length_raises_field_range(n: int) -> None:
    with pytest.raises(FieldRangeError, match="bulk_write"):
        bp.bulk_write(bytes(n))


@pytest.mark.parametrize(
    "hz,byte", [(5_000, 0x60), (50_000, 0x61), (100_000, 0x62), (400_000, 0x63)]
)
def test_speed_codes_match_documentation(hz: int, byte: int) -> None:
    assert bp.speed(hz) == bytes([byte])


def test_speed_unsupported_rate_raises() -> None:
    with pytest.raises(FieldRangeError, match="speed"):
        bp.speed(1_000_000)


def test_peripherals_bits_power_pullups_aux_cs() -> None:
    assert bp.peripherals(power=True, pullups=True) == b"\x4c"
    assert bp.peripherals(power=False, pullups=False, aux=True, cs=True) == b"\x43"


def test_write_then_read_encoding_lengths_big_endian() -> None:
    cmd = bp.write_then_read(b"\x21", 11)
    assert cmd == bytes.fromhex("08 0001 000b 21")
    assert bp.parse_write_then_read(cmd) == (b"\x21", 11)


def test_parse_write_then_read_truncated_overlong_unknown() -> None:
    with pytest.raises(TruncatedError):
        bp.parse_write_then_read(bytes.fromhex("08 0002 0000 21"))
    with pytest.raises(OverlongError):
        bp.parse_write_then_read(bytes.fromhex("08 0001 0000 21 22"))
    with pytest.raises(UnknownCommandError):
        bp.parse_write_then_read(bytes.fromhex("09 0001 0000 21"))


def test_decode_bulk_write_reply_acks_and_errors() -> None:
    assert bp.decode_bulk_write_reply(b"\x01\x00\x01", 2) == (True, False)
    with pytest.raises(TruncatedError):
        bp.decode_bulk_write_reply(b"\x01\x00", 2)
    with pytest.raises(OverlongError):
        bp.decode_bulk_write_reply(b"\x01\x00\x00\x00", 2)
    with pytest.raises(ReplyError, match="ack"):
        bp.decode_bulk_write_reply(b"\x01\x07", 1)
    with pytest.raises(ReplyError):
        bp.decode_bulk_write_reply(b"\x00\x00", 1)


def test_decode_write_then_read_reply_success_and_failure() -> None:
    assert bp.decode_write_then_read_reply(b"\x01\xaa\xbb", 2) == b"\xaa\xbb"
    assert bp.decode_write_then_read_reply(b"\x00", 2) is None
    with pytest.raises(TruncatedError):
        bp.decode_write_then_read_reply(b"\x01\xaa", 2)
    with pytest.raises(ReplyError):
        bp.decode_write_then_read_reply(b"\x05\xaa\xbb", 2)


# --- entering binary mode ----------------------------------------------------------------------


def test_enter_plan_from_terminal_needs_twenty_zeros_then_sets_speed_and_power() -> None:
    dev, _ = _device({})
    sent: list[bytes] = []
    bp.run_plan(bp.enter_i2c_plan(bus_hz=400_000, power=True, pullups=True), _exchange(dev, sent))
    assert sent[:20] == [b"\x00"] * 20
    assert sent[20:] == [b"\x02", b"\x63", b"\x4c"]
    assert dev.mode is bp.Mode.I2C and dev.bus_hz == 400_000 and dev.power and dev.pullups


def test_enter_plan_from_bitbang_needs_one_zero() -> None:
    dev, _ = _device({}, mode=bp.Mode.BITBANG)
    sent: list[bytes] = []
    bp.run_plan(bp.enter_i2c_plan(), _exchange(dev, sent))
    assert sent == [b"\x00", b"\x02", b"\x62", b"\x40"]


def test_enter_plan_tolerates_extra_bbio1_before_i2c1() -> None:
    dev, _ = _device({}, mode=bp.Mode.BITBANG)

    def exchange(step: bp.Step) -> bytes:
        reply = dev.feed(step.send)
        return bp.BBIO_ID * 2 + reply if step.send == b"\x02" else reply

    bp.run_plan(bp.enter_i2c_plan(), exchange)
    assert dev.mode is bp.Mode.I2C


def test_enter_plan_i2c1_split_over_two_reads_is_accepted() -> None:
    replies = iter([b"BBIO1", b"I2", b"C1", b"\x01", b"\x01"])
    bp.run_plan(bp.enter_i2c_plan(), lambda step: next(replies))


def test_enter_plan_silent_port_raises_after_twenty_tries() -> None:
    sent: list[bytes] = []
    with pytest.raises(ReplyError, match="BBIO1"):
        bp.run_plan(bp.enter_i2c_plan(), lambda step: sent.append(step.send) or b"")
    assert len(sent) == 20


def test_enter_plan_garbage_instead_of_i2c1_raises_reply_error() -> None:
    replies = iter([b"BBIO1", b"SPI1"])
    with pytest.raises(ReplyError, match="I2C1"):
        bp.run_plan(bp.enter_i2c_plan(), lambda step: next(replies))


def test_exit_plan_returns_device_to_terminal() -> None:
    dev, _ = _device({}, mode=bp.Mode.I2C)
    bp.run_plan(bp.exit_plan(), _exchange(dev, []))
    assert dev.mode is bp.Mode.TERMINAL


# --- transactions back to back -----------------------------------------------------------------


def test_command_transaction_host_bytes_are_start_addr_bulk_stop() -> None:
    slave = FakeSlave()
    dev, bus = _device({0x10: slave}, mode=bp.Mode.I2C)
    txn = F.command_transaction(0x10, F.Command(seq=5, torque=1.5))
    sent: list[bytes] = []
    res = bp.run_plan(bp.transaction_plan(txn), _exchange(dev, sent))
    data = txn.messages[0].data
    assert sent == [b"\x02", b"\x10\x20", bytes([0x15]) + data, b"\x03"]
    assert res.ok and slave.written == [data]
    assert F.parse_command(slave.written[0], addr=0x10) == F.Command(seq=5, torque=1.5)


def test_status_transaction_through_device_parses_to_the_slave_status() -> None:
    slave = FakeSlave(reply=F.build_status_reply(0x11, STATUS))
    dev, bus = _device({0x11: slave}, mode=bp.Mode.I2C)
    res = bp.run_plan(bp.transaction_plan(F.status_request(0x11)), _exchange(dev, []))
    assert F.parse_status_result(res) == STATUS
    assert bus.log[:5] == ["S", "A22+", "W02+", "S", "A23+"]  # repeated START before the read
    assert bus.log[-3:] == ["R" + f"{res.messages[1].data[-1]:02x}", "nack", "P"]


def test_address_nack_ends_transaction_with_stop() -> None:
    dev, bus = _device({}, mode=bp.Mode.I2C)
    sent: list[bytes] = []
    res = bp.run_plan(bp.transaction_plan(F.status_request(0x12)), _exchange(dev, sent))
    assert not res.ok and res.first_nack() == (0, 0) and len(res.messages) == 1
    assert sent[-1] == b"\x03" and bus.log == ["S", "A24-", "P"]


def test_data_nack_byte_exact_with_chunk_one() -> None:
    slave = FakeSlave(nack_write_at=2)
    dev, bus = _device({0x10: slave}, mode=bp.Mode.I2C)
    txn = i2c_rdwr(I2CMessage.write(0x10, b"\x01\x02\x03\x04"))
    res = bp.run_plan(bp.transaction_plan(txn, chunk=1), _exchange(dev, []))
    assert res.messages[0].data == b"\x01\x02\x03" and res.messages[0].acks == (True, True, False)
    assert res.first_nack() == (0, 3) and "W04+" not in " ".join(bus.log)


def test_transaction_plan_long_write_is_split_into_16_byte_bulks() -> None:
    dev, _ = _device({0x10: FakeSlave()}, mode=bp.Mode.I2C)
    sent: list[bytes] = []
    txn = i2c_rdwr(I2CMessage.write(0x10, bytes(20)))
    assert bp.run_plan(bp.transaction_plan(txn), _exchange(dev, sent)).ok
    assert [s[0] for s in sent] == [0x02, 0x10, 0x1F, 0x13, 0x03]


def test_transaction_plan_bad_start_reply_raises_reply_error() -> None:
    with pytest.raises(ReplyError, match="start"):
        bp.run_plan(bp.transaction_plan(F.latch_transaction(1)), lambda step: b"\x00")


# --- device specifics --------------------------------------------------------------------------


def test_device_write_then_read_has_no_repeated_start() -> None:
    slave = FakeSlave(reply=b"\xaa\xbb")
    dev, bus = _device({0x10: slave}, mode=bp.Mode.I2C)
    assert dev.feed(bp.write_then_read(b"\x21", 2)) == b"\x01\xaa\xbb"
    assert bus.log == ["S", "A21+", "Raa", "ack", "Rbb", "nack", "P"]


def test_device_write_then_read_nack_replies_zero() -> None:
    dev, _ = _device({}, mode=bp.Mode.I2C)
    assert dev.feed(bp.write_then_read(b"\x20\x02", 1)) == b"\x00"


def test_device_write_then_read_too_long_strict_raises_lenient_zero() -> None:
    cmd = bytes.fromhex("08 1001 0000")
    with pytest.raises(FieldRangeError):
        _device({}, mode=bp.Mode.I2C)[0].feed(cmd)
    assert _device({}, mode=bp.Mode.I2C, strict=False)[0].feed(cmd) == b"\x00"


@pytest.mark.parametrize(
    "byte,lenient", [(0x05, 0), (0x09, 0), (0x0F, 0), (0x20, 0), (0x50, 0), (0x64, 1), (0xFF, 0)]
)
def test_device_unknown_i2c_command_strict_raises_lenient_as_firmware(
    byte: int, lenient: int
) -> None:
    dev, _ = _device({}, mode=bp.Mode.I2C)
    with pytest.raises(UnknownCommandError, match=r"buspirate\.i2c\.command"):
        dev.feed(bytes([byte]))
    assert dev.feed(b"\x01") == b"I2C1"  # still usable, still in I2C mode
    # Lenient: 0x00 like the firmware's default case; 0x64 is masked to speed code 0 like binI2C.c.
    assert _device({}, mode=bp.Mode.I2C, strict=False)[0].feed(bytes([byte])) == bytes([lenient])


def test_device_unknown_error_carries_replies_already_due() -> None:
    dev, _ = _device({}, mode=bp.Mode.I2C)
    with pytest.raises(UnknownCommandError) as info:
        dev.feed(b"\x01\x05")
    assert info.value.partial_reply == b"I2C1"  # type: ignore[attr-defined]


def test_device_bitbang_reset_and_mode_switches() -> None:
    dev, _ = _device({}, mode=bp.Mode.I2C)
    assert dev.feed(b"\x00") == b"BBIO1" and dev.mode is bp.Mode.BITBANG
    assert dev.feed(b"\x00\x00") == b"BBIO1BBIO1"
    assert dev.feed(b"\x0f") == b"\x01" and dev.mode is bp.Mode.TERMINAL
    assert dev.feed(b"\x00" * 19 + b"x") == b"" and dev.feed(b"\x00" * 20) == b"BBIO1"


def test_device_bulk_write_split_across_feeds_keeps_state() -> None:
    slave = FakeSlave()
    dev, _ = _device({0x10: slave}, mode=bp.Mode.I2C)
    assert dev.feed(b"\x02\x12\x20") == b"\x01\x01\x00"
    assert dev.feed(b"\x01\x02") == b"\x00\x00"
    dev.feed(b"\x03")
    assert slave.written == [b"\x01\x02"]
