"""Round trips and decode errors of the lockstep byte formats (emulator/lockstep/wire.py)."""

from __future__ import annotations

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.lockstep import wire
from protocol.errors import FieldRangeError, OverlongError, TruncatedError, UnknownCommandError
from protocol.transaction import I2CMessage, MessageResult, Transaction, TransactionResult

FAST = settings(max_examples=60, deadline=None)

addrs = st.integers(0, 0x7F)
writes = st.builds(I2CMessage.write, addrs, st.binary(max_size=40))
reads = st.builds(I2CMessage.read, addrs, st.integers(1, 300))
messages = st.one_of(writes, reads)
transactions = st.lists(messages, min_size=1, max_size=5).map(lambda m: Transaction(tuple(m)))
cycles = st.integers(0, wire.U64_MAX)
stretches = st.dictionaries(
    st.tuples(st.integers(0, wire.U8_MAX), st.integers(0, wire.U16_MAX)),
    st.integers(0, wire.U32_MAX),
    max_size=12,
)


@st.composite
def results(draw: st.DrawFn) -> TransactionResult:
    txn = draw(transactions)
    count = draw(st.integers(0, len(txn.messages)))
    out = []
    for m in txn.messages[:count]:
        n = draw(st.integers(0, m.length if not m.is_read else min(m.length, 50)))
        data = m.data[:n] if not m.is_read else draw(st.binary(min_size=n, max_size=n))
        acks = tuple(draw(st.lists(st.booleans(), min_size=n, max_size=n)))
        out.append(MessageResult(m, draw(st.booleans()), data, acks))
    return TransactionResult(txn, tuple(out))


@FAST
@given(transactions)
def test_wire_transaction_any_roundtrips_equal(txn: Transaction) -> None:
    assert wire.decode_transaction(wire.encode_transaction(txn)) == txn


@FAST
@given(results())
def test_wire_result_any_roundtrips_equal(res: TransactionResult) -> None:
    assert wire.decode_result(wire.encode_result(res)) == res


@FAST
@given(stretches)
def test_wire_stretch_any_roundtrips_equal(stretch: dict[tuple[int, int], int]) -> None:
    assert wire.decode_stretch(wire.encode_stretch(stretch)) == stretch


@FAST
@given(transactions, cycles)
def test_wire_transfer_request_any_roundtrips_equal(txn: Transaction, start: int) -> None:
    assert wire.decode_transfer_request(wire.encode_transfer_request(txn, start)) == (txn, start)


@FAST
@given(results(), cycles, stretches)
def test_wire_transfer_reply_any_roundtrips_equal(
    res: TransactionResult, end: int, stretch: dict[tuple[int, int], int]
) -> None:
    buf = wire.encode_transfer_reply(res, end, stretch)
    assert wire.decode_transfer_reply(buf) == (res, end, stretch)


@FAST
@given(st.sampled_from(list(wire.Kind)), st.binary(max_size=200))
def test_wire_frame_any_roundtrips_equal(kind: wire.Kind, payload: bytes) -> None:
    assert wire.decode_frame(wire.encode_frame(kind, payload)) == (kind, payload)


@FAST
@given(st.sampled_from(list(wire.ErrorCode)), st.text(max_size=20), st.text(max_size=80))
def test_wire_error_record_any_roundtrips_equal(code: wire.ErrorCode, origin: str, msg: str):
    if len(origin.encode()) > wire.U8_MAX:
        return
    assert wire.decode_error(wire.encode_error(code, origin, msg)) == (code, origin, msg)


@FAST
@given(results(), cycles, stretches, st.data())
def test_wire_transfer_reply_truncated_raises_truncated(res, end, stretch, data) -> None:  # type: ignore[no-untyped-def]
    buf = wire.encode_transfer_reply(res, end, stretch)
    cut = data.draw(st.integers(0, len(buf) - 1))
    with pytest.raises(TruncatedError):
        wire.decode_transfer_reply(buf[:cut])


def test_wire_transaction_known_bytes_match_layout() -> None:
    txn = Transaction((I2CMessage.write(0x10, b"\x01\x02"), I2CMessage.read(0x10, 3)))
    assert wire.encode_transaction(txn) == bytes.fromhex("02 10 00 0200 0102 10 01 0300")


def test_wire_stretch_insertion_order_gives_same_bytes() -> None:
    a = {(1, 2): 5, (0, 0): 7}
    b = {(0, 0): 7, (1, 2): 5}
    assert wire.encode_stretch(a) == wire.encode_stretch(b)


def test_wire_acks_nine_bytes_pack_lsb_first() -> None:
    m = I2CMessage.write(0x20, bytes(9))
    acks = (True,) * 8 + (False,)
    res = TransactionResult(Transaction((m,)), (MessageResult(m, True, bytes(9), acks),))
    assert wire.encode_result(res).endswith(b"\xff\x00")


def test_wire_transaction_trailing_byte_raises_overlong() -> None:
    buf = wire.encode_transaction(Transaction((I2CMessage.read(1, 1),))) + b"\x00"
    with pytest.raises(OverlongError):
        wire.decode_transaction(buf)


def test_wire_transaction_zero_messages_raises_field_range() -> None:
    with pytest.raises(FieldRangeError, match="transaction.count"):
        wire.decode_transaction(b"\x00")


def test_wire_message_bad_address_raises_field_range() -> None:
    with pytest.raises(FieldRangeError, match="addr"):
        wire.decode_transaction(bytes.fromhex("01 80 01 0100"))


def test_wire_message_unknown_flag_raises_unknown_command() -> None:
    with pytest.raises(UnknownCommandError, match="message.flags"):
        wire.decode_transaction(bytes.fromhex("01 10 02 0100"))


def test_wire_frame_unknown_kind_raises_unknown_command() -> None:
    with pytest.raises(UnknownCommandError, match="frame.kind"):
        wire.decode_frame(wire.FRAME_HEADER.pack(0, 99))


def test_wire_frame_huge_length_raises_field_range() -> None:
    with pytest.raises(FieldRangeError, match="frame.length"):
        wire.decode_frame_header(wire.FRAME_HEADER.pack(wire.MAX_PAYLOAD + 1, wire.Kind.REPLY))


def test_wire_stretch_cycles_too_large_raises_field_range() -> None:
    with pytest.raises(FieldRangeError, match="stretch.cycles"):
        wire.encode_stretch({(0, 1): wire.U32_MAX + 1})


def test_wire_stretch_duplicate_key_raises_field_range() -> None:
    entry = wire._STRETCH_ENTRY.pack(0, 1, 5)
    with pytest.raises(FieldRangeError, match="stretch.key"):
        wire.decode_stretch(b"\x02" + entry + entry)


def test_wire_result_foreign_message_raises_field_range() -> None:
    m, other = I2CMessage.read(1, 1), I2CMessage.read(2, 1)
    res = TransactionResult(Transaction((m,)), (MessageResult(other, False),))
    with pytest.raises(FieldRangeError, match=r"result\[0\].message"):
        wire.encode_result(res)


def test_wire_request_negative_cycle_raises_field_range() -> None:
    with pytest.raises(FieldRangeError, match="start_cycle"):
        wire.encode_transfer_request(Transaction((I2CMessage.read(1, 1),)), -1)
