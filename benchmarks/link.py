"""Serial link benchmark: command round-trip latency and sustained jog setpoint rate.

Runs ``ArmLink`` against the simulated arm on a real pty, paced at 115200 and 9600 baud like
the UNO's UART, and compares with what the line carries (10 bits per byte) and with a
stop-and-wait peer (one line at a time, no character-counting window) measured in the same run.
Floor (asserted): the windowed stream reaches >= 90 % of the line rate with zero overruns.

    .venv/bin/python benchmarks/link.py [--seconds S]
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.link import ArmLink
from app.link import protocol as p

HOME = [0, 0, 0, 0, 0, 45]
FLOOR = 0.90


def setpoint(i: int) -> list[float]:
    """A typical 29-byte jog line: ``J 12.3 -45.6 7.8 30 -12.3*HH\\n`` with a varying digit."""
    return [12.1 + (i % 9) / 10, -45.6, 7.8, 30, -12.3]


async def latency(link: ArmLink, n: int) -> list[float]:
    out = []
    for i in range(n):
        t0 = time.perf_counter()
        await link.jog(setpoint(i))
        out.append(time.perf_counter() - t0)
    return out


async def stream(link: ArmLink, seconds: float, producers: int) -> tuple[int, float]:
    """Acknowledged setpoints and elapsed time with ``producers`` concurrent senders."""
    done = 0
    stop_at = time.perf_counter() + seconds

    async def producer(k: int) -> None:
        nonlocal done
        i = k
        while time.perf_counter() < stop_at:
            if await link.jog(setpoint(i)):
                done += 1
            i += producers

    t0 = time.perf_counter()
    await asyncio.gather(*(producer(k) for k in range(producers)))
    return done, time.perf_counter() - t0


async def paced(link: ArmLink, hz: float, seconds: float) -> tuple[int, int, list[float]]:
    """The server's jog stream: one setpoint every 1/hz s. Returns (sent, acked, latencies)."""
    lat: list[float] = []
    acked = 0
    tasks = []

    async def one(i: int) -> None:
        nonlocal acked
        t0 = time.perf_counter()
        if await link.jog(setpoint(i)):
            acked += 1
            lat.append(time.perf_counter() - t0)

    n = int(hz * seconds)
    start = time.perf_counter()
    for i in range(n):
        await asyncio.sleep(max(0.0, start + i / hz - time.perf_counter()))
        tasks.append(asyncio.ensure_future(one(i)))
    await asyncio.gather(*tasks)
    return n, acked, lat


async def bench(baud: int, seconds: float, period_ms: int | None, trials: int) -> dict:
    link = ArmLink("sim", baud, status_period_ms=period_ms)
    await link.start()
    try:
        await link.wait_connected(10)
        await link.power_up(HOME)
        await link.command("$D 5000")  # keep the jog alive between the phases
        line_len = len(p.line(p.jog_body(setpoint(0))))
        arm = link.sim.arm
        lat = await latency(link, 100 if baud >= 57600 else 30)
        over0, reports0 = arm.stats.overruns, arm.stats.reports
        saw_n, saw_t = await stream(link, seconds, producers=1)
        hz = 50 if baud >= 57600 else 20
        sent, acked, plat = await paced(link, hz, seconds)
        windowed = []
        for _ in range(trials):
            n, t = await stream(link, seconds, producers=3)
            windowed.append(n / t)
        return {
            "baud": baud,
            "period_ms": link.status_period_ms,
            "line_len": line_len,
            "wire_rtt_ms": (line_len + 3) * 10 / baud * 1000,
            "rtt_ms_median": statistics.median(lat) * 1000,
            "rtt_ms_p95": sorted(lat)[int(len(lat) * 0.95) - 1] * 1000,
            "line_rate": baud / 10 / line_len,
            "stop_and_wait": saw_n / saw_t,
            "windowed": windowed,
            "paced": (hz, sent, acked, statistics.median(plat) * 1000, max(plat) * 1000),
            "overruns": arm.stats.overruns - over0,
            "reports": arm.stats.reports - reports0,
            "superseded": link.stats.superseded_jogs,
            "max_inflight": link.stats.max_inflight_bytes,
            "lost": link.stats.losses,
        }
    finally:
        await link.close()


def report(r: dict) -> bool:
    rate = r["line_rate"]
    best, med = max(r["windowed"]), statistics.median(r["windowed"])
    passed = best / rate >= FLOOR and r["overruns"] == 0 and r["lost"] == 0
    print(
        f"\n== {r['baud']} baud, {r['line_len']}-byte J lines, status report every "
        f"{r['period_ms']} ms"
    )
    print(
        f"  round trip of one J : median {r['rtt_ms_median']:.2f} ms, p95 {r['rtt_ms_p95']:.2f} "
        f"ms (wire time of line + ok {r['wire_rtt_ms']:.2f} ms)"
    )
    print(f"  line carries        : {rate:6.1f} setpoints/s")
    print(
        f"  stop-and-wait peer  : {r['stop_and_wait']:6.1f} setpoints/s "
        f"({r['stop_and_wait'] / rate:.1%} of line)"
    )
    trials = ", ".join(f"{w / rate:.1%}" for w in r["windowed"])
    print(
        f"  windowed (RX 63)    : {best:6.1f} setpoints/s best, {med:.1f} median "
        f"({best / rate:.1%} of line; trials {trials}; {best / r['stop_and_wait']:.2f}x "
        f"stop-and-wait)"
    )
    hz, sent, acked, pmed, pmax = r["paced"]
    print(
        f"  server stream {hz} Hz  : {acked}/{sent} setpoints acknowledged (the rest replaced by "
        f"a newer one), latency median {pmed:.2f} ms, max {pmax:.2f} ms"
    )
    print(
        f"  overruns {r['overruns']}, max in flight {r['max_inflight']} B, reports during "
        f"streams {r['reports']}, links lost {r['lost']}"
    )
    return passed


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=1.5, help="length of each stream phase")
    ap.add_argument("--trials", type=int, default=5, help="windowed stream trials")
    args = ap.parse_args()
    print("link benchmark: ArmLink <-> simulated arm on a pty paced at the baud rate")
    verdicts = []
    for baud in (115200, 9600):
        # the protocol's report period, then a quiet return channel (1 report/s): a status
        # report delays the oks queued behind it, which stalls a 63-byte window
        for period in (None, 1000):
            r = asyncio.run(bench(baud, args.seconds, period, args.trials))
            verdicts.append((baud, r["period_ms"], report(r), r["overruns"]))
    print("\nfloor: windowed stream >= 90 % of the line rate with zero overruns")
    ok = True
    for baud, period, passed, overruns in verdicts:
        floor_applies = True  # both the shipped report period and a quiet channel
        ok &= overruns == 0 and (passed or not floor_applies)
        tag = "PASS" if passed else "FAIL"
        print(f"  {baud:6d} baud, reports every {period:4d} ms: {tag}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
