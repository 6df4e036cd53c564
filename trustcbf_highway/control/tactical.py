"""Tactical layer: a crossing order per path conflict and the CBF rows it implies (docs/tactical.md).

Pure numpy; the conflicts come in as plain arrays (built from highway-env's lane graph by
:mod:`trustcbf_highway.vehicles.paths`, or by hand — a merge point is a conflict like any other).

A **conflict** k is an interval of the ego's path ``[ego_in_k, ego_out_k]`` and an interval of
one path that car ``car_k`` can take ``[other_in_k, other_out_k]``, both as *remaining*
distances [m] (negative ``in`` = already inside). For every conflict the layer decides an
**order** (:data:`EGO_FIRST` or :data:`OTHER_FIRST`, :class:`CrossingOrder`) and then builds
rows of the ego's worst-case CBF-QP (:func:`stopping_rows`, :func:`rear_end_row`); the footprint
backstop is the package's pairwise barrier (``control/barriers.py``) on a short range.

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

Rows (each with its own α_ij, the paper's trust-tuned rate of car j)
--------------------------------------------------------------------
* ego second → stopping-distance barrier at the nearest entry of the car's other-first
  conflicts, ``h = ego_in − v²/(2 b_stop) − stop_margin`` (relative degree 1 in a):
  ``ḣ = −v − (v/b) a ≥ −α h``. At standstill ḣ does not depend on a; the row uses
  ``max(v, creep_speed)`` in its gradient so that a standing ego near its stop point may only creep.
* same path, car ahead → rear-end barrier with time headway τ (Xiao & Cassandras' OCBF):
  ``h = gap − τ v − d₀``, ``ḣ = v_l − v − τ a ≥ −α h``.
* ego first → no path row; the footprint backstop (short range) stays for every near car: an
  ellipse around the car, aligned with its heading, sized by the two bodies' relative heading
  (:func:`footprint_axes`), as a high-order barrier with the worst-case acceleration ball.

Everything is vectorised over conflicts; the order keeps its hysteresis in a dict keyed by
``ConflictSet.key``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.errors import ConfigError

__all__ = [
    "EGO_FIRST",
    "OTHER_FIRST",
    "NO_CONFLICT",
    "TacticalConfig",
    "ConflictSet",
    "OrderResult",
    "CrossingOrder",
    "LivenessGuard",
    "travel_time",
    "footprint_axes",
    "stopping_rows",
    "rear_end_row",
    "car_orders",
    "peer_order",
]

EGO_FIRST = 1
OTHER_FIRST = -1
NO_CONFLICT = 0

#: Why a conflict got its order (``OrderResult.reason``).
REASONS = (
    "other-inside", "committed", "physics", "trusted-yield", "priority", "released", "wait",
    "queued", "peer",
)  # fmt: skip
_R = {name: k for k, name in enumerate(REASONS)}


@dataclass(frozen=True)
class TacticalConfig(ConfigBase):
    """Parameters of the tactical layer (the ``"tactical"`` entry of ``controller_config``)."""

    trust_threshold: float = param(0.3, ge=-1.0, le=1.0, doc="ρ at or above it: trusted [-]")
    distrust_threshold: float = param(-0.3, ge=-1.0, le=1.0, doc="ρ at or below: distrusted [-]")
    ego_accel_mps2: float = param(3.0, gt=0.0, doc="ego acceleration assumed to clear [m/s²]")
    ego_speed_max_mps: float = param(
        9.0, gt=0.0, doc="ego speed cap when clearing (the intersection ego's desired speed) [m/s]"
    )
    other_accel_mps2: float = param(4.0, ge=0.0, doc="worst-case acceleration of a car [m/s²]")
    other_speed_max_mps: float = param(
        15.0, gt=0.0, doc="worst-case speed of a distrusted car or one above its limit [m/s]"
    )
    limit_tolerance_mps: float = param(
        1.0, ge=0.0, doc="a car faster than its lane's limit plus this is not law-abiding [m/s]"
    )
    time_margin_s: float = param(0.5, ge=0.0, doc="gap acceptance margin [s]")
    hysteresis_s: float = param(0.3, ge=0.0, doc="extra margin to switch to ego first [s]")
    distrust_margin_s: float = param(1.0, ge=0.0, doc="extra margin against distrusted cars [s]")
    yield_brake_mps2: float = param(3.0, gt=0.0, doc="braking a yielding car is assumed to use")
    yield_margin_m: float = param(0.0, ge=0.0, doc="a yielding car stops this far before [m]")
    yield_evidence_mps2: float = param(
        0.2, ge=0.0, doc="a moving trusted car yields only while braking this hard [m/s²]"
    )
    yield_needs_braking: bool = param(
        True, doc="a moving trusted car must brake (yield_evidence_mps2) for its yield to count"
    )
    stop_brake_mps2: float = param(5.0, gt=0.0, doc="b of the ego's stopping row [m/s²]")
    commit_brake_mps2: float = param(6.0, gt=0.0, doc="ego's hardest braking (commitment) [m/s²]")
    stop_margin_m: float = param(1.5, ge=0.0, doc="ego stops this far before an entry [m]")
    creep_speed_mps: float = param(0.5, gt=0.0, doc="speed used in the stopping row's gradient")
    headway_s: float = param(1.0, ge=0.0, doc="τ of the rear-end row [s]")
    standstill_gap_m: float = param(2.0, ge=0.0, doc="d₀ of the rear-end row [m]")
    backstop_range_m: float = param(15.0, gt=0.0, doc="footprint backstop for cars this near [m]")
    car_length_m: float = param(5.0, gt=0.0, doc="length of the cars and the ego [m]")
    car_width_m: float = param(2.0, gt=0.0, doc="width of the cars and the ego [m]")
    backstop_margin_m: float = param(0.5, ge=0.0, doc="clearance the backstop keeps [m]")
    backstop_corner: float = param(
        1.1, ge=1.0, doc="scale of the backstop ellipse (it cuts the corners of the footprint sum)"
    )
    backstop_kappa: float = param(2.0, gt=0.0, doc="κ of the backstop's high-order barrier [1/s]")
    stall_speed_mps: float = param(0.5, gt=0.0, doc="slower than this counts as standing [m/s]")
    stall_time_s: float = param(2.0, gt=0.0, doc="standing this long is a stall [s]")
    stall_release_any_s: float = param(
        6.0, gt=0.0, doc="after this long a stall also releases standing cars with priority [s]"
    )
    release_distrusted: bool = param(False, doc="the guard may also pass distrusted cars")
    peer_floor_speed_mps: float = param(
        2.0, gt=0.0, doc="speed floor of the egos' arrival times in the peer rule [m/s]"
    )
    peer_tie_s: float = param(0.5, ge=0.0, doc="arrival times this close are a tie [s]")

    def validate(self) -> None:
        if self.distrust_threshold >= self.trust_threshold:
            raise ConfigError(
                f"TacticalConfig.distrust_threshold ({self.distrust_threshold}) must be below "
                f"trust_threshold ({self.trust_threshold})"
            )
        if self.commit_brake_mps2 < self.stop_brake_mps2:
            raise ConfigError(
                f"TacticalConfig.commit_brake_mps2 ({self.commit_brake_mps2}) must be >= "
                f"stop_brake_mps2 ({self.stop_brake_mps2})"
            )
        if self.stall_release_any_s < self.stall_time_s:
            raise ConfigError(
                f"TacticalConfig.stall_release_any_s ({self.stall_release_any_s}) must be >= "
                f"stall_time_s ({self.stall_time_s})"
            )


@dataclass(frozen=True)
class ConflictSet:
    """n conflicts between the ego's path and the paths of m cars (remaining distances).

    Attributes
    ----------
    car : (n,) int ndarray
        Index of the car (into the step's neighbour arrays, 0..m-1).
    ego_in, ego_out : (n,) ndarray
        Ego's remaining distance to the conflict's entry and exit along its path [m].
    other_in, other_out : (n,) ndarray
        The car's remaining distance to the same conflict along the path it lies on [m].
    priority : (n,) int ndarray
        +1: the ego's lane has priority; −1: the car's; 0: equal.
    key : (n,) int ndarray
        Stable identity of the conflict across steps (hysteresis), e.g. car id and the entry's
        position on the ego's route.
    """

    car: np.ndarray
    ego_in: np.ndarray
    ego_out: np.ndarray
    other_in: np.ndarray
    other_out: np.ndarray
    priority: np.ndarray
    key: np.ndarray

    @classmethod
    def empty(cls) -> ConflictSet:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=int)
        return cls(zi, z, z, z, z, zi, zi)

    @classmethod
    def build(
        cls,
        car,
        ego_in,
        ego_out,
        other_in,
        other_out,
        priority=None,
        key=None,
    ) -> ConflictSet:
        """Validated construction from array-likes (hand-built geometry, tests, merges).

        ``priority`` defaults to 0 (equal), ``key`` to ``car * 1000 + k``.
        """
        car = np.asarray(car, dtype=int).reshape(-1)
        n = len(car)
        arrs = []
        for name, a in (("ego_in", ego_in), ("ego_out", ego_out), ("other_in", other_in),
                        ("other_out", other_out)):  # fmt: skip
            a = np.asarray(a, dtype=float).reshape(-1)
            if a.shape != (n,):
                raise ConfigError(f"ConflictSet.{name} needs {n} entries, got {a.shape[0]}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"ConflictSet.{name} must be finite")
            arrs.append(a)
        if np.any(arrs[1] < arrs[0]) or np.any(arrs[3] < arrs[2]):
            raise ConfigError("ConflictSet: every interval needs in <= out")
        pr = np.zeros(n, int) if priority is None else np.sign(np.asarray(priority)).astype(int)
        ky = car * 1000 + np.arange(n) if key is None else np.asarray(key, dtype=int).reshape(-1)
        if pr.shape != (n,) or ky.shape != (n,):
            raise ConfigError(f"ConflictSet.priority and key need {n} entries")
        return cls(car, *arrs, pr, ky)

    def __len__(self) -> int:
        return len(self.car)


def footprint_axes(
    heading_other: np.ndarray, heading_ego: float, config: TacticalConfig
) -> tuple[np.ndarray, np.ndarray]:
    """Semi-axes [m] of the footprint backstop's ellipse around each car, along and across its
    heading: half the car plus the ego's body projected on each axis (their relative heading
    Δψ) plus a margin, scaled by ``backstop_corner`` (the ellipse through the sides of the
    Minkowski sum of two rectangles cuts its corners)::

        a = (L/2 + L/2 |cos Δψ| + W/2 |sin Δψ| + margin) · corner
        b = (W/2 + L/2 |sin Δψ| + W/2 |cos Δψ| + margin) · corner
    """
    d = np.asarray(heading_other, float) - float(heading_ego)
    c, s = np.abs(np.cos(d)), np.abs(np.sin(d))
    half_l, half_w = 0.5 * config.car_length_m, 0.5 * config.car_width_m
    k, m = config.backstop_corner, config.backstop_margin_m
    return (half_l + half_l * c + half_w * s + m) * k, (half_w + half_l * s + half_w * c + m) * k


def travel_time(
    distance: np.ndarray, v0: np.ndarray, accel: float, v_max: float | np.ndarray
) -> np.ndarray:
    """Time [s] to cover ``distance`` [m] from speed ``v0`` [m/s], accelerating at ``accel``
    [m/s²] up to ``v_max`` [m/s] (scalar or one per entry; then constant). 0 for distance ≤ 0,
    inf if never (standing with no acceleration)."""
    d = np.maximum(np.asarray(distance, dtype=float), 0.0)
    v0 = np.clip(np.asarray(v0, dtype=float), 0.0, None)
    v_top = np.maximum(v0, v_max)
    if accel <= 0:
        with np.errstate(divide="ignore"):
            t = np.where(d > 0, d / np.maximum(v0, 0.0), 0.0)
        return np.where((d > 0) & (v0 <= 0), np.inf, t)
    t_acc = (v_top - v0) / accel  # time to reach the cap
    d_acc = v0 * t_acc + 0.5 * accel * t_acc**2
    with np.errstate(divide="ignore", invalid="ignore"):
        # still accelerating: d = v0 t + a t²/2, in the form without cancellation (≥ 0; the
        # textbook (-v0 + √(v0² + 2ad))/a went negative for d = 0 and a v0 whose square underflows)
        t_in = np.where(d > 0, 2.0 * d / (v0 + np.sqrt(v0**2 + 2.0 * accel * d)), 0.0)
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
        n = len(conflicts)
        if n == 0:
            self._last = {}
            z = np.zeros(0)
            return OrderResult(np.zeros(0, int), np.zeros(0, int), np.zeros(0, bool), z, z)
        c = conflicts
        j = c.car
        v = max(float(ego_speed), 0.0)
        vj = np.maximum(np.asarray(other_speed, float)[j], 0.0)
        r = np.asarray(rho, float)[j]
        prev = np.array([self._last.get(int(k), OTHER_FIRST) for k in c.key.tolist()])
        # half the stop margin: an ego standing at its stop point is not committed
        committed = c.ego_in < v * v / (2.0 * cfg.commit_brake_mps2) + 0.5 * cfg.stop_margin_m
        inside = (c.other_in <= 0.0) & (c.other_out > 0.0)
        t_clear = travel_time(c.ego_out, np.full(n, v), cfg.ego_accel_mps2, cfg.ego_speed_max_mps)
        trusted = r >= cfg.trust_threshold
        distrusted = r <= cfg.distrust_threshold
        v_cap = np.full(n, cfg.other_speed_max_mps)
        if speed_limit is not None:
            lim = np.nan_to_num(np.asarray(speed_limit, float)[j], nan=np.inf)
            lawful = ~distrusted & (vj <= lim + cfg.limit_tolerance_mps)
            v_cap = np.where(lawful, np.minimum(np.maximum(lim, vj), v_cap), v_cap)
        t_arr = travel_time(c.other_in, vj, cfg.other_accel_mps2, v_cap)
        t_arr = np.where(inside, 0.0, t_arr)
        margin = cfg.time_margin_s + np.where(prev == EGO_FIRST, 0.0, cfg.hysteresis_s)
        margin = margin + np.where(distrusted, cfg.distrust_margin_s, 0.0)
        physics = t_clear + margin <= t_arr
        can_yield = vj * vj / (2.0 * cfg.yield_brake_mps2) <= c.other_in - cfg.yield_margin_m
        yielding = np.ones(n, bool)
        if other_accel is not None and cfg.yield_needs_braking:
            aj = np.nan_to_num(np.asarray(other_accel, float)[j], nan=0.0)
            yielding = (aj <= -cfg.yield_evidence_mps2) | (vj < cfg.stall_speed_mps)
        ego_nearer = c.ego_in < c.other_in
        by_priority = (c.priority > 0) | ((c.priority == 0) & ego_nearer)
        neutral = ~trusted & ~distrusted
        standing = vj < cfg.stall_speed_mps
        rel = np.zeros(n, bool)
        if released is not None:
            rel = np.asarray(released, bool)[j] & (can_yield | standing)
            if not cfg.release_distrusted:
                rel &= ~distrusted

        order = np.full(n, OTHER_FIRST)
        reason = np.full(n, _R["wait"])
        for mask, name in (
            (rel, "released"),
            (neutral & by_priority & can_yield, "priority"),
            (trusted & can_yield & yielding, "trusted-yield"),
            (physics, "physics"),
        ):
            order = np.where(mask, EGO_FIRST, order)
            reason = np.where(mask, _R[name], reason)
        # a trusted car standing (also just inside the zone) yields: ego first, the footprint
        # backstop guards its body
        stand_yield = trusted & standing
        order = np.where(stand_yield, EGO_FIRST, order)
        reason = np.where(stand_yield & (reason == _R["wait"]), _R["trusted-yield"], reason)
        # a moving car inside the conflict goes first unless the ego is committed; a standing one
        # only if neither trusted nor released
        first_inside = inside & ~committed & ~((stand_yield | rel) & standing)
        order = np.where(first_inside, OTHER_FIRST, order)
        reason = np.where(first_inside, _R["other-inside"], reason)
        # committed: keep ego first (never stop inside); a conflict the ego took second and can
        # no longer stop before stays second only if the car is inside (the backstop acts)
        keep_first = committed & ((prev == EGO_FIRST) | ~inside)
        order = np.where(keep_first, EGO_FIRST, order)
        reason = np.where(keep_first & (order == EGO_FIRST) & (prev == EGO_FIRST),
                          _R["committed"], reason)  # fmt: skip
        if queue_leader is not None and queue_gap is not None:
            order, reason = self._queued(c, order, reason, committed, other_speed, queue_leader,
                                         queue_gap)  # fmt: skip
        if forced is not None:
            forced = np.asarray(forced, int)
            f = forced != 0
            order = np.where(f, forced, order)
            reason = np.where(f, _R["peer"], reason)
        self._last = dict(zip(c.key.tolist(), order.tolist()))
        return OrderResult(order, reason, committed, t_clear, t_arr)

    def _queued(self, c, order, reason, committed, other_speed, leader, gap):
        cfg = self.config
        leader = np.asarray(leader, int)
        if not (leader >= 0).any():
            return order, reason
        gap = np.asarray(gap, float)
        speed = np.maximum(np.asarray(other_speed, float), 0.0)
        m = len(leader)
        for _ in range(3):  # queues of up to three cars
            per_car = car_orders(c, order, m)
            i = leader[c.car]
            has = i >= 0
            ii = np.where(has, i, 0)
            holds = has & (per_car[ii] == EGO_FIRST)
            g = gap[c.car]
            vj = speed[c.car]
            behind = holds & (c.other_in > g) & (vj * vj / (2.0 * cfg.yield_brake_mps2) <= g)
            new = behind & (order == OTHER_FIRST) & ~((c.other_in <= 0) & ~committed)
            if not new.any():
                break
            order = np.where(new, EGO_FIRST, order)
            reason = np.where(new, _R["queued"], reason)
        return order, reason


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


def car_orders(conflicts: ConflictSet, order: np.ndarray, m: int) -> np.ndarray:
    """Per car: OTHER_FIRST if any of its conflicts is other first, EGO_FIRST if it has
    conflicts and all are ego first, NO_CONFLICT without conflicts; (m,) int."""
    out = np.zeros(m, dtype=int)
    if len(conflicts):
        np.maximum.at(out, conflicts.car, np.ones(len(conflicts), int))
        second = conflicts.car[np.asarray(order) == OTHER_FIRST]
        out[second] = OTHER_FIRST
    return out


def stopping_rows(
    conflicts: ConflictSet,
    order: np.ndarray,
    ego_speed: float,
    alpha: np.ndarray,
    config: TacticalConfig,
    committed: np.ndarray | None = None,
    stop_line_m: float = float("inf"),
    behind: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stopping-distance rows for the cars the ego takes second (one per car, nearest entry).

    Row on the ego's acceleration a: ``−(max(v, v_c)/b) a ≥ −α_j h + v`` with
    ``h = ego_in − v²/(2 b) − margin`` (module docstring). Committed conflicts get no row.

    Parameters
    ----------
    conflicts, order : ConflictSet and its (n,) order
    ego_speed : float
        v [m/s].
    alpha : (m,) ndarray
        α_j of each car [1/s].
    config : TacticalConfig
    committed : (n,) bool ndarray, optional
    stop_line_m : float, optional
        Ego's remaining distance to a stop line (e.g. the junction's entry) [m]; while it is
        ahead (≥ 0) no stopping point lies beyond it: turning cars sweep wider than their
        centre-lines, so the ego waits at the stop line rather than at the conflict itself.
    behind : (n,) bool ndarray, optional
        Conflicts the ego passes *behind* a car that is inside and moving: their stopping point
        stays the conflict's entry (the car is leaving; stopping at the stop line would only
        cost speed).

    Returns
    -------
    cars : (r,) int ndarray
        Car index of each row.
    a_coef : (r,) ndarray
        Coefficient of a in the row (``A u ≥ b`` with ``A = [a_coef, 0]``).
    b : (r,) ndarray
    h : (r,) ndarray
        Barrier value [m].
    """
    sel = np.asarray(order) == OTHER_FIRST
    if committed is not None:
        sel &= ~np.asarray(committed, bool)
    if not sel.any():
        z = np.zeros(0)
        return np.zeros(0, int), z, z, z
    cars = conflicts.car[sel]
    entry = conflicts.ego_in[sel]
    if 0.0 <= stop_line_m < np.inf:
        clip = np.ones(len(entry), bool) if behind is None else ~np.asarray(behind, bool)[sel]
        entry = np.where(clip, np.minimum(entry, stop_line_m), entry)
    # nearest entry per car
    idx = np.lexsort((entry, cars))
    cars, entry = cars[idx], entry[idx]
    first = np.concatenate(([True], cars[1:] != cars[:-1]))
    cars, entry = cars[first], entry[first]
    v = max(float(ego_speed), 0.0)
    b_stop = config.stop_brake_mps2
    h = entry - v * v / (2.0 * b_stop) - config.stop_margin_m
    a_coef = np.full(len(cars), -max(v, config.creep_speed_mps) / b_stop)
    b = -np.asarray(alpha, float)[cars] * h + v
    return cars, a_coef, b, h


def rear_end_row(
    gap_m: float, ego_speed: float, leader_speed: float, alpha: float, config: TacticalConfig
) -> tuple[float, float, float]:
    """Rear-end row towards the car ahead on the ego's path: ``(a_coef, b, h)``.

    ``h = gap − τ v − d₀`` [m], ``ḣ = v_l − v − τ a ≥ −α h`` ⇒ ``−τ a ≥ −α h − v_l + v``.
    With τ = 0 the row does not depend on a (a_coef 0)."""
    tau = config.headway_s
    v = max(float(ego_speed), 0.0)
    h = float(gap_m) - tau * v - config.standstill_gap_m
    return -tau, -float(alpha) * h - float(leader_speed) + v, h


class LivenessGuard:
    """Detects a stall and names the standing cars the ego may pass (docs/design.md: liveness guard).

    A stall: the ego slower than ``stall_speed`` for more than ``stall_time`` while every car it
    waits for (an other-first conflict) is standing or, at its current speed, arrives after the
    ego would have cleared — i.e. no car can reach a conflict before the ego; a mutual wait.
    The rule that breaks it: the standing blockers over which the ego has the road's priority
    (or equal priority and is nearer the conflict), or whose yield is trusted, are released
    (passed first); after ``stall_release_any`` every standing, not distrusted blocker is.
    Each stall is counted once (:attr:`stalls`), until the ego moves again.
    """

    def __init__(self, config: TacticalConfig | None = None):
        self.config = config or TacticalConfig()
        self.reset()

    def reset(self) -> None:
        self.slow_s = 0.0
        self.stalls = 0
        self._in_stall = False
        self._released: set[int] = set()

    @property
    def stalled(self) -> bool:
        return self._in_stall

    def released_mask(self, ids: np.ndarray) -> np.ndarray:
        return np.array([int(i) in self._released for i in np.asarray(ids).tolist()], bool)

    def update(
        self,
        dt: float,
        ego_speed: float,
        ids: np.ndarray,
        conflicts: ConflictSet,
        order: OrderResult,
        other_speed: np.ndarray,
        rho: np.ndarray,
    ) -> None:
        """Advance the stall timer by one step and update the released cars."""
        cfg = self.config
        ids = np.asarray(ids, dtype=int)
        if ego_speed >= cfg.stall_speed_mps:
            if self._in_stall and ego_speed >= 2.0 * cfg.stall_speed_mps:
                self._in_stall = False
            self.slow_s = 0.0
            # keep releases while the ego is still before the released conflicts
            return
        self.slow_s += dt
        if self.slow_s <= cfg.stall_time_s:
            return
        second = np.asarray(order.order) == OTHER_FIRST
        if not second.any():
            return  # standing for some other reason (leader, footprint): not the order's stall
        j = conflicts.car[second]
        vj = np.asarray(other_speed, float)[j]
        standing = vj < cfg.stall_speed_mps
        cv_arrival = np.where(
            standing, np.inf, np.maximum(conflicts.other_in[second], 0.0) / np.maximum(vj, 1e-6)
        )
        if not np.all(standing | (cv_arrival > order.t_clear[second])):
            return  # a moving car really arrives first: waiting is right
        r = np.asarray(rho, float)[j]
        prio = conflicts.priority[second]
        nearer = conflicts.ego_in[second] < conflicts.other_in[second]
        ok = standing & ((prio > 0) | ((prio == 0) & nearer) | (r >= cfg.trust_threshold))
        if self.slow_s > cfg.stall_release_any_s:
            ok |= standing & (r > cfg.distrust_threshold)
        if cfg.release_distrusted:
            ok |= standing & (self.slow_s > cfg.stall_release_any_s)
        if not ok.any():
            return
        if not self._in_stall:
            self.stalls += 1
            self._in_stall = True
        self._released |= set(ids[j[ok]].tolist())

    def forget(self, ids_moving: np.ndarray) -> None:
        """Cancel the release of cars that moved off again (they no longer wait)."""
        for i in np.asarray(ids_moving, dtype=int).tolist():
            self._released.discard(int(i))
