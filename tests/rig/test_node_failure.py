"""Killing a node mid-run ends the rig cleanly: exit 1, one line naming the node, log flushed,
no process left behind."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path


def _children(pid: int) -> list[int]:
    out = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
        except OSError:
            continue
        ppid = int(stat.rsplit(")", 1)[1].split()[1])
        if ppid == pid:
            out.append(int(entry))
    return out


def _cmdline(pid: int) -> str:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
    except OSError:
        return ""


def test_rig_slave_sigkilled_mid_run_exits_1_naming_node(tmp_path: Path) -> None:
    out = tmp_path / "run"
    proc = subprocess.Popen(
        [sys.executable, "-m", "emulator", "run", "--duration", "60", "--no-plots",
         "--mode", "multiprocess", "--out", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        victim = None
        deadline = time.monotonic() + 60
        while victim is None and time.monotonic() < deadline:
            for child in _children(proc.pid):
                if "--name slave_r " in _cmdline(child):  # not the master's --call slave_r=
                    victim = child
            time.sleep(0.05)
        assert victim is not None, "no slave_r process found"
        # let it run a little so the log has rows
        while (not (out / "log.csv").exists() or (out / "log.csv").stat().st_size < 20000) \
                and time.monotonic() < deadline:
            time.sleep(0.05)
        others = [c for c in _children(proc.pid) if c != victim]
        os.kill(victim, signal.SIGKILL)
        killed_at = time.monotonic()
        _, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - killed_at
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 1, err
    lines = [ln for ln in err.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and "slave_r" in lines[0] and "SIGKILL" in lines[0], err
    assert "Traceback" not in err
    assert elapsed < 5.0
    rows = (out / "log.csv").read_text().splitlines()
    assert len(rows) > 10 and rows[-1].count(",") == rows[0].count(",")  # complete last row
    assert (out / "trace.pcap").stat().st_size > 24
    for pid in others:
        status = Path(f"/proc/{pid}/status")
        assert not status.exists() or "zombie" in status.read_text()
