"""Goal positions of ``SdkBus``: goal limits, the goals checked and encoded (one ``struct`` call
for a plain hand, per servo otherwise), prepared ahead, and sent in one sync write.
"""
from __future__ import annotations

import operator
import struct
from collections.abc import Callable, Mapping

from controller.bus.base import GoalLimitError, PreparedGoals
from controller.bus.codecs import Encoding
from controller.bus.sdkcore import _GoalEncoder, _GoalPlan
from controller.bus.sdkread import SdkStateReads
from controller.bus.sdktypes import QuietPort
from controller.bus.tables import Reg


class SdkGoals(SdkStateReads):
    """Checking, encoding and sending goal positions."""

    def set_goal_limits(self, limits: Mapping[int, tuple[int, int]]) -> None:
        checked = {}
        for sid, (lo, hi) in limits.items():
            self._model(sid)
            if lo > hi:
                raise ValueError(f"servo {sid}: goal limits {lo}..{hi} are empty")
            checked[sid] = (int(lo), int(hi))
        self._goal_limits = checked
        self._goal_plans.clear()
        self._goal_generation += 1

    def write_goals(self, goals: Mapping[int, int]) -> None:
        """Sync-write goal positions (signed ticks). Nothing is sent if any goal is refused."""
        self._require_open()
        if not goals:
            return
        self._send_goals(*self._encode_goals(goals))

    def prepare_goals(self, goals: Mapping[int, int]) -> PreparedGoals:
        """Goals checked and encoded now (the whole packet, CRC included, where the packet handler
        builds one); ``write_prepared`` then only writes it. Tied to the goal limits and servos of
        this moment: if either changes before the send, the goals are encoded again."""
        self._require_open()
        goals = dict(goals)
        if not goals:
            return PreparedGoals(goals)
        address, size, param = self._encode_goals(goals)
        build = getattr(self._ph, "build_sync_write", None)
        packet = build(address, size, param) if build is not None else None
        return PreparedGoals(goals, (self._goal_generation, address, size, param, packet))

    def write_prepared(self, prepared: PreparedGoals) -> None:
        wire = prepared.wire
        if not isinstance(wire, tuple) or wire[0] != self._goal_generation:
            self.write_goals(prepared.goals)   # limits or servos changed since (or nothing to send)
            return
        _, address, size, param, packet = wire
        if packet is None:
            self._send_goals(address, size, param)
        else:
            self._send_goals_with(lambda port: self._ph.send_broadcast(port, packet))

    def _encode_goals(self, goals: Mapping[int, int]) -> tuple[int, int, list[int] | bytes]:
        """(address, size, sync-write parameters) for ``goals``; the errors ``write_goals`` documents."""
        ids = tuple(goals)
        try:
            plan = self._goal_plans[ids]
        except KeyError:
            plan = self._goal_plans[ids] = self._goal_plan(ids)
        if plan is not None:
            values = list(goals.values())
            for value, lo, hi in zip(values, plan.lo, plan.hi, strict=True):
                if not lo <= value <= hi:
                    break     # the per-servo path below names the goal and the limit it breaks
            else:
                flat = plan.flat.copy()
                flat[1::2] = values
                try:
                    return plan.address, plan.size, plan.body.pack(*flat)
                except struct.error:
                    pass      # not an int: the per-servo path raises the TypeError
        encoders = self._goal_encoders
        limits = self._goal_limits
        param: list[int] = []
        enc = None
        for sid, goal in goals.items():
            enc = encoders.get(sid) or self._goal_encoder(sid)
            goal = operator.index(goal)
            lim = limits.get(sid)
            if lim is not None and not lim[0] <= goal <= lim[1]:
                raise GoalLimitError(sid, goal, lim[0], lim[1])
            _, reg_codec, lo, hi, mask, codec, size, order = enc
            word = ((codec or reg_codec).encode_word(goal) if codec is not None or not lo <= goal <= hi
                    else goal & mask)
            param.append(sid)
            param += word.to_bytes(size, order)
        assert enc is not None
        return enc.address, enc.size, param

    def _send_goals(self, address: int, size: int, param: list[int] | bytes) -> None:
        """One sync write of encoded goals (id, value bytes per servo); no reply comes."""
        self._send_goals_with(lambda port: self._ph.syncWriteTxOnly(port, address, size, param, len(param)))

    def _send_goals_with(self, send: Callable[[QuietPort], int]) -> None:
        """Run ``send(port)`` (an SDK-style call returning its result code) as the goals' sync write:
        port claimed and released whatever happens, no input flush (no reply comes), errors named."""
        self.stats.transactions += 1

        def send_keeping_input(port: QuietPort) -> int:
            port.keep_input = True   # no reply comes; the next read discards stale input itself
            try:
                return send(port)
            finally:
                port.keep_input = False

        result = self._sdk(send_keeping_input, self._port)
        if result != 0:
            raise self._fail(result, None, "sync write of goal positions")

    def _goal_plan(self, ids: tuple[int, ...]) -> _GoalPlan | None:
        """How to pack goals for exactly these servos in one ``struct`` call, or None when the
        per-servo path is needed (sign-magnitude words, mixed addresses or sizes). ``lo``/``hi``
        are each servo's codec range narrowed by its goal limits."""
        encs = [self._goal_encoders.get(sid) or self._goal_encoder(sid) for sid in ids]
        address, size, order = encs[0].address, encs[0].size, encs[0].order
        fmt = {1: "b", 2: "h", 4: "i"}.get(size)
        if fmt is None or any(e.slow_codec is not None or (e.address, e.size, e.order) != (address, size, order)
                              for e in encs):
            return None
        lo, hi = [], []
        for sid, enc in zip(ids, encs, strict=True):
            c_lo, c_hi = enc.lo, enc.hi
            lim = self._goal_limits.get(sid)
            if lim is not None:
                c_lo, c_hi = max(c_lo, lim[0]), min(c_hi, lim[1])
            # struct's signed format takes the two's-complement range; an unsigned codec's upper half
            # would not fit it, so such servos keep the per-servo path
            if c_lo < -(1 << (8 * size - 1)) or c_hi >= 1 << (8 * size - 1):
                return None
            lo.append(c_lo)
            hi.append(c_hi)
        flat: list[int] = [0] * (2 * len(ids))
        flat[0::2] = ids
        body = struct.Struct(("<" if order == "little" else ">") + ("B" + fmt) * len(ids))
        return _GoalPlan(address, size, body, tuple(lo), tuple(hi), flat)

    def _goal_encoder(self, servo_id: int) -> _GoalEncoder:
        """Goal Position of one servo, precompiled. Two's complement and unsigned words need only
        the range check and a mask (out of range, the codec raises its own error); sign-magnitude
        ones go through the codec (``slow_codec`` set). Cached per servo; cleared when the servos
        change."""
        reg = self._model(servo_id).table[Reg.GOAL_POSITION]
        codec = reg.codec
        lo, hi = codec.value_range
        slow = codec if codec.encoding is Encoding.SIGN_MAGNITUDE else None
        enc = _GoalEncoder(reg.address, codec, lo, hi, (1 << (8 * reg.size)) - 1, slow, reg.size,
                           "big" if codec.big_endian else "little")
        self._goal_encoders[servo_id] = enc
        return enc
