"""The tactical layer's crossing order: ego first or other first per path conflict, with
hysteresis (:class:`CrossingOrder`), and the rule between two egos (:func:`peer_order`);
docs/tactical.md.

Order of one conflict (ego speed v, car speed v_j, trust ρ_j)
--------------------------------------------------------------
1. *Committed*: the ego cannot stop before the entry any more
   (``ego_in < v²/(2 b_commit) + stop_margin/2``) or is inside → ego first. Once committed the ego
   never gets a stopping row for that conflict, so it never stops inside a conflict zone.
2. *Physics (gap acceptance)*: ego first when ``t_clear + margin ≤ t_arrive``, with t_clear the
   ego's time to the conflict's exit accelerating at ``ego_accel`` up to ``ego_speed_max`` and
   t_arrive the car's earliest arrival at the entry when it accelerates at ``other_accel`` from
   its measured speed up to its lane's speed limit (or its speed, if higher) — or up to
   ``other_speed_max`` if it is distrusted or already faster than its limit plus
   ``limit_tolerance`` (0 if it is inside). Switching to ego first needs
   ``hysteresis_s`` more margin than staying ego first.
3. *Trust*: a **trusted** car (ρ ≥ ``trust_threshold``) that can still stop comfortably before
   its entry (``v_j² /(2 yield_brake) ≤ other_in − yield_margin``), or stands (slower than
   ``stall_speed``, also just inside the zone: the backstop guards its body), lets the ego go
   first; a
   **distrusted** car (ρ ≤ ``distrust_threshold``) is only passed behind — ego first only by
   physics, with ``distrust_margin_s`` more margin; a **neutral** car is expected to follow the
   road's priority: ego first when the ego's lane has priority (or, on equal priority, the ego is
   nearer the conflict) and the car can still stop comfortably.
4. *Liveness guard* (:class:`LivenessGuard`): after a stall, standing blockers the guard
   releases are passed first (if they can still stop, i.e. they are standing before their entry).
5. *Queues*: a car queued in its lane behind a car the ego goes first against cannot reach a
   conflict beyond that car before it: ego first there too (``queue_leader``).

Everything is vectorised over conflicts (a fixed number of numpy calls per step, scalars of
the ego in plain floats); the order keeps its hysteresis in a dict keyed by ``ConflictSet.key``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.conflicts import ConflictSet, car_orders
from trustcbf_highway.control.tactical_config import (
    EGO_FIRST,
    OTHER_FIRST,
    REASONS,
    TacticalConfig,
)

__all__ = ["OrderResult", "CrossingOrder", "travel_time", "peer_order"]

_R = {name: k for k, name in enumerate(REASONS)}
_OTHER_INSIDE, _COMMITTED, _PHYSICS, _TRUSTED_YIELD = (_R[k] for k in (
    "other-inside", "committed", "physics", "trusted-yield"))  # fmt: skip
_PRIORITY, _RELEASED, _WAIT, _QUEUED, _PEER = (_R[k] for k in (
    "priority", "released", "wait", "queued", "peer"))  # fmt: skip


def travel_time(
    distance: np.ndarray, v0: np.ndarray, accel: float, v_max: float | np.ndarray
) -> np.ndarray:
    """Time [s] to cover ``distance`` [m] from speed ``v0`` [m/s], accelerating at ``accel``
    [m/s²] up to ``v_max`` [m/s] (scalar or one per entry; then constant). 0 for distance ≤ 0,
    inf if never (standing with no acceleration)."""
    d = np.maximum(np.asarray(distance, dtype=float), 0.0)
    v0 = np.maximum(np.asarray(v0, dtype=float), 0.0)
    v_top = np.maximum(v0, v_max)
    if accel <= 0:
        with np.errstate(divide="ignore"):
            t = np.where(d > 0, d / np.maximum(v0, 0.0), 0.0)
        return np.where((d > 0) & (v0 <= 0), np.inf, t)
    with np.errstate(divide="ignore", invalid="ignore"):
        return _accelerating(d, v0, accel, v_top, (v_top - v0) / accel)


def _accelerating(d, v0, accel, v_top, t_acc):
    """:func:`travel_time` for ``accel`` > 0 from ``d`` ≥ 0, ``v0`` ≥ 0, ``v_top`` ≥ v0 and the
    time ``t_acc`` to reach ``v_top`` (arrays or plain floats, ``accel`` one per entry or one for
    all; the same operations on every entry either way)."""
    d_acc = v0 * t_acc + 0.5 * accel * (t_acc * t_acc)  # distance while accelerating
    # still accelerating: d = v0 t + a t²/2, in the form without cancellation (≥ 0; the
    # textbook (-v0 + √(v0² + 2ad))/a went negative for d = 0 and a v0 whose square underflows)
    pos = d > 0
    t_in = 2.0 * d / np.where(pos, v0 + np.sqrt(v0 * v0 + 2.0 * accel * d), 1.0)
    t_cap = t_acc + (d - d_acc) / v_top
    return np.where(d <= d_acc, t_in, t_cap)


@dataclass(frozen=True)
class OrderResult:
    """Order of every conflict of one step (arrays follow the :class:`ConflictSet`)."""

    order: np.ndarray  # (n,) EGO_FIRST / OTHER_FIRST
    reason: np.ndarray  # (n,) index into REASONS
    committed: np.ndarray  # (n,) bool
    t_clear: np.ndarray  # (n,) [s]
    t_arrive: np.ndarray  # (n,) [s]

    def reasons(self) -> list[str]:
        return [REASONS[int(r)] for r in self.reason]


class CrossingOrder:
    """Decides ego first / other first per conflict, with hysteresis (module docstring)."""

    def __init__(self, config: TacticalConfig | None = None):
        self.config = config or TacticalConfig()
        self._last: dict[int, int] = {}

    def reset(self) -> None:
        self._last.clear()

    def decide(
        self,
        conflicts: ConflictSet,
        ego_speed: float,
        other_speed: np.ndarray,
        rho: np.ndarray,
        released: np.ndarray | None = None,
        queue_leader: np.ndarray | None = None,
        queue_gap: np.ndarray | None = None,
        speed_limit: np.ndarray | None = None,
        forced: np.ndarray | None = None,
        other_accel: np.ndarray | None = None,
    ) -> OrderResult:
        """Order of every conflict.

        Parameters
        ----------
        conflicts : ConflictSet
        ego_speed : float
            Ego speed along its path [m/s].
        other_speed : (m,) ndarray
            Each car's speed along its path [m/s].
        rho : (m,) ndarray
            Each car's trust ρ ∈ [−1, 1].
        released : (m,) bool ndarray, optional
            Cars the liveness guard lets the ego pass.
        queue_leader : (m,) int ndarray, optional
            Index of the car directly ahead of each car in its lane (−1: none). A car queued
            behind a car the ego goes first against cannot reach a conflict beyond that car
            before it (no overtaking): its conflicts there are ego first too ("queued").
        queue_gap : (m,) ndarray, optional
            Distance to that car along the lane [m].
        speed_limit : (m,) ndarray, optional
            Speed limit of each car's lane [m/s] (inf or NaN: none). A car that is not
            distrusted and drives at most ``limit_tolerance_mps`` above its limit is assumed to
            stay below ``max(limit, its speed)`` in the worst case; any other car (and every
            car without it) may reach ``other_speed_max_mps``.
        forced : (n,) int ndarray, optional
            Per conflict: EGO_FIRST / OTHER_FIRST decided by the caller (e.g. :func:`peer_order`
            between two egos running this layer), 0 where the layer decides. A forced order
            wins over every rule above (reason ``"peer"``).
        other_accel : (m,) ndarray, optional
            Each car's measured acceleration along its path [m/s²]. When given, a trusted car
            that still moves is taken to yield only while it brakes (at least
            ``yield_evidence_mps2``): a car rolling on towards its entry is not yielding yet,
            however much trust it earned (a fake-yielder rolls at constant speed to the zone).
        """
        cfg = self.config
        c = conflicts
        n = len(c.car)
        if n == 0:
            self._last = {}
            z = np.zeros(0)
            return OrderResult(np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool), z, z)
        j = c.car
        v = max(float(ego_speed), 0.0)
        vj = np.maximum(np.asarray(other_speed, float)[j], 0.0)
        r = np.asarray(rho, float)[j]
        if self._last:
            get = self._last.get
            prev_first = np.array([get(k, OTHER_FIRST) == EGO_FIRST for k in c.key.tolist()], bool)
        else:  # first step, or no conflict at the last one
            prev_first = np.zeros(n, bool)
        # half the stop margin: an ego standing at its stop point is not committed
        committed = c.ego_in < v * v / (2.0 * cfg.commit_brake_mps2) + 0.5 * cfg.stop_margin_m
        other_in = c.other_in
        inside = (other_in <= 0.0) & (c.other_out > 0.0)
        trusted = r >= cfg.trust_threshold
        distrusted = r <= cfg.distrust_threshold
        cap = cfg.other_speed_max_mps
        if speed_limit is not None:
            # a NaN limit compares False (not lawful): the cap stays other_speed_max, as for inf
            lim = np.asarray(speed_limit, float)[j]
            lawful = ~distrusted & (vj <= lim + cfg.limit_tolerance_mps)
            cap = np.where(lawful, np.minimum(np.maximum(lim, vj), cap), cap)
        a_e, a_o = cfg.ego_accel_mps2, cfg.other_accel_mps2
        if a_o > 0:  # the ego's time to clear and the cars' to arrive in one pass (travel_time)
            d = np.maximum(np.concatenate((c.ego_out, other_in)), 0.0)
            v0 = np.concatenate((np.full(n, v), vj))
            v_top = np.concatenate((np.full(n, max(v, cfg.ego_speed_max_mps)),
                                    np.maximum(vj, cap)))  # fmt: skip
            acc = np.full(2 * n, a_o)
            acc[:n] = a_e
            with np.errstate(divide="ignore", invalid="ignore"):  # a cap of 0 (limit 0)
                t = _accelerating(d, v0, acc, v_top, (v_top - v0) / acc)
            t_clear, t_arr = t[:n], t[n:]
        else:
            t_clear = travel_time(c.ego_out, v, a_e, cfg.ego_speed_max_mps)
            t_arr = travel_time(other_in, vj, a_o, cap)
        t_arr = np.where(inside, 0.0, t_arr)
        margin = cfg.time_margin_s + np.where(prev_first, 0.0, cfg.hysteresis_s)
        margin = margin + np.where(distrusted, cfg.distrust_margin_s, 0.0)
        physics = t_clear + margin <= t_arr
        can_yield = vj * vj / (2.0 * cfg.yield_brake_mps2) <= other_in - cfg.yield_margin_m
        standing = vj < cfg.stall_speed_mps
        trusted_yield = trusted & can_yield
        if other_accel is not None and cfg.yield_needs_braking:
            aj = np.asarray(other_accel, float)[j]
            braking = aj <= -cfg.yield_evidence_mps2
            if 0.0 <= -cfg.yield_evidence_mps2:  # NaN counts as 0 (no evidence of braking)
                braking |= np.isnan(aj)
            trusted_yield &= braking | standing
        prio = c.priority
        by_priority = (prio > 0) | ((prio == 0) & (c.ego_in < other_in))
        neutral = ~(trusted | distrusted)
        by_priority &= neutral & can_yield
        # the rules in increasing precedence; each later rule overwrites the reason
        first = by_priority | trusted_yield | physics
        reason = np.full(n, _WAIT)
        if released is not None:
            rel = np.asarray(released, bool)[j] & (can_yield | standing)
            if not cfg.release_distrusted:
                rel &= ~distrusted
            first |= rel
            reason[rel] = _RELEASED
        else:
            rel = None
        reason[by_priority] = _PRIORITY
        reason[trusted_yield] = _TRUSTED_YIELD
        reason[physics] = _PHYSICS
        # a trusted car standing (also just inside the zone) yields: ego first, the footprint
        # backstop guards its body
        stand_yield = trusted & standing
        first |= stand_yield
        reason[stand_yield & (reason == _WAIT)] = _TRUSTED_YIELD
        # a moving car inside the conflict goes first unless the ego is committed; a standing one
        # only if neither trusted nor released
        passable = stand_yield if rel is None else stand_yield | rel
        first_inside = inside & ~committed & ~(passable & standing)
        first &= ~first_inside
        reason[first_inside] = _OTHER_INSIDE
        # committed: keep ego first (never stop inside); a conflict the ego took second and can
        # no longer stop before stays second only if the car is inside (the backstop acts)
        keep_first = committed & (prev_first | ~inside)
        first |= keep_first
        reason[keep_first & prev_first] = _COMMITTED
        order = np.where(first, EGO_FIRST, OTHER_FIRST)
        if queue_leader is not None and queue_gap is not None:
            self._queued(c, order, reason, committed, other_speed, queue_leader, queue_gap)
        if forced is not None:
            forced = np.asarray(forced, int)
            f = forced != 0
            order = np.where(f, forced, order)
            reason[f] = _PEER
        self._last = dict(zip(c.key.tolist(), order.tolist()))
        return OrderResult(order, reason, committed, t_clear, t_arr)

    def _queued(self, c, order, reason, committed, other_speed, leader, gap) -> None:
        """Queues (rule 5), in place: a car queued behind a car the ego goes first against (up to
        three cars deep) cannot reach a conflict beyond that car before it."""
        leader = np.asarray(leader, int)
        i = leader[c.car]
        has = i >= 0
        if not np.count_nonzero(has):
            return
        g = np.asarray(gap, float)[c.car]
        vj = np.maximum(np.asarray(other_speed, float), 0.0)[c.car]
        other_in = c.other_in
        # what does not change over the passes: behind its leader, able to stay behind it, and
        # not a car inside the conflict the ego is not committed to
        cand = has & (other_in > g) & (vj * vj / (2.0 * self.config.yield_brake_mps2) <= g)
        cand &= ~((other_in <= 0) & ~committed)
        if not np.count_nonzero(cand):
            return
        ii = np.where(has, i, 0)
        m = len(leader)
        for _ in range(3):  # queues of up to three cars
            holds = car_orders(c, order, m)[ii] == EGO_FIRST
            new = cand & holds & (order == OTHER_FIRST)
            if not np.count_nonzero(new):
                break
            order[new] = EGO_FIRST
            reason[new] = _QUEUED


def peer_order(
    entry_ego: float,
    entry_other: float,
    speed_ego: float,
    speed_other: float,
    priority: int,
    id_ego: int,
    id_other: int,
    config: TacticalConfig,
    previous: int = 0,
    held_ego: bool = False,
    held_other: bool = False,
    turn: int = 0,
) -> int:
    """Who goes first between two egos that run this layer: a rule both compute the same.

    Each ego evaluates it on the same physical conflict with the roles swapped, from states
    both observe, so the two answers are always opposite (no wait for each other, no race):

    1. *Committed*: an ego that can no longer stop before the entry at its hardest braking
       (``entry < v²/(2 b_commit) + stop_margin/2``) goes first; if both are, the nearer one.
    2. *Held*: an ego that stands waiting for traffic (``held_*``, from its last decision: slow
       and taking some other car second) cannot arrive first; the other goes first.
    3. *First to arrive*: arrival time ``entry / max(v, peer_floor_speed)``; the earlier goes
       first, unless the two are within ``peer_tie_s`` (plus the tie again to overturn the
       previous decision: hysteresis).
    4. *Ties*: the road's priority (``priority`` +1: the ego's lane), then the lower id.

    ``turn`` (EGO_FIRST / OTHER_FIRST; 0 none) is the group liveness rule's order for the pair
    (:func:`~trustcbf_highway.control.peer_liveness.stall_turn`): it replaces rules 3 and 4 when
    given (commitment and held still come first).

    Parameters
    ----------
    entry_ego, entry_other : float
        Distance of each ego to the conflict's entry along its own route, *unwidened* (the
        same interval both see) [m].
    speed_ego, speed_other : float
        [m/s]
    priority : int
        +1 the ego's lane has priority, −1 the other's, 0 equal.
    id_ego, id_other : int
        Vehicle ids (distinct).
    config : TacticalConfig
    previous : int, optional
        The last decision for this pair (EGO_FIRST / OTHER_FIRST, 0 none).
    held_ego, held_other : bool, optional
        Each ego stands waiting for traffic (shared by the egos, like their routes).
    turn : int, optional
        The group liveness rule's order (0: none).

    Returns
    -------
    int
        EGO_FIRST or OTHER_FIRST.
    """
    cfg = config
    v_e, v_o = max(float(speed_ego), 0.0), max(float(speed_other), 0.0)
    half = 0.5 * cfg.stop_margin_m
    com_e = entry_ego < v_e * v_e / (2.0 * cfg.commit_brake_mps2) + half
    com_o = entry_other < v_o * v_o / (2.0 * cfg.commit_brake_mps2) + half
    if com_e != com_o:
        return EGO_FIRST if com_e else OTHER_FIRST
    if com_e and com_o:
        return EGO_FIRST if (entry_ego, id_ego) < (entry_other, id_other) else OTHER_FIRST
    if bool(held_ego) != bool(held_other):
        return OTHER_FIRST if held_ego else EGO_FIRST
    if turn:
        return EGO_FIRST if turn == EGO_FIRST else OTHER_FIRST
    t_e = max(float(entry_ego), 0.0) / max(v_e, cfg.peer_floor_speed_mps)
    t_o = max(float(entry_other), 0.0) / max(v_o, cfg.peer_floor_speed_mps)
    tie = cfg.peer_tie_s
    if previous == EGO_FIRST and t_e <= t_o + 2.0 * tie:
        return EGO_FIRST
    if previous == OTHER_FIRST and t_o <= t_e + 2.0 * tie:
        return OTHER_FIRST
    if t_e < t_o - tie:
        return EGO_FIRST
    if t_o < t_e - tie:
        return OTHER_FIRST
    if priority != 0:
        return EGO_FIRST if priority > 0 else OTHER_FIRST
    return EGO_FIRST if id_ego < id_other else OTHER_FIRST
