"""Damped least squares on the real chain: the polish after a closed form (a calibrated robot's
small non-ideal parameters) and the one general method for a chain without the closed form.

Residual rows: position (mm), then for a pitch the approach's z component, for an approach
its three components (both scaled by ORIENT_MM so a degree of tilt weighs like a millimetre
at that radius). Plain floats: the frame and Jacobian come from the generated code
(kinematics.codegen, per degree), the normal equations are solved by Cholesky in Python.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from operator import mul

ORIENT_MM = 100.0
POS_TOL = 1e-7  # mm: converged
DIR_TOL = 1e-9  # unit vector


@dataclass(frozen=True)
class Task:
    """What the TCP must do: a position (mm), and a pitch sine or an approach unit vector."""

    position: tuple[float, float, float]
    sin_pitch: float | None = None
    approach: tuple[float, float, float] | None = None

    def error(self, f) -> tuple[float, float]:
        """(position error mm, orientation error) of a TCP frame."""
        P = self.position
        pe = math.sqrt((f[9] - P[0]) ** 2 + (f[10] - P[1]) ** 2 + (f[11] - P[2]) ** 2)
        if self.approach is not None:
            a = self.approach
            return pe, math.sqrt((f[6] - a[0]) ** 2 + (f[7] - a[1]) ** 2 + (f[8] - a[2]) ** 2)
        if self.sin_pitch is not None:
            return pe, abs(f[8] - self.sin_pitch)
        return pe, 0.0

    def met(self, f, pos_tol: float = POS_TOL) -> bool:
        pe, oe = self.error(f)
        return pe <= pos_tol and oe <= DIR_TOL

    def rows(self, fj, free):
        """Residuals and Jacobian rows (per degree of the ``free`` joints) from frame+Jacobian."""
        P = self.position
        m = (len(fj) - 12) // 6  # joints
        r = [fj[9] - P[0], fj[10] - P[1], fj[11] - P[2]]
        J = [[fj[12 + k * m + i] for i in free] for k in range(3)]
        if self.sin_pitch is None and self.approach is None:
            return r, J
        z0, z1, z2 = fj[6], fj[7], fj[8]
        w = [[fj[12 + (3 + k) * m + i] for i in free] for k in range(3)]
        n = len(free)
        # d z / dq = omega x z
        dz = (
            [w[1][i] * z2 - w[2][i] * z1 for i in range(n)],
            [w[2][i] * z0 - w[0][i] * z2 for i in range(n)],
            [w[0][i] * z1 - w[1][i] * z0 for i in range(n)],
        )
        if self.approach is not None:
            a = self.approach
            for k, zk in enumerate((z0, z1, z2)):
                r.append(ORIENT_MM * (zk - a[k]))
                J.append([ORIENT_MM * v for v in dz[k]])
        else:
            r.append(ORIENT_MM * (z2 - self.sin_pitch))
            J.append([ORIENT_MM * v for v in dz[2]])
        return r, J


def _cholesky_solve(A, b):
    """Solve A x = b for a small symmetric positive definite A (lists), or None."""
    n = len(b)
    L = [[0.0] * n for _ in range(n)]
    for i in range(n):
        Li = L[i]
        for j in range(i + 1):
            Lj = L[j]
            s = A[i][j]
            for k in range(j):
                s -= Li[k] * Lj[k]
            if i == j:
                if s <= 0.0:
                    return None
                Li[i] = math.sqrt(s)
            else:
                Li[j] = s / Lj[j]
    y = [0.0] * n
    for i in range(n):
        s = b[i]
        for k in range(i):
            s -= L[i][k] * y[k]
        y[i] = s / L[i][i]
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s -= L[k][i] * y[k]
        y[i] = s / L[i][i]
    return y


def dls(fj, task: Task, q0, lo, hi, *, hold=(), max_iter: int = 30, damping: float = 1e-6):
    """Levenberg-Marquardt from q0 (degrees), joints ``hold`` kept, each step clipped into
    [lo, hi]: a step that lowers the residual is taken and the damping relaxed, one that does
    not is dropped and the damping raised. ``fj``: the chain's frame+Jacobian function.
    Returns (q, frame) of the best iterate; at most ``max_iter`` evaluations."""
    q = [min(h, max(lo_, v)) for v, lo_, h in zip(q0, lo, hi, strict=True)]
    free = [i for i in range(len(q)) if i not in hold]
    out = fj(*q)
    r, J = task.rows(out, free)
    err = sum(v * v for v in r)
    lam = damping
    for _ in range(max_iter - 1):
        if task.met(out):
            break
        cols = list(zip(*J, strict=True))
        n = len(cols)
        A = [[0.0] * n for _ in range(n)]
        g = [0.0] * n
        for i in range(n):
            ci = cols[i]
            for j in range(i + 1):
                A[i][j] = A[j][i] = sum(map(mul, ci, cols[j]))
            A[i][i] += lam * (1.0 + A[i][i])
            g[i] = -sum(map(mul, ci, r))
        dq = _cholesky_solve(A, g)
        if dq is None:
            break
        step = max(abs(v) for v in dq)
        if step > 20.0:  # degrees: keep a step inside where the linearisation holds
            dq = [v * 20.0 / step for v in dq]
        qn = list(q)
        for i, v in zip(free, dq, strict=True):
            qn[i] = min(hi[i], max(lo[i], q[i] + v))
        on = fj(*qn)
        rn, Jn = task.rows(on, free)
        en = sum(v * v for v in rn)
        if en < err:
            q, out, r, J, err = qn, on, rn, Jn, en
            lam = max(lam * 0.1, 1e-12)
        else:
            lam *= 10.0
            if lam > 1e6 or step < 1e-13:
                break
    return q, out[:12]
