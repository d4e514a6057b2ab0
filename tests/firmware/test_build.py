"""The AVR build: it links against Debian's Arduino core, reports and bounds flash and RAM, and
the generated robot_config.h matches the robot file."""

from __future__ import annotations

import re
import subprocess
import sys

import pytest

from tests.conftest import REPO
from tests.support.emulator import FIRMWARE, build_emulation, make

pytestmark = pytest.mark.firmware


def test_build_reports_flash_and_ram_within_budget():
    build_emulation()
    out = make("size")
    m = re.search(
        r"flash: (\d+) of (\d+) bytes \(([\d.]+) %\), RAM: (\d+) of (\d+) bytes \(([\d.]+) %\)", out
    )
    assert m, out
    flash, flash_max, flash_pct, ram, ram_max, ram_pct = m.groups()
    assert int(flash_max) == 32256 and int(ram_max) == 2048
    assert 0 < float(flash_pct) <= 80
    assert 0 < float(ram_pct) <= 75
    print(f"firmware flash {flash} B ({flash_pct} %), RAM {ram} B ({ram_pct} %)")


def test_size_check_fails_over_budget():
    build_emulation()
    r = subprocess.run(
        ["make", "-C", str(FIRMWARE), "size", "RAM_MAX_PCT=1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode != 0
    assert "RAM use above 1 %" in r.stdout


def _gen(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, str(FIRMWARE / "gen_config.py"), *args],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_robot_config_header_is_in_sync_with_the_robot_file():
    r = _gen("--check")
    assert r.returncode == 0, r.stderr


def test_generator_notices_a_changed_robot_file(tmp_path):
    robot = (REPO / "kinematics" / "robots" / "thangs5.toml").read_text()
    changed = tmp_path / "robot.toml"
    changed.write_text(robot.replace("max_deg = 120.0", "max_deg = 110.0", 1))
    r = _gen("--robot", str(changed), "--out", str(FIRMWARE / "src" / "robot_config.h"), "--check")
    assert r.returncode == 1
    out = tmp_path / "cfg.h"
    assert _gen("--robot", str(changed), "--out", str(out)).returncode == 0
    text = out.read_text()
    assert "MAX_DD[RC_CHANNELS] = {900, 600, 900, 1100, 900, 900}" in text
    assert "PIN[RC_CHANNELS] = {3, 5, 6, 9, 10, 11}" in text


def test_generator_refuses_values_the_firmware_cannot_hold(tmp_path):
    robot = (REPO / "kinematics" / "robots" / "thangs5.toml").read_text()
    bad = tmp_path / "robot.toml"
    bad.write_text(robot.replace("min_deg = -90.0", "min_deg = -89.75", 1))
    r = _gen("--robot", str(bad), "--out", str(tmp_path / "x.h"))
    assert r.returncode != 0 and "precision" in r.stderr
