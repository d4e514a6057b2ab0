"""Fixtures for the firmware tests: the built ELF and bridge, and a fresh emulated UNO."""

from __future__ import annotations

import pytest

from tests.conformance.wire import ArmPort
from tests.firmware.emulator import Emulator, build_emulation


@pytest.fixture(scope="session")
def emulation_build():
    return build_emulation()


@pytest.fixture
def emu(emulation_build):
    elf, bridge = emulation_build
    e = Emulator(elf, bridge)
    try:
        yield e
    finally:
        e.stop()


@pytest.fixture
def uno(emu):
    """A synced raw port to the emulated UNO (opening it resets the AVR, as on a real board)."""
    port = ArmPort(emu.path)
    try:
        port.sync()
        yield port
    finally:
        port.close()
