"""Kinematics benchmark: FK and IK of the shipped arm next to roboticstoolbox-python and ikpy.

Run: .venv/bin/python benchmarks/kinematics.py [--n 1000] [--ikpy-n 200] [--seed 1]

Targets: the TCP poses of N random joint vectors drawn uniformly inside the joint limits
(fixed seed), so every target is reachable. Tasks: (a) position, (b) position + approach
(tool z axis), (c) position + pitch. Our success: a solution inside the limits with position
error <= 1e-6 mm (and approach / pitch matched). Peers are given the same arm (built from the
same robot file), the same targets and their own default settings; their success: their solver
returns joints inside the limits with position error <= 1e-3 mm (approach within 1e-3).
Per-call times are wall clock (perf_counter) and, in brackets, the thread's CPU time: on a
shared machine the wall figure includes time the process was not running. Floors are judged
on the CPU figure; the load average is printed.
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

# this file is named like the package: put the repository first, drop benchmarks/
sys.path = [str(Path(__file__).resolve().parents[1])] + [
    p for p in sys.path if Path(p or ".").resolve() != Path(__file__).resolve().parent
]

import kinematics  # noqa: E402
from kinematics.chain import Chain  # noqa: E402

FLOORS = {
    "success_pct": 99.9,
    "pos_err_mm": 1e-6,
    "ik_a_median_us": 10.0,
    "ik_b_median_us": 50.0,
    "ik_b_p99_us": 500.0,
    "fk_us": 5.0,
    "fk_batch_per_s": 4e6,
}


# ---------------------------------------------------------------- helpers


def dh_matrix(a, alpha, d, theta):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
         [0, sa, ca, d], [0, 0, 0, 1.0]]
    )  # fmt: skip


def chain_fixed(chain: Chain):
    """(base 4x4, per-link (a, alpha, d, offset, sense), tool 4x4) of the folded chain."""
    b = chain.base
    base = np.eye(4)
    base[:3, :3] = np.array(b[:9]).reshape(3, 3)
    base[:3, 3] = b[9:12]
    links = [
        (lk.a, math.atan2(lk.sa, lk.ca), lk.d, lk.offset, 1 if lk.scale > 0 else -1)
        for lk in chain.links
    ]
    t = chain.tool
    tool = dh_matrix(t.a, math.atan2(t.sa, t.ca), t.d, t.offset)
    return base, links, tool


class Timer:
    def __init__(self):
        self.wall: list[float] = []
        self.cpu: list[float] = []

    def run(self, fn, *args, **kw):
        c0, w0 = time.thread_time_ns(), time.perf_counter_ns()
        out = fn(*args, **kw)
        w1, c1 = time.perf_counter_ns(), time.thread_time_ns()
        self.wall.append((w1 - w0) / 1e3)
        self.cpu.append((c1 - c0) / 1e3)
        return out

    def median(self):
        return statistics.median(self.wall), statistics.median(self.cpu)

    def p99(self):
        return float(np.percentile(self.wall, 99)), float(np.percentile(self.cpu, 99))


def best_rate(fn, n_calls: int, repeat: int = 7):
    """Seconds per call: min over repeats (wall, cpu)."""
    bw = bc = math.inf
    for _ in range(repeat):
        c0, w0 = time.thread_time(), time.perf_counter()
        for _ in range(n_calls):
            fn()
        w1, c1 = time.perf_counter(), time.thread_time()
        bw, bc = min(bw, (w1 - w0) / n_calls), min(bc, (c1 - c0) / n_calls)
    return bw, bc


def fmt_us(w, c):
    return f"{w:9.1f} us [cpu {c:8.1f}]"


def ratio(peer, ours):
    return f"{peer / ours:8.1f}x" if ours > 0 and math.isfinite(peer) else "     n/a"


def in_limits(robot, q, tol=1e-6):
    return all(
        j.min_deg - tol <= v <= j.max_deg + tol for j, v in zip(robot.joints, q, strict=True)
    )


# ---------------------------------------------------------------- peers


class RTBPeer:
    """roboticstoolbox-python: the arm as an ETS robot (its C++ IK works on the ETS; a DHRobot
    built from the same table loses the joint offsets in ik_LM). Task (a): ik_LM with mask
    (1,1,1,0,0,0); task (b): ik_LM on the full target pose (the targets are reachable poses,
    so matching the pose matches position + approach)."""

    name = "roboticstoolbox"

    def __init__(self, robot):
        import roboticstoolbox as rtb
        from roboticstoolbox import ET
        from spatialmath import SE3

        base, links, tool = chain_fixed(robot.chain)
        e = ET.SE3(SE3(base, check=False))
        for (a, alpha, d, off, sense), j in zip(links, robot.joints, strict=True):
            if off:
                e = e * ET.Rz(off)
            qlim = [math.radians(j.min_deg), math.radians(j.max_deg)]
            e = e * ET.Rz(flip=sense < 0, qlim=qlim)
            if d:
                e = e * ET.tz(d)
            if a:
                e = e * ET.tx(a)
            if alpha:
                e = e * ET.Rx(alpha)
        self.robot = rtb.Robot(e * ET.SE3(SE3(tool, check=False)))

    def fk(self, q_deg):
        return self.robot.fkine(np.radians(q_deg)).A

    def fk_batch(self, Q_deg):
        return self.robot.fkine(np.radians(Q_deg))

    def ik(self, T, task):
        mask = np.array([1, 1, 1, 0, 0, 0], dtype=float) if task == "a" else None
        sol = self.robot.ik_LM(T, mask=mask)
        return np.degrees(sol.q) if sol.success else None


class IKPyPeer:
    name = "ikpy"

    def __init__(self, robot):
        import warnings

        from ikpy.chain import Chain as IKChain
        from ikpy.link import OriginLink, URDFLink

        warnings.filterwarnings("ignore")
        base, links, tool = chain_fixed(robot.chain)
        prev = base
        ik_links = [OriginLink()]
        for i, ((a, alpha, d, off, sense), j) in enumerate(zip(links, robot.joints, strict=True)):
            origin = prev @ dh_matrix(0.0, 0.0, 0.0, off)
            ik_links.append(
                URDFLink(
                    name=f"j{i + 1}",
                    origin_translation=origin[:3, 3],
                    origin_orientation=np.radians(kinematics.rotation_to_ypr(origin)[::-1]),
                    rotation=np.array([0.0, 0.0, float(sense)]),
                    bounds=(math.radians(j.min_deg), math.radians(j.max_deg)),
                )
            )
            prev = dh_matrix(a, alpha, d, 0.0)
        last = prev @ tool
        ik_links.append(
            URDFLink(
                name="tcp",
                origin_translation=last[:3, 3],
                origin_orientation=np.radians(kinematics.rotation_to_ypr(last)[::-1]),
                joint_type="fixed",
            )
        )
        mask = [False] + [True] * 5 + [False]
        self.chain = IKChain(ik_links, active_links_mask=mask)

    def _full(self, q_deg):
        return np.concatenate([[0.0], np.radians(q_deg), [0.0]])

    def fk(self, q_deg):
        return self.chain.forward_kinematics(self._full(q_deg))

    def ik(self, T, task):
        kw = {} if task == "a" else {"target_orientation": T[:3, 2], "orientation_mode": "Z"}
        q = self.chain.inverse_kinematics(T[:3, 3], initial_position=self._full(np.zeros(5)), **kw)
        return np.degrees(q[1:6])


def load_peers(robot):
    peers = []
    for cls, pkg in ((RTBPeer, "roboticstoolbox-python"), (IKPyPeer, "ikpy")):
        try:
            peer = cls(robot)
            ok = np.abs(peer.fk([10, 20, 30, 40, 50]) - robot.fk([10, 20, 30, 40, 50])).max()
            if ok > 1e-6:
                print(f"# {cls.name}: model mismatch ({ok:.2e} mm), skipped")
                continue
            peers.append(peer)
        except Exception as exc:
            print(f"# {pkg}: not available ({type(exc).__name__}: {exc}); its columns are n/a")
    return peers


# ---------------------------------------------------------------- runs


def our_ik(robot, targets, task):
    timer, errs, ok = Timer(), [], 0
    for T, q in targets:
        kw = {}
        if task == "b":
            kw["approach"] = T[:3, 2]
        elif task == "c":
            kw["pitch"] = robot.tool_pitch(q)
        sols = timer.run(robot.ik, T[:3, 3], **kw)
        good = bool(sols)
        worst = 0.0
        for s in sols:
            Ts = robot.fk(s)
            worst = max(worst, float(np.abs(Ts[:3, 3] - T[:3, 3]).max()))
            good &= in_limits(robot, s)
            if task == "b":
                good &= float(np.abs(Ts[:3, 2] - T[:3, 2]).max()) <= 1e-9
            if task == "c":
                good &= abs(Ts[2, 2] - T[2, 2]) <= 1e-9
        good &= worst <= FLOORS["pos_err_mm"]
        ok += good
        if sols:
            errs.append(worst)
    return timer, ok, errs


def peer_ik(peer, robot, targets, task):
    timer, errs, ok = Timer(), [], 0
    for T, _q in targets:
        q = timer.run(peer.ik, T, task)
        if q is None:
            continue
        Ts = robot.fk(q)
        err = float(np.abs(Ts[:3, 3] - T[:3, 3]).max())
        good = in_limits(robot, q) and err <= 1e-3
        if task == "b":
            good &= float(np.abs(Ts[:3, 2] - T[:3, 2]).max()) <= 1e-3
        ok += good
        errs.append(err)
    return timer, ok, errs


def complete_line(robot, targets, fast_median) -> None:
    """(b) with complete=True (every solution, kinematics.ik_approach's sweep) next to the
    fast path on the same targets: time, solutions per target, targets where the fast path
    returned fewer."""
    timer, n_fast, n_all, fewer = Timer(), 0, 0, 0
    for T, _q in targets:
        fast = robot.ik(T[:3, 3], approach=T[:3, 2])
        sols = timer.run(robot._ik.solutions, T[:3, 3], approach=T[:3, 2], complete=True)
        n_fast, n_all = n_fast + len(fast), n_all + len(sols)
        fewer += len(fast) < len(sols)
    med = timer.median()
    n = len(targets)
    print(
        f"    complete=True      median {fmt_us(*med)} p99 {fmt_us(*timer.p99())} on {n}: "
        f"{n_all / n:.2f} solutions per target (fast path {n_fast / n:.2f}), the fast path "
        f"returned fewer on {100.0 * fewer / n:.1f} %; time ratio complete/fast "
        f"{ratio(med[0], fast_median[0]).strip()}"
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="IK targets (default 1000)")
    ap.add_argument("--ikpy-n", type=int, default=200, help="targets given to ikpy (slow)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--complete-n", type=int, default=200, help="targets for (b) complete=True")
    args = ap.parse_args(argv)

    robot = kinematics.default_robot()
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    rng = np.random.default_rng(args.seed)
    Q = rng.uniform(lo, hi, size=(args.n, 5))
    targets = [(robot.fk(q), q) for q in Q]
    print(
        f"# armpendant kinematics benchmark: {robot.name}, {args.n} random in-limit targets, "
        f"seed {args.seed}, load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus"
    )
    peers = load_peers(robot)
    verdicts = []

    # single FK
    q = [10.0, 20.0, 30.0, 40.0, 50.0]
    w, c = best_rate(lambda: robot.fk(q), 20000)
    fk_us = (w * 1e6, c * 1e6)
    line = f"fk single (4x4 ndarray)      ours {fmt_us(*fk_us)}"
    for p in peers:
        pw, _pc = best_rate(lambda p=p: p.fk(q), 2000 if p.name != "ikpy" else 200, repeat=3)
        line += f" | {p.name} {pw * 1e6:8.1f} us ({ratio(pw * 1e6, fk_us[0]).strip()})"
    print(line)
    verdicts.append(("fk single <= 5 us", fk_us[1] <= FLOORS["fk_us"]))

    # batch FK
    QB = rng.uniform(lo, hi, size=(1_000_000, 5))
    robot.fk_batch(QB[:1000])
    w, c = best_rate(lambda: robot.fk_batch(QB), 1, repeat=5)
    rate_w, rate_c = len(QB) / w, len(QB) / c
    line = f"fk batch (N x 4 x 4)         ours {rate_w / 1e6:7.2f} M/s [cpu {rate_c / 1e6:6.2f}]"
    for p in peers:
        if p.name == "roboticstoolbox":
            pw, _ = best_rate(lambda p=p: p.fk_batch(QB[:10000]), 1, repeat=3)
            prate = 10000 / pw
        else:
            pw, _ = best_rate(lambda p=p: [p.fk(x) for x in QB[:200]], 1, repeat=2)
            prate = 200 / pw
        line += f" | {p.name} {prate / 1e6:7.4f} M/s (ours {rate_w / prate:,.0f}x)"
    print(line)
    verdicts.append(("fk batch >= 4 M/s", rate_c >= FLOORS["fk_batch_per_s"]))

    # IK
    names = {"a": "position", "b": "position+approach", "c": "position+pitch"}
    for task in "abc":
        timer, ok, errs = our_ik(robot, targets, task)
        med, p99 = timer.median(), timer.p99()
        pct = 100.0 * ok / len(targets)
        print(
            f"ik ({task}) {names[task]:<18}   ours median {fmt_us(*med)} p99 {fmt_us(*p99)} "
            f"success {pct:6.2f}% max err {max(errs):.1e} mm"
        )
        for p in peers:
            if task == "c":
                print(f"    {p.name:<16} n/a (no position+pitch task)")
                continue
            sub = targets if p.name != "ikpy" else targets[: args.ikpy_n]
            pt, pok, perrs = peer_ik(p, robot, sub, task)
            pmed = pt.median()
            print(
                f"    {p.name:<16} median {fmt_us(*pmed)} p99 {fmt_us(*pt.p99())} "
                f"success {100.0 * pok / len(sub):6.2f}% on {len(sub)}; "
                f"median time ratio peer/ours {ratio(pmed[0], med[0]).strip()}"
                + (f", median err {statistics.median(perrs):.1e} mm" if perrs else "")
            )
        if task == "b":
            complete_line(robot, targets[: args.complete_n], med)
        verdicts.append((f"ik ({task}) success >= 99.9 %", pct >= FLOORS["success_pct"]))
        verdicts.append((f"ik ({task}) position error <= 1e-6 mm", max(errs) <= 1e-6))
        if task == "a":
            verdicts.append(("ik (a) median <= 10 us", med[1] <= FLOORS["ik_a_median_us"]))
        if task == "b":
            verdicts.append(("ik (b) median <= 50 us", med[1] <= FLOORS["ik_b_median_us"]))
            verdicts.append(("ik (b) p99 <= 500 us", p99[1] <= FLOORS["ik_b_p99_us"]))

    print("floors: " + "; ".join(f"{n}: {'PASS' if v else 'FAIL'}" for n, v in verdicts))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
