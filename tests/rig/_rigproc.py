"""Helpers of the rig's subprocess tests: run wmr-rig, watch its run directory, find children."""

from __future__ import annotations

import csv
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def start_run(out: Path, *args: str) -> subprocess.Popen[str]:
    cmd = [sys.executable, "-m", "emulator", "run", "--no-plots", "--out", str(out), *args]
    return subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def wait_rows(out: Path, rows: int, proc: subprocess.Popen[str], timeout_s: float = 60.0) -> None:
    """Until log.csv holds ``rows`` data rows (the run is in its tick loop)."""
    deadline = time.monotonic() + timeout_s
    log = out / "log.csv"
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise AssertionError(f"run ended early: {proc.returncode} {proc.stderr.read()}")
        if log.exists() and log.read_text().count("\n") > rows:
            return
        time.sleep(0.02)
    raise AssertionError("run did not reach its tick loop")


def log_rows(out: Path) -> list[dict[str, str]]:
    """All rows; every one complete (no cut line), k consecutive from 0."""
    with (out / "log.csv").open() as f:
        reader = csv.DictReader(f)
        rows = list(reader)
        assert reader.fieldnames is not None
    for i, r in enumerate(rows):
        assert None not in r.values() and int(r["k"]) == i
    return rows


def children_of(pid: int) -> list[int]:
    """Live rig node processes started by ``pid`` (``--parent-pid PID`` on their command line)."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            argv = Path(f"/proc/{entry}/cmdline").read_bytes().split(b"\0")
        except OSError:
            continue
        if b"--parent-pid" in argv and argv[argv.index(b"--parent-pid") + 1] == str(pid).encode():
            found.append(int(entry))
    return found
