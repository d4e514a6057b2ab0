"""Handlers that used to hold the event loop, each on its own (issue 10 item 7).

The state stream is measured by the server's own frame timestamps: its longest pause while
the handler runs must stay within ``MAX_GAP_S``, or, on a machine so busy that the stream
already pauses longer with nothing running, within ``SLACK_S`` of the pause measured over the
60 frames just before (the peer). A handler that holds the loop (the old code: 0.4-2 s) fails
either way. Each measurement may be repeated (``ATTEMPTS``); one attempt must pass.
(The issue's absolute floor under load is tests/server/test_loop_floor.py.)
"""

from __future__ import annotations

import inspect
import itertools
import os
import signal
import threading
from pathlib import Path

import httpx
import pytest

from app.camera import api as camera_api
from app.server import api_bringup, api_link, api_motion, api_teach, ws
from app.server.pose_memory import LAST_POSE_KEY, PoseMemory
from app.server.store import Store
from tests.support.server import confirmed_client, start_server, wait_for
from tests.support.teach import big_import

ATTEMPTS = 3
MAX_GAP_S = 0.100
SLACK_S = 0.050
PEER_FRAMES = 60


def _max_gap(frames: list[dict]) -> float:
    """Longest pause between consecutive frames, by the times the server stamped on them."""
    times = [m["time"] for m in frames]
    assert len(times) >= 2, "no state frames while measuring"
    return max(b - a for a, b in itertools.pairwise(times))


def _passes(gap: float, peer: float) -> bool:
    return gap <= max(MAX_GAP_S, peer + SLACK_S)


def _gap_during(watch, action) -> list[tuple[float, float]]:
    """(longest pause of the stream while ``action()`` runs, the same over the frames just
    before) per attempt; stops at the first attempt that passes. Only the server's clock: the
    window is the newest frame before the action, those that came during it, and the first
    one after it."""
    results: list[tuple[float, float]] = []
    for _ in range(ATTEMPTS):
        since = watch.mark()
        first = watch.state(timeout=5, since=since)["seq"]
        watch.state(lambda m, n=first + PEER_FRAMES: m["seq"] >= n, timeout=30, since=since)
        peer_frames = watch.states(since)
        assert len(peer_frames) > 3, "no state frames while measuring"
        before = watch.mark()
        start = watch.states()[-1]
        action()
        during = watch.states(before)
        after = watch.state(timeout=30, since=watch.mark())
        results.append((_max_gap([start, *during, after]), _max_gap(peer_frames)))
        if _passes(*results[-1]):
            break
    return results


def _check(results: list[tuple[float, float]]) -> None:
    figures = [f"{g * 1000:.0f} ms (peer {p * 1000:.0f} ms)" for g, p in results]
    print("longest pause of the state stream:", figures)
    assert any(_passes(g, p) for g, p in results), f"the state stream paused {figures}"


@pytest.fixture(scope="module")
def arm(server) -> httpx.Client:
    c = confirmed_client(server, "loop-test")
    c.timeout = httpx.Timeout(120.0)
    return c


def test_listing_10000_positions_does_not_hold_the_loop(server, arm, ws_factory):
    r = arm.post("/import", json=big_import("list", 10_000))
    assert r.status_code == 200, r.text
    fk = arm.post("/fk", json={"joints": [0, 1.5, 2.25, 3, 4]}).json()
    watch = ws_factory(server, "list-watch")
    listed: list = []
    results = _gap_during(watch, lambda: listed.append(arm.get("/positions").json()))
    rows = [p for p in listed[-1] if p["name"].startswith("list-")]
    assert len(rows) == 10_000
    assert rows[0]["tcp"]["position"] == pytest.approx(fk["position"], abs=1e-3)
    assert rows[0]["tcp"]["ypr"] == pytest.approx(fk["ypr"], abs=1e-3)
    _check(results)


def test_starting_a_100000_step_program_does_not_stall(server, arm, ws_factory):
    arm = confirmed_client(server, "loop-test")  # confirmed again, whatever ran before
    arm.timeout = httpx.Timeout(120.0)
    pos = {"name": "big-program-home", "joints": [0, 0, 0, 0, 0]}
    steps = [{"type": "move", "position": pos["name"], "speed_percent": 100}] * 100_000
    data = {"positions": [pos], "programs": [{"name": "big-program", "steps": steps}]}
    r = arm.post("/import", json=data)
    assert r.status_code == 200, r.text
    prog = next(p for p in arm.get("/programs").json() if p["name"] == "big-program")
    watch = ws_factory(server, "program-watch")

    def run_and_stop() -> None:
        if not arm.get("/state").json()["confirmed"]:  # seen after a stop on a busy machine
            confirmed_client(server, "loop-test")
        r = arm.post(f"/programs/{prog['id']}/run", json={})
        assert r.status_code == 200, r.text
        print(f"run answered: {r.json()}")
        watch.state(lambda m: (m["program"] or {}).get("step", 0) > 2, timeout=30)
        assert arm.post("/program/stop", json={}).status_code == 200
        wait_for(lambda: arm.get("/program").json()["program"] is None, 10, what="stopped")

    _check(_gap_during(watch, run_and_stop))

    listed: list = []  # and the programs listed, the 100,000 steps with them
    results = _gap_during(watch, lambda: listed.append(arm.get("/programs").json()))
    big = next(p for p in listed[-1] if p["name"] == "big-program")
    assert len(big["steps"]) == 100_000 and big["steps"][-1]["speed_percent"] == 100
    _check(results)
    one = arm.get(f"/programs/{prog['id']}").json()  # read in a worker process, as the list
    assert one["name"] == "big-program" and len(one["steps"]) == 100_000
    missing = arm.get("/programs/999999")
    assert missing.status_code == 404 and "does not exist" in missing.text, missing.text
    exported = arm.get("/export").json()
    assert len(next(p for p in exported["programs"] if p["name"] == "big-program")["steps"]) == (
        100_000
    )


def test_saving_the_pose_never_waits_for_the_store(tmp_path):
    import kinematics

    store = Store(tmp_path)
    memory = PoseMemory(store, kinematics.default_robot())
    held, release = threading.Event(), threading.Event()

    def long_transaction() -> None:  # what a big import does to the store's lock
        with store._tx():
            held.set()
            release.wait(60)  # until the save below is back (or a minute: it waited)

    holder = threading.Thread(target=long_transaction)
    holder.start()
    assert held.wait(5)
    memory.save([1.0, 2.0, 3.0, 4.0, 5.0, 60.0], force=True)
    # back while the transaction still holds the store: the save did not wait for it
    still_held = holder.is_alive() and not release.is_set()
    release.set()
    holder.join(5)
    assert still_held, "the save waited for the store's transaction"
    assert memory.load()[1] == 60.0  # answered from memory, not the store
    assert memory.flush(5)
    assert store.get_setting(LAST_POSE_KEY) == [1.0, 2.0, 3.0, 4.0, 5.0, 60.0]
    memory.save([1.0, 2.0, 3.0, 4.0, 5.0, 61.0], force=True)
    memory.close()
    assert store.get_setting(LAST_POSE_KEY)[5] == 61.0  # close writes the last one
    store.close()


def _pool_workers(pid: int) -> list[int]:
    """The server's pool processes (not multiprocessing's resource tracker)."""
    out = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        for child in (task / "children").read_text().split():
            cmd = Path(f"/proc/{child}/cmdline").read_bytes()
            if b"spawn_main" in cmd and b"resource_tracker" not in cmd:
                out.append(int(child))
    return out


def test_a_dead_worker_process_is_a_503_then_replaced(server):
    asker = server.client("dead-worker")
    asker.timeout = httpx.Timeout(120.0)
    far = {"position": [2000.0, 0.0, 0.0]}
    assert asker.post("/ik", json=far).status_code == 200  # the pool's processes are up
    workers = _pool_workers(server.proc.pid)
    assert workers, "no worker process"
    for pid in workers:
        os.kill(pid, signal.SIGKILL)
    r = asker.post("/ik", json=far)
    assert r.status_code == 503 and r.json()["error"]["code"] == "worker_failed", r.text
    r = asker.post("/ik", json=far)
    assert r.status_code == 200 and r.json()["reachable"] is False, r.text


def test_the_pool_processes_leave_with_a_killed_server(tmp_path):
    """A server SIGKILLed (nothing of it runs to shut the pool down) leaves no process."""
    srv = start_server(tmp_path)
    try:
        asker = srv.client("pool-orphans")
        asker.timeout = httpx.Timeout(120.0)
        assert asker.post("/ik", json={"position": [2000.0, 0.0, 0.0]}).status_code == 200
        workers = _pool_workers(srv.proc.pid)
        assert workers, "no worker process"
        srv.proc.send_signal(signal.SIGKILL)
        srv.proc.wait(10)

        def gone() -> bool:
            return not any(Path(f"/proc/{pid}").exists() for pid in workers)

        wait_for(gone, 20, what="the pool processes of the killed server to exit")
    finally:
        srv.stop()


def test_no_request_hops_to_a_thread_before_its_handler():
    """FastAPI runs a plain ``def`` endpoint or dependency in its thread pool: a hop per
    dependency on every request, the E-stop's included (measured: 0.7 ms of a quiet
    machine's 3 ms E-stop, far more while the pool's thread waits for a core), and the
    controller touched off the loop. Every endpoint and dependency is ``async``; slow work
    is sent to a worker by the handler itself."""
    sync = []
    for module in (api_motion, api_link, api_bringup, api_teach, ws, camera_api):
        for route in module.router.routes:
            stack = [route.dependant]
            while stack:
                dep = stack.pop()
                stack.extend(dep.dependencies)
                if dep.call is not None and not inspect.iscoroutinefunction(dep.call):
                    sync.append(f"{module.__name__}: {route.path} -> {dep.call.__qualname__}")
    assert not sync, "run in FastAPI's thread pool:\n" + "\n".join(sorted(set(sync)))
