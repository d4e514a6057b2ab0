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

from kinematics.chain import DEG, IDENTITY_BASE, Chain, Link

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
) -> str:
    """Source of a function returning the 12-value frame (x, y, z columns, then origin) of
    joints ``start..upto`` (from the base when start is 0, else from the frame before joint
    ``start``), then the tool when ``tool`` and the chain runs to its end.

    Arguments: ``q{i}`` (degrees) for the joints used, or with ``trig_args`` ``c{i}, s{i}``
    (cos and sin of the joint angle in radians, before sense and offset). With ``matrix`` it
    returns ``matrix(*row_major_16)`` instead (``matrix`` must be in the namespace); with
    ``position_only`` just the origin (x, y, z), unused temporaries dropped."""
    n = len(chain.links) if upto is None else upto
    em = Emitter()
    f = _base(chain, identity=start > 0)
    for i in range(start, n):
        c, s = _joint_cs(em, chain.links[i], str(i), trig_args)
        f = _step(em, f, chain.links[i], c, s)
    if tool and n == len(chain.links):
        c, s = _joint_cs(em, chain.tool, None, trig_args)
        f = _step(em, f, chain.tool, c, s)
    args = ", ".join(f"c{i}, s{i}" if trig_args else f"q{i}" for i in range(start, n))
    if matrix:
        rows = [[f[c_][r] for c_ in range(4)] for r in range(3)]
        flat = [em.out(v) for row in rows for v in row] + ["0.0", "0.0", "0.0", "1.0"]
        ret = f"matrix({', '.join(flat)})"
    elif position_only:
        ret = "(" + ", ".join(em.out(v) for v in f[3]) + ")"
    else:
        ret = "(" + ", ".join(em.out(v) for col in f for v in col) + ")"
    lines = _live(em.lines, ret) if position_only else em.lines
    body = "\n".join(f"    {ln}" for ln in lines)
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


def jacobian_source(chain: Chain, name: str) -> str:
    """Source of ``name(q0, ..., q4)`` returning ``matrix(*row_major_30)``: the (6, 5)
    geometric Jacobian of kinematics.jacobian (column i: sense_i [z x (p_tcp - o); z] of the
    frame before joint i) from one unrolled pass over the chain, constants folded."""
    em = Emitter()
    f = _base(chain, identity=False)
    before = []
    for i, link in enumerate(chain.links):
        before.append((f[2], f[3]))
        c, s = _joint_cs(em, link, str(i), False)
        f = _step(em, f, link, c, s)
    c, s = _joint_cs(em, chain.tool, None, False)
    p = _step(em, f, chain.tool, c, s)[3]
    cols = []
    for link, (z, o) in zip(chain.links, before, strict=True):
        k = 1.0 if link.scale > 0 else -1.0
        d = [em.add(p[j], (-o[j][0], o[j][1])) for j in range(3)]
        v = [
            em.lin(((z[1], d[2]), ((-z[2][0], z[2][1]), d[1]))),
            em.lin(((z[2], d[0]), ((-z[0][0], z[0][1]), d[2]))),
            em.lin(((z[0], d[1]), ((-z[1][0], z[1][1]), d[0]))),
        ]
        cols.append([(k * kv, nv) for kv, nv in (*v, *z)])
    flat = [em.out(cols[c_][r]) for r in range(6) for c_ in range(len(cols))]
    ret = f"matrix({', '.join(flat)})"
    body = "\n".join(f"    {ln}" for ln in _live(em.lines, ret))
    args = ", ".join(f"q{i}" for i in range(len(chain.links)))
    return f"def {name}({args}):\n{body}\n    return {ret}\n"


def compile_jacobian(chain: Chain, namespace: dict):
    """Compile jacobian_source; ``namespace`` supplies cos, sin and matrix."""
    ns = dict(namespace)
    exec(compile(jacobian_source(chain, "jac"), f"<jacobian {id(chain)}>", "exec"), ns)
    return ns["jac"]
