"""docs/protocol.md's hex examples and timing table, checked against the code both ways."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from protocol import frames as F
from protocol.timing import FAST_MODE_HZ, STANDARD_MODE_HZ, BusTiming

DOC = Path(__file__).resolve().parents[2] / "docs" / "protocol.md"
TEXT = DOC.read_text(encoding="utf-8")
BLOCKS = re.findall(r"^```frame\n(.+)\n(.+)\n```$", TEXT, re.M)


def _kv(spec: str) -> tuple[str, dict[str, str]]:
    kind, *pairs = spec.split()
    return kind, dict(p.split("=", 1) for p in pairs)


def _int(v: str) -> int:
    return int(v, 0)


def _bool(kv: dict[str, str], key: str) -> bool:
    return kv.get(key, "0") == "1"


def _tokens(txn_wire: list[tuple[str, bytes]]) -> list[str]:
    out: list[str] = []
    for cond, wire in txn_wire:
        out.append(cond)
        out += [f"{b:02X}" for b in wire]
    return out + ["P"]


def _expected(kind: str, kv: dict[str, str]) -> tuple[bytes, list[str], object]:
    """(whole wire image, S/Sr/P token list, decoded value) computed by the code."""
    if kind == "command":
        addr = _int(kv["addr"])
        cmd = F.Command(
            seq=_int(kv["seq"]),
            torque=float(kv["torque"]),
            enable=_bool(kv, "enable"),
            brake=_bool(kv, "brake"),
            clear_fault=_bool(kv, "clear_fault"),
        )
        (m,) = F.command_transaction(addr, cmd).messages
        wire = F.build_command(addr, cmd)
        assert wire == bytes([m.address_byte]) + m.data
        decoded = F.Command(
            cmd.seq,
            F.TORQUE.from_raw(F.TORQUE.to_raw(cmd.torque)),
            cmd.enable,
            cmd.brake,
            cmd.clear_fault,
        )
        return wire, _tokens([("S", wire)]), (addr, decoded)
    if kind == "status":
        addr = _int(kv["addr"])
        flags = {n: _bool(kv, n) for n in F._STATUS_FLAG_NAMES}
        st = F.Status(
            seq=_int(kv["seq"]),
            encoder=_int(kv["encoder"]),
            speed=float(kv["speed"]),
            duty=_int(kv["duty"]),
            **flags,
        )
        wire = F.build_status_wire(addr, st)
        w, r = F.status_request(addr).messages
        assert wire == bytes([w.address_byte]) + w.data + bytes(
            [r.address_byte]
        ) + F.build_status_reply(addr, st)
        return wire, _tokens([("S", wire[:2]), ("Sr", wire[2:])]), (addr, st)
    if kind == "latch":
        seq = _int(kv["seq"])
        wire = F.build_latch(seq)
        return wire, _tokens([("S", wire)]), seq
    raise AssertionError(f"unknown example kind {kind!r}")


def test_docs_have_examples_of_every_frame_kind() -> None:
    kinds = {_kv(spec)[0] for spec, _ in BLOCKS}
    assert kinds == {"command", "status", "latch"} and len(BLOCKS) >= 6


@pytest.mark.parametrize("spec,wire_line", BLOCKS, ids=[s for s, _ in BLOCKS])
def test_docs_example_matches_build_and_parse(spec: str, wire_line: str) -> None:
    kind, kv = _kv(spec)
    wire, tokens, value = _expected(kind, kv)
    assert wire_line.split() == tokens  # byte order and S / Sr / P placement
    doc_wire = bytes.fromhex("".join(t for t in wire_line.split() if t not in ("S", "Sr", "P")))
    assert doc_wire == wire
    parse = {
        "command": F.parse_command_wire,
        "status": F.parse_status_wire,
        "latch": lambda w: F.parse_latch(w[1:]),
    }[kind]
    assert parse(doc_wire) == value


def test_docs_pec_check_value_is_stated() -> None:
    from protocol.pec import pec

    assert f"check value `{pec(b'123456789'):02X}`" in TEXT


def test_docs_timing_table_matches_bus_timing_rule() -> None:
    rows = dict(
        (m.group(1), m.groups()[1:])
        for m in re.finditer(
            r"^\| (command|status|latch|tick) \| (\d+) \| ([\d.]+) \| ([\d.]+) \|$", TEXT, re.M
        )
    )
    wires = {"command": [7], "status": [2, 12], "latch": [4]}
    slow, fast = BusTiming(STANDARD_MODE_HZ), BusTiming(FAST_MODE_HZ)
    ns = {k: (slow.transaction_ns(v), fast.transaction_ns(v)) for k, v in wires.items()}
    ns["tick"] = tuple(2 * ns["command"][i] + 2 * ns["status"][i] + ns["latch"][i] for i in (0, 1))
    assert set(rows) == set(ns)
    for k, (bits, us_slow, us_fast) in rows.items():
        assert int(bits) == ns[k][0] // slow.bit_ns
        assert float(us_slow) == ns[k][0] / 1000 and float(us_fast) == ns[k][1] / 1000


def test_docs_buspirate_example_matches_plan_and_device() -> None:
    from protocol import buspirate as bp
    from tests.protocol.fakebus import FakeBus, FakeSlave

    line = re.search(r"^`02 \[01\]`.*$", TEXT, re.M)
    assert line is not None
    pairs = re.findall(r"`([0-9A-F ]+) \[([0-9A-F ]+)\]`", line.group(0))
    dev = bp.BusPirateDevice(FakeBus({0x10: FakeSlave()}), mode=bp.Mode.I2C)  # type: ignore[arg-type]
    seen: list[tuple[str, str]] = []

    def exchange(step: bp.Step) -> bytes:
        reply = dev.feed(step.send)
        seen.append((step.send.hex(" ").upper(), reply.hex(" ").upper()))
        return reply

    bp.run_plan(bp.transaction_plan(F.command_transaction(0x10, F.Command(5, 1.5))), exchange)
    assert seen == pairs
