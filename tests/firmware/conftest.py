"""Fixtures for the firmware tests: the built ELF and bridge, and a fresh emulated UNO."""

from __future__ import annotations

import pytest

from tests.support.emulator import build_emulation, build_hooked, running
from tests.support.wire import ArmPort


@pytest.fixture(scope="session")
def emulation_build():
    return build_emulation()


@pytest.fixture
def emu(emulation_build):
    with running(*emulation_build) as e:
        yield e


@pytest.fixture
def uno(emu):
    """A synced raw port to the emulated UNO (opening it resets the AVR, as on a real board)."""
    port = ArmPort(emu.path)
    try:
        port.sync()
        yield port
    finally:
        port.close()


@pytest.fixture(scope="session")
def hooked_build():
    """The TEST_HOOKS=1 firmware (never shipped) and the bridge."""
    return build_hooked()


@pytest.fixture
def hooked_emu(hooked_build):
    with running(*hooked_build) as e:
        yield e
