"""EEPROM settings on the emulated UNO across power cycles (the bridge keeps the EEPROM in a
file): valid images are used, anything else falls back to the built-in defaults."""

from __future__ import annotations

import os

import pytest

from tests.support.emulator import running
from tests.support.wire import ArmPort, check_report

pytestmark = pytest.mark.firmware


def boot(build, eeprom) -> tuple[str, list[str]]:
    """Power the board up with this EEPROM file; returns its info line and $S lines."""
    with running(*build, eeprom=eeprom) as emu:
        port = ArmPort(emu.path)
        try:
            port.sync()
            info = check_report(port.send("$I")[0])
            settings = [check_report(x) for x in port.send("$S")[:-1]]
        finally:
            port.close()
    return info, settings


def configure(build, eeprom, *bodies: str) -> None:
    with running(*build, eeprom=eeprom) as emu:
        port = ArmPort(emu.path)
        try:
            port.sync()
            for body in bodies:
                assert port.reply(body) == "ok"
        finally:
            port.close()


def test_settings_survive_a_power_cycle(emulation_build, tmp_path):
    ee = tmp_path / "eeprom.bin"
    info, settings = boot(emulation_build, ee)  # no file: an erased EEPROM
    assert info.endswith("|EE:0]")
    configure(emulation_build, ee, "$T 1 77", "$L 3 -30 45.5")
    assert ee.stat().st_size == 1024
    info, settings = boot(emulation_build, ee)
    assert info.endswith("|EE:1]")
    assert "[SET|CH:1|MIN:-90|MAX:90|TRIM:77]" in settings
    assert "[SET|CH:3|MIN:-30|MAX:45.5|TRIM:0]" in settings


def test_random_eeprom_falls_back_to_defaults(emulation_build, tmp_path):
    ee = tmp_path / "eeprom.bin"
    ee.write_bytes(os.urandom(1024))
    info, settings = boot(emulation_build, ee)
    assert info.endswith("|EE:0]")
    assert "[SET|CH:1|MIN:-90|MAX:90|TRIM:0]" in settings


def test_one_flipped_bit_falls_back_to_defaults(emulation_build, tmp_path):
    ee = tmp_path / "eeprom.bin"
    configure(emulation_build, ee, "$T 2 -120")
    image = bytearray(ee.read_bytes())
    image[4] ^= 0x01  # inside the trims, the checksum no longer matches
    ee.write_bytes(bytes(image))
    info, settings = boot(emulation_build, ee)
    assert info.endswith("|EE:0]")
    assert "[SET|CH:2|MIN:-60|MAX:60|TRIM:0]" in settings
