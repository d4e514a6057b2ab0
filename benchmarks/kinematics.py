"""Kinematics benchmark: FK, Jacobian and IK of the shipped arm next to roboticstoolbox-python,
pinocchio and ikpy, measured in the same run (pure Python: the package has no compiled part).

Run: .venv/bin/python benchmarks/kinematics.py [--n 2000] [--seed 1] [--check-n 100000]

Targets: the TCP poses of random joint vectors drawn uniformly inside the limits from a seeded
generator (each independent, each reachable). Tasks: position, position + pitch, position +
approach (tool z axis), each from q_near = home (a fresh target) and from q_near = the
target's joints with joints 1-3 and 5 moved by U(-2, 2) degrees, the roll kept (a jog or line
step from the previous setpoint). Ours: every solution (robot.ik); a target counts as solved
when one comes back; a solution is wrong when its FK misses the target by more than 1e-6 mm
(or the pitch by 1e-9, the approach by 1e-8) or it leaves the limits. Peers get the same arm
(built from the same robot file and checked against our FK), the same targets, their defaults;
rtb's ik_LM gets the full 6-D pose for pitch and approach (one solution). Out of reach: points
beyond the reach in a box around the arm. Times are CPU time of the thread per call
(thread_time), medians and p99; the load average is printed (the machine is shared).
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

FLOORS = {  # issue 23 (CPU time, pure Python)
    "pitch_median_us": 20.0,
    "pitch_p99_us": 60.0,
    "approach_median_us": 40.0,
    "approach_p99_us": 150.0,
    "refuse_median_us": 10.0,
    "completeness": 0.999,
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
    (1,1,1,0,0,0); tasks (b) and (c): ik_LM on the full target pose (the targets are reachable
    poses, so matching the pose matches position + approach or pitch: a stricter task)."""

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

    def jacobian(self, q_deg):
        return self.robot.jacob0(np.radians(q_deg))

    def fk_batch(self, Q_deg):
        return self.robot.fkine(np.radians(Q_deg))

    def ik(self, T, task):
        mask = np.array([1, 1, 1, 0, 0, 0], dtype=float) if task == "a" else None
        sol = self.robot.ik_LM(T, mask=mask)
        return np.degrees(sol.q) if sol.success else None


class PinocchioPeer:
    """pinocchio: a revolute-z joint per DH row (placement: the previous row's fixed part and
    this row's theta offset), the TCP as an operational frame. FK: framesForwardKinematics
    then the frame's placement; Jacobian: computeFrameJacobian at the TCP, world-aligned."""

    name = "pinocchio"

    def __init__(self, robot):
        import pinocchio as pin

        self.pin = pin
        base, links, tool = chain_fixed(robot.chain)
        model = pin.Model()
        parent, prev = 0, base
        for i, ((a, alpha, d, off, sense), j) in enumerate(zip(links, robot.joints, strict=True)):
            M = prev @ dh_matrix(0.0, 0.0, 0.0, off)
            joint = pin.JointModelRZ() if sense > 0 else pin.JointModelRevoluteUnaligned(0, 0, -1)
            parent = model.addJoint(
                parent,
                joint,
                pin.SE3(M[:3, :3], M[:3, 3]),
                f"j{i + 1}",
                np.zeros(1) + 1e6,  # effort, velocity, limits (unused here)
                np.zeros(1) + 1e6,
                np.array([math.radians(j.min_deg)]),
                np.array([math.radians(j.max_deg)]),
            )
            prev = dh_matrix(a, alpha, d, 0.0)
        last = prev @ tool
        self.fid = model.addFrame(
            pin.Frame("tcp", parent, 0, pin.SE3(last[:3, :3], last[:3, 3]), pin.FrameType.OP_FRAME)
        )
        self.model, self.data = model, model.createData()

    def fk(self, q_deg):
        pin = self.pin
        pin.framesForwardKinematics(self.model, self.data, np.radians(q_deg))
        return self.data.oMf[self.fid].homogeneous

    def fk_rad(self, q_rad):
        self.pin.framesForwardKinematics(self.model, self.data, q_rad)
        return self.data.oMf[self.fid]

    def jacobian(self, q_deg):
        return self.jacobian_rad(np.radians(q_deg))

    def jacobian_rad(self, q_rad):
        pin = self.pin
        return pin.computeFrameJacobian(
            self.model, self.data, q_rad, self.fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        )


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
    peers = {}
    for cls, pkg in (
        (RTBPeer, "roboticstoolbox-python"),
        (PinocchioPeer, "pin"),
        (IKPyPeer, "ikpy"),
    ):
        try:
            peer = cls(robot)
            q = [10, 20, 30, 40, 50]
            ok = np.abs(peer.fk(q) - robot.fk(q)).max()
            if hasattr(peer, "jacobian"):
                ok = max(ok, np.abs(np.asarray(peer.jacobian(q)) - robot.jacobian(q)).max())
            if ok > 1e-6:
                print(f"# {cls.name}: model mismatch ({ok:.2e}), skipped")
                continue
            peers[cls.name] = peer
        except Exception as exc:
            print(f"# {pkg}: not available ({type(exc).__name__}: {exc}); its columns are n/a")
    return peers


# ---------------------------------------------------------------- runs

TASKS = ("position", "pitch", "approach")


def make_targets(robot, rng, n):
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    Q = rng.uniform(lo, hi, (n, 5))
    return [(robot.fk(q), q) for q in Q]


def task_kw(robot, T, q, task) -> dict:
    if task == "pitch":
        return {"pitch": robot.tool_pitch(q)}
    if task == "approach":
        return {"approach": T[:3, 2]}
    return {}


def wrong(robot, s, T, task) -> bool:
    Ts = robot.fk(s)
    bad = np.abs(Ts[:3, 3] - T[:3, 3]).max() > 1e-6 or not in_limits(robot, s, 1e-9)
    if task == "pitch":
        bad |= abs(Ts[2, 2] - T[2, 2]) > 1e-9
    if task == "approach":
        bad |= np.abs(Ts[:3, 2] - T[:3, 2]).max() > 1e-8
    return bool(bad)


def q_nears(robot, targets, rng, start):
    if start == "home":
        return [np.array(robot.home, float)] * len(targets)
    out = []
    for _T, q in targets:
        d = rng.uniform(-2.0, 2.0, 5)
        d[3] = 0.0  # the roll kept, as a jog holds it
        lo = np.array([j.min_deg for j in robot.joints])
        hi = np.array([j.max_deg for j in robot.joints])
        out.append(np.clip(q + d, lo, hi))
    return out


def our_ik(robot, targets, task, nears):
    timer, solved, bad = Timer(), 0, 0
    for (T, q), qn in zip(targets, nears, strict=True):
        kw = task_kw(robot, T, q, task)
        sols = timer.run(robot.ik, T[:3, 3], q_near=qn, **kw)
        solved += bool(sols)
        bad += sum(wrong(robot, s, T, task) for s in sols)
    return timer, solved / len(targets), bad


def peer_ik(peer, robot, targets, task):
    timer, solved = Timer(), 0
    for T, _q in targets:
        mode = "a" if task == "position" else "full"
        sol = timer.run(peer.ik, T, mode)
        if sol is not None and not wrong(robot, sol, T, "position"):
            solved += 1
    return timer, solved / len(targets)


def single_figures(robot, peers, rng, verdicts):
    qs = [q for q in rng.uniform(-60, 60, (200, 5))]
    ql = [q.tolist() for q in qs]
    it = iter(range(10**9))

    def cycle(xs):
        return lambda: xs[next(it) % len(xs)]

    pick, pickl = cycle(qs), cycle(ql)
    print("## single calls (best of 7, CPU)")
    fk = best_rate(lambda: robot.fk(pickl()), 2000)[1] * 1e6
    jac = best_rate(lambda: robot.jacobian(pickl()), 2000)[1] * 1e6
    print(f"ours            FK {fk:7.2f} us   Jacobian {jac:7.2f} us")
    pin = peers.get("pinocchio")
    for name, peer in peers.items():
        if not hasattr(peer, "jacobian"):
            continue
        pf = best_rate(lambda p=peer: p.fk(pick()), 2000)[1] * 1e6
        pj = best_rate(lambda p=peer: p.jacobian(pick()), 2000)[1] * 1e6
        print(
            f"{name:15s} FK {pf:7.2f} us   Jacobian {pj:7.2f} us   "
            f"ratio {ratio(pf, fk)} {ratio(pj, jac)}"
        )
        if peer is pin:
            verdicts.append(("FK no slower than pinocchio", fk <= pf, f"{fk:.2f} vs {pf:.2f} us"))
            verdicts.append(
                ("Jacobian no slower than pinocchio", jac <= pj, f"{jac:.2f} vs {pj:.2f} us")
            )
    Q = rng.uniform(-60, 60, (100_000, 5))
    _w, c = best_rate(lambda: robot.fk_batch(Q), 1, repeat=3)
    print(f"ours            batch FK {len(Q) / c / 1e6:6.2f} M poses/s (CPU)")
    if "roboticstoolbox" in peers:
        sub = Q[:2000]
        _w, pc = best_rate(lambda: peers["roboticstoolbox"].fk_batch(sub), 1, repeat=3)
        print(f"roboticstoolbox batch FK {len(sub) / pc / 1e6:6.2f} M poses/s (CPU)")


def ik_block(robot, peers, args, verdicts):
    rng = np.random.default_rng(args.seed)
    targets = make_targets(robot, rng, args.n)
    print(f"## IK on {args.n} seeded random reachable targets (seed {args.seed})")
    for task in TASKS:
        rows = {}
        for start in ("home", "jog"):
            nears = q_nears(robot, targets, np.random.default_rng(args.seed + 1), start)
            timer, rate, bad = our_ik(robot, targets, task, nears)
            med, p99 = timer.median()[1], timer.p99()[1]
            rows[start] = (med, p99, rate, bad)
            print(
                f"ours {task:9s} q_near {start:4s}: median {med:8.1f} us  p99 {p99:9.1f} us  "
                f"solved {100 * rate:6.2f} %  wrong {bad}"
            )
        for name, peer in peers.items():
            if not hasattr(peer, "ik"):
                continue
            sub = targets[: args.ikpy_n if name == "ikpy" else args.peer_n]
            pt, prate = peer_ik(peer, robot, sub, task)
            pm = pt.median()[1]
            print(
                f"{name:15s} {task:9s} on {len(sub)}: median {pm:8.1f} us  p99 "
                f"{pt.p99()[1]:9.1f} us  solved {100 * prate:6.2f} %   median ratio (peer/ours, "
                f"home) {ratio(pm, rows['home'][0])}"
            )
        if task in ("pitch", "approach"):
            for start, (med, p99, _r, _b) in rows.items():
                verdicts.append(
                    (
                        f"{task} median ({start})",
                        med <= FLOORS[f"{task}_median_us"],
                        f"{med:.1f} us",
                    )
                )
                verdicts.append(
                    (f"{task} p99 ({start})", p99 <= FLOORS[f"{task}_p99_us"], f"{p99:.1f} us")
                )
        for start, (_m, _p, rate, bad) in rows.items():
            verdicts.append(
                (
                    f"{task} completeness ({start})",
                    rate >= FLOORS["completeness"],
                    f"{100 * rate:.2f} %",
                )
            )
            verdicts.append((f"{task} wrong solutions ({start})", bad == 0, str(bad)))


def refusal_block(robot, args, verdicts):
    rng = np.random.default_rng(args.seed + 2)
    far = []
    while len(far) < args.far_n:
        P = rng.uniform(-900, 900, 3)
        if np.linalg.norm(P - [0, 0, 97.5]) > 450.0:
            far.append(P.tolist())
    timer = Timer()
    refused = 0
    for P in far:
        refused += not timer.run(robot.ik, P, pitch=0.0)
    med = timer.median()[1]
    print(
        f"## out of reach: {len(far)} points beyond 450 mm: median {med:.2f} us, refused {refused}"
    )
    verdicts.append(
        ("out-of-reach refusal median", med <= FLOORS["refuse_median_us"], f"{med:.2f} us")
    )


def check_block(robot, args, verdicts):
    """Wrong solutions on check-n targets per task (q_near home): the correctness count."""
    if not args.check_n:
        return
    rng = np.random.default_rng(args.seed + 3)
    targets = make_targets(robot, rng, args.check_n)
    for task in TASKS:
        n = args.check_n if task != "approach" else max(1, args.check_n // 10)
        _t, rate, bad = our_ik(robot, targets[:n], task, [np.array(robot.home, float)] * n)
        print(f"## {task}: {n} targets: wrong solutions {bad}, solved {100 * rate:.3f} %")
        verdicts.append((f"{task}: 0 wrong in {n}", bad == 0, str(bad)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--n", type=int, default=2000, help="random IK targets")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--peer-n", type=int, default=300, help="of those, given to rtb")
    ap.add_argument("--ikpy-n", type=int, default=50, help="of those, given to ikpy")
    ap.add_argument("--far-n", type=int, default=500, help="out-of-reach points")
    ap.add_argument(
        "--check-n", type=int, default=100_000, help="targets counted for wrong answers"
    )
    ap.add_argument("--no-peers", action="store_true")
    args = ap.parse_args(argv)
    robot = kinematics.default_robot()
    print(
        f"# armpendant kinematics benchmark: {robot.name}, seed {args.seed}, load average "
        f"{', '.join(f'{v:.1f}' for v in os.getloadavg())}, Python {sys.version.split()[0]}"
    )
    peers = {} if args.no_peers else load_peers(robot)
    verdicts: list[tuple[str, bool, str]] = []
    single_figures(robot, peers, np.random.default_rng(args.seed), verdicts)
    ik_block(robot, peers, args, verdicts)
    refusal_block(robot, args, verdicts)
    check_block(robot, args, verdicts)
    print("## floors")
    for what, ok, fig in verdicts:
        print(f"{'PASS' if ok else 'FAIL'}  {what}: {fig}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
