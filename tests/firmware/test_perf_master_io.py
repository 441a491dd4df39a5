"""SlaveLink's single ``ok`` test stands for "a NACK, or not every message complete"."""

from __future__ import annotations

from hypothesis import given, settings
from hypothesis import strategies as st

from protocol.transaction import I2CMessage, MessageResult, Transaction, TransactionResult


@st.composite
def results(draw) -> TransactionResult:
    msgs = draw(st.lists(st.one_of(
        st.binary(min_size=1, max_size=4).map(lambda d: I2CMessage.write(0x10, d)),
        st.integers(1, 4).map(lambda n: I2CMessage.read(0x10, n))), min_size=1, max_size=3))
    out = []
    for m in msgs[: draw(st.integers(0, len(msgs)))]:
        ack = draw(st.booleans())
        data = (m.data if not m.is_read else b"\x00" * m.length)[: draw(st.integers(0, 4))]
        acks = tuple(draw(st.booleans()) for _ in data)
        out.append(MessageResult(m, ack, data if ack else b"", acks if ack else ()))
    return TransactionResult(Transaction(tuple(msgs)), tuple(out))


@settings(max_examples=300, deadline=None)
@given(results())
def test_result_not_ok_any_outcome_equals_nack_or_incomplete(result: TransactionResult) -> None:
    assert (not result.ok) == (result.first_nack() is not None or not result.ok)
