"""The event loop keeps serving while slow work runs (issue 10 item 7), on a real server.

While one client posts an out-of-reach ``/ik`` every 250 ms, large imports run back to back
and straight-line moves are planned, a WebSocket watcher measures the state stream by the
server's own frame timestamps (>= 45 frames/s, no gap over 100 ms) and an E-stop button in its
own process, pressed 5 ms into each plan, lands within 50 ms: the server has written '!' to
the arm and latched (its ``estop`` event's time, by the server's clock, minus the button's
time of sending), and the button has its answer within 100 ms. The button is another device
than the loaded clients: timed from this process, the round trip would include the wait for
this process's own threads to give up the GIL. (A quiet whole-suite run once answered in
59.3 ms with the latch at 11.9 ms, the stream's largest gap 46 ms that run: the loop was held
after the latch; what held it is not known yet.)
"""

from __future__ import annotations

import itertools
import json
import threading
import time
from concurrent.futures import ThreadPoolExecutor

import httpx

from tests.support.estop_button import EstopButton
from tests.support.server import confirmed_client, wait_for
from tests.support.teach import big_import

LINE_START = [-40.0, 10.0, 40.0, 0.0, 20.0]
OUT_OF_REACH = {"position": [2000.0, 0.0, 0.0]}
IMPORT_ROWS = 20_000
ESTOP_SAMPLES = 5
MIN_FPS, MAX_GAP_S = 45.0, 0.100
LATCH_MAX_S, ANSWER_MAX_S = 0.050, 0.100  # the E-stop lands / the presser has its answer


def encoded_imports(count: int, n: int = IMPORT_ROWS) -> list[bytes]:
    """Bodies made before measuring: encoding them would stall this process, not the server."""
    return [json.dumps(big_import(f"bulk{i}", n)).encode() for i in range(count)]


class _Background(threading.Thread):
    """Repeat ``fn(i)`` until stopped; keep what it returned and the first error."""

    def __init__(self, fn, period: float = 0.0) -> None:
        super().__init__(daemon=True)
        self.fn, self.period = fn, period
        self.results: list = []
        self.error: BaseException | None = None
        self.stop = threading.Event()

    def run(self) -> None:
        i = 0
        while not self.stop.is_set():
            t0 = time.monotonic()
            try:
                self.results.append(self.fn(i))
            except BaseException as exc:  # reported by the test
                self.error = exc
                return
            i += 1
            self.stop.wait(max(0.0, self.period - (time.monotonic() - t0)))


def _reset(arm: httpx.Client) -> bool:
    r = arm.post("/reset", json={})
    return r.status_code == 200 and not r.json()["state"]["estop"]


def _line_start(arm: httpx.Client) -> dict:
    wait_for(lambda: _reset(arm), 30, what="the E-stop reset")
    r = arm.post("/move", json={"joints": LINE_START, "speed_percent": 100})
    assert r.status_code == 200, r.text
    wait_for(lambda: arm.get("/state").json()["mode"] == "idle", 20, what="at the line start")
    p0 = arm.get("/state").json()["tcp"]["position"]
    return {"position": [p0[0], p0[1] + 200.0, p0[2]], "kind": "linear", "speed_percent": 100}


def test_loop_serves_during_ik_import_and_plan(server_factory, ws_factory):
    srv = server_factory()
    arm = confirmed_client(srv, "arm")
    arm.timeout = httpx.Timeout(120.0)
    importer = srv.client("arm")
    importer.timeout = httpx.Timeout(120.0)
    asker = srv.client("asker")
    asker.timeout = httpx.Timeout(120.0)  # the first /ik starts a worker process
    watch = ws_factory(srv, "watch")

    def ik(_: int) -> int:
        return asker.post("/ik", json=OUT_OF_REACH).status_code

    bodies = encoded_imports(4)
    headers = {"Content-Type": "application/json"}

    def imp(i: int) -> tuple[int, float]:
        if i >= len(bodies):
            time.sleep(0.05)
            return 200, 0.0
        t0 = time.monotonic()
        r = importer.post("/import", content=bodies[i], headers=headers)
        return r.status_code, time.monotonic() - t0

    # the first IK and import start the server's worker processes: not part of the floor
    with ThreadPoolExecutor(2) as pool:
        warm_ik = pool.submit(ik, 0)
        warm_import = pool.submit(importer.post, "/import", json=big_import("warm", 1))
        assert warm_ik.result(60) == 200 and warm_import.result(60).status_code == 200
    # the button's connection is open before it is pressed: a TCP connect is not the answer
    button = EstopButton(srv.host, srv.port)
    try:
        _measure(arm, button, watch, ik, imp, line_start=_line_start(arm))
    finally:
        button.close()


def _measure(arm, button: EstopButton, watch, ik, imp, line_start: dict) -> None:
    line = line_start
    since = watch.mark()
    t_start = time.time()
    iks, imports = _Background(ik, period=0.25), _Background(imp)
    iks.start()
    imports.start()
    estops, latched, plans = [], [], []
    try:
        for _ in range(ESTOP_SAMPLES):
            with ThreadPoolExecutor(1) as pool:
                planned = pool.submit(arm.post, "/move", json=line)
                time.sleep(0.005)  # the E-stop lands while the plan is being solved
                mark = watch.mark()
                sent, rtt, status = button.press()
                assert status == 200, status
                estops.append(rtt)
                event = watch.wait(_estop_event, timeout=10, since=mark, what="the E-stop event")
                latched.append(event["time"] - sent)  # by the server's clock: '!' written
                plans.append(planned.result(60).status_code)
            line = _line_start(arm)
        wait_for(lambda: imports.results or imports.error, 120, what="one import finished")
    finally:
        t_end = time.time()
        iks.stop.set()
        imports.stop.set()
        iks.join(120)
        imports.join(120)
    watch.state(lambda m: m["time"] > t_end, timeout=30, since=since)  # all frames up to t_end
    assert iks.error is None and imports.error is None, (iks.error, imports.error)
    assert iks.results and set(iks.results) == {200}, iks.results
    assert all(code == 200 for code, _ in imports.results), imports.results

    frames = [m["time"] for m in watch.states(since) if t_start <= m["time"] <= t_end]
    gaps = [b - a for a, b in itertools.pairwise([t_start, *frames, t_end])]
    fps = (len(frames) - 1) / (frames[-1] - frames[0])
    figures = (
        f"{fps:.1f} frames/s, max gap {max(gaps) * 1000:.0f} ms, E-stops answered in "
        f"{[round(e * 1000, 1) for e in estops]} ms, latched "
        f"{[round(e * 1000, 1) for e in latched]} ms after sending, "
        f"{len(iks.results)} /ik, imports "
        f"{[round(t, 2) for _, t in imports.results if t]} s, plans {plans}"
    )
    print(figures)
    assert fps >= MIN_FPS, figures
    assert max(gaps) <= MAX_GAP_S, figures
    assert max(latched) <= LATCH_MAX_S, figures
    assert max(estops) <= ANSWER_MAX_S, figures


def _estop_event(m: dict) -> bool:
    return m.get("type") == "event" and m.get("event") == "estop"
