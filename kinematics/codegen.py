"""Specialise a chain's FK into straight-line Python source (constant folding included).

Why: the robot is data (any DH table), yet the scalar FK must run in a few microseconds and
the batch FK at millions of poses per second. Unrolling the DH products for one chain with its
constants folded in (zero lengths, +-90 degree twists and offsets, the identity base, senses)
removes most of the arithmetic. The same source runs on floats (``math``) and, elementwise,
on NumPy arrays. The generated code is pure arithmetic on its arguments; nothing else.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field

from kinematics.chain import DEG, IDENTITY_BASE, TWIST_0, Chain, Link

# A value is a known constant (name None) or coef * variable.
Value = tuple[float, str | None]
ZERO: Value = (0.0, None)
ONE: Value = (1.0, None)


def _fmt(k: float) -> str:
    return repr(float(k))


@dataclass
class Emitter:
    """Builds straight-line code; every non-trivial product/sum becomes one temporary."""

    lines: list[str] = field(default_factory=list)
    count: int = 0

    def temp(self, expr: str) -> Value:
        self.count += 1
        name = f"t{self.count}"
        self.lines.append(f"{name} = {expr}")
        return (1.0, name)

    def term(self, v: Value) -> str:
        k, n = v
        if n is None:
            return _fmt(k)
        if k == 1.0:
            return n
        if k == -1.0:
            return f"-{n}"
        return f"{_fmt(k)} * {n}"

    def mul(self, a: Value, b: Value) -> Value:
        (ka, na), (kb, nb) = a, b
        if ka == 0.0 or kb == 0.0:
            return ZERO
        if na is None or nb is None:
            return (ka * kb, na if nb is None else nb)
        return (ka * kb, self.temp(f"{na} * {nb}")[1])

    def add(self, *vals: Value) -> Value:
        const = sum(k for k, n in vals if n is None)
        terms = [(k, n) for k, n in vals if n is not None and k != 0.0]
        if not terms:
            return (const, None)
        if len(terms) == 1 and const == 0.0:
            return terms[0]
        parts = [self.term(t) for t in terms]
        if const:
            parts.append(_fmt(const))
        return self.temp(" + ".join(parts).replace("+ -", "- "))

    def lin(self, pairs) -> Value:
        """Sum of products as one expression (products of two variables inline)."""
        vals, inline = [], []
        for (ka, na), (kb, nb) in pairs:
            if ka == 0.0 or kb == 0.0:
                continue
            if na is not None and nb is not None:
                inline.append((ka * kb, f"{na} * {nb}"))
            else:
                vals.append((ka * kb, na if nb is None else nb))
        if not inline:
            return self.add(*vals)
        const = sum(k for k, n in vals if n is None)
        parts = [self.term(t) for t in inline + [(k, n) for k, n in vals if n is not None]]
        if const:
            parts.append(_fmt(const))
        return self.temp(" + ".join(parts).replace("+ -", "- "))

    def out(self, v: Value) -> str:
        return self.term(v)


def _exact(x: float) -> float:
    """Snap cos/sin of multiples of 90 degrees to exact 0/+-1."""
    r = round(x)
    return float(r) if abs(x - r) < 1e-15 else x


def _joint_cs(em: Emitter, link: Link, name: str | None, trig_args: bool):
    """(cos theta, sin theta) for theta = sense * x + offset, x the joint angle in radians.

    With ``trig_args`` the function receives cos x and sin x as ``c{i}, s{i}``; otherwise it
    computes them from the degrees argument ``q{i}``. Sense and offset fold into constants."""
    co, so = _exact(math.cos(link.offset)), _exact(math.sin(link.offset))
    if name is None:  # fixed row (tool)
        return (co, None), (so, None)
    if trig_args:
        c, s = (1.0, f"c{name}"), (1.0, f"s{name}")
    else:
        x = em.temp(f"q{name} * {_fmt(DEG)}")[1]
        c, s = (1.0, em.temp(f"cos({x})")[1]), (1.0, em.temp(f"sin({x})")[1])
    sense = 1.0 if link.scale > 0 else -1.0
    return (
        em.add(em.mul(c, (co, None)), em.mul(s, (-sense * so, None))),
        em.add(em.mul(s, (sense * co, None)), em.mul(c, (so, None))),
    )


def _pair_cs(em: Emitter, chain: Chain, i: int, trig_args: bool, cs_i):
    """(cos, sin) of theta_i + theta_{i+1}: two parallel joints (link i's twist is 0) turn
    the frame after joint i + 1 by their sum. Scalar code takes the trig of the summed angle
    (one call each instead of rotating every column twice); with ``trig_args`` the sum
    formulas on the given cos and sin."""
    li, lj = chain.links[i], chain.links[i + 1]
    if trig_args:
        (ci, si), (cj, sj) = cs_i, _joint_cs(em, lj, str(i + 1), True)
        return (
            em.lin(((ci, cj), ((-si[0], si[1]), sj))),
            em.lin(((si, cj), (ci, sj))),
        )
    off = li.offset + lj.offset
    if li.scale == lj.scale:
        angle = f"(q{i} + q{i + 1}) * {_fmt(li.scale)}"
    else:
        angle = f"q{i} * {_fmt(li.scale)} + q{i + 1} * {_fmt(lj.scale)}"
    x = em.temp(f"{angle} + {_fmt(off)}" if off else angle)[1]
    return (1.0, em.temp(f"cos({x})")[1]), (1.0, em.temp(f"sin({x})")[1])


def _step(em: Emitter, f, link: Link, c: Value, s: Value):
    x, y, z, p = f
    nx = [em.lin(((c, x[i]), (s, y[i]))) for i in range(3)]
    u = [em.lin(((c, y[i]), ((-s[0], s[1]), x[i]))) for i in range(3)]
    a, d = (link.a, None), (link.d, None)
    np_ = [em.add(p[i], em.mul(a, nx[i]), em.mul(d, z[i])) for i in range(3)]
    ca, sa = (_exact(link.ca), None), (_exact(link.sa), None)
    ny = [em.lin(((ca, u[i]), (sa, z[i]))) for i in range(3)]
    nz = [em.lin(((ca, z[i]), ((-sa[0], None), u[i]))) for i in range(3)]
    return nx, ny, nz, np_


def _base(chain: Chain, identity: bool):
    b = IDENTITY_BASE if identity else chain.base
    col = [[(_exact(b[3 * r + c_]), None) for r in range(3)] for c_ in range(3)]
    return col[0], col[1], col[2], [(b[9], None), (b[10], None), (b[11], None)]


def _walk(em: Emitter, chain: Chain, start: int, n: int, trig_args: bool, tool: bool):
    """The frame (x, y, z columns, origin) after joints start..n-1 (and the tool), plus the
    (z, origin) of the frame before each of those joints, and the finishing map.

    From the base (start 0) joint 1's rotation is applied last: the rest of the chain is
    walked in the frame ``B Rz(theta1)`` (B the base), where the columns keep their zeros
    (constant folding drops most products), and ``finish(v, point)`` maps a vector of that
    frame to the base frame (one planar rotation, then B). Two parallel joints in a row
    (twist 0) are walked as one rotation by their summed angle (see _pair_cs)."""
    links = chain.links
    defer = start == 0 and n > 0
    f = _base(chain, identity=True) if defer else _base(chain, identity=start > 0)
    before = []
    i = start
    first = None
    while i < n:
        link = links[i]
        if defer and i == 0:
            first = _joint_cs(em, link, "0", trig_args)
            before.append((f[2], f[3]))
            f = _step(em, f, link, ONE, ZERO)
            i += 1
            continue
        if link.kind == TWIST_0 and i + 1 < n:
            x, y, z, p = f
            cs = _joint_cs(em, link, str(i), trig_args) if trig_args or link.a else None
            if link.a:
                c, s = cs
                nx = [em.lin(((c, x[j]), (s, y[j]))) for j in range(3)]
                p = [em.add(p[j], em.mul((link.a, None), nx[j])) for j in range(3)]
            p = [em.add(p[j], em.mul((link.d, None), z[j])) for j in range(3)]
            before.append((z, f[3]))
            before.append((z, p))
            c, s = _pair_cs(em, chain, i, trig_args, cs)
            f = _step(em, (x, y, z, p), links[i + 1], c, s)
            i += 2
            continue
        before.append((f[2], f[3]))
        c, s = _joint_cs(em, link, str(i), trig_args)
        f = _step(em, f, link, c, s)
        i += 1
    if tool and n == len(links):
        c, s = _joint_cs(em, chain.tool, None, trig_args)
        f = _step(em, f, chain.tool, c, s)

    if not defer:
        return f, before, lambda v, point=False: v
    (c1, s1) = first
    bx, by, bz, bp = _base(chain, identity=False)

    def finish(v, point=False):
        r0 = em.lin(((c1, v[0]), ((-s1[0], s1[1]), v[1])))
        r1 = em.lin(((s1, v[0]), (c1, v[1])))
        r = (r0, r1, v[2])
        out = []
        for j in range(3):
            terms = [(bx[j], r[0]), (by[j], r[1]), (bz[j], r[2])]
            if point:
                terms.append((bp[j], ONE))
            out.append(em.lin(terms))
        return out

    return f, before, finish


def chain_source(
    chain: Chain,
    name: str,
    *,
    start: int = 0,
    upto: int | None = None,
    tool: bool = True,
    trig_args: bool = False,
    matrix: bool = False,
    position_only: bool = False,
    wrap: str = "matrix({})",
) -> str:
    """Source of a function returning the 12-value frame (x, y, z columns, then origin) of
    joints ``start..upto`` (from the base when start is 0, else from the frame before joint
    ``start``), then the tool when ``tool`` and the chain runs to its end.

    Arguments: ``q{i}`` (degrees) for the joints used, or with ``trig_args`` ``c{i}, s{i}``
    (cos and sin of the joint angle in radians, before sense and offset). With ``matrix`` it
    returns ``matrix(*row_major_16)`` instead (``matrix`` must be in the namespace; ``wrap``
    replaces that call, ``{}`` standing for the 16 values); with
    ``position_only`` just the origin (x, y, z). Unused temporaries are dropped."""
    n = len(chain.links) if upto is None else upto
    em = Emitter()
    f, _before, finish = _walk(em, chain, start, n, trig_args, tool)
    if position_only:
        f = (None, None, None, finish(f[3], True))
    else:
        f = (finish(f[0]), finish(f[1]), finish(f[2]), finish(f[3], True))
    args = ", ".join(f"c{i}, s{i}" if trig_args else f"q{i}" for i in range(start, n))
    if matrix:
        rows = [[f[c_][r] for c_ in range(4)] for r in range(3)]
        flat = [em.out(v) for row in rows for v in row] + ["0.0", "0.0", "0.0", "1.0"]
        ret = wrap.format(", ".join(flat))
    elif position_only:
        ret = "(" + ", ".join(em.out(v) for v in f[3]) + ")"
    else:
        ret = "(" + ", ".join(em.out(v) for col in f for v in col) + ")"
    body = "\n".join(f"    {ln}" for ln in _live(em.lines, ret))
    return f"def {name}({args}):\n{body}\n    return {ret}\n"


def _live(lines: list[str], ret: str) -> list[str]:
    """Drop assignments whose temporaries the return expression does not need."""
    need = set(re.findall(r"\bt\d+\b", ret))
    kept = []
    for ln in reversed(lines):
        name, expr = ln.split(" = ", 1)
        if name in need:
            kept.append(ln)
            need.update(re.findall(r"\bt\d+\b", expr))
    return kept[::-1]


def compile_chain(chain: Chain, namespace: dict | None = None, **kw):
    """Compile chain_source; cos/sin come from ``namespace`` (default: math)."""
    src = chain_source(chain, "frame", **kw)
    ns = {"cos": math.cos, "sin": math.sin} if namespace is None else dict(namespace)
    exec(compile(src, f"<chain {id(chain)}>", "exec"), ns)
    return ns["frame"]


def jacobian_source(
    chain: Chain, name: str, *, with_frame: bool = False, wrap: str = "matrix({})"
) -> str:
    """Source of ``name(q0, ..., q4)`` returning ``matrix(*row_major_30)``: the (6, 5)
    geometric Jacobian of kinematics.jacobian (column i: sense_i [z x (p_tcp - o); z] of the
    frame before joint i) from one unrolled pass over the chain, constants folded. The
    columns are formed in _walk's frame and mapped to the base frame after.

    ``with_frame``: return a plain 42-tuple instead, the TCP frame (12 values as
    chain_source) then the Jacobian row-major per degree of joint angle (the damped least
    squares of kinematics.ik.numeric)."""
    em = Emitter()
    n = len(chain.links)
    f, before, finish = _walk(em, chain, 0, n, False, True)
    p = f[3]
    cols = []
    for link, (z, o) in zip(chain.links, before, strict=True):
        k = 1.0 if link.scale > 0 else -1.0
        if with_frame:
            k = link.scale
        d = [em.add(p[j], (-o[j][0], o[j][1])) for j in range(3)]
        v = [
            em.lin(((z[1], d[2]), ((-z[2][0], z[2][1]), d[1]))),
            em.lin(((z[2], d[0]), ((-z[0][0], z[0][1]), d[2]))),
            em.lin(((z[0], d[1]), ((-z[1][0], z[1][1]), d[0]))),
        ]
        cols.append([(k * kv, nv) for kv, nv in (*finish(v), *finish(z))])
    flat = [em.out(cols[c_][r]) for r in range(6) for c_ in range(len(cols))]
    if with_frame:
        frame = [*finish(f[0]), *finish(f[1]), *finish(f[2]), *finish(p, True)]
        ret = f"({', '.join([em.out(v) for v in frame] + flat)})"
    else:
        ret = wrap.format(", ".join(flat))
    body = "\n".join(f"    {ln}" for ln in _live(em.lines, ret))
    args = ", ".join(f"q{i}" for i in range(n))
    return f"def {name}({args}):\n{body}\n    return {ret}\n"


def compile_jacobian(chain: Chain, namespace: dict, **kw):
    """Compile jacobian_source; ``namespace`` supplies cos, sin and matrix (or what
    ``wrap`` calls)."""
    ns = dict(namespace)
    src = jacobian_source(chain, "jac", **kw)
    exec(compile(src, f"<jacobian {id(chain)}>", "exec"), ns)
    return ns["jac"]
