"""``armpendant flash``: build, upload with the real avrdude over a real pty to an UNO's
bootloader (the STK500v1 fake in optiboot_fake.py), verify, then check the new firmware's banner."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest
import serial

from tests.conftest import REPO, require_tool
from tests.support.emulator import BUILD, make
from tests.support.optiboot_fake import FakeUno, read_hex

HEX = BUILD / "armpendant.hex"


def flash(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "app", "flash", *args],
        capture_output=True,
        text=True,
        timeout=240,
        cwd=REPO,
    )


@pytest.fixture(scope="module")
def image() -> dict[int, int]:
    require_tool("avr-gcc", "make", "avrdude")
    make("all")
    return read_hex(HEX)


def test_flash_builds_uploads_verifies_and_checks_the_banner(image):
    uno = FakeUno(image)
    try:
        run = flash("--port", uno.path)
        out = run.stdout + run.stderr
        assert run.returncode == 0, out
        assert uno.image_matches() and uno.pages_written >= len(image) // 128
        assert uno.booted.is_set()
        assert "uploaded and verified" in out
        assert "ok " in out and "armpendant firmware" in out and "(protocol 1)" in out
    finally:
        uno.close()


def test_an_upload_that_does_not_start_says_so(image):
    wrong = dict(image)
    wrong[0] ^= 0xFF  # the board "expects" another image: after the upload no sketch answers
    uno = FakeUno(wrong)
    try:
        run = flash("--port", uno.path, "--hex", str(HEX), "--timeout", "1.5")
        assert uno.left_progmode.is_set() and not uno.booted.is_set()
        assert run.returncode == 1
        assert "FAIL" in run.stdout and "no answer" in run.stdout
    finally:
        uno.close()


def test_a_busy_port_is_refused_before_avrdude_runs(image):
    uno = FakeUno(image)
    holder = serial.Serial(uno.path, 115200, exclusive=True)
    try:
        run = flash("--port", uno.path, "--hex", str(HEX))
        assert run.returncode == 1
        assert "in use by another program" in run.stdout
        assert uno.pages_written == 0
    finally:
        holder.close()
        uno.close()


def test_missing_avrdude_says_how_to_install_it(tmp_path):
    run = flash("--port", os.devnull, "--avrdude", str(tmp_path / "no-avrdude"))
    assert run.returncode == 1
    assert "apt-get install avrdude" in run.stdout
