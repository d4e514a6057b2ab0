"""Through the real server: teach, restart, replay; and SIGKILL of the server mid-writes."""

from __future__ import annotations

import random
import signal
import threading
import time

import httpx

from app.server.store import Store
from tests.support.teach import near, ready_client, wait_joints

TARGET = [25.0, 10.0, 20.0, -5.0, 15.0]


def test_teach_restart_replay(server_factory, tmp_path):
    data = tmp_path / "data"
    srv = server_factory(data=data)
    arm = ready_client(srv)
    start = arm.teach("start", joints=[0, 0, 0, 0, 0], gripper=90)
    end = arm.teach("end", joints=TARGET, gripper=90)
    prog = arm.create_program(
        "replay me",
        loops=2,
        steps=[
            {"type": "move", "position_id": start["id"], "speed_percent": 100},
            {"type": "gripper", "action": "close"},
            {"type": "move", "position_id": end["id"], "speed_percent": 100},
        ],
    )
    before = arm.export()
    arm.close()
    srv.stop()

    srv2 = server_factory(data=data)
    arm = ready_client(srv2)
    assert arm.export() == before
    assert arm.program(prog["id"])["loops"] == 2
    arm.run_program(prog["id"])
    last = arm.wait_program_done(timeout=60)
    assert last["result"] == "done", last
    state = wait_joints(arm, TARGET)
    assert near(state["joints"], TARGET) and state["gripper"] == 0.0
    arm.close()


def _write_until_killed(srv, rng: random.Random, tag: str) -> list[str]:
    """POST positions in a loop; SIGKILL the server a random time after the first ack."""
    acked: list[str] = []
    headers = {"X-Client-Id": "writer"}
    if srv.token:
        headers["Authorization"] = f"Bearer {srv.token}"
    killer = threading.Timer(rng.uniform(0.02, 0.5), srv.proc.send_signal, [signal.SIGKILL])
    deadline = time.monotonic() + 30
    with httpx.Client(base_url=srv.url + "/api/v1", headers=headers, timeout=5) as http:
        i = 0
        while time.monotonic() < deadline:
            name = f"{tag}-{i}"
            try:
                r = http.post("/positions", json={"name": name, "joints": [i % 30, 0, 0, 0, 0]})
            except httpx.TransportError:
                break
            assert r.status_code == 201, r.text
            acked.append(name)
            if i == 0:
                killer.start()
            i += 1
    assert acked, f"the server acknowledged no write:\n{srv.output()[-2000:]}"
    killer.join()
    srv.proc.wait(timeout=10)
    assert srv.proc.returncode == -signal.SIGKILL
    return acked


def test_server_sigkill_during_writes_loses_nothing_acknowledged(server_factory, tmp_path):
    data = tmp_path / "data"
    rng = random.Random()
    everything: list[str] = []
    for round_no in range(3):
        srv = server_factory(data=data)
        everything += _write_until_killed(srv, rng, f"k{round_no}")
        store = Store(data)
        try:
            assert store.integrity_check() == "ok"
            names = {p.name for p in store.list_positions()}
            missing = [n for n in everything if n not in names]
            assert not missing, f"acknowledged but lost: {missing[:5]}"
        finally:
            store.close()
    assert len(everything) >= 3
