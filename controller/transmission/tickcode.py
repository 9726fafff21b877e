"""The tick path's goal ticks and clamp as straight-line Python, generated once per mapping.

``TendonMapping.goal_ticks`` and ``clamp`` as loops pay, per servo, for the iteration and for
unpacking its constants; written out servo by servo with the constants as literals they take about
half the time. Each servo's arithmetic is the loop's, in its order (a tendon servo's
``zero + Σ k_j·θ_j`` left to right, then ``round``; a linear servo's ``(lo + (θ − q0)·r) / scale``,
then ``int`` or ``round``), so every goal is the one the loops gave. Only numbers reach the text.
"""
from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from controller.model.tickcode import float_literal as _f

GoalFn = Callable[[Sequence[float]], list[int]]
ClampFn = Callable[[Sequence[int]], "tuple[list[int], int] | None"]   # None: not this many servos


@dataclass(frozen=True)
class TendonGoal:
    """``round(zero + Σ k·θ[j])``, the terms in this order."""

    zero: float
    terms: tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class LinearGoal:
    """``q = θ[j]`` (one joint) or ``0 + Σ c·θ[j]``; ``d = (q_hi − q)·r`` (inverted) or ``(q − q_lo)·r``;
    ``(lo + d) / scale``, truncated or rounded."""

    coeffs: tuple[tuple[int, float], ...]
    q_lo: float
    q_hi: float
    inverted: bool
    lo_rad: float
    ratio: float
    scale: float
    truncate: bool


@dataclass(frozen=True)
class FastGoal:
    """A 1:1 servo as the folded path writes it: ``(lo + (θ[j] − q0)·r) / scale`` (r < 0 when inverted)."""

    joint: int
    q0: float
    r: float
    lo_rad: float
    scale: float
    truncate: bool


def _goal(i: int, g: TendonGoal | LinearGoal | FastGoal) -> str:
    if isinstance(g, TendonGoal):
        acc = _f(g.zero)
        for j, k in g.terms:
            acc = f"({acc} + {_f(k)} * t[{int(j)}])"
        return f"    g{i} = round({acc})"
    if isinstance(g, FastGoal):
        x = f"({_f(g.lo_rad)} + (t[{int(g.joint)}] - {_f(g.q0)}) * {_f(g.r)}) / {_f(g.scale)}"
        return f"    g{i} = {'int' if g.truncate else 'round'}({x})"
    if len(g.coeffs) == 1:
        q = f"t[{int(g.coeffs[0][0])}]"
    else:
        q = "0"
        for j, c in g.coeffs:
            q = f"({q} + {_f(c)} * t[{int(j)}])"
    d = f"(({_f(g.q_hi)} - {q}) * {_f(g.ratio)})" if g.inverted else f"(({q} - {_f(g.q_lo)}) * {_f(g.ratio)})"
    return f"    g{i} = {'int' if g.truncate else 'round'}(({_f(g.lo_rad)} + {d}) / {_f(g.scale)})"


def _compile(name: str, lines: list[str]) -> Callable:
    namespace: dict[str, object] = {}
    exec(compile("\n".join(lines), f"<{name}>", "exec"), namespace)
    fn = namespace[name]
    assert callable(fn)
    return fn


def goal_ticks_fn(servos: Sequence[TendonGoal | LinearGoal | FastGoal]) -> GoalFn:
    """θ (degrees, channel order) → goal ticks in servo order, not clamped."""
    lines = ["def goal_ticks(t):"] + [_goal(i, g) for i, g in enumerate(servos)]
    lines.append("    return [" + ", ".join(f"g{i}" for i in range(len(servos))) + "]")
    return _compile("goal_ticks", lines)


def clamp_fn(limits: Sequence[tuple[int, int]]) -> ClampFn:
    """Ticks → (ticks forced into each servo's [min, max], how many were moved)."""
    n = len(limits)
    lines = ["def clamp(ticks):",
             f"    if len(ticks) != {n}:",        # the loop zipped: a shorter list gave a shorter result
             "        return None",
             "    " + "".join(f"a{i}, " for i in range(n)) + "= ticks"]
    for i, (lo, hi) in enumerate(limits):
        lo_s, hi_s = str(int(lo)), str(int(hi))
        lines.append(f"    c{i} = {lo_s} if a{i} < {lo_s} else ({hi_s} if a{i} > {hi_s} else a{i})")
    out = ", ".join(f"c{i}" for i in range(n))
    moved = " + ".join(f"(c{i} != a{i})" for i in range(n)) or "0"
    lines += [f"    out = [{out}]", f"    return out, {moved}"]
    return _compile("clamp", lines)
