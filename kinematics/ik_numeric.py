"""Numerical IK: damped least squares (Levenberg-Marquardt) inside the joint limits.

Plain floats (a 5-joint arm needs at most a 5 x 5 solve), so one iteration costs a few
microseconds. Residual rows: TCP position (mm), then for the approach task the approach axis
against two unit vectors perpendicular to the target approach, or for the pitch task the
approach's vertical component; orientation rows are weighted in mm.
Used where no closed form applies, when a closed-form track stalls (wrist singularity), as the
fall-back, and for the nearest reachable point of an unreachable target.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from functools import cached_property

from kinematics.chain import Chain
from kinematics.codegen import compile_jacobian, jacobian_source

ORIENT_WEIGHT = 100.0  # mm per unit of direction error


def perpendiculars(a):
    """Two unit vectors completing a to an orthonormal basis."""
    ax, ay, az = a
    # a x (1, 0, 0) unless a is close to x, then a x (0, 1, 0)
    t = (0.0, az, -ay) if abs(ax) < 0.6 else (-az, 0.0, ax)
    n = math.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    e1 = (t[0] / n, t[1] / n, t[2] / n)
    e2 = (ay * e1[2] - az * e1[1], az * e1[0] - ax * e1[2], ax * e1[1] - ay * e1[0])
    return e1, e2


def approach_rows(a) -> tuple[float, ...]:
    """newton_near's g for an approach a: its two perpendiculars, then a (9 floats)."""
    e, f = perpendiculars(a)
    return (*e, *f, *map(float, a))


@dataclass(frozen=True)
class Task:
    """position: (3,) mm; approach: unit vector or None; up_component: sin(pitch) or None."""

    position: tuple[float, float, float]
    approach: tuple[float, float, float] | None = None
    up_component: float | None = None

    @cached_property
    def perpendiculars(self) -> tuple:
        """Computed on first use: most tasks are solved in closed form without it."""
        return () if self.approach is None else perpendiculars(self.approach)

    def rows(self, chain: Chain, q):
        """(residual list, Jacobian rows per degree) at q."""
        v = _frame_jacobian(chain)(*q)
        P = self.position
        res = [v[9] - P[0], v[10] - P[1], v[11] - P[2]]
        J = [list(v[12:17]), list(v[17:22]), list(v[22:27])]
        w = ORIENT_WEIGHT
        if self.approach is not None:
            a0, a1, a2 = v[6], v[7], v[8]
            wx, wy, wz = v[27:32], v[32:37], v[37:42]
            for e in self.perpendiculars:
                # d(e . a)/dq = omega . (a x e)
                c0 = w * (a1 * e[2] - a2 * e[1])
                c1 = w * (a2 * e[0] - a0 * e[2])
                c2 = w * (a0 * e[1] - a1 * e[0])
                res.append(w * (a0 * e[0] + a1 * e[1] + a2 * e[2]))
                J.append([wx[i] * c0 + wy[i] * c1 + wz[i] * c2 for i in range(5)])
        elif self.up_component is not None:
            a0, a1 = w * v[6], w * v[7]
            res.append(w * (v[8] - self.up_component))
            # d(a_z)/dq = (omega x a)_z
            wx, wy = v[27:32], v[32:37]
            J.append([wx[i] * a1 - wy[i] * a0 for i in range(5)])
        return res, J, v[:12]

    def satisfied(self, t, pos_tol: float, dir_tol: float) -> bool:
        """t: TCP frame tuple. Position within pos_tol mm, orientation within dir_tol."""
        P = self.position
        if math.dist(t[9:12], P) > pos_tol:
            return False
        a = t[6:9]
        if self.approach is not None:
            return math.dist(a, self.approach) <= dir_tol
        if self.up_component is not None:
            return abs(a[2] - self.up_component) <= dir_tol
        return True


_FRAME_JACOBIAN: dict[int, tuple] = {}


def _frame_jacobian(chain: Chain):
    """The chain's TCP frame and Jacobian per degree as one generated function (see
    kinematics.codegen.jacobian_source, ``with_frame``), compiled once per chain (keyed by
    identity: hashing the frozen dataclass costs more than the call)."""
    hit = _FRAME_JACOBIAN.get(id(chain))
    if hit is None or hit[0] is not chain:
        if len(_FRAME_JACOBIAN) > 32:
            _FRAME_JACOBIAN.clear()
        fn = compile_jacobian(chain, {"cos": math.cos, "sin": math.sin}, with_frame=True)
        hit = _FRAME_JACOBIAN[id(chain)] = (chain, fn)
    return hit[1]


def _solve(A, b):
    """Solve A x = b for a small symmetric positive definite A (Cholesky), None if A is not
    positive definite."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        Li, Ai = L[i], A[i]
        for j in range(i + 1):
            Lj = L[j]
            v = Ai[j]
            for k in range(j):
                v -= Li[k] * Lj[k]
            if i == j:
                if v <= 0.0:
                    return None
                Li[i] = math.sqrt(v)
            else:
                Li[j] = v / Lj[j]
    y = [0.0] * n
    for i in range(n):
        v = b[i]
        Li = L[i]
        for k in range(i):
            v -= Li[k] * y[k]
        y[i] = v / Li[i]
    x = [0.0] * n
    for i in range(n - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, n):
            v -= L[k][i] * x[k]
        x[i] = v / L[i][i]
    return x


def _dls_step(J, r, lam, free):
    """dq = -Jf^T (Jf Jf^T + lam I)^-1 r over the free joints only (others 0)."""
    m = len(r)
    Jf = (
        J if all(free) else [[v if f else 0.0 for v, f in zip(row, free, strict=True)] for row in J]
    )
    if len(Jf[0]) == 5 and m in _STEPS5:
        return _STEPS5[m](Jf, r, lam)
    mul = operator.mul
    JJ = [[0.0] * m for _ in range(m)]
    for i in range(m):
        Ji = Jf[i]
        for j in range(i, m):
            JJ[i][j] = JJ[j][i] = sum(map(mul, Ji, Jf[j]))
        JJ[i][i] += lam
    y = _solve(JJ, r)
    if y is None:
        return None
    return [-sum(map(mul, col, y)) for col in zip(*Jf, strict=True)]


def _step_source(m: int, n: int) -> str:
    """Source of ``step(J, r, lam)``: _dls_step with all joints free for m residual rows and
    n joints, unrolled (J J^T + lam I, its Cholesky factor, the two triangular solves and
    -J^T y as straight-line code: a 5-joint step in a few microseconds instead of ~20)."""
    rows = ", ".join("(" + ", ".join(f"j{i}_{k}" for k in range(n)) + ",)" for i in range(m))
    lines = [f"({rows},) = J", f"({', '.join(f'r{i}' for i in range(m))},) = r"]
    for i in range(m):
        for j in range(i + 1):
            dot = " + ".join(f"j{i}_{k} * j{j}_{k}" for k in range(n))
            lines.append(f"a{i}_{j} = {dot}" + (" + lam" if i == j else ""))
    for i in range(m):  # Cholesky: l{i}_{j}, inverse diagonal d{i}
        for j in range(i + 1):
            v = f"a{i}_{j}" + "".join(f" - l{i}_{k} * l{j}_{k}" for k in range(j))
            if i == j:
                lines += [f"v = {v}", "if not v > 0.0:", "    return None", f"d{i} = 1.0 / sqrt(v)"]
            else:
                lines.append(f"l{i}_{j} = ({v}) * d{j}")
    for i in range(m):
        lines.append(
            f"y{i} = (r{i}" + "".join(f" - l{i}_{k} * y{k}" for k in range(i)) + f") * d{i}"
        )
    for i in reversed(range(m)):
        v = f"y{i}" + "".join(f" - l{k}_{i} * x{k}" for k in range(i + 1, m))
        lines.append(f"x{i} = ({v}) * d{i}")
    cols = [" + ".join(f"j{i}_{k} * x{i}" for i in range(m)) for k in range(n)]
    lines.append("return [" + ", ".join(f"-({c})" for c in cols) + "]")
    body = "\n".join(f"    {ln}" for ln in lines)
    return f"def step(J, r, lam):\n{body}\n"


def _compile_step(m: int, n: int):
    ns = {"sqrt": math.sqrt}
    exec(compile(_step_source(m, n), f"<dls step {m}x{n}>", "exec"), ns)
    return ns["step"]


# residual rows -> unrolled step for 5 joints: position, + pitch, + approach
_STEPS5 = {m: _compile_step(m, 5) for m in (3, 4, 5)}


def solve_dls(
    chain: Chain,
    task: Task,
    q0,
    lo,
    hi,
    *,
    max_iter: int = 100,
    tol: float = 1e-10,
    min_gain: float = 0.0,
):
    """Damped least squares from q0 inside the box lo..hi (degrees).

    Step dq = -J^T (J J^T + lam I)^-1 r with lam adapted (Levenberg-Marquardt). A joint on a
    limit whose step points outwards is frozen for that step (active set), so the solver
    slides along the limits instead of sticking to them. ``min_gain``: stop once a step
    lowers the squared residual by less than this fraction (stalled: the target is out of
    reach or the start is caught on a limit). Returns (q, |r|, TCP frame tuple)."""
    n = len(lo)
    q = [min(hi[i], max(lo[i], float(q0[i]))) for i in range(n)]
    r, J, t = task.rows(chain, q)
    cost = sum(v * v for v in r)
    lam = 1e-6 * max(1.0, max(sum(v * v for v in row) for row in J))
    for _ in range(max_iter):
        if cost < tol * tol:
            break
        accepted = False
        for _ in range(12):
            free = [True] * n
            dq = _dls_step(J, r, lam, free)
            for _ in range(n):  # freeze joints pushed out through a limit, re-solve
                if dq is None:
                    break
                out = [
                    k for k in range(n) if free[k] and (
                        (q[k] <= lo[k] and dq[k] < 0.0) or (q[k] >= hi[k] and dq[k] > 0.0))
                ]  # fmt: skip
                if not out:
                    break
                for k in out:
                    free[k] = False
                dq = _dls_step(J, r, lam, free)
            if dq is None:
                lam *= 10.0
                continue
            qn = [min(hi[k], max(lo[k], q[k] + dq[k])) for k in range(n)]
            rn, Jn, tn = task.rows(chain, qn)
            cn = sum(v * v for v in rn)
            if cn < cost:
                step = max(abs(a - b) for a, b in zip(q, qn, strict=True))
                if cost - cn < min_gain * cost:
                    step = 0.0  # stalled
                q, r, J, t, cost = qn, rn, Jn, tn, cn
                lam = max(lam * 0.1, 1e-15)
                accepted = True
                break
            lam *= 10.0
        if not accepted or step < 1e-13:
            break
    return q, math.sqrt(cost), t


def seeds(lo, hi, first, count: int = 8) -> list[list[float]]:
    """Deterministic starts: the given ones, the limits' centre, then a fixed quasi-random
    spread inside the limits (golden-ratio sequence: the same every call)."""
    n = len(lo)
    out = [list(map(float, f)) for f in first]
    out.append([0.5 * (lo[i] + hi[i]) for i in range(n)])
    g = [math.sqrt(p) % 1.0 for p in (2.0, 3.0, 5.0, 7.0, 11.0)]
    for k in range(1, count + 1):
        out.append([lo[i] + (hi[i] - lo[i]) * ((0.5 + k * g[i % 5]) % 1.0) for i in range(n)])
    return out


def _newton_source(chain: Chain, kind: str, hold: int | None) -> str:
    """Source of ``newton(q0, .., q4, P0, P1, P2, g, lam)`` -> (|position error|^2,
    |direction error|^2, dq or None): the chain's frame and Jacobian (codegen), the task's
    residual rows and one damped step, unrolled into one function (no tuples of rows, no
    slices: the nearest mode's inner loop). kind "c": g = sin(pitch), one row a_z - g; kind
    "b": g = (e0, e1, e2, f0, f1, f2, a0, a1, a2), the approach's perpendiculars and the
    approach itself, two rows a . e, a . f (a . approach < 0 counts as a direction error of 4:
    those rows vanish with the tool reversed too). Joint ``hold`` gets no column."""
    jac = jacobian_source(chain, "jac", with_frame=True)
    head, ret = jac.rsplit("    return ", 1)
    lines = [ln[4:] for ln in head.splitlines()[1:]]
    lines.append("(" + ", ".join(f"v{i}" for i in range(42)) + ",) = " + ret.strip())
    cols = [k for k in range(5) if k != hold]
    n = len(cols)
    lines += ["r0 = v9 - P0", "r1 = v10 - P1", "r2 = v11 - P2"]
    lines.append("pos2 = r0 * r0 + r1 * r1 + r2 * r2")
    for row in range(3):
        for c, k in enumerate(cols):
            lines.append(f"j{row}_{c} = v{12 + 5 * row + k}")
    w = repr(ORIENT_WEIGHT)
    if kind == "c":
        lines += ["d1 = v8 - g", "dir2 = d1 * d1", f"r3 = {w} * d1"]
        lines += [f"wa0 = {w} * v6", f"wa1 = {w} * v7"]
        for c, k in enumerate(cols):
            lines.append(f"j3_{c} = v{27 + k} * wa1 - v{32 + k} * wa0")
        m = 4
    else:
        lines += [
            "e0, e1, e2, f0, f1, f2, g0, g1, g2 = g",
            "d1 = v6 * e0 + v7 * e1 + v8 * e2",
            "d2 = v6 * f0 + v7 * f1 + v8 * f2",
            "dir2 = d1 * d1 + d2 * d2",
            "if v6 * g0 + v7 * g1 + v8 * g2 < 0.0:",
            "    dir2 = 4.0",
            f"r3 = {w} * d1",
            f"r4 = {w} * d2",
        ]
        for row, (x, y, z) in ((3, ("e0", "e1", "e2")), (4, ("f0", "f1", "f2"))):
            lines += [
                f"c0 = {w} * (v7 * {z} - v8 * {y})",
                f"c1 = {w} * (v8 * {x} - v6 * {z})",
                f"c2 = {w} * (v6 * {y} - v7 * {x})",
            ]
            for c, k in enumerate(cols):
                lines.append(f"j{row}_{c} = v{27 + k} * c0 + v{32 + k} * c1 + v{37 + k} * c2")
        m = 5
    step = _step_source(m, n).splitlines()[3:]  # the solve, without unpacking J and r
    for ln in step:
        ln = ln[4:]
        if ln.strip() == "return None":
            ln = ln.replace("return None", "return pos2, dir2, None")
        elif ln.startswith("return ["):
            dq = ln[len("return [") : -1].split(", -")
            dq = [dq[0]] + ["-" + d for d in dq[1:]]
            full, it = [], iter(dq)
            for k in range(5):
                full.append("0.0" if k == hold else next(it))
            ln = "return pos2, dir2, (" + ", ".join(full) + ")"
        lines.append(ln)
    body = "\n".join(f"    {ln}" for ln in lines)
    return f"def newton(q0, q1, q2, q3, q4, P0, P1, P2, g, lam):\n{body}\n"


_NEWTON: dict[tuple, tuple] = {}


def _newton(chain: Chain, kind: str, hold: int | None):
    key = (id(chain), kind, hold)
    hit = _NEWTON.get(key)
    if hit is None or hit[0] is not chain:
        if len(_NEWTON) > 64:
            _NEWTON.clear()
        ns = {"cos": math.cos, "sin": math.sin, "sqrt": math.sqrt}
        src = _newton_source(chain, kind, hold)
        exec(compile(src, f"<newton {kind} {hold}>", "exec"), ns)
        hit = _NEWTON[key] = (chain, ns["newton"])
    return hit[1]


NEAR_ITER = 8  # nearest mode: Newton steps from one start
NEAR_LAM = 1e-9  # its damping (J per degree: squared rows of order 1-100)
NEAR_MAX_STEP = 25.0  # degrees: a longer Newton step is scaled down to this
NEAR_POS_TOL = 1e-7  # mm
NEAR_DIR_TOL = 1e-10  # pitch (sin) / approach residual
NEAR_CHECK = 1e-6  # squared residual below which the next iterate is checked by FK alone
_STEP4_HELD = _compile_step(4, 4)
_NEAR = (NEAR_LAM, NEAR_MAX_STEP, NEAR_POS_TOL, NEAR_DIR_TOL, NEAR_CHECK, ORIENT_WEIGHT)


def newton_near(
    chain: Chain,
    frame,
    position,
    q0,
    lo,
    hi,
    *,
    up_component=None,
    approach=None,
    hold: int | None = None,
    max_iter: int = NEAR_ITER,
    native=None,
    rows=None,
):
    """The nearest-solution mode's solver: damped Newton from q0 on the reduced task
    (position, plus the pitch's row or the two rows of the approach, a unit vector: one of
    ``up_component`` / ``approach`` is required), joint
    ``hold`` kept at q0's value (the pitch task only), every iterate clipped into lo..hi.
    Gauss-Newton steps with a tiny damping (quadratic convergence from a nearby start: 3-5 steps); a
    step that does not lower the residual is retried with 100 times the damping. ``frame``:
    the compiled TCP frame (the check of an iterate expected to have converged costs half a
    Jacobian). Returns the joints when the position is within NEAR_POS_TOL mm and the pitch
    / approach residual within NEAR_DIR_TOL, else None (the caller falls back).
    ``native``: a kinematics.native.NativeFK for this chain (CompiledFK.native): the same
    loop in C. ``rows``: approach_rows(approach), when the caller has it (one per target,
    several starts)."""
    if native is not None:  # first: the Python set-up below costs more than the C loop
        P = tuple(map(float, position))
        if approach is not None:
            g = approach_rows(approach) if rows is None else rows
            return native.newton_near("b", None, q0, P, g, lo, hi, _NEAR, max_iter)
        g = float(up_component)
        return native.newton_near("c", hold, q0, P, g, lo, hi, _NEAR, max_iter)
    P0, P1, P2 = map(float, position)
    w2 = ORIENT_WEIGHT * ORIENT_WEIGHT
    q = [min(hi[i], max(lo[i], float(q0[i]))) for i in range(5)]
    if approach is not None:
        g = approach_rows(approach) if rows is None else rows
        newton = _newton(chain, "b", None)
        ax, ay, az = g[6:]

        def done(t):
            a0, a1, a2 = t[6], t[7], t[8]
            return (a0 - ax) ** 2 + (a1 - ay) ** 2 + (a2 - az) ** 2 <= NEAR_DIR_TOL**2
    else:
        g = float(up_component)
        newton = _newton(chain, "c", hold)

        def done(t):
            return abs(t[8] - g) <= NEAR_DIR_TOL

    tol2 = NEAR_POS_TOL * NEAR_POS_TOL
    cost_prev, lam, q_prev, cheap = math.inf, NEAR_LAM, q, False
    for _ in range(3 * max_iter):
        if cheap:  # expected to have converged: the frame alone tells
            t = frame(*q)
            if (t[9] - P0) ** 2 + (t[10] - P1) ** 2 + (t[11] - P2) ** 2 <= tol2 and done(t):
                return q
        pos2, dir2, dq = newton(*q, P0, P1, P2, g, lam)
        if pos2 <= tol2 and dir2 <= NEAR_DIR_TOL * NEAR_DIR_TOL:
            return q
        cost = pos2 + w2 * dir2
        if cost >= cost_prev:  # no gain: back to the last iterate, more damping
            lam *= 100.0
            if lam > 1e-2:
                return None
            q = q_prev
            pos2, dir2, dq = newton(*q, P0, P1, P2, g, lam)
            cost = cost_prev
        else:
            cost_prev, q_prev, lam = cost, q, NEAR_LAM
        if dq is None:
            return None
        m = max(map(abs, dq))
        k = NEAR_MAX_STEP / m if m > NEAR_MAX_STEP else 1.0
        q = [min(hi[i], max(lo[i], q[i] + k * dq[i])) for i in range(5)]
        cheap = cost < NEAR_CHECK
    return None
