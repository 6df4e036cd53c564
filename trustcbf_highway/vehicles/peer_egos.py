"""Several egos of the tactical layer: peer order, group liveness, shared state."""

from __future__ import annotations

import numpy as np

from trustcbf_highway.control.peer_liveness import (
    PeerLivenessConfig,
    stall_turn,
    standing_since,
)
from trustcbf_highway.control.tactical import peer_order
from trustcbf_highway.control.tactical_controller import TacticalScene
from trustcbf_highway.vehicles.paths import CarConflicts

__all__ = ["PeerEgo", "PEER_LIVENESS"]

#: The group liveness rule between egos of this layer (control/peer_liveness.py)
PEER_LIVENESS = PeerLivenessConfig()


class PeerEgo:
    """Mixin of :class:`~trustcbf_highway.vehicles.tactical_ego.TacticalEgoVehicle`: what an ego
    of this layer shares with, and decides against, the other egos of this layer.

    Egos of this layer share their routes and two values, as connected automated vehicles
    would: ``held`` (standing while taking some traffic car second) and ``standing_since`` (when
    it began to stand, NaN while it moves). Both are read **as of the previous frame**, for this
    ego and the other alike (:meth:`_shared`): the egos act one after the other within a frame,
    and an ego acting later would otherwise see an earlier one's new values while the earlier
    one saw the later one's old ones — the two answers of a pair could then agree (both wait, or
    both go) for a step. The host provides ``table``, ``full_route``, ``_route_offsets``,
    ``_ego_path()``, ``tactical_config``, ``speed``, ``time``, ``road`` and ``vid``."""

    def _init_peer_state(self) -> None:
        self._peer_last: dict[int, int] = {}
        self._peer_turn: dict[int, int] = {}
        #: when this ego began to stand (NaN: moving; shared with other egos' group rule)
        self.standing_since = np.nan
        #: standing and waiting for traffic at the last step (shared with other egos' peer rule)
        self.held = False
        #: (frame time, held, standing_since) of the last frames, for :meth:`_shared`
        self._peer_hist: list[tuple[float, bool, float]] = []

    def _frame_time(self) -> float:
        """The frame being simulated [s] — the same for every ego acting in it (the road's
        ``time_s``; the ego's own clock on a road without one)."""
        t = getattr(getattr(self, "road", None), "time_s", None)
        return round(float(self.time if t is None else t), 6)

    def _shared(self, ego=None) -> tuple[bool, float]:
        """``(held, standing_since)`` that ``ego`` (default: this one) published for the last
        frame before this one; ``(False, NaN)`` if none (its first frame)."""
        ego = self if ego is None else ego
        now = self._frame_time()
        for t, held, since in reversed(getattr(ego, "_peer_hist", ())):
            if t < now:
                return held, since
        return False, np.nan

    def _update_peer_state(self, dec, scene: TacticalScene) -> None:
        """After the step's decision: the shared ``held`` bit and ``standing_since``."""
        now = self._frame_time()
        self.held = self._held_by_traffic(dec, scene)
        self.standing_since = standing_since(self.standing_since, now, float(self.speed),
                                             PEER_LIVENESS)  # fmt: skip
        hist = [h for h in self._peer_hist if h[0] < now][-1:]  # the previous frame's stays
        hist.append((now, bool(self.held), float(self.standing_since)))
        self._peer_hist = hist

    def _peer_conflicts(self, v, path: tuple, ego_s: float, offset: float):
        """Conflicts with another ego of this layer, on *its* route, and the peer rule's order.

        Egos of this layer share their routes (as connected automated vehicles do); each
        computes :func:`~trustcbf_highway.control.tactical.peer_order` on the pair's first
        conflict (the one nearest to both, unwidened entries) from states both observe, so the
        two egos reach opposite decisions and never wait for each other. Returns None for a car
        that is not such an ego (its possible paths are used instead)."""
        if not isinstance(v, PeerEgo) or getattr(v, "crashed", False):
            return None
        theirs = v._ego_path()
        if theirs is None:
            return None
        t = self.table
        other_path, other_s, _ = theirs
        pc = t.path_pair(path, other_path)
        e_in, e_out = pc.ego_in - ego_s, pc.ego_out - ego_s
        o_in, o_out = pc.other_in - other_s, pc.other_out - other_s
        keep = (e_out > 0) & (o_out > 0)
        vid = int(getattr(v, "vid", -1))
        if not keep.any():
            self._peer_last.pop(vid, None)
            self._peer_turn.pop(vid, None)
            return CarConflicts.empty(), 0
        e_in, e_out, o_in, o_out = e_in[keep], e_out[keep], o_in[keep], o_out[keep]
        raw_e, raw_o = e_in + t.widen_m, o_in + t.widen_other_m
        first = int(np.argmin(np.maximum(raw_e, 0.0) + np.maximum(raw_o, 0.0)))
        prio = int(np.sign(pc.ego_priority[keep][first] - pc.other_priority[keep][first]))
        mine, theirs_shared = self._shared(), self._shared(v)  # (held, standing_since) each
        turn = self._stall_turn(vid, mine, theirs_shared)
        held_e, held_o = mine[0], theirs_shared[0]
        decision = peer_order(float(raw_e[first]), float(raw_o[first]), float(self.speed),
                              float(v.speed), prio, int(getattr(self, "vid", -1)), vid,
                              self.tactical_config, self._peer_last.get(vid, 0),
                              held_e, held_o, turn)  # fmt: skip
        self._peer_last[vid] = decision
        pr = np.sign(pc.ego_priority[keep] - pc.other_priority[keep]).astype(int)
        c = CarConflicts(e_in, e_out, o_in, o_out, pr, pc.ego_in[keep] + offset)
        return c, decision

    def _stall_turn(self, vid: int, mine: tuple[bool, float], theirs: tuple[bool, float]) -> int:
        """The group liveness rule's order against the other ego ``vid``
        (:func:`~trustcbf_highway.control.peer_liveness.stall_turn`) from the two egos'
        :meth:`_shared` values, kept once given until the pair has no conflict left or one of
        the two is held by traffic: the ego that got the turn starts to move, and without the
        memory the arrival rule could hand the turn back before it is through."""
        (held_e, since_e), (held_o, since_o) = mine, theirs
        if held_e or held_o:
            self._peer_turn.pop(vid, None)
            return 0
        turn = self._peer_turn.get(vid, 0)
        if not turn:
            turn = stall_turn(since_e, since_o, self._frame_time(), int(getattr(self, "vid", -1)),
                              vid, PEER_LIVENESS)  # fmt: skip
            if turn:
                self._peer_turn[vid] = turn
        return turn

    def _held_by_traffic(self, dec, scene: TacticalScene) -> bool:
        """Slow and taking some car second that is not another ego, or stopping for a body on
        its path (peer rule's ``held``)."""
        if float(self.speed) >= self.tactical_config.peer_floor_speed_mps or dec.order is None:
            return False
        if _obstacle_rows(dec, scene):
            return True
        second = np.asarray(dec.order.order) < 0
        if scene.forced is not None:
            second &= np.asarray(scene.forced) == 0
        return bool(second.any())


def _obstacle_rows(dec, scene: TacticalScene) -> bool:
    """The decision had an obstacle row (a stopping row for a car it does not take second)."""
    if scene.obstacle_m is None or dec.h_stop is None:
        return False
    return bool((np.isfinite(scene.obstacle_m) & np.isfinite(np.asarray(dec.h_stop, float))).any())
