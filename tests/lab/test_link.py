"""The lab link at its edges, against a real mosquitto: the broker's accounts and ACL, a
pendant the broker refuses or that finds no broker (it keeps serving its arm), and the
options' own refusals."""

from __future__ import annotations

import argparse
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from app.lab import config
from app.lab.acl import acl_text
from tests.conftest import require_tool
from tests.support.lab import NOT_AUTHORIZED, Watcher, accepted, start_pendant
from tests.support.mosquitto import MOSQUITTO, MOSQUITTO_PASSWD, Broker, start_broker
from tests.support.server import REPO, confirmed_client, free_port, joint_settled_at, wait_for


@pytest.fixture(scope="module")
def small_broker(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Broker]:
    require_tool(MOSQUITTO, MOSQUITTO_PASSWD)
    b = start_broker(tmp_path_factory.mktemp("broker"), ["arm00", "arm01"])
    yield b
    b.stop()


def test_a_wrong_password_is_refused_by_the_broker(small_broker: Broker) -> None:
    # CONNACK 135 "not authorized" (mosquitto says so for a bad password and an unknown user)
    with Watcher(small_broker, "arm00", password="not-the-password") as w:
        assert w.connack == NOT_AUTHORIZED, w.connack
    with Watcher(small_broker, "nobody", password="x") as w:
        assert w.connack == NOT_AUTHORIZED, w.connack
    with Watcher(small_broker, "arm00") as ok:
        assert ok.connack == 0


def test_a_pendant_publishes_only_its_own_tree(small_broker: Broker) -> None:
    with Watcher(small_broker, "arm00") as arm00:
        assert accepted(arm00.publish("armpendant/arm00/state", {"x": 1}))
        for topic in (
            "armpendant/arm01/state",  # another arm's tree
            "armpendant/arm01/cmd/estop",  # commanding another arm
            "armpendant/arm00/cmd/estop",  # commanding itself: only readers of cmd
            "other/topic",
        ):
            assert arm00.publish(topic, {"x": 1}) == NOT_AUTHORIZED, topic
    with Watcher(small_broker, "lab") as lab:
        assert accepted(lab.publish("armpendant/arm01/cmd/estop", {}))
        # the lab's account may only stop
        assert lab.publish("armpendant/arm01/cmd/reset", {}) == NOT_AUTHORIZED
        assert lab.publish("armpendant/arm01/state", {}) == NOT_AUTHORIZED


def test_a_refused_pendant_keeps_serving_its_arm_and_says_the_lab_link_is_down(
    tmp_path: Path, small_broker: Broker
) -> None:
    (tmp_path / "arm01").mkdir()
    wrong = tmp_path / "wrong.pw"
    wrong.write_text("nope\n")
    srv = start_pendant(tmp_path, small_broker, "arm01", "--mqtt-password-file", str(wrong))
    try:
        lab = wait_for(
            lambda: (r := srv.client().get("/lab").json())["status"] == "down" and r,
            timeout=60,
            what="the lab link down",
        )
        assert "refused" in lab["error"] and "password" in lab["error"], lab
        assert lab["arm"] == "arm01" and lab["retry_in_s"] > 0
        # the arm is the pendant's, broker or not
        c = confirmed_client(srv, "local")
        c.post("/move", json={"joints": [5, 0, 0, 0, 0]}).raise_for_status()
        joint_settled_at(srv, 5, "a move with the broker refusing us")
        assert c.post("/estop").json()["state"]["estop"]
        assert "lab link down" in srv.output()
    finally:
        srv.stop()
    srv.assert_no_tracebacks()


def test_no_broker_at_all_costs_nothing_and_the_retries_back_off(
    tmp_path: Path, small_broker: Broker
) -> None:
    (tmp_path / "arm00").mkdir()
    nowhere = f"mqtt://127.0.0.1:{free_port()}"
    srv = start_pendant(tmp_path, small_broker, "arm00", "--mqtt", nowhere)
    try:
        first = wait_for(
            lambda: (
                (r := srv.client().get("/lab").json())["status"] != "up" and r["retry_in_s"] and r
            ),
            timeout=60,
            what="a first retry",
        )
        assert "no broker answers" in first["error"], first
        # the delay grows (0.25 s doubling, with jitter, up to 5 s)
        wait_for(
            lambda: (srv.client().get("/lab").json()["retry_in_s"] or 0) > 1.0,
            timeout=60,
            what="the retry delay to back off",
        )
        assert srv.state()["link"]["status"] == "connected"
        assert srv.client("x").post("/estop").json()["state"]["estop"]
    finally:
        srv.stop()
    srv.assert_no_tracebacks()


def _args(*argv: str) -> argparse.Namespace:
    p = argparse.ArgumentParser()
    config.add_options(p, bridge=True)
    return p.parse_args(argv)


@pytest.mark.parametrize(
    ("argv", "words"),
    [
        (["--mqtt", "http://b"], "mqtt:// (plain, port 1883) or mqtts://"),
        (["--mqtt", "mqtt://"], "no broker host"),
        (["--mqtt", "mqtt://b:99999", "--mqtt-arm", "a"], "port must be 1..65535"),
        (["--mqtt", "mqtt://b"], "needs the arm's name"),
        (["--mqtt", "mqtt://b", "--mqtt-arm", "a/b"], "one MQTT topic level"),
        (["--mqtt", "mqtt://b", "--mqtt-arm", "a", "--mqtt-cafile", "/etc/hostname"], "mqtts"),
        (["--mqtt", "mqtt://b", "--mqtt-arm", "a", "--mqtt-password-file", "/no"], "no such"),
    ],
)
def test_bad_lab_options_say_what_is_allowed(argv: list[str], words: str) -> None:
    with pytest.raises(ValueError) as err:
        config.from_args(_args(*argv))
    assert words in str(err.value)


def test_the_url_and_the_user_name_the_arm() -> None:
    cfg = config.from_args(_args("--mqtt", "mqtts://arm07:s%40cret@broker.lab"))
    assert (cfg.host, cfg.port, cfg.tls, cfg.username, cfg.arm) == (
        "broker.lab",
        8883,
        True,
        "arm07",
        "arm07",
    )
    assert cfg.password == "s@cret"
    assert "s@cret" not in repr(cfg) and "s@cret" not in cfg.display


def test_serve_refuses_a_bad_mqtt_url_with_words() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "app", "serve", "--mqtt", "ftp://x", "--no-viewer"],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 2
    assert "mqtt:// (plain, port 1883) or mqtts:// (TLS" in out.stderr


def _rules(text: str) -> dict[str, list[str]]:
    rules: dict[str, list[str]] = {}
    user = None
    for line in text.splitlines():
        if line.startswith("user "):
            user = line.split()[1]
            rules.setdefault(user, [])
        elif line.startswith("topic ") and user is not None:
            rules[user].append(line)
    return rules


def test_the_acl_gives_each_account_only_its_part() -> None:
    rules = _rules(acl_text(["arm01"], labs=["lab"], teachers=["t"], students=["s"]))
    assert rules["arm01"] == [
        "topic write armpendant/arm01/state",
        "topic write armpendant/arm01/online",
        "topic write armpendant/arm01/event",
        "topic write armpendant/arm01/reply",
        "topic read armpendant/arm01/cmd/#",
    ]
    assert [r for r in rules["lab"] if "write" in r] == ["topic write armpendant/+/cmd/estop"]
    assert [r for r in rules["t"] if "write" in r] == ["topic write armpendant/+/cmd/#"]
    assert rules["s"] and all(r.startswith("topic read") for r in rules["s"])
    assert not any("reply" in r or "cmd" in r for r in rules["s"])
    with pytest.raises(ValueError, match="one MQTT topic level"):
        acl_text(["bad/arm"])
