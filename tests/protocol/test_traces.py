"""pcap and VCD writers, checked by decoding their output with tshark and sigrok-cli."""

from __future__ import annotations

import io
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from protocol import frames as F
from protocol.errors import TruncatedError, UnknownCommandError
from protocol.pcap import PcapWriter, read_pcap
from protocol.timing import FAST_MODE_HZ, STANDARD_MODE_HZ, BusTiming
from protocol.transaction import I2CMessage, MessageResult, TransactionResult
from protocol.vcd import VcdWriter

TSHARK = shutil.which("tshark")
SIGROK = shutil.which("sigrok-cli")
needs_tshark = pytest.mark.skipif(TSHARK is None, reason="tshark not installed (apt: tshark)")
needs_sigrok = pytest.mark.skipif(
    SIGROK is None, reason="sigrok-cli not installed (apt: sigrok-cli)"
)

STATUS = F.Status(seq=7, encoder=-100_000, speed=0.25, duty=-300, enabled=True)


def _ok_write(txn_msg: I2CMessage) -> MessageResult:
    return MessageResult(txn_msg, True, txn_msg.data, (True,) * txn_msg.length)


def _status_result(addr: int = 0x10) -> TransactionResult:
    t = F.status_request(addr)
    reply = F.build_status_reply(addr, STATUS)
    return TransactionResult(
        t,
        (
            _ok_write(t.messages[0]),
            MessageResult(t.messages[1], True, reply, (True,) * 10 + (False,)),
        ),
    )


def _command_result(addr: int = 0x11, nack_at: int | None = None) -> TransactionResult:
    t = F.command_transaction(addr, F.Command(seq=8, torque=-2.25, brake=True))
    m = t.messages[0]
    if nack_at is None:
        return TransactionResult(t, (_ok_write(m),))
    acks = (True,) * nack_at + (False,)
    return TransactionResult(t, (MessageResult(m, True, m.data[: nack_at + 1], acks),))


def _absent_result() -> TransactionResult:
    t = F.status_request(0x12)
    return TransactionResult(t, (MessageResult(t.messages[0], False),))


RESULTS = [
    _status_result(),
    _command_result(),
    _absent_result(),
    TransactionResult(F.latch_transaction(8), (_ok_write(F.latch_transaction(8).messages[0]),)),
]


# --- pcap --------------------------------------------------------------------------------------


def _pcap_bytes(results: list[TransactionResult], times: list[int], bus: int = 0) -> bytes:
    buf = io.BytesIO()
    w = PcapWriter(buf, bus=bus)
    for t, r in zip(times, results, strict=True):
        w.transaction(t, r)
    w.flush()
    return buf.getvalue()


def test_pcap_global_header_nanosecond_magic_and_linktype_209() -> None:
    data = _pcap_bytes([], [])
    assert data[:4] == bytes.fromhex("4d3cb2a1") and int.from_bytes(data[20:24], "little") == 209


def test_pcap_packet_layout_pseudo_header_then_address_then_data() -> None:
    data = _pcap_bytes([_command_result()], [1_500], bus=3)
    rec = data[24:]
    assert int.from_bytes(rec[4:8], "little") == 1_500  # ns field
    payload = rec[16:]
    assert payload[0] == 3 and payload[1:5] == b"\x00\x00\x00\x00"
    assert payload[5] == 0x22 and payload[6:] == _command_result().messages[0].data


def test_pcap_read_back_one_packet_per_message_with_read_flag() -> None:
    pkts = list(read_pcap(_pcap_bytes([_status_result()], [42])))
    assert [(p.t_ns, p.flags, p.wire[0]) for p in pkts] == [(42, 0, 0x20), (42, 1, 0x21)]
    assert F.parse_status(pkts[1].wire[1:], addr=0x10) == STATUS


def test_pcap_transaction_with_timing_stamps_each_message_at_its_start() -> None:
    buf = io.BytesIO()
    timing = BusTiming(STANDARD_MODE_HZ)
    PcapWriter(buf).transaction(1000, _status_result(), timing=timing)
    t0, t1 = (p.t_ns for p in read_pcap(buf.getvalue()))
    assert t1 - t0 == timing.start_ns + 2 * timing.byte_ns


def test_pcap_reader_rejects_bad_magic_and_truncation() -> None:
    data = _pcap_bytes([_command_result()], [0])
    with pytest.raises(UnknownCommandError, match="pcap.header"):
        list(read_pcap(b"\xd4\xc3\xb2\xa1" + data[4:]))
    with pytest.raises(TruncatedError, match="pcap.record"):
        list(read_pcap(data[:-2]))


@needs_tshark
def test_pcap_tshark_decodes_same_addresses_flags_bytes_and_times(tmp_path: Path) -> None:
    times = [1_000, 2_000_000, 3_000_000_123, 4_000_000_000]
    path = tmp_path / "trace.pcap"
    path.write_bytes(_pcap_bytes(RESULTS, times, bus=1))
    out = subprocess.run(
        [
            TSHARK,
            "-r",
            str(path),
            "-T",
            "fields",
            "-E",
            "separator=,",
            "-e",
            "frame.time_epoch",
            "-e",
            "i2c.bus",
            "-e",
            "i2c.addr",
            "-e",
            "i2c.flags",
            "-e",
            "data.data",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout.split()
    expected = []
    for t, r in zip(times, RESULTS, strict=True):
        for m in r.messages:
            wire = bytes([m.message.address_byte]) + m.data
            expected.append((t, 1, m.message.addr, m.message.flags, wire))
    got = []
    for line in out:
        ts, bus, addr, flags, data = line.split(",")
        sec, frac = ts.split(".")
        got.append(
            (
                int(sec) * 10**9 + int(frac.ljust(9, "0")[:9]),
                int(bus),
                int(addr, 16),
                int(flags, 16),
                bytes.fromhex(data),
            )
        )
    assert got == expected


# --- VCD ---------------------------------------------------------------------------------------


def _vcd(
    results: list[TransactionResult], hz: int, gap_ns: int = 20_000, stretch: dict | None = None
) -> tuple[str, list[int]]:
    buf = io.StringIO()
    w = VcdWriter(buf, timing=BusTiming(hz))
    t, spans = gap_ns, []
    for i, r in enumerate(results):
        end = w.transaction(t, r, stretch=(stretch or {}).get(i))
        spans.append(end - t)
        t = end + gap_ns
    w.close()
    return buf.getvalue(), spans


def test_vcd_header_names_scl_sda_and_sets_both_high_at_zero() -> None:
    text, _ = _vcd([], STANDARD_MODE_HZ)
    assert "$var wire 1 ! scl $end" in text and '$var wire 1 " sda $end' in text
    assert text.split("#0\n", 1)[1].startswith('$dumpvars\n1!\n1"\n$end')


@pytest.mark.parametrize("hz", [STANDARD_MODE_HZ, FAST_MODE_HZ])
def test_vcd_span_equals_bus_timing_rule_with_stretch(hz: int) -> None:
    stretch = {0: {(1, 0): 12_345, (0, 1): 1_000}}
    _, spans = _vcd(RESULTS, hz, stretch=stretch)
    timing = BusTiming(hz)
    for i, (r, span) in enumerate(zip(RESULTS, spans, strict=True)):
        assert span == timing.transaction_ns([m.wire_bytes for m in r.messages], stretch.get(i))


def test_vcd_timestamps_strictly_increase_and_end_after_last_edge() -> None:
    text, _ = _vcd(RESULTS, STANDARD_MODE_HZ)
    stamps = [int(x) for x in re.findall(r"^#(\d+)$", text, re.M)]
    assert stamps == sorted(set(stamps)) and stamps[0] == 0
    assert text.rstrip().splitlines()[-1] == f"#{stamps[-1]}"  # final stamp has no value change


def test_vcd_stretch_holds_scl_low_for_the_stretch() -> None:
    buf = io.StringIO()
    w = VcdWriter(buf, timing=BusTiming(STANDARD_MODE_HZ))
    w.transaction(0, _status_result(), stretch={(1, 0): 50_000})
    lows = re.findall(
        r"#(\d+)\n(?:1\"\n|0\"\n)?0!\n(?:[01]\"\n)?#(\d+)\n(?:[01]\"\n)?1!", buf.getvalue()
    )
    longest = max(int(b) - int(a) for a, b in lows)
    assert longest == 50_000 + BusTiming(STANDARD_MODE_HZ).bit_ns // 2


def test_vcd_going_back_in_time_raises() -> None:
    w = VcdWriter(io.StringIO(), timing=BusTiming())
    end = w.transaction(1_000, _command_result())
    with pytest.raises(ValueError, match="t_start_ns"):
        w.transaction(end - 1, _command_result())
    with pytest.raises(ValueError, match="t_end_ns"):
        w.close(end - BusTiming().bit_ns)


def test_vcd_stretch_for_byte_not_on_wire_raises() -> None:
    w = VcdWriter(io.StringIO(), timing=BusTiming())
    with pytest.raises(ValueError, match="stretch"):
        w.transaction(0, _absent_result(), stretch={(0, 3): 100})


_ANN = re.compile(
    r"i2c-1: (Start repeat|Start|Stop|ACK|NACK|Address (?:read|write): ([0-9A-F]{2})"
    r"|Data (?:read|write): ([0-9A-F]{2}))$"
)


def _expected_events(results: list[TransactionResult]) -> list[str]:
    ev: list[str] = []
    for r in results:
        for i, m in enumerate(r.messages):
            ev.append("Start repeat" if i else "Start")
            kind = "read" if m.message.is_read else "write"
            ev += [f"Address {kind}: {m.message.addr:02X}", "ACK" if m.address_ack else "NACK"]
            for b, a in zip(m.data, m.acks, strict=True):
                ev += [f"Data {kind}: {b:02X}", "ACK" if a else "NACK"]
        ev.append("Stop")
    return ev


@needs_sigrok
@pytest.mark.parametrize("hz", [STANDARD_MODE_HZ, FAST_MODE_HZ])
def test_vcd_sigrok_decodes_same_conditions_and_bytes(tmp_path: Path, hz: int) -> None:
    results = RESULTS + [_command_result(nack_at=2)]
    text, _ = _vcd(results, hz, stretch={0: {(1, 0): 30_000, (1, 5): 7_000}})
    path = tmp_path / "trace.vcd"
    path.write_text(text, encoding="ascii")
    out = subprocess.run(
        [
            SIGROK,
            "-I",
            "vcd",
            "-i",
            str(path),
            "-P",
            "i2c:scl=scl:sda=sda",
            "-A",
            "i2c=start:repeat-start:stop:ack:nack:address-read:address-write:data-read:data-write",
        ],
        capture_output=True,
        text=True,
        check=True,
        timeout=60,
    ).stdout
    got = [m.group(1) for line in out.splitlines() if (m := _ANN.match(line.strip()))]
    assert got == _expected_events(results)
