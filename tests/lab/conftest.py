"""The lab's real parts: mosquitto with per-arm accounts and the ACL, N pendants on the sim
with their bridges, the lab server, and headless chromium."""

from __future__ import annotations

import os
from collections.abc import Iterator
from dataclasses import dataclass

import pytest

from tests.conftest import require_tool
from tests.support.lab import LabServer, arm_names, start_lab_server, start_pendants
from tests.support.mosquitto import MOSQUITTO, MOSQUITTO_PASSWD, Broker, start_broker
from tests.support.server import ServerProcess

# 10 pendant processes: on this shared 2-core machine at load average 30-50 they took
# 160-270 s to start and 20 did not start within 20 minutes; on a quiet machine 20 start in
# well under a minute (ARMPENDANT_LAB_ARMS=20). The tests use arm00..arm09.
ARMS = int(os.environ.get("ARMPENDANT_LAB_ARMS", "10"))
# an account the ACL lets send every command, as a misconfigured ACL would a student's: what
# it forges must still meet the pendant's own control rules
INTRUDER_ACL = "# a hole in the ACL, on purpose\nuser intruder\ntopic write armpendant/+/cmd/#\n"


@dataclass
class Lab:
    broker: Broker
    pendants: dict[str, ServerProcess]
    server: LabServer


@pytest.fixture(scope="module")
def broker(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Broker]:
    require_tool(MOSQUITTO, MOSQUITTO_PASSWD)
    b = start_broker(
        tmp_path_factory.mktemp("broker"),
        arm_names(ARMS),
        teachers=("teacher",),
        students=("student", "intruder"),
        extra_acl=INTRUDER_ACL,
    )
    yield b
    b.stop()


@pytest.fixture(scope="module")
def lab(tmp_path_factory: pytest.TempPathFactory, broker: Broker) -> Iterator[Lab]:
    tmp = tmp_path_factory.mktemp("lab")
    # a test's REST client holds control across a slow page load (the default grace is 10 s)
    pendants = start_pendants(tmp, broker, arm_names(ARMS), "--control-grace-s", "600")
    try:
        server = start_lab_server(tmp, broker)
    except BaseException:
        for p in pendants.values():
            p.stop()
        raise
    yield Lab(broker, pendants, server)
    server.stop()
    for p in pendants.values():
        p.stop()
    for arm, p in pendants.items():
        out = p.output()
        bad = _tracebacks(out)
        assert not bad, f"{arm} logged:\n{out[max(0, bad[0] - 300) : bad[0] + 3000]}"


# aiomqtt 2.5 schedules paho's add_writer with call_soon_threadsafe; when the broker dies
# between the scheduling and the call, uvloop logs EBADF for the closed socket. Harmless (the
# link reconnects), upstream's; anything else logged is a failure.
_KNOWN_RACE_MARK = "Loop.add_writer"


def _tracebacks(out: str) -> list[int]:
    found, at = [], out.find("Traceback (most recent call last)")
    while at >= 0:
        window = out[max(0, at - 300) : at + 1500]
        if not (_KNOWN_RACE_MARK in window and "Bad file descriptor" in window):
            found.append(at)
        at = out.find("Traceback (most recent call last)", at + 1)
    return found


@pytest.fixture(scope="module")
def browser():
    from tests.support.browser import CHROMIUM, CHROMIUM_ARGS

    require_tool(CHROMIUM)
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=CHROMIUM, headless=True, args=CHROMIUM_ARGS)
        yield b
        b.close()
