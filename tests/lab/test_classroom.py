"""A classroom: ARMS (10; ARMPENDANT_LAB_ARMS=20 for twenty) real pendants on the sim, each
with its lab bridge, one real mosquitto with per-arm accounts and the ACL, the real lab
server, and the lab page in headless chromium. Timing comes from the servers' own clocks."""

from __future__ import annotations

import os
import time

import pytest

from tests.support.lab import NOT_AUTHORIZED, Watcher, accepted
from tests.support.server import confirmed_client, joint_settled_at, wait_for

from .conftest import ARMS

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]

# A ceiling, not the floor: the 200 ms p99 floor of issue 26 is a speed goal, checked and
# printed by benchmarks/lab.py (speed is measured by benchmarks, not timed tests). This catches
# a stop-all that goes arm by arm or waits on an answer before the next (seconds), while a
# loaded 2-core machine running ten pendants stays under it (259-716 ms measured at load 34-54).
STOP_ALL_S = 2.0


def _state(srv) -> dict:
    """The pendant's state over REST (a generous timeout: 20 pendants share 2 busy cores)."""
    return srv.client("watcher").get("/state", timeout=60).json()


def _lab_link(srv) -> dict:
    return srv.client("watcher").get("/lab", timeout=60).json()


def _reset(srv, client_id: str = "teacher-rest") -> None:
    c = srv.client(client_id)
    c.post("/control", json={"action": "takeover"}).raise_for_status()
    c.post("/reset").raise_for_status()
    c.post("/control", json={"action": "release"}).raise_for_status()


def _open_lab(browser, lab):
    page = browser.new_page(viewport={"width": 1400, "height": 1000})
    page.set_default_timeout(120_000)
    page.goto(lab.server.url + "/")
    page.wait_for_function(
        f"document.querySelectorAll('.card[data-mode]:not([data-mode=\"\"])').length === {ARMS}"
    )
    return page


@pytest.mark.browser
def test_the_lab_page_shows_every_arm_and_who_controls_it(lab, browser) -> None:
    srv = lab.pendants["arm03"]
    c = srv.client("ada-secret", name="Ada")
    c.post("/control", json={"action": "acquire"}).raise_for_status()
    page = _open_lab(browser, lab)
    try:
        assert page.locator(".card").count() == ARMS
        for arm, pendant in lab.pendants.items():
            card = page.locator(f'.card[data-arm="{arm}"]')
            assert card.locator(".mode").inner_text() == _state(pendant)["mode"]
            assert card.locator(".joints").inner_text().startswith("0.0")
            assert "mm" in card.locator(".tcp").inner_text()
            assert card.locator(".open").get_attribute("href") == pendant.url + "/"
            assert "online" in card.locator(".health").inner_text()
        page.wait_for_function(
            "document.querySelector('.card[data-arm=\"arm03\"] .owner').textContent === 'Ada'"
        )
        assert page.locator('.card[data-arm="arm04"] .owner').inner_text() == "nobody"
        assert page.locator("#lab-link").get_attribute("data-state") == "up"
    finally:
        c.post("/control", json={"action": "release"}).raise_for_status()
        page.close()


@pytest.mark.browser
def test_stop_all_latches_every_arm_at_once(lab, browser) -> None:
    page = _open_lab(browser, lab)
    with Watcher(lab.broker, "lab", subscriptions=("armpendant/+/reply",)) as watch:
        try:
            # a double tap on "Stop all…" stops nothing: the confirm is asleep and elsewhere
            page.locator("#stop-all").dblclick()
            assert page.locator("#confirm-all").is_disabled()
            assert not any(_state(p)["estop"] for p in lab.pendants.values())
            page.locator("#confirm-all").click()  # waits for it to wake up, then taps it
            page.wait_for_function(f"document.querySelectorAll('.card.latched').length === {ARMS}")
            replies = {}
            for arm in lab.pendants:

                def answered(arm=arm):
                    hits = watch.found(
                        lambda m, arm=arm: (
                            m.topic == f"armpendant/{arm}/reply"
                            and str((m.data or {}).get("ref", "")).startswith("all-")
                        )
                    )
                    return hits[0].data if hits else None

                replies[arm] = wait_for(answered, timeout=30, what=f"{arm}'s E-stop answer")
            # sent: the lab server's clock when it queued the stop; time: the pendant's
            # when the latch was set (one machine, one clock)
            latency = {arm: r["time"] - r["sent"] for arm, r in replies.items()}
            # where the time went: lab server and broker to the pendant, and in the pendant
            transit = {a: round((r["received"] - r["sent"]) * 1000, 1) for a, r in replies.items()}
            inside = {a: round((r["time"] - r["received"]) * 1000, 1) for a, r in replies.items()}
            print(f"transit ms {transit}; in the pendant ms {inside}")
            print(
                f"stop-all to {ARMS} arms: max {max(latency.values()) * 1000:.1f} ms, "
                f"median {sorted(latency.values())[len(latency) // 2] * 1000:.1f} ms"
            )
            assert all(r["ok"] and r["state"]["estop"] for r in replies.values()), replies
            slow = {a: round(v * 1000, 1) for a, v in latency.items() if v > STOP_ALL_S}
            assert not slow, (
                f"arms latched later than {STOP_ALL_S} s after the stop-all: {slow} (ms; transit "
                f"{transit}, in the pendant {inside}; load average {os.getloadavg()[0]:.0f})"
            )
            for arm, pendant in lab.pendants.items():
                state = _state(pendant)
                assert state["estop"], arm
                assert "by lab page" in (state["message"] or ""), state["message"]
        finally:
            page.close()
            for pendant in lab.pendants.values():
                _reset(pendant)


def test_a_student_cannot_stop_and_a_forged_command_meets_the_control_rules(lab) -> None:
    arm = "arm05"
    srv = lab.pendants[arm]
    owner = srv.client("owner-secret", name="Owner")
    owner.post("/control", json={"action": "acquire"}).raise_for_status()
    try:
        with (
            Watcher(lab.broker, "student") as student,
            Watcher(lab.broker, "intruder") as intruder,
            Watcher(lab.broker, "lab", subscriptions=(f"armpendant/{arm}/reply",)) as watch,
        ):
            # the broker itself refuses the student's E-stop and stop (PUBACK 135)
            for verb in ("estop", "stop"):
                code = student.publish(f"armpendant/{arm}/cmd/{verb}", {"ref": f"s-{verb}"})
                assert code == NOT_AUTHORIZED, f"the broker let a student's {verb} by: {code}"
            # an account the ACL wrongly lets through: the pendant's own rules refuse it
            tag = _state(srv)["control"]["owner"]  # published: the holder's tag, not its id
            for n, body in enumerate(
                [
                    {},  # anonymous
                    {"client_id": "intruder-secret"},  # not the holder
                    {"client_id": tag},  # the holder's public tag is not its id
                ]
            ):
                for verb, extra in (("reset", {}), ("run", {"program_id": 1})):
                    ref = f"f-{verb}-{n}"
                    assert (
                        intruder.publish(
                            f"armpendant/{arm}/cmd/{verb}", {"ref": ref, **body, **extra}
                        )
                        == 0
                    )
                    r = watch.reply(arm, ref)
                    assert not r["ok"], r
                    assert r["error"]["code"] == "not_in_control", r
                    assert set(r["error"]) == {"code", "message", "allowed"}
            state = _state(srv)
            assert state["control"]["owner_name"] == "Owner"
            assert not state["estop"]
            assert state["program"] is None
            assert not watch.found(lambda m: str((m.data or {}).get("ref", "")).startswith("s-"))
    finally:
        owner.post("/control", json={"action": "release"}).raise_for_status()


def test_a_teacher_sends_every_verb_as_a_client_with_control(lab) -> None:
    arm = "arm06"
    srv = lab.pendants[arm]
    me = {"client_id": "teacher-secret-1", "name": "Teacher"}
    with Watcher(lab.broker, "teacher", subscriptions=(f"armpendant/{arm}/reply",)) as t:
        assert accepted(t.publish(f"armpendant/{arm}/cmd/estop", {"ref": "t1"}))
        assert t.reply(arm, "t1")["state"]["estop"]
        assert accepted(t.publish(f"armpendant/{arm}/cmd/reset", {"ref": "t2", **me}))
        r = t.reply(arm, "t2")
        assert r["ok"] and not r["state"]["estop"], r
        assert r["state"]["control"]["owner_name"] == "Teacher"  # the first to ask holds it
        # a student at the pendant cannot take the arm from the teacher without a takeover
        refused = srv.client("student-at-pendant").post("/reset")
        assert refused.status_code == 409 and refused.json()["error"]["code"] == "not_in_control"
        run = {"ref": "t3", **me, "program_id": 999}
        assert accepted(t.publish(f"armpendant/{arm}/cmd/run", run))
        r = t.reply(arm, "t3")  # the pendant's own rule first: its pose is not confirmed
        assert not r["ok"] and r["error"]["code"] == "not_confirmed", r
        assert accepted(t.publish(f"armpendant/{arm}/cmd/run", {"ref": "t4", **me}))
        assert t.reply(arm, "t4")["error"]["code"] == "validation"
        assert accepted(t.publish(f"armpendant/{arm}/cmd/stop", {"ref": "t5"}))
        assert t.reply(arm, "t5")["ok"]
        assert accepted(t.publish(f"armpendant/{arm}/cmd/dance", {"ref": "t6"}))
        r = t.reply(arm, "t6")
        assert r["error"]["allowed"] == {"verbs": ["estop", "reset", "run", "stop"]}
    srv.client("teacher-rest").post("/control", json={"action": "takeover"}).raise_for_status()
    srv.client("teacher-rest").post("/control", json={"action": "release"}).raise_for_status()


def test_the_broker_killed_and_restarted_loses_nothing(lab) -> None:
    latched_arm, moved_arm = "arm07", "arm08"
    lab.broker.kill()
    killed_at = time.time()
    try:
        for arm, srv in lab.pendants.items():
            wait_for(
                lambda srv=srv: _lab_link(srv)["status"] != "up",
                timeout=180,
                what=f"{arm} to see the lab link down",
            )
        wait_for(lambda: lab.server.arms()["link"]["status"] != "up", timeout=180, what="lab")
        # every pendant serves its page and its arm as before
        for srv in lab.pendants.values():
            assert _state(srv)["link"]["status"] == "connected"
            assert _lab_link(srv)["error"]
        lab.pendants[latched_arm].client().post("/estop").raise_for_status()
        mover = confirmed_client(lab.pendants[moved_arm], "mover")
        mover.post("/move", json={"joints": [10, 0, 0, 0, 0]}).raise_for_status()
        joint_settled_at(lab.pendants[moved_arm], 10, "the move during the outage")
        assert "lab link down" in lab.pendants[moved_arm].output()
    finally:
        lab.broker.start()
    for arm, srv in lab.pendants.items():
        wait_for(
            lambda srv=srv: _lab_link(srv)["status"] == "up",
            timeout=180,
            what=f"{arm} back on the broker",
        )

    def fresh() -> bool:
        arms = lab.server.arms()
        return arms["link"]["status"] == "up" and all(
            (a["state"] or {}).get("time", 0) > killed_at for a in arms["arms"].values()
        )

    wait_for(fresh, timeout=180, what="every arm's state again on the lab server")
    arms = lab.server.arms()["arms"]
    assert len(arms) == ARMS
    assert arms[latched_arm]["state"]["estop"]
    assert arms[moved_arm]["state"]["joints"][0] == pytest.approx(10, abs=0.2)
    assert all(a["online"]["online"] for a in arms.values())
    # and the lab still stops an arm through the restarted broker
    with Watcher(lab.broker, "lab", subscriptions=("armpendant/arm09/reply",)) as w:
        assert accepted(w.publish("armpendant/arm09/cmd/estop", {"ref": "after"}))
        assert w.reply("arm09", "after")["state"]["estop"]
    for arm in (latched_arm, "arm09"):
        _reset(lab.pendants[arm])
    mover.post("/control", json={"action": "release"})
