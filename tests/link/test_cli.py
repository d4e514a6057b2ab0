"""``armpendant crc`` and ``armpendant sim --pty`` as a user runs them (real subprocesses)."""

from __future__ import annotations

import subprocess
import sys

from app.link.crc import crc8
from tests.conftest import REPO
from tests.link.conftest import Wire


def test_crc_prints_the_line_to_type() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "app", "crc", "M 0 0 0 0 0"],
        cwd=REPO,
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert out == f"M 0 0 0 0 0*{crc8(b'M 0 0 0 0 0'):02X}"
    assert out.endswith("*85")


def test_sim_pty_serves_until_killed() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "app", "sim", "--pty", "--baud", "9600"],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        first = proc.stdout.readline().split()
        assert first[0] == "PTY" and first[1].startswith("/dev/pts/")
        w = Wire(first[1], 9600)
        w.reset()
        w.send(b"$I\n")
        lines, reply = w.reply()
        assert reply == "ok" and "FW:armpendant-sim" in lines[0]
        w.close()
    finally:
        proc.terminate()
        assert proc.wait(5) == 0
