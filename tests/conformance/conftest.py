"""The conformance suite runs every case against the simulated arm and the emulated firmware."""

from __future__ import annotations

import pytest

from tests.support.wire import ArmPort


@pytest.fixture(scope="session")
def emulation_build():
    from tests.support.emulator import build_emulation

    return build_emulation()


@pytest.fixture(params=["sim", "firmware"])
def arm(request):
    """A synced ``ArmPort`` to a fresh arm (a new sim or a new emulated UNO per test)."""
    if request.param == "sim":
        from app.link.pty_sim import start_pty_sim

        target = start_pty_sim(115200)
    else:
        from tests.support.emulator import Emulator

        elf, bridge = request.getfixturevalue("emulation_build")
        target = Emulator(elf, bridge)
    port = ArmPort(target.path)
    port.kind = request.param
    try:
        port.sync()
        yield port
    finally:
        port.close()
        target.stop()
