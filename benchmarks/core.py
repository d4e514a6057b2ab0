"""Safety core figures: events per second and the cost of one event (issue 22).

    .venv/bin/python benchmarks/core.py [--cycles 300]

Drives the pure core (no I/O, time passed in) through a representative cycle of events:
take control, connect, confirm, a hold-to-jog (heartbeats and 50 Hz ticks), its stop and the
halt's ack, status reports, a planned move ticked to its end, a stop, a trim and its answer,
refusals (another client, a move while latched), an E-stop, reset and confirm again. Each
event is timed alone (``perf_counter_ns`` around the one call); printed are the events per
second over the whole run, the median and p99 of one event, per kind, next to the peer
measured in the same run: an empty method call timed the same way (the timer's own cost is
in both). Two robots: the toy one of the core's tests (the core's own cost) and the robot
file's (the jog increment and the limit check the server really uses). The floor: the median
event <= 20 us; the script exits 1 below it.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from collections import defaultdict
from functools import partial
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from app.server import motion
from app.server.safety_core import Config, Kind, SafetyCore
from kinematics import default_robot
from tests.support.safety_core import LinePath, Spec, jog_step, limits

FLOOR_US = 20.0
ANGLES = (0.0, 10.0, 20.0, 0.0, 5.0, 45.0)


def toy_core() -> tuple[SafetyCore, object]:
    core = SafetyCore(Config(), q=np.zeros(5), gripper=45.0, jog_step=jog_step, limits=limits)
    return core, Spec(0, 1)


def robot_core() -> tuple[SafetyCore, object]:
    robot, caps = default_robot(), motion.JogCaps()

    def step(q, spec, dt, pct, ramp):
        return motion.jog_increment(robot, q, spec, dt, pct, caps, ramp)

    core = SafetyCore(
        Config(),
        q=np.zeros(5),
        gripper=45.0,
        jog_step=step,
        limits=partial(motion.limit_violations, robot),
    )
    return core, motion.JogSpec("joint", 1, 1)


def cycle(core: SafetyCore, spec, t0: float):
    """The events of one cycle, as (kind, call) pairs; ``t`` advances as the server's would."""
    t = [t0]

    def at(dt: float = 0.02) -> float:
        t[0] += dt
        return t[0]

    yield "control", lambda: core.control("a")
    yield "link up", lambda: core.link_up(at(), arm_state="Idle", angles=ANGLES,
                                          saved=(np.zeros(5), 45.0))  # fmt: skip
    yield "confirm", lambda: core.confirm_begin((180.0,))
    yield "confirm", lambda: core.confirm_done(at())
    yield "jog start", lambda: core.jog_start(at(), t[0], spec, "a")
    for _ in range(25):
        yield "heartbeat", lambda: core.heartbeat(at(0.0), t[0], "a")
        yield "tick", lambda: core.tick(at())
    yield "jog stop", lambda: core.jog_stop()
    yield "halt ack", lambda: core.halt_done()
    for i in range(10):
        yield "status", lambda i=i: core.status(at(), "Idle", ANGLES)
    path = LinePath(np.zeros(5), np.array([10.0, -5.0, 3.0, 0.0, 2.0]), 0.4)
    yield "move", lambda: core.begin(at(), path, kind=Kind.MOVE, client_id="a")
    for _ in range(25):
        yield "tick", lambda: core.tick(at())
    yield "refused", lambda: core.check_motion(client_id="b")
    yield "stop", lambda: core.stop()
    yield "halt ack", lambda: core.halt_done()
    yield "setting", lambda: core.setting("$T 2 10", client_id="a")
    yield "setting", lambda: core.setting_done()
    yield "estop", lambda: core.estop(at(), "bench")
    yield "refused", lambda: core.begin(at(), path, kind=Kind.MOVE, client_id="a")
    yield "reset", lambda: core.reset_begin()
    yield "reset", lambda: core.reset_done(at())
    yield "link down", lambda: core.link_down("bench")


def measure(make, cycles: int) -> tuple[dict[str, list[int]], float, int]:
    per: dict[str, list[int]] = defaultdict(list)
    clock = time.perf_counter_ns
    total_ns, n = 0, 0
    for c in range(cycles):
        core, spec = make()
        for kind, call in cycle(core, spec, c * 100.0):
            a = clock()
            call()
            b = clock()
            per[kind].append(b - a)
            total_ns += b - a
            n += 1
    return per, total_ns / 1e9, n


class _Peer:
    def nothing(self) -> None:
        return None


def peer(n: int) -> list[int]:
    obj, clock, out = _Peer(), time.perf_counter_ns, []
    for _ in range(n):
        a = clock()
        obj.nothing()
        b = clock()
        out.append(b - a)
    return out


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--cycles", type=int, default=300)
    args = ap.parse_args()
    ok = True
    empty = statistics.median(peer(20_000)) / 1000
    print(f"peer: an empty method call, timed the same way: median {empty:.2f} us")
    for name, make in (("toy robot", toy_core), ("robot file", robot_core)):
        per, seconds, n = measure(make, args.cycles)
        every = sorted(v for vs in per.values() for v in vs)
        med = statistics.median(every) / 1000
        p99 = every[int(0.99 * (len(every) - 1))] / 1000
        print(
            f"\ncore, {name}: {n} events in {seconds * 1000:.0f} ms of step time: "
            f"{n / seconds:,.0f} events/s; one event median {med:.1f} us, p99 {p99:.1f} us "
            f"({med / empty:.0f} x the empty call); floor {FLOOR_US:g} us: "
            f"{'met' if med <= FLOOR_US else 'MISSED'}"
        )
        for kind, vs in sorted(per.items(), key=lambda kv: -statistics.median(kv[1])):
            print(f"  {kind:10s} {len(vs):6d} x  median {statistics.median(vs) / 1000:6.1f} us")
        ok = ok and med <= FLOOR_US
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
