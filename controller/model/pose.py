"""The pose pipeline: contractions u → joint angles θ → dip rule → constraints (one tick, or vectorized).

Order of one evaluation:

1. ``θ* = kinematics(u)`` for all 15 channels (docs/design.md §2, exact);
2. the hand's rules (``HandModel.rules``): a passive joint always gets ``θ = k·θ_of``; a driven joint
   with a rule (a long finger's dip: eq. (2), ``θ_dip = 2/3 θ_pip``) gets it when the motion does not
   write that channel (in angle space);
3. the hand's constraints (static limits, coupling bounds) make the posture feasible;
4. if the constraints moved a ruled finger's pip, its dip follows the new pip again (the rule couples
   the real joints, so a blocked pip also stops the dip), and the constraints are applied once more.
   The result is feasible, and a feasible, rule-abiding input comes out unchanged.

``active`` reports which constraints acted at that instant (for logs and plots), by the hand's
constraint names, as the constraint engine reports them.
"""
from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from controller.model.hand import HandModel

DIP_RATIO = 2.0 / 3.0   # paper eq. (2)


class Pose:
    """u → θ for one hand and one motion (which channels the motion writes decides the dip rule)."""

    def __init__(self, hand: HandModel, given: Iterable[str]) -> None:
        self.hand = hand
        self.kinematics = hand.kinematics
        self.constraints = hand.constraints
        self.names: tuple[str, ...] = tuple(self.constraints.names)
        given = frozenset(given)
        channels = hand.channels
        rules = [r for r in hand.rules if r.always or channels[r.joint] not in given]
        self.ruled: tuple[str, ...] = tuple(channels[r.joint] for r in rules)
        self.ruled_fingers: tuple[str, ...] = tuple(dict.fromkeys(c.split(".", 1)[0] for c in self.ruled))
        # (of, joint, k) per rule; one k for all (the default hand: 2/3) keeps a scalar multiply
        self._rule = [(r.of, r.joint, r.k) for r in rules]
        self._pips = np.array([p for p, _, _ in self._rule], dtype=int)
        self._dips = np.array([d for _, d, _ in self._rule], dtype=int)
        ks = {k for _, _, k in self._rule}
        self._k_rows: float | np.ndarray = ks.pop() if len(ks) == 1 else np.array([[k] for _, _, k in self._rule])

    # ------------------------------------------------------------------------------ one tick
    def prepare_tick(self) -> None:
        """Write the tick path's code now (kinematics and constraints), before a realtime loop's
        first tick, instead of after its first ``tickcode.GENERATE_AFTER`` ticks."""
        for part in (self.kinematics, self.constraints):
            prepare = getattr(part, "prepare_tick", None)
            if prepare is not None:
                prepare()

    def desired_tick(self, u: Sequence[float]) -> list[float]:
        """θ* after kinematics and the dip rule, before constraints (degrees)."""
        theta = self.kinematics.theta_deg_tick(u)         # a fresh list: the rule may write into it
        for p, d, k in self._rule:
            theta[d] = k * theta[p]
        return theta

    def theta_deg_tick(self, u: Sequence[float]) -> tuple[list[float], tuple[str, ...]]:
        """Feasible joint angles (degrees, channel order) and the names of the constraints that acted."""
        return self._feasible(self.desired_tick(u))

    def feasible_tick(self, theta: Sequence[float]) -> tuple[list[float], tuple[str, ...]]:
        """Joint angles (deg) → the rules, then the constraints: what the hand makes of a posture."""
        desired = list(theta)
        for p, d, k in self._rule:
            desired[d] = k * desired[p]
        return self._feasible(desired)

    def _feasible(self, desired: list[float]) -> tuple[list[float], tuple[str, ...]]:
        theta, active = self.constraints.apply_tick(desired)
        if self._rule:
            moved = False
            for p, d, k in self._rule:
                want = k * theta[p]
                if want != theta[d]:
                    theta[d] = want
                    moved = True
            if moved:
                theta, again = self.constraints.apply_tick(theta)
                if again:
                    active = tuple(dict.fromkeys((*active, *again)))
        return theta, active

    def u_from_theta_tick(self, theta: Sequence[float]) -> list[float]:
        """Back to contractions (the exact inverse of the kinematics)."""
        return list(self.kinematics.u_from_theta_tick(theta))

    # ------------------------------------------------------------------------------ vectorized
    # ``*_rows`` work on (channels, N) arrays, one contiguous row per channel: the layout the
    # kinematics and constraints compute in, which the render keeps from sampling to u. ``*_many``
    # take and give (N, channels).
    def desired_rows(self, u: np.ndarray) -> np.ndarray:
        """``(channels, N)`` θ* after kinematics and the dip rule, before constraints."""
        theta = self.kinematics.theta_deg_rows(u)
        self._dip_rule_rows(theta)
        return theta

    def _dip_rule_rows(self, theta: np.ndarray) -> None:
        """The dip rule on rows, in place: each ruled dip is k times its pip."""
        if self._rule:
            theta[self._dips] = self._k_rows * theta[self._pips]

    def constrain_rows(self, desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraints (and the dip rule's follow-up) on ``(channels, N)`` desired angles; ``active`` is (N, names)."""
        theta, active = self.constraints.apply_rows(desired)
        self._follow_rule(theta, active)
        return theta, active

    def _follow_rule(self, theta: np.ndarray, active: np.ndarray) -> None:
        """Step 4: where the constraints moved a ruled pip, its dip follows and the constraints run again."""
        if self._rule:
            want = self._k_rows * theta[self._pips]
            moved = np.any(want != theta[self._dips], axis=0)
            if moved.any():
                fixed = theta[:, moved]
                fixed[self._dips] = want[:, moved]
                again, again_active = self.constraints.apply_rows(fixed)
                theta[:, moved] = again
                active[moved] |= again_active

    def u_from_theta_rows(self, theta: np.ndarray) -> np.ndarray:
        """``(channels, N)`` angles → contractions (the exact inverse of the kinematics)."""
        return self.kinematics.u_from_theta_rows(theta)

    def rows_into(self, u: np.ndarray, theta_desired: np.ndarray, theta: np.ndarray, u_out: np.ndarray,
                  active: np.ndarray, work: np.ndarray, mask: np.ndarray) -> None:
        """The render's pose stages on one block of ``(channels, M)`` rows ``u``: θ* (``desired_rows``),
        θ and ``active`` (``constrain_rows``), u of θ (``u_from_theta_rows``), the same values, written
        into the caller's arrays and computed in ``work`` ((3, channels, M) float) and ``mask``
        ((channels, M) bool), which the render reuses block after block instead of allocating."""
        self.kinematics.theta_rows_into(u, theta_desired, work, mask)
        self._dip_rule_rows(theta_desired)
        self.constraints.apply_rows_into(theta_desired, theta, active, work[0])
        self._follow_rule(theta, active)
        self.kinematics.u_rows_into(theta, u_out, work, mask)

    def desired_many(self, u: np.ndarray) -> np.ndarray:
        """``(N, channels)`` θ* after kinematics and the dip rule, before constraints."""
        return np.ascontiguousarray(self.desired_rows(np.asarray(u, dtype=float).T).T)

    def theta_deg_many(self, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(θ (N, channels), active (N, n_constraints) bool)``; row k equals ``theta_deg_tick(u[k])``."""
        theta, active = self.constrain_rows(self.desired_rows(np.asarray(u, dtype=float).T))
        return np.ascontiguousarray(theta.T), active

    def constrain_many(self, desired: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Constraints (and the dip rule's follow-up) on desired angles ``(N, channels)``."""
        theta, active = self.constrain_rows(np.ascontiguousarray(np.asarray(desired, dtype=float).T))
        return np.ascontiguousarray(theta.T), active

    def u_from_theta_many(self, theta: np.ndarray) -> np.ndarray:
        return np.asarray(self.kinematics.u_from_theta(theta), dtype=float)

    def active_names(self, active_row: Sequence[bool]) -> tuple[str, ...]:
        return tuple(n for n, on in zip(self.names, active_row, strict=False) if on)
