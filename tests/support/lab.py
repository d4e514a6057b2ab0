"""A lab of arms for the tests and the benchmark: a real mosquitto (tests/support/mosquitto.py),
N real pendants (``armpendant serve --serial sim --mqtt ...``, started side by side), the real
lab server (``armpendant lab``), and a paho MQTT client that watches and publishes."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import httpx
import paho.mqtt.client as mqtt
from paho.mqtt.enums import CallbackAPIVersion
from paho.mqtt.packettypes import PacketTypes
from paho.mqtt.properties import Properties

from .mosquitto import Broker
from .server import REPO, ServerProcess, free_port, start_server, wait_for

NOT_AUTHORIZED = 135  # MQTT v5 reason code, in a CONNACK or a PUBACK


def accepted(code: int) -> bool:
    """A PUBACK reason below 0x80 is a success (0, or 16: accepted, nobody subscribed)."""
    return code < 0x80


def arm_names(n: int) -> list[str]:
    return [f"arm{i:02d}" for i in range(n)]


def start_pendant(tmp: Path, broker: Broker, arm: str, *extra: str, **kw) -> ServerProcess:
    """One pendant on the sim whose lab bridge logs in as ``arm`` with its own password."""
    return start_server(
        tmp / arm,
        "--mqtt",
        broker.url,
        "--mqtt-user",
        arm,
        "--mqtt-password-file",
        str(broker.password_file(arm)),
        "--log-level",
        "info",
        *extra,
        data=tmp / arm / "data",
        timeout=kw.pop("timeout", 600.0),  # 20 at once on 2 busy cores: minutes
        **kw,
    )


def start_pendants(
    tmp: Path, broker: Broker, arms: list[str], *extra: str
) -> dict[str, ServerProcess]:
    """All of them at once (each start is mostly waiting for imports on a busy machine)."""
    for arm in arms:
        (tmp / arm).mkdir(parents=True, exist_ok=True)
    started: dict[str, ServerProcess] = {}
    with ThreadPoolExecutor(max_workers=len(arms)) as pool:
        futures = {arm: pool.submit(start_pendant, tmp, broker, arm, *extra) for arm in arms}
        errors = []
        for arm, fut in futures.items():
            try:
                started[arm] = fut.result()
            except BaseException as exc:
                errors.append(f"{arm}: {exc}")
    if errors:
        for srv in started.values():
            srv.stop()
        raise AssertionError("pendants did not start:\n" + "\n".join(errors))
    return started


@dataclass
class LabServer:
    proc: subprocess.Popen
    port: int
    log: Path

    @property
    def url(self) -> str:
        return f"http://127.0.0.1:{self.port}"

    def arms(self) -> dict:
        return httpx.get(self.url + "/api/lab/arms", timeout=5.0).json()

    def output(self) -> str:
        return self.log.read_text(errors="replace") if self.log.exists() else ""

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.terminate()
            try:
                self.proc.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(timeout=10)


def start_lab_server(tmp: Path, broker: Broker, user: str = "lab") -> LabServer:
    port = free_port()
    log = tmp / f"lab-{port}.log"
    cmd = [
        sys.executable,
        "-m",
        "app",
        "lab",
        "--mqtt",
        broker.url,
        "--mqtt-user",
        user,
        "--mqtt-password-file",
        str(broker.password_file(user)),
        "--port",
        str(port),
    ]
    with open(log, "wb") as out:
        proc = subprocess.Popen(
            cmd,
            cwd=REPO,
            stdout=out,
            stderr=subprocess.STDOUT,
            env=dict(os.environ, PYTHONUNBUFFERED="1"),
        )
    lab = LabServer(proc, port, log)

    def up() -> bool:
        if proc.poll() is not None:
            raise RuntimeError(f"lab server exited:\n{lab.output()}")
        return lab.arms()["link"]["status"] == "up"

    wait_for(up, timeout=120, interval=0.1, what="lab server up and on the broker")
    return lab


@dataclass
class Received:
    topic: str
    data: dict | None


@dataclass
class Watcher:
    """A paho client (MQTT v5) on the broker as ``user``: collects what its subscriptions
    bring, publishes and reports the broker's answer to a QoS 1 publish (PUBACK reason)."""

    broker: Broker
    user: str
    password: str | None = None
    subscriptions: tuple[str, ...] = ()
    messages: list[Received] = field(default_factory=list)
    acks: dict[int, int] = field(default_factory=dict)  # mid -> PUBACK reason code
    connack: int | None = None
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.client = mqtt.Client(
            CallbackAPIVersion.VERSION2,
            client_id=f"test-{self.user}-{os.urandom(3).hex()}",
            protocol=mqtt.MQTTv5,
        )
        password = self.password if self.password is not None else self.broker.passwords[self.user]
        self.client.username_pw_set(self.user, password)
        self.client.on_connect = self._on_connect
        self.client.on_message = self._on_message
        self.client.on_publish = self._on_publish

    def _on_connect(self, client, userdata, flags, reason, properties) -> None:
        self.connack = reason.value
        if not reason.is_failure:
            for topic in self.subscriptions:
                client.subscribe(topic, qos=1)

    def _on_message(self, client, userdata, msg) -> None:
        try:
            data = json.loads(msg.payload) if msg.payload else None
        except ValueError:
            data = None
        with self._lock:
            self.messages.append(Received(msg.topic, data))

    def _on_publish(self, client, userdata, mid, reason, properties) -> None:
        self.acks[mid] = reason.value

    def __enter__(self) -> Watcher:
        self.client.connect("127.0.0.1", self.broker.port, keepalive=10)
        self.client.loop_start()
        wait_for(lambda: self.connack is not None, timeout=20, what=f"CONNACK for {self.user}")
        return self

    def __exit__(self, *exc) -> None:
        self.client.disconnect()
        self.client.loop_stop()

    def publish(self, topic: str, body: dict | None) -> int:
        """QoS 1; returns the PUBACK reason code (see :func:`accepted`, NOT_AUTHORIZED)."""
        payload = json.dumps(body).encode() if body is not None else b""
        props = Properties(PacketTypes.PUBLISH)
        info = self.client.publish(topic, payload, qos=1, properties=props)
        wait_for(lambda: info.mid in self.acks, timeout=20, what=f"PUBACK on {topic}")
        return self.acks[info.mid]

    def found(self, pred: Callable[[Received], bool]) -> list[Received]:
        with self._lock:
            return [m for m in self.messages if pred(m)]

    def reply(self, arm: str, ref: str, timeout: float = 30.0) -> dict:
        """The pendant's answer to the command sent with ``ref``."""

        def got():
            hits = self.found(
                lambda m: m.topic == f"armpendant/{arm}/reply" and (m.data or {}).get("ref") == ref
            )
            return hits[0].data if hits else None

        return wait_for(got, timeout=timeout, what=f"{arm}'s reply to {ref}")
