"""The master's transfer fast paths (PeerBus, wire) give exactly what the general paths give."""

from __future__ import annotations

import pytest

from emulator.lockstep import wire
from emulator.rig.peerbus import PeerBus, _combine, _combine_general
from protocol.frames import latch_transaction, status_request
from protocol.timing import BusTiming
from protocol.transaction import I2CMessage, MessageResult, Transaction, TransactionResult

FOSC = 40_000_000


def _write(addr: int, data: bytes) -> Transaction:
    return Transaction((I2CMessage.write(addr, data),))


def _answer(txn: Transaction, acks: tuple[bool, ...], *, address_ack: bool = True) -> (
    TransactionResult
):
    m = txn.messages[0]
    if not address_ack:
        return TransactionResult(txn, (MessageResult(m, False),))
    return TransactionResult(txn, (MessageResult(m, True, m.data[: len(acks)], acks),))


LATCH = latch_transaction(7)
ALL_ACK = (True, True, True)
CASES = [
    [_answer(LATCH, ALL_ACK), _answer(LATCH, ALL_ACK)],  # every LATCH of a healthy rig
    [_answer(LATCH, ALL_ACK), _answer(LATCH, (True, False))],
    [_answer(LATCH, (True, False)), _answer(LATCH, (True, False))],
    [_answer(LATCH, ALL_ACK), _answer(LATCH, (), address_ack=False)],
    [_answer(LATCH, (), address_ack=False), _answer(LATCH, (), address_ack=False)],
    [_answer(LATCH, ALL_ACK)],
]


@pytest.mark.parametrize("results", CASES)
def test_combine_any_answers_equals_general_combination(results: list[TransactionResult]) -> None:
    assert _combine(results) == _combine_general(results)


class _Echo:
    """A slave node that ACKs every byte of a write and answers reads with ``fill``."""

    def __init__(self, fill: int = 0x5A) -> None:
        self.fill = fill
        self.requests: list[bytes] = []

    def call(self, request: bytes) -> bytes:
        self.requests.append(request)
        txn, start = wire.decode_transfer_request(request[1:])
        msgs = []
        for m in txn.messages:
            data = bytes([self.fill]) * m.length if m.is_read else m.data
            acks = tuple(i < len(data) - 1 or not m.is_read for i in range(len(data)))
            msgs.append(MessageResult(m, True, data, acks))
        result = TransactionResult(txn, tuple(msgs))
        return wire.encode_transfer_reply(result, start + 9, {(0, 1): 3})


@pytest.mark.parametrize("txn", [status_request(0x10), _write(0x11, b"\x01\x02"), LATCH])
def test_transfer_any_frame_equals_decoded_reply(txn: Transaction) -> None:
    right, left = _Echo(), _Echo()
    bus = PeerBus({0x10: right, 0x11: left}, timing=BusTiming(100_000), fosc_hz=FOSC)
    result, stretch = bus._transfer(txn, 100)
    replies = [p.call(r) for p in (right, left) for r in p.requests[:1]]
    general = [wire.decode_transfer_reply(r) for r in replies]
    expected = general[0][0] if len(general) == 1 else _combine_general([g[0] for g in general])
    assert result == expected
    assert stretch == general[0][2]


def test_decode_transfer_reply_sent_other_echo_decodes_echo() -> None:
    sent = _write(0x10, b"\x01")
    echoed = _write(0x10, b"\x02")
    reply = wire.encode_transfer_reply(_answer(echoed, (True,)), 5, {})
    res, _, _ = wire.decode_transfer_reply(reply, sent=(sent, wire.encode_transaction(sent)))
    assert res.transaction == echoed
    assert res == wire.decode_transfer_reply(reply)[0]


def test_decode_transfer_reply_sent_same_echo_reuses_the_sent_value() -> None:
    sent = _write(0x10, b"\x01")
    reply = wire.encode_transfer_reply(_answer(sent, (True,)), 5, {(0, 1): 2})
    sent_bytes = wire.encode_transaction(sent)
    res, end, stretch = wire.decode_transfer_reply(reply, sent=(sent, sent_bytes))
    assert res.transaction is sent
    assert (res, end, stretch) == wire.decode_transfer_reply(reply)
