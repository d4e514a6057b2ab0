"""Kinematics benchmark: FK, Jacobian and IK of the shipped arm next to roboticstoolbox-python,
pinocchio and ikpy, measured in the same run.

Run: .venv/bin/python benchmarks/kinematics.py [--n 1000] [--seeds 1 2 3] [--ikpy-n 100]

Targets, per seed: the TCP poses of N random joint vectors drawn uniformly inside the joint
limits (so every target is reachable) plus the slowest targets seen in issue 14. Tasks: (a)
position, (b) position + approach (tool z axis), (c) position + pitch; (b) and (c) in the
complete mode (every solution, q_near = home) and in the nearest-solution mode (one solution,
nearest=True, as the server's motion.ik_near needs) from q_near = home and from q_near = the
target's joints moved by U(-10, 10) degrees per joint: the floors judge the nearest mode
(rtb's ik_LM also returns one solution). Out-of-reach targets
(uniform in a box around the arm, those with no position solution); a cartesian jog (IK from
the previous setpoint, 2 mm steps along straight lines, pitch held). Our success: every
returned solution inside the limits with position error <= 1e-6 mm (approach / pitch matched).
Peers get the same arm (built from the same robot file and checked against our FK), the same
targets and their default settings; rtb's ik_LM gets the full 6-D pose for (b) and (c).
Times are CPU time of the thread (thread_time) per call, the load average is printed: the
machine is shared, and wall time would include time the process was not running.
Our figures come twice where the compiled part is built (kinematics/_native.c): "C" the
default path, "py" the same model with native=False (the pure-Python fallback); single FK,
Jacobian, batch FK, the nearest mode and the jog are judged for both, labelled.
"""

from __future__ import annotations

import argparse
import dataclasses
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

FLOORS = {  # issue 14 (CPU time)
    "pos_err_mm": 1e-6,
    "ik_b_median_us": 50.0,
    "ik_b_p99_us": 500.0,
    "ik_c_median_us": 100.0,
    "ik_c_p99_us": 1000.0,
    "ik_c_rtb_ratio": 1.5,
    "refuse_median_us": 1000.0,
    "nearest_median_us": 10000.0,
    "fk_us": 2.0,
    "jacobian_us": 3.0,
    "fk_batch_per_s": 6e6,
    "jog_median_us": 200.0,
}
# the slowest targets of issue 14: (position, pitch or None)
SLOW_TARGETS = [((-17.45, 34.55, 452.13), 68.5), ((-248.9, -37.9, 210.1), None)]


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


def make_targets(robot, rng, n):
    """(T, q, pitch) of n random in-limit joint vectors, then the slow targets of issue 14
    (their pose from our solution: the peers need a full pose)."""
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    out = []
    for q in rng.uniform(lo, hi, size=(n, 5)):
        T = robot.fk(q)
        out.append((T, q, robot.tool_pitch(q)))
    slow = []
    for P, pitch in SLOW_TARGETS:
        sols = robot.ik(P, pitch=pitch) if pitch is not None else robot.ik(P)
        q = sols[0]
        slow.append((robot.fk(q), q, robot.tool_pitch(q) if pitch is None else pitch))
    return out + slow


def check(robot, sols, T, task, pitch) -> tuple[bool, float]:
    good, worst = bool(sols), 0.0
    for s in sols:
        Ts = robot.fk(s)
        worst = max(worst, float(np.abs(Ts[:3, 3] - T[:3, 3]).max()))
        good &= in_limits(robot, s)
        if task == "b":
            good &= float(np.abs(Ts[:3, 2] - T[:3, 2]).max()) <= 1e-9
        if task == "c":
            good &= abs(Ts[2, 2] - math.sin(math.radians(pitch))) <= 1e-9
    return good and worst <= FLOORS["pos_err_mm"], worst


NEAR_PERTURB_DEG = 10.0


def near_starts(robot, targets, rng, start):
    """q_near per target for the nearest mode: home ("home"), or the target's own joints
    moved by U(-10, 10) degrees per joint, clipped into the limits ("perturbed")."""
    if start == "home":
        return [np.array(robot.home, float)] * len(targets)
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    d = NEAR_PERTURB_DEG
    return [np.clip(q + rng.uniform(-d, d, 5), lo, hi) for _T, q, _p in targets]


def our_ik(robot, targets, task, q_nears=None):
    """Every solution (complete mode, q_near = home) or, with q_nears, the nearest mode
    (robot.ik(..., nearest=True): one solution)."""
    timer, errs, ok = Timer(), [], 0
    for i, (T, _q, pitch) in enumerate(targets):
        kw = {}
        if task == "b":
            kw["approach"] = T[:3, 2]
        elif task == "c":
            kw["pitch"] = pitch
        if q_nears is not None:
            kw["q_near"], kw["nearest"] = q_nears[i], True
        sols = timer.run(robot.ik, T[:3, 3], **kw)
        good, worst = check(robot, sols, T, task, pitch)
        ok += good
        if sols:
            errs.append(worst)
    return timer, ok, errs


def peer_ik(peer, robot, targets, task):
    timer, errs, ok = Timer(), [], 0
    for T, _q, _p in targets:
        q = timer.run(peer.ik, T, "a" if task == "a" else "pose" if task == "c" else task)
        if q is None:
            continue
        Ts = robot.fk(q)
        err = float(np.abs(Ts[:3, 3] - T[:3, 3]).max())
        good = in_limits(robot, q) and err <= 1e-3
        if task in "bc":
            good &= float(np.abs(Ts[:3, 2] - T[:3, 2]).max()) <= 1e-3
        ok += good
        errs.append(err)
    return timer, ok, errs


def out_of_reach_targets(robot, rng, n):
    """n points drawn uniformly in a box around the arm that have no position solution."""
    out = []
    while len(out) < n:
        P = rng.uniform((-500.0, -500.0, -300.0), (500.0, 500.0, 700.0))
        if not robot.ik(P):
            out.append(P)
    return out


def jog_ticks(robot, rng, paths: int = 20, ticks: int = 60, step_mm: float = 2.0):
    """A cartesian jog: from a random in-limit pose, 2 mm steps along a random direction with
    the pitch held, each tick's IK from the previous setpoint (q_near, track=True: as the
    server's motion.ik_near calls it). Returns the timer."""
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    timer = Timer()
    for _ in range(paths):
        q = rng.uniform(0.7 * lo, 0.7 * hi)
        P, pitch = robot.position(q), robot.tool_pitch(q)
        d = rng.normal(size=3)
        d *= step_mm / np.linalg.norm(d)
        for _ in range(ticks):
            P = P + d
            sols = timer.run(robot.ik, P, pitch=pitch, q_near=q, track=True)
            if not sols:
                break
            q = sols[0]
    return timer


def complete_line(robot, targets, fast_median) -> None:
    """(b) with complete=True (every solution, kinematics.ik_approach's sweep) next to the
    fast path on the same targets."""
    timer, n_fast, n_all, fewer = Timer(), 0, 0, 0
    for T, _q, _p in targets:
        fast = robot.ik(T[:3, 3], approach=T[:3, 2])
        sols = timer.run(robot._ik.solutions, T[:3, 3], approach=T[:3, 2], complete=True)
        n_fast, n_all = n_fast + len(fast), n_all + len(sols)
        fewer += len(fast) < len(sols)
    med = timer.median()
    n = len(targets)
    print(
        f"    complete=True      median {fmt_us(*med)} p99 {fmt_us(*timer.p99())} on {n}: "
        f"{n_all / n:.2f} solutions per target (fast path {n_fast / n:.2f}), the fast path "
        f"returned fewer on {100.0 * fewer / n:.1f} %; cpu ratio complete/fast "
        f"{ratio(med[1], fast_median[1]).strip()}"
    )


def single_figures(impls, peers, rng, verdicts):
    """impls: {"C": robot, "py": the same robot, pure Python} (or just one)."""
    robot = next(iter(impls.values()))
    q = [10.0, 20.0, 30.0, 40.0, 50.0]
    lo = np.array([j.min_deg for j in robot.joints])
    hi = np.array([j.max_deg for j in robot.joints])
    QB = rng.uniform(lo, hi, size=(1_000_000, 5))
    for what, floor, key in (
        ("fk single (4x4 ndarray)  ", "fk single <= 2 us", "fk_us"),
        ("jacobian (6x5 ndarray)   ", "jacobian <= 3 us", "jacobian_us"),
        ("fk batch (N x 4 x 4)     ", "fk batch >= 6 M/s", "fk_batch_per_s"),
    ):
        line, ours = what, {}
        for tag, r in impls.items():
            if key == "fk_batch_per_s":
                r.fk_batch(QB[:1000])
                _w, c = best_rate(lambda r=r: r.fk_batch(QB), 1, repeat=5)
                ours[tag] = len(QB) / c
                line += f" ours {tag} cpu {ours[tag] / 1e6:6.2f} M/s |"
            else:
                fn = r.fk if key == "fk_us" else r.jacobian
                _w, c = best_rate(lambda fn=fn: fn(q), 20000)
                ours[tag] = c * 1e6
                line += f" ours {tag} cpu {ours[tag]:6.2f} us |"
        first = next(iter(ours.values()))
        for p in peers.values():
            if key == "jacobian_us" and not hasattr(p, "jacobian"):
                continue
            if key == "fk_batch_per_s":
                if p.name == "roboticstoolbox":
                    _pw, pc = best_rate(lambda p=p: p.fk_batch(QB[:10000]), 1, repeat=3)
                    prate = 10000 / pc
                else:
                    m = 200 if p.name == "ikpy" else 5000
                    _pw, pc = best_rate(lambda p=p, m=m: [p.fk(x) for x in QB[:m]], 1, repeat=2)
                    prate = m / pc
                line += f" {p.name} {prate / 1e6:7.4f} M/s (ours {first / prate:,.0f}x) |"
                continue
            n = 200 if p.name == "ikpy" else 5000
            fn = p.fk if key == "fk_us" else p.jacobian
            _pw, pc = best_rate(lambda fn=fn: fn(q), n, repeat=3)
            line += f" {p.name} {pc * 1e6:6.2f} us ({ratio(pc * 1e6, first).strip()}) |"
        if "pinocchio" in peers and key != "fk_batch_per_s":
            pin_peer, qr = peers["pinocchio"], np.radians(q)
            fn = pin_peer.fk_rad if key == "fk_us" else pin_peer.jacobian_rad
            _pw, pc = best_rate(lambda fn=fn, qr=qr: fn(qr), 5000, repeat=3)
            out = ", SE3 out" if key == "fk_us" else ""
            line += f" pinocchio in radians{out} {pc * 1e6:6.2f} us"
        print(line.rstrip(" |"))
        for tag, v in ours.items():
            if key == "fk_batch_per_s":
                verdicts.append((f"[{tag}] {floor}", v / 1e6, v >= FLOORS[key]))
            else:
                verdicts.append((f"[{tag}] {floor}", v, v <= FLOORS[key]))


def near_block(impls, targets, task, seed, rtb_median, verdicts):
    """(b) / (c) in the nearest-solution mode (what the product calls: one solution, the
    one continuing q_near), from home and from the target's joints perturbed, for each
    implementation; the floors' verdicts use these."""
    for impl, robot in impls.items():
        _near_block(impl, robot, targets, task, seed, rtb_median, verdicts)


def _near_block(impl, robot, targets, task, seed, rtb_median, verdicts):
    n = len(targets)
    for start in ("home", "perturbed"):
        q_nears = near_starts(robot, targets, np.random.default_rng(seed + 100), start)
        timer, ok, errs = our_ik(robot, targets, task, q_nears)
        med, p99 = timer.median(), timer.p99()
        what = "q_near home" if start == "home" else "q_near target +-10 deg"
        print(
            f"    [{impl}] nearest mode, {what:<22} median {fmt_us(*med)} p99 {fmt_us(*p99)} "
            f"max cpu {max(timer.cpu):8.0f} us, solved {ok}/{n}, max err {max(errs):.1e} mm"
            + (
                f"; cpu ratio rtb/ours {ratio(rtb_median, med[1]).strip()}"
                if rtb_median is not None and task == "c"
                else ""
            )
        )
        tag = f"[{impl}] seed {seed} ik ({task}) nearest mode, {what}:"
        verdicts.append((f"{tag} every target solved, err <= 1e-6 mm", ok, ok == n))
        if task == "b":
            verdicts.append((f"{tag} median <= 50 us", med[1], med[1] <= FLOORS["ik_b_median_us"]))
            verdicts.append((f"{tag} p99 <= 500 us", p99[1], p99[1] <= FLOORS["ik_b_p99_us"]))
        else:
            verdicts.append((f"{tag} median <= 100 us", med[1], med[1] <= FLOORS["ik_c_median_us"]))
            verdicts.append((f"{tag} p99 <= 1 ms", p99[1], p99[1] <= FLOORS["ik_c_p99_us"]))
            if rtb_median is not None:
                r = rtb_median / med[1]
                verdicts.append((f"{tag} rtb ik_LM (pose) / ours >= 1.5", r, r >= 1.5))


def seed_block(impls, peers, seed, args, verdicts):
    robot = next(iter(impls.values()))
    rng = np.random.default_rng(seed)
    targets = make_targets(robot, rng, args.n)
    n = len(targets)
    print(f"## seed {seed}: {n} targets ({args.n} random + {len(SLOW_TARGETS)} slow ones)")
    names = {"a": "position", "b": "position+approach", "c": "position+pitch"}
    rtb = peers.get("roboticstoolbox")
    for task in "abc":
        timer, ok, errs = our_ik(robot, targets, task)
        med, p99 = timer.median(), timer.p99()
        mode = ", complete mode (every solution)," if task in "bc" else ""
        print(
            f"ik ({task}) {names[task]:<18} ours{mode} median {fmt_us(*med)} p99 {fmt_us(*p99)} "
            f"max cpu {max(timer.cpu):8.0f} us, solved {ok}/{n}, max err {max(errs):.1e} mm"
        )
        pmed = None
        for p in peers.values():
            if not hasattr(p, "ik") or (
                p.name == "ikpy" and (task == "c" or seed != args.seeds[0])
            ):
                continue
            sub = targets if p.name != "ikpy" else targets[: args.ikpy_n]
            pt, pok, _perrs = peer_ik(p, robot, sub, task)
            what = " (full 6-D pose)" if task in "bc" and p.name != "ikpy" else ""
            print(
                f"    {p.name + what:<31} median {fmt_us(*pt.median())} p99 {fmt_us(*pt.p99())} "
                f"success {100.0 * pok / len(sub):6.2f}% on {len(sub)}; "
                f"cpu ratio peer/ours {ratio(pt.median()[1], med[1]).strip()}"
            )
            if p is rtb:
                pmed = pt.median()[1]
        if task == "b" and seed == args.seeds[0]:
            complete_line(robot, targets[: args.complete_n], med)
        tag = f"seed {seed} ik ({task})"
        verdicts.append((f"{tag} every target solved, err <= 1e-6 mm", ok, ok == n))
        if task in "bc":
            near_block(impls, targets, task, seed, pmed, verdicts)
        for (P, pitch), (_T, _q, _p) in zip(
            SLOW_TARGETS, targets[-len(SLOW_TARGETS) :], strict=True
        ):
            if (task == "c") == (pitch is not None) and task != "b":
                t = Timer()
                for _ in range(3):
                    kw = {"pitch": pitch} if pitch is not None else {}
                    t.run(robot.ik, P, **kw)
                print(f"    slow target {P} {kw}: cpu {min(t.cpu):8.0f} us (best of 3)")

    far = out_of_reach_targets(robot, rng, args.far_n)
    t_no, t_near, beyond = Timer(), Timer(), 0
    for P in far:
        t_no.run(robot.ik, P)
        beyond += not robot._ik.may_reach(P.tolist())
    for P in far[: args.near_n]:
        t_near.run(robot.solve_ik, P)
    print(
        f"out of reach ({len(far)} uniform in a box, {beyond} outside the reach bound): "
        f"refused median {fmt_us(*t_no.median())} p99 {fmt_us(*t_no.p99())}; "
        f"solve_ik (nearest point) on {args.near_n}: median {fmt_us(*t_near.median())} "
        f"p99 {fmt_us(*t_near.p99())}"
    )
    inside = [c for c, P in zip(t_no.cpu, far, strict=True) if robot._ik.may_reach(P.tolist())]
    if inside:
        print(
            f"    of these, inside the bound (limits block them): median cpu "
            f"{statistics.median(inside):8.0f} us, max {max(inside):8.0f} us"
        )
    if rtb is not None:
        pt = Timer()
        T = np.eye(4)
        for P in far[:100]:
            T[:3, 3] = P
            pt.run(rtb.ik, T, "a")
        print(f"    roboticstoolbox ik_LM (position mask) to fail: median {fmt_us(*pt.median())}")
    tag = f"seed {seed}"
    m = t_no.median()[1]
    verdicts.append(
        (f"{tag} out of reach refused median <= 1 ms", m, m <= FLOORS["refuse_median_us"])
    )
    m = t_near.median()[1]
    verdicts.append(
        (f"{tag} nearest reachable median <= 10 ms", m, m <= FLOORS["nearest_median_us"])
    )
    jog_seed = int(rng.integers(1 << 30))
    for impl, r in impls.items():
        jt = jog_ticks(r, np.random.default_rng(jog_seed))
        m = jt.median()[1]
        print(
            f"[{impl}] cartesian jog tick (IK from the previous setpoint, pitch held): "
            f"{len(jt.cpu)} ticks, median {fmt_us(*jt.median())} p99 {fmt_us(*jt.p99())}"
        )
        verdicts.append(
            (f"[{impl}] {tag} jog tick median <= 200 us", m, m <= FLOORS["jog_median_us"])
        )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000, help="random IK targets per seed")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--ikpy-n", type=int, default=100, help="targets given to ikpy (slow)")
    ap.add_argument("--complete-n", type=int, default=200, help="targets for (b) complete=True")
    ap.add_argument("--far-n", type=int, default=200, help="out-of-reach targets per seed")
    ap.add_argument("--near-n", type=int, default=50, help="of those, given to solve_ik")
    args = ap.parse_args(argv)

    robot = kinematics.default_robot()
    if robot.compiled.native is not None:
        impls = {"C": robot, "py": dataclasses.replace(robot, native=False)}
    else:
        impls = {"py": robot}
    t0 = time.perf_counter()
    print(
        f"# armpendant kinematics benchmark: {robot.name}, seeds {args.seeds}, "
        f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cpus; CPU times; "
        f"implementations: {', '.join(impls)} (C: kinematics/_native.c, py: pure Python"
        f"{'' if 'C' in impls else '; the C part is not built'})"
    )
    peers = load_peers(robot)
    verdicts: list = []
    single_figures(impls, peers, np.random.default_rng(args.seeds[0]), verdicts)
    for seed in args.seeds:
        seed_block(impls, peers, seed, args, verdicts)
    print(f"# done in {time.perf_counter() - t0:.0f} s, load average now {os.getloadavg()[0]:.2f}")
    print(
        "floors (ik (b), (c): the nearest-solution mode, robot.ik(..., nearest=True), as the"
        " product calls it; the complete mode's figures above are not judged):"
    )
    for name, value, ok in verdicts:
        print(f"  {'PASS' if ok else 'FAIL'}  {name}  ({value:.4g})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
