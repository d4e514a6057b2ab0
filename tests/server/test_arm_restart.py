"""Issue 10 item 4 in the pendant: when the link comes back from an arm whose controller
restarted by itself, the user is told so in words (not just asked to confirm again)."""

from __future__ import annotations

import pytest

from app.link.pty_sim import start_pty_sim
from tests.support.server import wait_for


@pytest.fixture
def pty_arm():
    sim = start_pty_sim(115200)
    yield sim
    sim.stop()


def test_a_watchdog_restart_of_the_arm_is_told_in_words(server_factory, pty_arm):
    srv = server_factory(serial=pty_arm.link_path)
    c = srv.client("t")
    c.post("/confirm").raise_for_status()
    wait_for(lambda: srv.state()["mode"] == "idle", 10, what="idle")
    connected = srv.state()["message"]
    assert "restarted" not in connected
    pty_arm.arm.reboot("watchdog")  # the arm's board reset itself: its boot banner comes unasked
    s = wait_for(
        lambda: (
            (s := srv.state())["link"]["status"] == "connected"
            and "restarted itself" in s["message"]
            and s
        ),
        10,
        what="the restart message",
    )
    assert s["message"].startswith("the arm's controller restarted itself: watchdog")
    assert s["mode"] == "unconfirmed" and not s["confirmed"]
    assert pty_arm.arm.state == "Limp"  # nothing powered it up again behind the user's back
