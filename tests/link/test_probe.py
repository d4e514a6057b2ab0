"""``armpendant doctor``'s verdicts, each from a real pty with something real on the far end:
the simulated arm, a silent line, a board at another baud, another sketch, an older firmware,
a port another program holds, a user outside the dialout group."""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import subprocess
import sys
import threading
import tty
from collections.abc import Callable, Iterator

import pytest
import serial

from app.link.crc import with_crc
from app.link.probe import probe
from app.link.pty_sim import start_pty_sim


@contextlib.contextmanager
def far_end(answer: Callable[[bytes], bytes]) -> Iterator[str]:
    """A pty whose far end writes ``answer(bytes received)`` back; yields the port's path."""
    master, slave = os.openpty()
    tty.setraw(slave)
    path = os.ttyname(slave)
    os.close(slave)  # the prober opens the path itself
    stop = threading.Event()

    def run() -> None:
        while not stop.is_set():
            try:
                data = os.read(master, 256)
            except OSError:  # no one has the port open yet (EIO), or closing
                if stop.wait(0.01):
                    return
                continue
            out = answer(data)
            if out:
                with contextlib.suppress(OSError):
                    os.write(master, out)

    t = threading.Thread(target=run, daemon=True)
    t.start()
    try:
        yield path
    finally:
        stop.set()
        t.join(2)
        os.close(master)


def banner(text: str) -> bytes:
    return (with_crc(text) + "\r\n").encode()


def test_the_simulated_arm_is_found_with_its_version():
    with start_pty_sim() as sim:
        v = probe(sim.path, 115200)
    assert v.ok, v
    assert v.problem is None and v.protocol == 1 and v.firmware
    assert v.firmware in v.message


def test_a_silent_line_says_flash_or_try_9600():
    with far_end(lambda _: b"") as path:
        v = probe(path, 115200, timeout=1.0)
    assert (v.ok, v.problem) == (False, "no_answer")
    assert "armpendant flash" in v.advice and "9600" in v.advice


def test_bytes_at_another_baud_say_try_the_other_baud():
    # what a 9600 board's reply looks like read at 115200: framing noise, never a line
    with far_end(lambda data: bytes([0xF8, 0x80, 0xFE, 0x00, 0xE0]) * len(data)) as path:
        v = probe(path, 9600, timeout=1.0)
    assert (v.ok, v.problem) == (False, "wrong_baud")
    assert "115200" in v.advice


def test_another_sketch_on_the_board_is_named():
    with far_end(lambda _: b"Grbl 1.1h ['$' for help]\r\n") as path:
        v = probe(path, 115200, timeout=1.0)
    assert (v.ok, v.problem) == (False, "other_firmware")
    assert "Grbl 1.1h" in v.message and "armpendant flash" in v.advice


def test_a_firmware_of_another_protocol_version_is_refused():
    reply = banner("[ARMPENDANT 2 firmware 9.0.0|RST:power-on]")
    with far_end(lambda _: reply) as path:
        v = probe(path, 115200, timeout=2.0)
    assert (v.ok, v.problem, v.protocol, v.firmware) == (False, "protocol_mismatch", 2, "9.0.0")
    assert "protocol 2" in v.message and "armpendant flash" in v.advice


def test_a_port_held_by_another_program_is_busy():
    with start_pty_sim() as sim:
        holder = serial.Serial(sim.path, 115200, exclusive=True)
        try:
            v = probe(sim.path, 115200, timeout=1.0)
        finally:
            holder.close()
        assert (v.ok, v.problem) == (False, "busy")
        assert "another program" in v.message
        assert probe(sim.path, 115200).ok  # free again once the holder closes it


def test_a_missing_port_says_so():
    v = probe("/dev/ttyACM-no-such-port", 115200)
    assert (v.ok, v.problem) == (False, "not_found")


def doctor(*args: str, user: list[str] | None = None) -> subprocess.CompletedProcess:
    cmd = [*(user or []), sys.executable, "-m", "app", "doctor", *args]
    here = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    return subprocess.run(cmd, capture_output=True, text=True, timeout=60, cwd=here)


@pytest.mark.skipif(
    os.geteuid() != 0 or not shutil.which("setpriv"), reason="needs root to become another user"
)
def test_a_user_outside_the_dialout_group_is_told_to_join_it():
    with start_pty_sim() as sim:
        os.chmod(sim.path, 0o660)  # a tty's usual mode: owner and group only
        run = doctor(
            "--port",
            sim.path,
            "--json",
            user=["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"],
        )
    assert run.returncode == 1, run.stderr
    (v,) = json.loads(run.stdout)
    assert v["problem"] == "permission_denied"
    assert "dialout" in v["advice"]


def test_doctor_on_the_command_line():
    with start_pty_sim() as sim:
        ok = doctor("--port", sim.path)
    assert ok.returncode == 0, ok.stdout + ok.stderr
    assert ok.stdout.startswith("ok ") and "armpendant firmware" in ok.stdout
    with far_end(lambda _: b"") as path:
        bad = doctor("--port", path, "--timeout", "0.5")
    assert bad.returncode == 1
    assert "FAIL" in bad.stdout and "try 9600" in bad.stdout
