"""Every decoder fed 10,000+ random byte strings raises only the documented ProtocolErrors."""

from __future__ import annotations

import random
from collections.abc import Callable

import pytest

from protocol import buspirate as bp
from protocol import frames as F
from protocol.errors import ProtocolError
from protocol.pcap import read_pcap
from tests.protocol.fakebus import FakeBus, FakeSlave

N = 10_000
SEED = 20240613


def _random_inputs(rng: random.Random, good: bytes) -> bytes:
    """Random strings of varied length, half of them one-byte mutations of a valid frame."""
    if good and rng.random() < 0.5:
        b = bytearray(good)
        op = rng.randrange(3)
        if op == 0:
            b[rng.randrange(len(b))] = rng.randrange(256)
        elif op == 1:
            del b[rng.randrange(len(b)) :]
        else:
            b += bytes(rng.randrange(256) for _ in range(rng.randint(1, 3)))
        return bytes(b)
    return bytes(rng.randrange(256) for _ in range(rng.randint(0, 2 * max(len(good), 8))))


def _device_feed(data: bytes) -> object:
    dev = bp.BusPirateDevice(FakeBus({0x10: FakeSlave(reply=b"\x55" * 4)}), mode=bp.Mode.BITBANG)
    return dev.feed(data)


def _plan_with_replies(data: bytes) -> object:
    """Host-side transaction plan fed random reply bytes."""
    it = iter(data)

    def exchange(step: bp.Step) -> bytes:
        return bytes(b for _, b in zip(range(step.reply_len), it, strict=False))

    return bp.run_plan(bp.transaction_plan(F.status_request(0x10)), exchange)


GOOD_CMD = F.build_command(0x10, F.Command(5, 1.5))
GOOD_ST = F.build_status_wire(0x10, F.Status(1, 2, 0.5, 3))
GOOD_LATCH = F.build_latch(5)

PARSERS: list[tuple[str, Callable[[bytes], object], bytes]] = [
    ("command_wire", F.parse_command_wire, GOOD_CMD),
    ("command", lambda d: F.parse_command(d, addr=0x10), GOOD_CMD[1:]),
    ("status_wire", F.parse_status_wire, GOOD_ST),
    ("status", lambda d: F.parse_status(d, addr=0x10), GOOD_ST[3:]),
    ("latch", F.parse_latch, GOOD_LATCH[1:]),
    ("slave_write", lambda d: F.parse_slave_write(d, addr=0x10), GOOD_CMD[1:]),
    ("bp_bulk_reply", lambda d: bp.decode_bulk_write_reply(d, 3), b"\x01\x00\x00\x01"),
    ("bp_wtr_reply", lambda d: bp.decode_write_then_read_reply(d, 2), b"\x01\xaa\xbb"),
    ("bp_wtr_command", bp.parse_write_then_read, bp.write_then_read(b"\x21", 2)),
    ("bp_device", _device_feed, b"\x02\x02\x10\x20\x04\x07\x03"),
    ("bp_plan", _plan_with_replies, b"\x01\x01\x00\x01\x01\x00\x01" + b"\x00\x01" * 11 + b"\x01"),
    ("pcap", lambda d: list(read_pcap(d)), b""),
]


@pytest.mark.parametrize("name,parse,good", PARSERS, ids=[p[0] for p in PARSERS])
def test_fuzz_parser_random_bytes_raise_only_protocol_errors(
    name: str, parse: Callable[[bytes], object], good: bytes
) -> None:
    rng = random.Random(f"{SEED}-{name}")
    rejected = 0
    for _ in range(N):
        data = _random_inputs(rng, good)
        try:
            parse(data)
        except ProtocolError:
            rejected += 1
    assert rejected > 0  # the fuzzer reached the error paths


def test_fuzz_pcap_mutations_of_a_real_capture_raise_only_protocol_errors() -> None:
    import io

    from protocol.pcap import PcapWriter
    from protocol.transaction import MessageResult, TransactionResult

    buf = io.BytesIO()
    t = F.command_transaction(0x10, F.Command(1, 0.0))
    PcapWriter(buf).transaction(5, TransactionResult(t, (MessageResult(t.messages[0], False),)))
    good = buf.getvalue()
    rng = random.Random(SEED)
    for _ in range(N):
        try:
            list(read_pcap(_random_inputs(rng, good)))
        except ProtocolError:
            pass
