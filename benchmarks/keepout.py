"""Keep-out check cost per pose (issue 13 item 3: at most 50 us, so 50 Hz jogging and planning
every 2 mm keep their speed): ``KeepOut.hits`` (the product's check, with the per-frame
bounding-sphere reject), next to the plain ``hits`` without the reject, the FK of all frames it
starts from and a single TCP FK, measured in the same run on the same poses.

Then what it adds where motion is decided, against the same work without it in the same run:
a straight-line plan (an IK per 2 mm sample) and a joint jog tick (``motion.jog_increment``).

Run: .venv/bin/python benchmarks/keepout.py [--n 2000] [--seeds 1 2 3]
CPU time of the thread per call; the load average is printed (the machine is shared).
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from kinematics import keepout as k
from kinematics.fk import frames
from kinematics.model import read_robot_file
from kinematics.robot import DEFAULT_ROBOT_FILE, RobotModel

FLOOR_US = 50.0


def per_call_us(fn, poses) -> float:
    samples = []
    for q in poses:
        t = time.thread_time_ns()
        fn(q)
        samples.append((time.thread_time_ns() - t) / 1000)
    return statistics.median(samples)


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    args = ap.parse_args()
    robot = read_robot_file(DEFAULT_ROBOT_FILE, factory=RobotModel)
    parts = k.arm_capsules(robot.chain)
    lims = np.array([(j.min_deg, j.max_deg) for j in robot.joints])
    zone_sets = {
        "table": k.Zones(),
        "table + 2 boxes": k.Zones(
            boxes=(
                k.Box("fixture", (150, -50, 0), (250, 50, 60)),
                k.Box("wall", (-300, 200, 0), (300, 220, 400)),
            )
        ),
    }
    print(f"load average {os.getloadavg()[0]:.2f}; {len(parts)} parts; floor {FLOOR_US} us")
    ok = True
    for seed in args.seeds:
        poses = np.random.default_rng(seed).uniform(lims[:, 0], lims[:, 1], (args.n, 5)).tolist()
        fk_all = per_call_us(lambda q: frames(robot.chain, q), poses)
        fk_tcp = per_call_us(robot.position, poses)
        for name, zones in zone_sets.items():
            check = k.KeepOut(robot.chain, zones, parts)
            us = per_call_us(check.hits, poses)
            ref = per_call_us(lambda q, z=zones: k.hits(robot.chain, parts, z, q), poses)
            ok &= us <= FLOOR_US
            print(
                f"seed {seed} {name:16s} keep-out {us:6.1f} us median | without the reject "
                f"{ref:5.1f} us | all frames "
                f"{fk_all:5.1f} us (x{us / fk_all:.1f}) | TCP FK {fk_tcp:5.1f} us "
                f"(x{us / fk_tcp:.1f}) | {'ok' if us <= FLOOR_US else 'OVER the floor'}"
            )
    motion_costs(robot, zone_sets["table + 2 boxes"])
    return 0 if ok else 1


def best_cpu_s(fn, repeat: int = 3) -> float:
    best = math.inf
    for _ in range(repeat):
        t = time.thread_time_ns()
        fn()
        best = min(best, (time.thread_time_ns() - t) / 1e9)
    return best


def motion_costs(robot, zones) -> None:
    """A 100 mm straight line (down from home, clear of the zones) planned with and without
    the zones, and a jog tick."""
    from app.server import motion
    from app.server.zones import Guard

    guard = Guard(robot, zones)
    q0 = np.zeros(5)
    p1 = robot.position(q0) + np.array([0.0, 0.0, -100.0])
    vmax, amax = motion.joint_caps(robot, 100)

    def line(g):
        steps = motion.linear_plan_steps(
            robot, q0, p1, None, vmax, amax, v_lin=250, a_lin=1000, guard=g
        )
        return motion.run_plan(steps)

    n = len(line(None).s) - 1
    bare, guarded = best_cpu_s(lambda: line(None)), best_cpu_s(lambda: line(guard))
    print(
        f"line of {n} samples (2 mm): {bare * 1e3 / n:.2f} ms a sample without the zones, "
        f"{guarded * 1e3 / n:.2f} ms with them ({(guarded - bare) / bare * 100:+.0f} %)"
    )
    spec, caps = motion.JogSpec("joint", 2, -1), motion.JogCaps()
    poses = np.random.default_rng(9).uniform(-20, 20, (500, 5))

    def tick(q, g=None):
        nxt, _ = motion.jog_increment(robot, q, spec, 0.02, 100, caps)
        return g.reason(q, nxt) if g is not None else None

    bare = per_call_us(tick, poses)
    guarded = per_call_us(lambda q: tick(q, guard), poses)
    print(
        f"joint jog tick: {bare:.1f} us without the zones, {guarded:.1f} us with them "
        f"(of a 20 ms tick at 50 Hz)"
    )


if __name__ == "__main__":
    sys.exit(main())
