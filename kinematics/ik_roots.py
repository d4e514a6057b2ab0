"""Small root finders used by the IK: a two-unknown fixed-point accelerator and the 1-D
bracketing (with folds and the edges of a valid region) for the pitch task. Plain floats."""

from __future__ import annotations

import math

FOLD_CHECK = 0.15  # |f| below which a local minimum without sign change is checked for a fold


def anderson(fs, gs):
    """Next iterate from the residuals f = G(x) - x and images G(x) seen so far (2D)."""
    f, gx = fs[-1], gs[-1]
    if len(fs) < 2:
        return gx
    if len(fs) > 3:
        del fs[0], gs[0]
    a = (f[0] - fs[-2][0], f[1] - fs[-2][1])
    ga = (gx[0] - gs[-2][0], gx[1] - gs[-2][1])
    if len(fs) >= 3:  # two differences: solve the 2x2 system exactly
        b = (fs[-2][0] - fs[-3][0], fs[-2][1] - fs[-3][1])
        gb = (gs[-2][0] - gs[-3][0], gs[-2][1] - gs[-3][1])
        det = a[0] * b[1] - a[1] * b[0]
        scale = (a[0] * a[0] + a[1] * a[1]) * (b[0] * b[0] + b[1] * b[1])
        if det * det > 1e-12 * scale:
            u = (f[0] * b[1] - f[1] * b[0]) / det
            v = (a[0] * f[1] - a[1] * f[0]) / det
            return (gx[0] - u * ga[0] - v * gb[0], gx[1] - u * ga[1] - v * gb[1])
    den = a[0] * a[0] + a[1] * a[1]
    if den == 0.0:
        return gx
    u = (a[0] * f[0] + a[1] * f[1]) / den
    return (gx[0] - u * ga[0], gx[1] - u * ga[1])


def brackets(f, xs, fs, zero: float = 1e-13):
    """Sign changes of f between samples, plus the pairs of roots hiding at a fold: where
    |f| has a small local minimum without a sign change, the extremum is located (golden
    section) and, if it crosses zero, both sides are bracketed. None samples are skipped."""
    xs, fs = with_edges(f, xs, fs)
    n = len(xs)
    out = [(x, v, x, v) for x, v in zip(xs, fs, strict=True) if v is not None and abs(v) < zero]
    for i in range(n - 1):
        f0, f1 = fs[i], fs[i + 1]
        if f0 is not None and f1 is not None and ((f0 > 0) != (f1 > 0) or f1 == 0.0):
            out.append((xs[i], f0, xs[i + 1], f1))
    for i in range(n):
        fi = fs[i]
        if fi is None or fi == 0.0 or abs(fi) > FOLD_CHECK:
            continue
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        lo = i if fs[lo] is None else lo
        hi = i if fs[hi] is None else hi
        if lo == hi or any(
            (fs[j] > 0) != (fi > 0) or abs(fs[j]) < abs(fi) for j in (lo, hi) if j != i
        ):
            continue
        sign = 1.0 if fi > 0 else -1.0
        xm, fm = golden_min(signed(f, sign), xs[lo], xs[hi])
        if xm is not None and abs(fm) < zero:  # a tangent (double) root
            out.append((xm, sign * fm, xm, sign * fm))
        elif xm is not None and fm < 0.0:
            fmv = sign * fm
            if lo != i or xs[lo] < xm:
                out.append((xs[lo], fs[lo] if lo != i else fi, xm, fmv))
            if hi != i or xs[hi] > xm:
                out.append((xm, fmv, xs[hi], fs[hi] if hi != i else fi))
    return out


def with_edges(f, xs, fs, steps: int = 14):
    """Insert, between a valid and an invalid (None) sample, the valid point next to the
    edge of the valid region (bisection): a root may sit between it and the last sample."""
    nx, nf = [xs[0]], [fs[0]]
    for i in range(len(xs) - 1):
        (x0, f0), (x1, f1) = (xs[i], fs[i]), (xs[i + 1], fs[i + 1])
        if (f0 is None) != (f1 is None):
            good, bad = (x0, x1) if f1 is None else (x1, x0)
            fg = f0 if f1 is None else f1
            for _ in range(steps):
                mid = 0.5 * (good + bad)
                fm = f(mid)
                if fm is None:
                    bad = mid
                else:
                    good, fg = mid, fm
            nx.append(good)
            nf.append(fg)
        nx.append(x1)
        nf.append(f1)
    return nx, nf


def signed(f, sign: float):
    def g(x):
        v = f(x)
        return None if v is None else sign * v

    return g


def golden_min(f, a, b, iters: int = 60):
    """Minimum of f on [a, b] by golden-section search: (x, f(x)), or (None, None)."""
    r = (math.sqrt(5.0) - 1.0) / 2.0
    c, d = b - r * (b - a), a + r * (b - a)
    fc, fd = f(c), f(d)
    for _ in range(iters):
        if fc is None or fd is None:
            return None, None
        if fc < 0.0 or fd < 0.0:
            break
        if fc < fd:
            b, d, fd = d, c, fc
            c = b - r * (b - a)
            fc = f(c)
        else:
            a, c, fc = c, d, fd
            d = a + r * (b - a)
            fd = f(d)
        if b - a < 1e-9:
            break
    if fc is None or fd is None:
        return None, None
    return (c, fc) if fc < fd else (d, fd)


def bracketed_root(f, x0, f0, x1, f1, tol=1e-12):
    """Illinois (modified regula falsi) root of f in [x0, x1]; f0, f1 of opposite sign."""
    if f0 == 0.0 or x0 == x1:
        return x0
    if f1 == 0.0:
        return x1
    side = 0
    for _ in range(80):
        x = x1 - f1 * (x1 - x0) / (f1 - f0)
        fx = f(x)
        if fx is None:
            return None
        if abs(fx) < 1e-15 or abs(x1 - x0) < tol:
            return x
        if (fx > 0) == (f1 > 0):
            x1, f1 = x, fx
            if side == -1:
                f0 *= 0.5
            side = -1
        else:
            x0, f0 = x, fx
            if side == 1:
                f1 *= 0.5
            side = 1
    return x
