"""The scalar tick path's u ↔ θ as straight-line Python, generated once per hand.

A loop over the joints pays, per joint, for the iteration, unpacking six constants and the list's
growth; a function written out joint by joint with its constants as literals does not, and runs the
kinematics of a 15-joint hand in about half the time. The formulas are those of
``controller.model.kinematics`` (chord joints) and ``controller.model.linear`` (linear joints), the
same operations in the same order on the same constants (``repr`` of a float reads back exactly),
so every value is the one the loops gave. The text is built from numbers only: nothing from a file
other than floats reaches it.
"""
from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable, Sequence
from dataclasses import dataclass

TickFn = Callable[[Sequence[float]], list[float]]

# A path is written out once it has run this many times (or when ``prepare_tick`` asks): until then
# the loops serve, so that a posture or two asked for while planning or checking does not pay for
# compiling the code (a few ms a hand); a realtime source prepares it before its first tick.
GENERATE_AFTER = 64

RAD2DEG = 180.0 / math.pi
DEG2RAD = math.pi / 180.0


@dataclass(frozen=True)
class Chord:
    """A chord-model joint's tick constants (``Kinematics``)."""

    u0: float
    rate: float
    two_ell0: float
    inv4ab: float
    inv_rate: float
    ell0: float
    ell0_sq: float
    four_ab: float
    tdiv: float
    tmin: float
    tmax: float


@dataclass(frozen=True)
class Linear:
    """A linear joint's tick constants (``MixedKinematics``)."""

    u0: float
    n: float
    lo: float
    hi: float
    up: float
    down: float
    inv_up: float
    inv_down: float


def float_literal(x: float) -> str:
    """A float as a literal that reads back to the same double."""
    value = float(x)
    if not math.isfinite(value):
        raise ValueError(f"a tick constant must be finite, got {value!r}")
    return repr(value)


_f = float_literal   # short, for the generated lines below


def _header(name: str, n: int, what: str) -> list[str]:
    # check_tick_values inlined: the count, then NaN by the sum (as the loops checked it)
    return [f"def {name}(values):",
            f"    if len(values) != {n}:",
            f"        raise ValueError(f'expected {n} values, got {{len(values)}}')",
            "    total = sum(values)",
            "    if total != total:",
            f"        raise ValueError('{what} contains NaN')",
            "    " + "".join(f"x{i}, " for i in range(n)) + "= values"]


def _theta_chord(i: int, c: Chord) -> list[str]:
    x, u0 = f"x{i}", _f(c.u0)
    return [f"    if {x} >= {u0}:",
            f"        if {x} < 1.0:",
            f"            d = ({x} - {u0}) * {_f(c.rate)}",
            f"            q = d * ({_f(c.two_ell0)} - d) * {_f(c.inv4ab)}",
            f"            r = {_f(2.0 * RAD2DEG)} * asin(sqrt(q if q < 1.0 else 1.0))",
            f"            o{i} = r if r < {_f(c.tmax)} else {_f(c.tmax)}",
            "        else:",
            f"            o{i} = {_f(c.tmax)}",
            "    else:",
            f"        o{i} = ({u0} - ({x} if {x} > 0.0 else 0.0)) / {u0} * {_f(c.tmin)}"]


def _u_chord(i: int, c: Chord) -> list[str]:
    x, u0 = f"x{i}", _f(c.u0)
    return [f"    if {x} >= 0.0:",
            f"        if {x} < {_f(c.tmax)}:",
            f"            h = tan({_f(0.5 * DEG2RAD)} * {x})",
            f"            q = h * h / (h * h + 1.0) * {_f(c.four_ab)}",
            f"            r = {u0} + q / ({_f(c.ell0)} + sqrt({_f(c.ell0_sq)} - q)) * {_f(c.inv_rate)}",
            f"            o{i} = r if r < 1.0 else 1.0",
            "        else:",
            f"            o{i} = 1.0",
            "    else:",
            f"        o{i} = {u0} * (1.0 - ({x} if {x} > {_f(c.tmin)} else {_f(c.tmin)}) / {_f(c.tdiv)})"]


def _theta_linear(i: int, j: Linear) -> list[str]:
    x, u0, lo, hi = f"x{i}", _f(j.u0), _f(j.lo), _f(j.hi)
    return [f"    if {x} >= 1.0:",
            f"        o{i} = {hi}",
            f"    elif {x} <= 0.0:",
            f"        o{i} = {lo}",
            "    else:",
            f"        t = {_f(j.n)} + ({x} - {u0}) * {_f(j.up)} if {x} >= {u0} else {_f(j.n)} - ({u0} - {x}) * {_f(j.down)}",
            f"        o{i} = {lo} if t < {lo} else {hi} if t > {hi} else t"]


def _u_linear(i: int, j: Linear) -> list[str]:
    x, u0, lo, hi, n = f"x{i}", _f(j.u0), _f(j.lo), _f(j.hi), _f(j.n)
    top = u0 if j.n >= j.hi else "1.0"
    bottom = u0 if j.n <= j.lo else "0.0"
    return [f"    if {x} >= {hi}:",
            f"        o{i} = {top}",
            f"    elif {x} <= {lo}:",
            f"        o{i} = {bottom}",
            "    else:",
            f"        v = {u0} + ({x} - {n}) * {_f(j.inv_up)} if {x} >= {n} else {u0} - ({n} - {x}) * {_f(j.inv_down)}",
            f"        o{i} = 0.0 if v < 0.0 else 1.0 if v > 1.0 else v"]


def _compile(name: str, lines: list[str], n: int) -> TickFn:
    lines.append("    return [" + ", ".join(f"o{i}" for i in range(n)) + "]")
    namespace: dict[str, object] = {"asin": math.asin, "sqrt": math.sqrt, "tan": math.tan}
    exec(compile("\n".join(lines), f"<{name}>", "exec"), namespace)
    fn = namespace[name]
    assert callable(fn)
    return fn


def theta_tick_fn(joints: Sequence[Chord | Linear]) -> TickFn:
    """u (one per joint) → θ (degrees), plain floats: the tick path of the kinematics."""
    lines = _header("theta_tick", len(joints), "u")
    for i, j in enumerate(joints):
        lines += _theta_chord(i, j) if isinstance(j, Chord) else _theta_linear(i, j)
    return _compile("theta_tick", lines, len(joints))


def u_tick_fn(joints: Sequence[Chord | Linear]) -> TickFn:
    """θ (degrees, one per joint) → u, plain floats: the tick path's inverse."""
    lines = _header("u_tick", len(joints), "theta")
    for i, j in enumerate(joints):
        lines += _u_chord(i, j) if isinstance(j, Chord) else _u_linear(i, j)
    return _compile("u_tick", lines, len(joints))


@dataclass(frozen=True)
class TableBound:
    """One coupling bound as the tick sweep evaluates it: the joint it reads, the table, and the
    value beyond which it cannot bind (``cheap``)."""

    other: int
    xs: tuple[float, ...]
    ys: tuple[float, ...]
    slopes: tuple[float, ...]
    cheap: float


@dataclass(frozen=True)
class SweepJoint:
    """A coupled joint of the sweep, in its order: static range, lower and upper bounds."""

    joint: int
    lo: float
    hi: float
    lows: tuple[TableBound, ...]
    highs: tuple[TableBound, ...]


def clamp_settled_fn(lo: Sequence[float], hi: Sequence[float],
                     sweep: Sequence[SweepJoint]) -> Callable[[Sequence[float]], tuple[list[float], int, float]]:
    """θ* → (θ* clamped to the static ranges, how many joints of the sweep it would leave unmoved
    before moving one (``len(sweep)`` when it moves none), and where it moves that one).

    The first steps of ``Constraints.apply_tick`` written out: the clamp, the NaN check on it, and the
    first Gauss-Seidel sweep evaluated on the clamped posture, stopping at the first joint it would
    move (until then the sweep reads that very posture, so this is the same arithmetic). When it
    moves none, that posture is the result; otherwise the loop goes on after that joint."""
    n = len(lo)
    tables: list[TableBound] = []
    body = [f"        if len(theta) != {n}:",
            f"            raise ValueError(f'expected {n} angles, got {{len(theta)}}')",
            "        " + "".join(f"t{i}, " for i in range(n)) + "= theta"]
    for i in range(n):
        a, b = _f(lo[i]), _f(hi[i])
        body.append(f"        w{i} = {a} if t{i} < {a} else ({b} if t{i} > {b} else t{i})")
    body += ["        total = " + " + ".join(f"w{i}" for i in range(n)),
             "        if total != total:",
             "            raise ValueError('theta contains NaN')",
             "        want = [" + ", ".join(f"w{i}" for i in range(n)) + "]"]
    body_joints: list[int] = []
    for sj in sweep:
        body += [f"        v = w{sj.joint}", f"        lo = {_f(sj.lo)}", f"        hi = {_f(sj.hi)}"]
        for side, bounds in (("lo", sj.lows), ("hi", sj.highs)):
            for bnd in bounds:
                k, last = len(tables), len(bnd.xs) - 1
                tables.append(bnd)
                skip, tighter = ("<", ">") if side == "lo" else (">", "<")
                body += [f"        if v {skip} {_f(bnd.cheap)}:",          # else it cannot bind (the loop's cheap test)
                         f"            x = w{int(bnd.other)}",
                         f"            k = bis(xs{k}, x) - 1",
                         f"            y = {_f(bnd.ys[0])} if k < 0 else ({_f(bnd.ys[last])} if k >= {last} else "
                         f"sl{k}[k] * (x - xs{k}[k]) + ys{k}[k])",
                         f"            if y {tighter} {side}:",
                         f"                {side} = y"]
        body += ["        new = lo if v < lo else v", "        if new > hi:", "            new = hi",
                 "        if new != v:", f"            return want, {len(body_joints)}, new"]
        body_joints.append(sj.joint)
    lines = ["def make(bis, tables):"]
    lines += [f"    xs{k}, ys{k}, sl{k} = tables[{k}]" for k in range(len(tables))]
    lines += ["    def clamp_settled(theta):", *body, f"        return want, {len(sweep)}, 0.0", "    return clamp_settled"]
    namespace: dict[str, object] = {}
    exec(compile("\n".join(lines), "<clamp_settled>", "exec"), namespace)   # the text holds numbers only (see above)
    make = namespace["make"]
    assert callable(make)
    fn = make(bisect_right, [(t.xs, t.ys, t.slopes) for t in tables])
    assert callable(fn)
    return fn
