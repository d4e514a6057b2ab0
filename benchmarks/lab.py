"""Lab benchmark: N arms (30) at 10 Hz through one real mosquitto.

Setup: mosquitto with per-arm accounts and the lab ACL (tests/support/mosquitto.py), N real
pendants on the sim with ``--mqtt`` (their bridges), ``armpendant lab`` (the lab server), and a
WebSocket client on the lab server's page socket standing in for the lab page; plus, in the
same run, M pendants without ``--mqtt`` as the CPU peer.

1. Publish-to-lab latency: for every state message the page socket receives, its arrival
   (this process's clock) minus ``published`` (the pendant's clock when its bridge queued it;
   one machine, one clock); also the state's age (arrival minus the state's own ``time``,
   which includes up to one 100 ms tick). Median and p99; and the rate per arm (10 Hz).
2. Bridge CPU per pendant: the CPU time (/proc, user + system) of the N bridged pendants
   over the window, per pendant, minus that of the M pendants without a bridge, measured in
   the same window. Floor: <= 2 % of one core.
3. Stop-all: the page socket sends ``estop_all``; each arm's reply carries ``sent`` (the lab
   server's clock when it queued the stops) and ``time`` (the pendant's when it latched).
   R rounds, each followed by a reset of every arm over REST. p99 over every arm and round,
   and the p99 of each round's slowest arm. Floor: <= 200 ms p99.

Run: ``.venv/bin/python benchmarks/lab.py [--arms 30] [--peers 5] [--seconds 20] [--rounds 10]``.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import httpx
import websockets

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from tests.support.lab import arm_names, start_lab_server, start_pendants  # noqa: E402
from tests.support.mosquitto import start_broker  # noqa: E402
from tests.support.server import start_server  # noqa: E402

TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICK  # utime, stime


def pct(values: list[float], q: float) -> float:
    s = sorted(values)
    return s[min(len(s) - 1, round(q / 100 * (len(s) - 1)))]


async def watch_states(ws_url: str, seconds: float) -> tuple[list[float], list[float], dict]:
    latency, age, per_arm = [], [], {}
    async with websockets.connect(ws_url, max_size=None) as ws:
        end = time.time() + seconds
        while (left := end - time.time()) > 0:
            try:
                text = await asyncio.wait_for(ws.recv(), left)
            except TimeoutError:
                break
            now = time.time()
            msg = json.loads(text)
            if msg.get("type") != "state" or not msg.get("data"):
                continue
            data = msg["data"]
            if "published" in data:
                latency.append(now - data["published"])
            age.append(now - data["time"])
            per_arm[msg["arm"]] = per_arm.get(msg["arm"], 0) + 1
    return latency, age, per_arm


async def stop_all(ws_url: str, count: int) -> list[float]:
    async with websockets.connect(ws_url, max_size=None) as ws:
        ref = f"bench-{time.time()}"
        await ws.send(json.dumps({"type": "estop_all", "count": count, "ref": ref}))
        got: dict[str, float] = {}
        end = time.time() + 30
        while len(got) < count and time.time() < end:
            msg = json.loads(await asyncio.wait_for(ws.recv(), end - time.time()))
            if "error" in msg and "type" not in msg:  # the lab server refused it
                raise RuntimeError(msg)
            data = msg.get("data") or {}
            if msg.get("type") == "reply" and data.get("ref") == ref and data.get("ok"):
                got[msg["arm"]] = data["time"] - data["sent"]
        if len(got) < count:
            raise RuntimeError(f"only {len(got)} of {count} arms answered the stop-all")
        return list(got.values())


def reset_all(pendants) -> None:
    """Every arm unlatched again (a reset the sim's ack missed under load is tried again)."""
    for srv in pendants.values():
        c = srv.client("bench-reset")
        c.post("/control", json={"action": "takeover"}, timeout=60).raise_for_status()
        for _ in range(30):  # the loaded sim's link may be down a moment: wait for it
            if c.post("/reset", timeout=60).status_code == 200:
                break
            time.sleep(1.0)
        else:
            raise RuntimeError(f"{srv.url}: reset refused 30 times: {srv.output()[-2000:]}")
        c.post("/control", json={"action": "release"}, timeout=60).raise_for_status()


def report_states(args, window, load, latency, age, per_arm, bridged, plain) -> None:
    rate = statistics.median(per_arm.values()) / window if per_arm else 0.0
    cpu_bridged = statistics.mean(bridged) * 100
    cpu_plain = statistics.mean(plain) * 100 if plain else float("nan")
    bridge = cpu_bridged - cpu_plain
    print(
        f"\n{args.arms} arms through one mosquitto, {window:.1f} s window, "
        f"load average {load:.1f} (2 cores)"
    )
    print(
        f"states at the lab page socket: {len(latency)}, {len(per_arm)} arms, "
        f"median {rate:.1f} Hz per arm (target 10)"
    )
    print(
        f"publish-to-lab latency: median {statistics.median(latency) * 1000:.1f} ms, "
        f"p99 {pct(latency, 99) * 1000:.1f} ms"
    )
    print(
        f"state age at the page: median {statistics.median(age) * 1000:.1f} ms, "
        f"p99 {pct(age, 99) * 1000:.1f} ms (includes the 100 ms tick)"
    )
    print(
        f"CPU per pendant: {cpu_bridged:.2f} % with the bridge, {cpu_plain:.2f} % without "
        f"(peer, {args.peers} pendants, same window): bridge {bridge:.2f} % of a core "
        f"(floor <= 2 %): {'ok' if bridge <= 2.0 else 'OVER'}"
    )


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--arms", type=int, default=30)
    ap.add_argument("--peers", type=int, default=5, help="pendants without a bridge (CPU peer)")
    ap.add_argument("--seconds", type=float, default=20.0)
    ap.add_argument("--rounds", type=int, default=10)
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="armpendant-lab-bench-"))
    arms = arm_names(args.arms)
    broker = start_broker(tmp / "broker", arms)
    t0 = time.time()
    pendants = start_pendants(tmp, broker, arms)
    peers = {}
    lab = None
    try:
        for i in range(args.peers):
            (tmp / f"peer{i}").mkdir()
            peers[i] = start_server(tmp / f"peer{i}", data=tmp / f"peer{i}" / "data", timeout=300)
        print(
            f"started {args.arms} bridged pendants and {args.peers} peers in "
            f"{time.time() - t0:.0f} s; load average {os.getloadavg()[0]:.1f}"
        )
        lab = start_lab_server(tmp, broker)
        httpx.get(lab.url + "/api/lab/arms", timeout=30).raise_for_status()
        ws_url = f"ws://127.0.0.1:{lab.port}/api/lab/ws"

        before = {a: cpu_seconds(p.proc.pid) for a, p in pendants.items()}
        before_peer = {i: cpu_seconds(p.proc.pid) for i, p in peers.items()}
        w0 = time.monotonic()
        latency, age, per_arm = asyncio.run(watch_states(ws_url, args.seconds))
        window = time.monotonic() - w0
        bridged = [(cpu_seconds(p.proc.pid) - before[a]) / window for a, p in pendants.items()]
        plain = [(cpu_seconds(p.proc.pid) - before_peer[i]) / window for i, p in peers.items()]
        load = os.getloadavg()[0]
        report_states(args, window, load, latency, age, per_arm, bridged, plain)

        stops: list[float] = []
        worst: list[float] = []
        for _ in range(args.rounds):
            got = asyncio.run(stop_all(ws_url, args.arms))
            stops += got
            worst.append(max(got))
            print(
                f"stop-all round: median {statistics.median(got) * 1000:.1f} ms, slowest "
                f"{max(got) * 1000:.1f} ms, load average {os.getloadavg()[0]:.1f}",
                flush=True,
            )
            reset_all(pendants)
    finally:
        if lab is not None:
            lab.stop()
        for p in [*pendants.values(), *peers.values()]:
            p.stop()
        broker.stop()

    print(
        f"stop-all, {args.rounds} rounds x {args.arms} arms: median "
        f"{statistics.median(stops) * 1000:.1f} ms, p99 {pct(stops, 99) * 1000:.1f} ms, "
        f"slowest arm per round p99 {pct(worst, 99) * 1000:.1f} ms (floor <= 200 ms): "
        f"{'ok' if pct(stops, 99) <= 0.2 else 'OVER'}"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
