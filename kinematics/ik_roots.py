"""Small root finders used by the IK: a two-unknown fixed-point accelerator and the 1-D
bracketing (with folds and the edges of a valid region) for the pitch task. Plain floats."""

from __future__ import annotations

import math

FOLD_CHECK = 0.15  # |f| below which a local minimum without sign change is checked for a fold
EDGE_ZERO = 1e-3  # |f| at the edge of the valid region below which the edge is a candidate


def anderson(new, prev, old):
    """Next iterate of the fixed-point iteration x = G(x) in two unknowns from the last three
    points seen: each (f0, f1, g0, g1), residual f = G(x) - x and image G(x); ``prev`` and
    ``old`` (the two before ``new``) may be None early on. Two differences solve the 2x2
    secant system exactly; one (or a degenerate pair) gives a one-dimensional secant."""
    f0, f1, g0, g1 = new
    if prev is None:
        return g0, g1
    p0, p1, pg0, pg1 = prev
    a0, a1 = f0 - p0, f1 - p1
    ga0, ga1 = g0 - pg0, g1 - pg1
    if old is not None:
        r0, r1, rg0, rg1 = old
        b0, b1 = p0 - r0, p1 - r1
        det = a0 * b1 - a1 * b0
        if det * det > 1e-12 * (a0 * a0 + a1 * a1) * (b0 * b0 + b1 * b1):
            u = (f0 * b1 - f1 * b0) / det
            v = (a0 * f1 - a1 * f0) / det
            return g0 - u * ga0 - v * (pg0 - rg0), g1 - u * ga1 - v * (pg1 - rg1)
    den = a0 * a0 + a1 * a1
    if den == 0.0:
        return g0, g1
    u = (a0 * f0 + a1 * f1) / den
    return g0 - u * ga0, g1 - u * ga1


def brackets(f, xs, fs, zero: float = 1e-13, fold_check: float = FOLD_CHECK, vertex=None):
    """Sign changes of f between samples, plus the pairs of roots hiding at a fold: where
    |f| has a small local minimum without a sign change, the extremum is located (golden
    section) and, if it crosses zero, both sides are bracketed. None samples are skipped.
    The edges of the valid region where |f| < EDGE_ZERO come as (x, f, x, f) too: a root
    there may not cross zero before the edge (the caller polishes them). ``fold_check``: the
    |f| below which a local minimum is searched for a fold (in f's units). ``vertex``: when
    given, only minima whose parabola through the three samples comes within ``vertex`` of
    zero are searched (f smooth on the scale of the samples)."""
    xs, fs, edges = with_edges(f, xs, fs)
    n = len(xs)
    out = [(x, v, x, v) for x, v in zip(xs, fs, strict=True) if v is not None and abs(v) < zero]
    out += [(x, v, x, v) for x, v in edges if zero <= abs(v) < EDGE_ZERO]
    for i in range(n - 1):
        f0, f1 = fs[i], fs[i + 1]
        if f0 is not None and f1 is not None and ((f0 > 0) != (f1 > 0) or f1 == 0.0):
            out.append((xs[i], f0, xs[i + 1], f1))
    for i in range(n):
        fi = fs[i]
        if fi is None or fi == 0.0 or abs(fi) > fold_check:
            continue
        lo, hi = max(i - 1, 0), min(i + 1, n - 1)
        lo = i if fs[lo] is None else lo
        hi = i if fs[hi] is None else hi
        if lo == hi or any(
            (fs[j] > 0) != (fi > 0) or abs(fs[j]) < abs(fi) for j in (lo, hi) if j != i
        ):
            continue
        sign = 1.0 if fi > 0 else -1.0
        if vertex is not None and lo < i < hi:
            v = parabola_min(xs[lo], sign * fs[lo], xs[i], sign * fi, xs[hi], sign * fs[hi])
            if v > vertex:
                continue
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


def parabola_min(x0, f0, x1, f1, x2, f2) -> float:
    """The lowest value of the parabola through three points (-inf when it opens down)."""
    d01, d12 = (f1 - f0) / (x1 - x0), (f2 - f1) / (x2 - x1)
    a = (d12 - d01) / (x2 - x0)
    if a <= 0.0:
        return -math.inf
    b = d01 - a * (x0 + x1)  # f = a x^2 + b x + c
    xv = -b / (2.0 * a)
    return f1 + (xv - x1) * (a * (xv + x1) + b)


def edge_point(f, good: float, bad: float, fg: float, steps: int, fine: int, small: float):
    """The valid point next to the edge between a valid (``good``, f = ``fg``) and an
    invalid (``bad``, f None) sample, and f there: ``steps`` bisections, then ``fine`` more
    where |f| is below ``small`` (at an edge f changes like a square root, and a root can
    lie very close to it). Used by both pitch solvers."""
    for k in range(steps + fine):
        if k == steps and abs(fg) > small:
            break
        mid = 0.5 * (good + bad)
        fm = f(mid)
        if fm is None:
            bad = mid
        else:
            good, fg = mid, fm
    return good, fg


def with_edges(f, xs, fs, steps: int = 14, fine_steps: int = 32):
    """Insert, between a valid and an invalid (None) sample, the valid point next to the
    edge of the valid region (bisection): a root may sit between it and the last sample.
    Where f is small there (below FOLD_CHECK) ``fine_steps`` more: at a reach edge f changes
    like a square root, and a root can lie within 1e-6 degrees of the edge.
    Returns (xs, fs, the edge points as (x, f))."""
    nx, nf, edges = [xs[0]], [fs[0]], []
    for i in range(len(xs) - 1):
        (x0, f0), (x1, f1) = (xs[i], fs[i]), (xs[i + 1], fs[i + 1])
        if (f0 is None) != (f1 is None):
            good, bad = (x0, x1) if f1 is None else (x1, x0)
            fg = f0 if f1 is None else f1
            good, fg = edge_point(f, good, bad, fg, steps, fine_steps, FOLD_CHECK)
            nx.append(good)
            nf.append(fg)
            edges.append((good, fg))
        nx.append(x1)
        nf.append(f1)
    return nx, nf, edges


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
