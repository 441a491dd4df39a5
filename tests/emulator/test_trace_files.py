"""Traces written by a run of MSSP master and slaves decode, in tshark and sigrok-cli, to the
bytes that were exchanged, at the virtual times the bus charged."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest

from emulator.trace import BusTracer
from protocol.timing import BusTiming
from protocol.transaction import I2CMessage, i2c_rdwr
from tests.emulator.test_mssp_firmware import FOSC, EchoSlave, RegisterFileSlave, rig

W = I2CMessage.write
R = I2CMessage.read
TOOL_TIMEOUT_S = 30


def _run_session(tmp_path: Path, *, vcd: bool) -> tuple[Path, Path | None, list]:
    pcap_path = tmp_path / "bus.pcap"
    vcd_path = tmp_path / "bus.vcd" if vcd else None
    tracer = BusTracer.to_files(
        fosc_hz=FOSC, timing=BusTiming(), pcap_path=pcap_path, vcd_path=vcd_path
    )
    master, bus, _ = rig(
        (0x20, EchoSlave(isr_cycles=120)), (0x30, RegisterFileSlave()), tracer=tracer
    )
    m = master.mssp
    results = [
        (master.sched.now, m.master_transfer(i2c_rdwr(W(0x20, b"\x01\x02"), R(0x20, 2)))),
        (master.sched.now, m.master_transfer(i2c_rdwr(W(0x33, b"\x09")))),
        (master.sched.now, m.master_transfer(i2c_rdwr(W(0x30, b"\x00\xc0\xde")))),
    ]
    bus.close()
    return pcap_path, vcd_path, results


def test_trace_pcap_decodes_to_exchanged_messages(tmp_path: Path) -> None:
    from protocol.pcap import read_pcap

    pcap_path, _, results = _run_session(tmp_path, vcd=False)
    packets = list(read_pcap(pcap_path.read_bytes()))
    wires = [p.wire for p in packets]
    assert wires == [b"\x40\x01\x02", b"\x41\x01\x02", b"\x66", b"\x60\x00\xc0\xde"]
    # message 2 starts after START + 3 bytes of message 1; transaction 2 after the stretches
    assert [p.t_ns for p in packets] == [0, 280_000, results[1][0] * 100, results[2][0] * 100]
    assert results[1][0] == 5700 + 2 * 120


def test_trace_pcap_decodes_in_tshark(tmp_path: Path) -> None:
    tshark = shutil.which("tshark")
    if tshark is None:
        pytest.skip("tshark is not installed")
    pcap_path, _, _ = _run_session(tmp_path, vcd=False)
    out = subprocess.run(
        [
            tshark,
            "-r",
            str(pcap_path),
            "-T",
            "fields",
            "-e",
            "i2c.addr",
            "-e",
            "i2c.flags",
            "-e",
            "data.data",
        ],
        capture_output=True,
        text=True,
        timeout=TOOL_TIMEOUT_S,
        check=True,
    ).stdout.split("\n")
    rows = [line.split("\t") for line in out if line.strip()]
    assert rows == [
        ["0x20", "0x00000000", "400102"],
        ["0x20", "0x00000001", "410102"],
        ["0x33", "0x00000000", "66"],
        ["0x30", "0x00000000", "6000c0de"],
    ]


def _sigrok_bytes(sigrok: str, vcd_path: Path) -> list[str]:
    names = re.findall(r"\$var\s+\w+\s+\d+\s+\S+\s+(\S+)", vcd_path.read_text())
    scl = next(n for n in names if "scl" in n.lower())
    sda = next(n for n in names if "sda" in n.lower())
    out = subprocess.run(
        [
            sigrok,
            "-I",
            "vcd",
            "-i",
            str(vcd_path),
            "-P",
            f"i2c:scl={scl}:sda={sda}",
            "-A",
            "i2c=address-read:address-write:data-read:data-write:ack:nack",
        ],
        capture_output=True,
        text=True,
        timeout=TOOL_TIMEOUT_S,
        check=True,
    ).stdout
    return [line.split(":", 1)[1].strip() for line in out.splitlines() if ":" in line]


def test_trace_vcd_decodes_in_sigrok(tmp_path: Path) -> None:
    pytest.importorskip("protocol.vcd", reason="protocol/vcd.py has not landed yet")
    sigrok = shutil.which("sigrok-cli")
    if sigrok is None:
        pytest.skip("sigrok-cli is not installed")
    _, vcd_path, _ = _run_session(tmp_path, vcd=True)
    assert vcd_path is not None
    assert _sigrok_bytes(sigrok, vcd_path) == [
        "Write", "Address write: 20", "ACK", "Data write: 01", "ACK", "Data write: 02", "ACK",
        "Read", "Address read: 20", "ACK", "Data read: 01", "ACK", "Data read: 02", "NACK",
        "Write", "Address write: 33", "NACK",
        "Write", "Address write: 30", "ACK", "Data write: 00", "ACK", "Data write: C0", "ACK",
        "Data write: DE", "ACK",
    ]  # fmt: skip


def test_trace_sfr_level_session_with_gaps_decodes_in_sigrok(tmp_path: Path) -> None:
    pytest.importorskip("protocol.vcd", reason="protocol/vcd.py has not landed yet")
    sigrok = shutil.which("sigrok-cli")
    if sigrok is None:
        pytest.skip("sigrok-cli is not installed")
    from tests.emulator.test_mssp_firmware import SfrMaster

    vcd_path = tmp_path / "s.vcd"
    tracer = BusTracer.to_files(fosc_hz=FOSC, timing=BusTiming(), vcd_path=vcd_path)
    master, bus, _ = rig((0x20, EchoSlave(isr_cycles=60)), tracer=tracer)
    d = SfrMaster(master, gap=30)  # the master firmware idles 30 cycles after every SSPIF
    d.start()
    d.send(0x40)
    d.send(0x7E)
    d.restart()
    d.send(0x41)
    got = d.recv(ack=False)
    d.stop()
    bus.close()
    assert got == 0x7E
    assert _sigrok_bytes(sigrok, vcd_path) == [
        "Write", "Address write: 20", "ACK", "Data write: 7E", "ACK",
        "Read", "Address read: 20", "ACK", "Data read: 7E", "NACK",
    ]  # fmt: skip
