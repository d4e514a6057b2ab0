"""Server benchmark: jog command to bytes on the serial line, and 50 Hz state fan-out.

Setup: ``armpendant sim --pty`` (the simulated arm on a pty, pacing its wire at 115200 baud),
a tap in this process (a second pty the server opens as its serial port; every byte is
timestamped and forwarded both ways), and ``armpendant serve --serial <tap>``.

1. Latency: a WebSocket ``jog_start`` until the first byte of its ``J`` line reaches the tap;
   peers in the same run: the same through REST ``POST /jog``, and the pty floor (a direct
   write into the tap). Floor: p99 <= 5 ms + the line's wire time at 115200 baud.
2. Fan-out: 20 WebSocket clients for a while; frames each received vs the frames the server
   published meanwhile (seq), versus 1 client as the peer. Floor: every client >= 99 %.
3. Memory: the server's resident set with 20 clients and the 3D view. Floor: < 150 MB.
4. E-stop while a 200 mm straight line is being planned (an IK solve per 2 mm, in a worker
   thread; the server shortens the GIL switch interval to 0.5 ms): ``POST /estop`` until the
   realtime ``!`` reaches the tap, versus the same with the arm idle, and how long a whole
   plan takes (what an E-stop would wait behind a plan solved on the event loop) as peers.
   Floor: p99 <= 25 ms during a plan, and the whole plan's median at least 3x the E-stop's.
5. The event loop under slow requests (issue 10 item 7): while one client posts an
   out-of-reach ``/ik`` every 250 ms, 20,000-position imports run back to back and 200 mm
   straight lines are planned, a WebSocket client measures the state stream by the server's
   frame timestamps and another client posts an E-stop 5 ms into each plan (answer time and
   the ``!`` on the tap). Peer in the same run: the same stream and E-stops with nothing else
   running. Floor: >= 45 frames/s, no gap over 100 ms, every E-stop answered within 50 ms.

Run: ``.venv/bin/python benchmarks/server.py [--samples 200] [--seconds 10] [--only-loop]``.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import os
import select
import socket
import statistics
import subprocess
import sys
import tempfile
import termios
import threading
import time
import tty
from pathlib import Path

import httpx
import websockets

REPO = Path(__file__).resolve().parents[1]
PY = sys.executable
BAUD = 115200


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Tap:
    """A pty pair between the server and the simulated arm that timestamps J/H lines."""

    def __init__(self, arm_path: str) -> None:
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.path = os.ttyname(slave)
        self._slave = slave
        self.arm = os.open(arm_path, os.O_RDWR | os.O_NOCTTY)
        tty.setraw(self.arm)
        attrs = termios.tcgetattr(self.arm)
        termios.tcsetattr(self.arm, termios.TCSANOW, attrs)
        self.cond = threading.Condition()
        self.lines: list[tuple[float, bytes]] = []  # (monotonic time of the first byte, line)
        self._partial = b""
        self._first_at = 0.0
        self._stop = False
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop:
            ready, _, _ = select.select([self.master, self.arm], [], [], 0.2)
            for fd in ready:
                try:
                    data = os.read(fd, 4096)
                except OSError:
                    continue
                now = time.monotonic()
                if fd == self.master:
                    os.write(self.arm, data)
                    self._host_bytes(data, now)
                else:
                    os.write(self.master, data)

    def _host_bytes(self, data: bytes, now: float) -> None:
        for b in data:
            if not self._partial:
                self._first_at = now
            if b in (0x21, 0x3F, 0x18):  # realtime characters are not lines: kept on their own
                with self.cond:
                    self.lines.append((now, bytes([b])))
                    self.cond.notify_all()
                continue
            self._partial += bytes([b])
            if b == 0x0A:
                with self.cond:
                    self.lines.append((self._first_at, self._partial))
                    self.cond.notify_all()
                self._partial = b""

    def wait_line(self, prefix: bytes, since: float, timeout: float = 2.0) -> float:
        deadline = time.monotonic() + timeout
        with self.cond:
            while True:
                for t, line in reversed(self.lines):
                    if t < since:
                        break
                    if line.startswith(prefix):
                        return t
                left = deadline - time.monotonic()
                if left <= 0:
                    raise TimeoutError(f"no {prefix!r} line on the tap")
                self.cond.wait(left)

    def close(self) -> None:
        self._stop = True
        self._thread.join(timeout=1)
        for fd in (self.master, self._slave, self.arm):
            os.close(fd)


def pty_floor(samples: int) -> list[float]:
    """Write a J line into a pty and time its first byte at the other end (no server)."""
    master, slave = os.openpty()
    tty.setraw(slave)
    tty.setraw(master)
    out = []
    line = b"J 12.3 -45.6 7.8 90 -12.3*AB\n"
    for _ in range(samples):
        t0 = time.monotonic()
        os.write(slave, line)
        got = os.read(master, 64)
        out.append(time.monotonic() - t0)
        while len(got) < len(line):
            got += os.read(master, 64)
        time.sleep(0.002)
    os.close(master)
    os.close(slave)
    return out


def start(cmd: list[str], **kw) -> subprocess.Popen:
    return subprocess.Popen(cmd, cwd=REPO, **kw)


def start_server(tap_path: str, port: int, data: str, viewer: bool, viser_port: int):
    cmd = [
        PY,
        "-m",
        "app",
        "serve",
        "--serial",
        tap_path,
        "--baud",
        str(BAUD),
        "--port",
        str(port),
        "--data",
        data,
        "--viser-port",
        str(viser_port),
    ]
    if not viewer:
        cmd.append("--no-viewer")
    log = open(Path(data) / "serve.log", "wb")  # noqa: SIM115 - lives as long as the server
    proc = start(cmd, stdout=log, stderr=subprocess.STDOUT)
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/healthz", timeout=1).json().get("link") == "connected":
                return proc, url
        except (httpx.HTTPError, ValueError):
            pass
        if proc.poll() is not None:
            raise RuntimeError((Path(data) / "serve.log").read_text())
        time.sleep(0.1)
    raise RuntimeError("server did not come up")


def rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def pct(values: list[float], q: float) -> float:
    values = sorted(values)
    return values[min(len(values) - 1, round(q / 100 * (len(values) - 1)))]


def fmt_ms(values: list[float]) -> str:
    ms = [v * 1000 for v in values]
    return f"median {statistics.median(ms):6.2f} ms  p99 {pct(ms, 99):6.2f} ms  (n={len(ms)})"


async def ws_latency(url: str, tap: Tap, samples: int) -> tuple[list[float], list[float]]:
    """(jog_start -> first J byte, jog_stop -> first H byte) per sample."""
    out, stops = [], []
    async with websockets.connect(url.replace("http", "ws") + "/api/v1/ws") as ws:
        await ws.send(json.dumps({"type": "hello", "client_id": "bench"}))
        for i in range(samples):
            msg = {
                "type": "jog_start",
                "mode": "joint",
                "axis": 1,
                "direction": 1 if i % 2 == 0 else -1,
                "id": i,
            }
            t0 = time.monotonic()
            await ws.send(json.dumps(msg))
            t_line = await asyncio.to_thread(tap.wait_line, b"J ", t0)
            out.append(t_line - t0)
            await asyncio.sleep(0.03)
            t_stop = time.monotonic()
            await ws.send(json.dumps({"type": "jog_stop", "id": f"s{i}"}))
            stops.append(await asyncio.to_thread(tap.wait_line, b"H", t_stop) - t_stop)
            while True:  # wait for the ack of the stop, draining state frames
                reply = json.loads(await ws.recv())
                if reply.get("ref") == f"s{i}":
                    break
    return out, stops


def rest_latency(url: str, tap: Tap, samples: int) -> list[float]:
    out = []
    with httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}) as c:
        for i in range(samples):
            body = {"mode": "joint", "axis": 1, "direction": 1 if i % 2 == 0 else -1}
            t0 = time.monotonic()
            c.post("/jog", json=body).raise_for_status()
            out.append(tap.wait_line(b"J ", t0) - t0)
            time.sleep(0.03)
            c.post("/jog/stop", json={}).raise_for_status()
    return out


def line_start(c: httpx.Client) -> dict:
    """Move to the start of the 200 mm test line; the body of the straight-line move."""
    c.post("/move", json={"joints": [-40.0, 10.0, 40.0, 0.0, 20.0]}).raise_for_status()
    while c.get("/state").json()["mode"] != "idle":
        time.sleep(0.02)
    p0 = c.get("/state").json()["tcp"]["position"]
    return {"position": [p0[0], p0[1] + 200.0, p0[2]], "kind": "linear"}


def plan_times(url: str, samples: int) -> list[float]:
    """How long a 200 mm straight-line move request takes to answer (its plan), stopped after."""
    out = []
    with httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}) as c:
        for _ in range(samples):
            line = line_start(c)
            t0 = time.monotonic()
            c.post("/move", json=line)
            out.append(time.monotonic() - t0)
            c.post("/stop", json={}).raise_for_status()
    return out


def estop_latency(url: str, tap: Tap, samples: int, during_plan: bool) -> dict:
    """POST /estop -> the ``!`` byte on the tap; optionally 5 ms into a straight-line plan."""
    import concurrent.futures

    out, refused = [], 0
    with (
        httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}) as c,
        httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}) as c2,
        concurrent.futures.ThreadPoolExecutor(1) as pool,
    ):
        for _ in range(samples):
            line = line_start(c)
            move = None
            if during_plan:
                move = pool.submit(c2.post, "/move", json=line)
                time.sleep(0.005)
            t0 = time.monotonic()
            c.post("/estop", json={}).raise_for_status()
            out.append(tap.wait_line(b"!", t0) - t0)
            if move is not None:
                refused += move.result().status_code != 200
            c.post("/reset", json={}).raise_for_status()
    return {"lat": out, "refused": refused}


async def fanout(url: str, clients: int, seconds: float, pid: int) -> dict:
    ws_url = url.replace("http", "ws") + "/api/v1/ws"
    results = []

    async def client(i: int) -> None:
        async with websockets.connect(ws_url, max_size=None) as ws:
            await ws.send(json.dumps({"type": "hello", "client_id": f"watch{i}"}))
            seqs = []
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                try:
                    msg = json.loads(await asyncio.wait_for(ws.recv(), 1.0))
                except TimeoutError:
                    continue
                if msg.get("type") == "state":
                    seqs.append(msg["seq"])
            results.append(seqs)

    cpu0, t0 = cpu_seconds(pid), time.monotonic()
    tasks = [asyncio.create_task(client(i)) for i in range(clients)]
    await asyncio.sleep(seconds * 0.6)
    rss = rss_mb(pid)
    await asyncio.gather(*tasks)
    cpu = (cpu_seconds(pid) - cpu0) / (time.monotonic() - t0)
    shares, rates = [], []
    for seqs in results:
        # frames the server published during this client's window (skip the first second)
        steady = seqs[50:]
        expected = steady[-1] - steady[0] + 1
        shares.append(len(set(steady)) / expected)
        rates.append(expected / (seconds - 1.0))
    return {
        "min_share": min(shares),
        "mean_share": statistics.mean(shares),
        "rate_hz": statistics.mean(rates),
        "rss_mb": rss,
        "cpu": cpu,
    }


LOOP_FPS, LOOP_GAP_S, LOOP_ESTOP_S = 45.0, 0.100, 0.050
OUT_OF_REACH = {"position": [2000.0, 0.0, 0.0]}


class StateWatch:
    """Server timestamps of the state frames one WebSocket client receives (in a thread)."""

    def __init__(self, url: str) -> None:
        from websockets.sync.client import connect

        self.ws = connect(url.replace("http", "ws") + "/api/v1/ws", max_size=None)
        self.ws.send(json.dumps({"type": "hello", "client_id": "loop-watch"}))
        self.times: list[float] = []
        self._thread = threading.Thread(target=self._read, daemon=True)
        self._thread.start()

    def _read(self) -> None:
        try:
            for raw in self.ws:
                msg = json.loads(raw)
                if msg.get("type") == "state":
                    self.times.append(msg["time"])
        except Exception:
            pass

    def between(self, t0: float, t1: float) -> dict:
        frames = [t for t in self.times if t0 <= t <= t1]
        gaps = [b - a for a, b in itertools.pairwise([t0, *frames, t1])]
        return {"fps": (len(frames) - 1) / max(frames[-1] - frames[0], 1e-9), "gap": max(gaps)}

    def close(self) -> None:
        self.ws.close()
        self._thread.join(timeout=5)


def _estops(url: str, tap: Tap, samples: int, plan: bool) -> list[tuple[float, float]]:
    """(answer, '!' on the tap) per E-stop from another client, 5 ms into a plan if ``plan``."""
    import concurrent.futures

    out = []
    with (
        httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}, timeout=60) as c,
        httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "other"}) as other,
        concurrent.futures.ThreadPoolExecutor(1) as pool,
    ):
        for _ in range(samples):
            deadline = time.monotonic() + 30
            while (st := c.get("/state").json())["estop"] or st["mode"] != "idle":
                if time.monotonic() > deadline:
                    raise RuntimeError(f"the arm did not come back to idle: {st['mode']}")
                c.post("/reset", json={})
                if not st["confirmed"]:
                    c.post("/confirm", json={})
                time.sleep(0.05)
            line = line_start(c)
            move = pool.submit(c.post, "/move", json=line) if plan else None
            time.sleep(0.005)
            t0 = time.monotonic()
            other.post("/estop", json={}).raise_for_status()
            answered = time.monotonic() - t0
            out.append((answered, tap.wait_line(b"!", t0) - t0))
            if move is not None:
                move.result()
        c.post("/reset", json={}).raise_for_status()
    return out


def loop_under_load(url: str, tap: Tap, samples: int) -> bool:
    rows = 20_000
    bodies = [
        json.dumps(
            {
                "format": "armpendant/1",
                "positions": [
                    {"name": f"bulk{k}-{i}", "joints": [i % 10, 1.5, 2.25, 3, 4], "gripper": 10}
                    for i in range(rows)
                ],
            }
        ).encode()
        for k in range(6)
    ]
    headers = {"X-Client-Id": "bench", "Content-Type": "application/json"}
    stop = threading.Event()
    iks: list[float] = []
    imports: list[float] = []

    def ik_loop() -> None:
        asker = {"X-Client-Id": "asker"}
        with httpx.Client(base_url=url + "/api/v1", headers=asker, timeout=60) as c:
            while not stop.is_set():
                t0 = time.monotonic()
                c.post("/ik", json=OUT_OF_REACH).raise_for_status()
                iks.append(time.monotonic() - t0)
                stop.wait(max(0.0, 0.25 - (time.monotonic() - t0)))

    def import_loop() -> None:
        with httpx.Client(base_url=url + "/api/v1", headers=headers, timeout=300) as c:
            for body in bodies:
                if stop.is_set():
                    return
                t0 = time.monotonic()
                c.post("/import", content=body).raise_for_status()
                imports.append(time.monotonic() - t0)

    with httpx.Client(base_url=url + "/api/v1", headers=headers, timeout=60) as c:
        c.post("/ik", json=OUT_OF_REACH).raise_for_status()  # starts the worker processes
        c.post("/import", json={"positions": [{"name": "warm", "joints": [0] * 5}]})
    watch = StateWatch(url)
    try:
        t0 = time.time()
        peer_estops = _estops(url, tap, samples, plan=False)
        t1 = time.time()
        while not watch.times or watch.times[-1] <= t1:
            time.sleep(0.01)
        peer = watch.between(t0, t1)
        threads = [threading.Thread(target=f, daemon=True) for f in (ik_loop, import_loop)]
        t0 = time.time()
        for t in threads:
            t.start()
        busy_estops = _estops(url, tap, samples, plan=True)
        t1 = time.time()
        stop.set()
        for t in threads:
            t.join(timeout=300)
        while not watch.times or watch.times[-1] <= t1:  # every frame up to t1 is in
            time.sleep(0.01)
        busy = watch.between(t0, t1)
    finally:
        watch.close()
    print(
        f"event loop under slow requests ({samples} E-stops each; /ik out of reach every "
        f"250 ms, {rows}-position imports, 200 mm plans):"
    )
    for label, stream, stops in (
        ("nothing else (peer)", peer, peer_estops),
        ("under load", busy, busy_estops),
    ):
        answers = [a for a, _ in stops]
        print(
            f"  {label:<20}: {stream['fps']:5.1f} frames/s, max gap {stream['gap'] * 1000:6.1f} ms;"
            f" E-stop answered {fmt_ms(answers)}, max {max(answers) * 1000:.1f} ms; '!' on the "
            f"wire p99 {pct([w for _, w in stops], 99) * 1000:.2f} ms"
        )
    print(
        f"  {len(iks)} /ik answered (median {statistics.median(iks) * 1000:.0f} ms), "
        f"{len(imports)} imports of {rows} (" + ", ".join(f"{t:.2f} s" for t in imports) + ")"
    )
    worst = max(a for a, _ in busy_estops)
    med_ratio = statistics.median([a for a, _ in busy_estops]) / statistics.median(
        [a for a, _ in peer_estops]
    )
    good = busy["fps"] >= LOOP_FPS and busy["gap"] <= LOOP_GAP_S and worst <= LOOP_ESTOP_S
    print(
        f"  ratio under load / peer: max gap {busy['gap'] / peer['gap']:.2f}x, E-stop median "
        f"{med_ratio:.2f}x;"
        f"  floor >= {LOOP_FPS:g} frames/s, gap <= {LOOP_GAP_S * 1000:g} ms, E-stop <= "
        f"{LOOP_ESTOP_S * 1000:g} ms: {'PASS' if good else 'FAIL'}"
    )
    return good


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=200)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--only-loop", action="store_true", help="only part 5 (the event loop)")
    args = ap.parse_args()

    sim = start(
        [PY, "-m", "app", "sim", "--pty", "--baud", str(BAUD)],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    arm_path = sim.stdout.readline().split()[1]
    tap = Tap(arm_path)
    data = tempfile.mkdtemp(prefix="armpendant-bench-")
    server, url = start_server(tap.path, free_port(), data, viewer=True, viser_port=free_port())
    ok = True
    try:
        with httpx.Client(base_url=url + "/api/v1", headers={"X-Client-Id": "bench"}) as c:
            c.post("/confirm", json={}).raise_for_status()
            c.put("/speed", json={"percent": 100}).raise_for_status()
        if args.only_loop:
            return 0 if loop_under_load(url, tap, max(5, args.samples // 20)) else 1
        wire = 29 * 10 / BAUD
        floor = pty_floor(args.samples)
        ws_lat, ws_stop = asyncio.run(ws_latency(url, tap, args.samples))
        rest_lat = rest_latency(url, tap, args.samples)
        limit = 0.005 + wire
        print(
            f"jog command -> first byte of its J line on the serial line ({BAUD} baud, "
            f"J line wire time {wire * 1000:.2f} ms)"
        )
        print(f"  WebSocket jog_start : {fmt_ms(ws_lat)}")
        print(f"  WebSocket jog_stop  : {fmt_ms(ws_stop)}  (to the H line)")
        print(f"  REST POST /jog      : {fmt_ms(rest_lat)}")
        print(f"  pty floor (no server): {fmt_ms(floor)}")
        print(
            f"  ratio WS/REST median {statistics.median(ws_lat) / statistics.median(rest_lat):.2f}"
            f"   floor p99 <= {limit * 1000:.2f} ms: "
            f"{'PASS' if pct(ws_lat, 99) <= limit else 'FAIL'}"
        )
        ok &= pct(ws_lat, 99) <= limit

        one = asyncio.run(fanout(url, 1, args.seconds, server.pid))
        many = asyncio.run(fanout(url, args.clients, args.seconds, server.pid))
        print(
            f"state fan-out over {args.seconds:g} s (server publishes at {many['rate_hz']:.1f} Hz):"
        )
        for label, r in (("1 client ", one), (f"{args.clients} clients", many)):
            print(
                f"  {label}: min {r['min_share'] * 100:6.2f} % of frames, mean "
                f"{r['mean_share'] * 100:6.2f} %, server CPU {r['cpu'] * 100:5.1f} %, "
                f"RSS {r['rss_mb']:.1f} MB"
            )
        print(
            f"  floor every client >= 99 %: {'PASS' if many['min_share'] >= 0.99 else 'FAIL'}"
            f";  RSS with {args.clients} clients and the 3D view < 150 MB: "
            f"{'PASS' if many['rss_mb'] < 150 else 'FAIL'}  (ratio 20/1 CPU "
            f"{many['cpu'] / max(one['cpu'], 1e-9):.1f}x)"
        )
        ok &= many["min_share"] >= 0.99 and many["rss_mb"] < 150

        n = max(10, args.samples // 10)
        full = plan_times(url, n)
        idle = estop_latency(url, tap, n, during_plan=False)
        busy = estop_latency(url, tap, n, during_plan=True)
        ratio = statistics.median(full) / statistics.median(busy["lat"])
        print(f"E-stop -> '!' on the serial line ({n} samples each):")
        print(f"  arm idle (peer)          : {fmt_ms(idle['lat'])}")
        print(f"  5 ms into a 200 mm plan  : {fmt_ms(busy['lat'])}  ({busy['refused']}/{n} moves "
              "refused: the E-stop came first)")  # fmt: skip
        print(f"  a whole 200 mm plan      : {fmt_ms(full)}  (what an E-stop would wait for "
              "behind a plan solved on the event loop)")  # fmt: skip
        good = pct(busy["lat"], 99) <= 0.025 and ratio >= 3
        print(
            f"  ratio whole plan / E-stop median {ratio:.1f}x;  floor p99 <= 25 ms and ratio "
            f">= 3: {'PASS' if good else 'FAIL'}"
        )
        ok &= good
        ok &= loop_under_load(url, tap, max(5, args.samples // 20))
    finally:
        server.terminate()
        server.wait(timeout=10)
        tap.close()
        sim.terminate()
        sim.wait(timeout=10)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
