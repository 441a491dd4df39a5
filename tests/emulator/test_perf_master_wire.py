"""wire.py's fast encoders give the bytes of their general forms."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from emulator.lockstep import wire
from protocol.transaction import I2CMessage, MessageResult, Transaction, TransactionResult

FAST = settings(max_examples=200, deadline=None)


@FAST
@given(st.lists(st.one_of(st.booleans(), st.sampled_from([0, 1, 2, 0.0, 1.0, None, "x"])),
                max_size=40))
def test_pack_acks_any_values_equals_bit_by_bit_loop(acks: list[object]) -> None:
    assert wire._pack_acks(tuple(acks)) == wire._pack_acks_general(tuple(acks))  # type: ignore[arg-type]


@FAST
@given(st.binary(min_size=1, max_size=20), st.integers(0, 2**64 - 1),
       st.dictionaries(st.tuples(st.integers(0, 1), st.integers(0, 20)), st.integers(0, 2**32 - 1),
                       max_size=4), st.booleans())
def test_encode_transfer_reply_any_result_equals_composed_encoders(
    data: bytes, end: int, stretch: dict[tuple[int, int], int], copy_message: bool
) -> None:
    txn = Transaction((I2CMessage.write(0x10, data), I2CMessage.read(0x10, 3)))
    first = I2CMessage.write(0x10, data) if copy_message else txn.messages[0]  # equal, or same
    read = MessageResult(txn.messages[1], True, b"abc", (True, True, False))
    res = TransactionResult(txn, (MessageResult(first, True, data, (True,) * len(data)), read))
    want = (wire._CYCLE_COUNT.pack(end, len(stretch)) + wire.encode_stretch(stretch)[1:]
            + wire.encode_result(res))
    assert wire.encode_transfer_reply(res, end, stretch) == want
    assert wire.decode_transfer_reply(want) == (res, end, stretch)
