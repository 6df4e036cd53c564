"""Gap choice for a merge: which pair of cars in the target lane the ego merges between
(docs/tactical.md, "Merge: gap choice").

Pure numpy; positions are arc lengths along the *target lane* [m] (the caller projects the ego
and the cars onto it, ``vehicles/merge_gaps.py``), speeds along it [m/s].

Candidate gaps
--------------
The m target-lane cars sorted front to back give m + 1 gaps: in front of the first car (no lead),
between consecutive cars (lead, lag), and behind the last car (no lag). A gap is identified
across steps by its (lead id, lag id) pair (hysteresis).

Score of a gap (vectorised over gaps × a time grid t ∈ [0, horizon])
---------------------------------------------------------------------
* **The ego's reachable positions** at time t: from accelerating at ``ego_accel`` up to
  ``ego_speed_max`` (front) to braking at ``ego_brake`` down to ``ego_speed_min`` (back),
  :func:`reach`.
* **The gap's worst case** (for ``worst_case_s``, then both cars drive on at their present
  speed: a bounded shift of their positions — the choice is re-made at every step): the lead
  brakes at ``lead_brake`` (down to 0), the lag accelerates
  at a rate set by its **trust** ρ: ``lag_accel_trusted`` for a trusted car (ρ ≥
  ``trust_threshold``; it yields, so it is not assumed to close the gap), ``lag_accel_neutral``
  for a neutral one, ``lag_accel_distrusted`` for a distrusted one (ρ ≤ ``distrust_threshold``;
  a gap-closer), up to ``lag_speed_max`` (a trusted or neutral lag gains at most
  ``lag_speed_gain`` over its current speed). The ego's centre must stay ``car_length + margin +
  headway · v`` behind the lead's centre and ahead of the lag's, giving an admissible interval
  ``[lower(t), upper(t)]``.
* **The merge zone**: the ego can enter the target lane only on ``[zone_start, zone_end]``.
* A gap is **feasible** at t when the ego's reachable interval, the gap's worst-case interval
  and the zone intersect with at least ``min_width`` to spare; its merge time T is the first
  such t, its **size** the worst-case interval's width at T.
* Cost ``J = time_weight·T − size_weight·min(size, size_cap) − trust_weight·ρ_lag`` (a gap with
  no lag counts as ρ_lag = 1: nobody can close it), minus ``hysteresis`` for the gap chosen at
  the last step. The feasible gap of least cost wins; if the chosen gap closes (no longer
  feasible) the next best one is taken — usually a later gap, behind the car that closed it.
  With no feasible gap the least infeasible one is kept (``feasible = False``): the ego slows
  down behind it and the lane-end barrier stops it in time.

The chosen gap gives (i) an **order** over the target-lane cars — the lead and every car in
front of it go first (:data:`~trustcbf_highway.control.tactical.OTHER_FIRST`), the lag and every
car behind it go second — which the tactical layer turns into conflict-point rows at the merge
point (:func:`~trustcbf_highway.control.tactical.stopping_rows`, :func:`rear_end_row`); and (ii)
a **speed reference** that tracks the gap (:func:`gap_reference`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.tactical import EGO_FIRST, OTHER_FIRST
from trustcbf_highway.errors import ConfigError

__all__ = [
    "GapConfig",
    "GapSet",
    "GapChoice",
    "GapChooser",
    "reach",
    "gap_reference",
    "mergers_first",
]


@dataclass(frozen=True)
class GapConfig(ConfigBase):
    """Parameters of the gap choice (the ``"gaps"`` entry of ``controller_config``)."""

    car_length_m: float = param(5.0, gt=0.0, doc="length of every car [m]")
    front_margin_m: float = param(3.0, ge=0.0, doc="bumper gap to the lead at the merge [m]")
    rear_margin_m: float = param(3.0, ge=0.0, doc="bumper gap to the lag at the merge [m]")
    front_headway_s: float = param(0.3, ge=0.0, doc="extra gap to the lead per m/s of it [s]")
    rear_headway_s: float = param(0.3, ge=0.0, doc="extra gap to the lag per m/s of it [s]")
    ego_accel_mps2: float = param(2.0, gt=0.0, doc="ego acceleration of the reachable set")
    ego_brake_mps2: float = param(3.0, gt=0.0, doc="ego braking of the reachable set [m/s²]")
    ego_speed_min_mps: float = param(4.0, ge=0.0, doc="ego's lowest speed when merging [m/s]")
    ego_speed_max_mps: float = param(24.0, gt=0.0, doc="ego's highest speed [m/s]")
    lead_brake_mps2: float = param(1.0, ge=0.0, doc="worst-case braking of the lead [m/s²]")
    lag_accel_trusted_mps2: float = param(0.0, doc="worst-case accel. of a trusted lag [m/s²]")
    lag_accel_neutral_mps2: float = param(1.0, doc="worst-case accel. of a neutral lag [m/s²]")
    lag_accel_distrusted_mps2: float = param(
        3.0, doc="worst-case acceleration of a distrusted lag (a gap-closer) [m/s²]"
    )
    lag_speed_max_mps: float = param(
        25.0, gt=0.0, doc="worst-case top speed of a distrusted lag [m/s]"
    )
    lag_speed_gain_mps: float = param(
        2.0, ge=0.0, doc="a trusted or neutral lag gains at most this much speed [m/s]"
    )
    trust_threshold: float = param(0.3, ge=-1.0, le=1.0, doc="ρ at or above it: trusted [-]")
    distrust_threshold: float = param(-0.3, ge=-1.0, le=1.0, doc="ρ at or below: distrusted")
    worst_case_s: float = param(
        2.5, gt=0.0, doc="lead and lag keep their worst case this long, then their speed [s]"
    )
    horizon_s: float = param(10.0, gt=0.0, doc="longest merge time considered [s]")
    time_step_s: float = param(0.25, gt=0.0, doc="time grid of the search [s]")
    min_width_m: float = param(1.0, ge=0.0, doc="feasible: this much room to spare [m]")
    time_weight: float = param(1.0, ge=0.0, doc="cost per second of merge time [1/s]")
    size_weight: float = param(0.1, ge=0.0, doc="cost per metre of gap size [1/m]")
    size_cap_m: float = param(20.0, gt=0.0, doc="gap size beyond this earns nothing [m]")
    trust_weight: float = param(1.0, ge=0.0, doc="cost per unit of the lag's trust [-]")
    hysteresis: float = param(3.0, ge=0.0, doc="cost bonus of keeping the chosen gap [-]")
    open_gap_m: float = param(12.0, gt=0.0, doc="target ahead of a lag with no lead [m]")
    follow_from_x_m: float | None = param(
        None, doc="the speed reference follows the chosen gap only from this x on; before it, "
        "the ego's own IDM (None: from the ramp's start) [m]",
    )  # fmt: skip
    ref_kp: float = param(0.25, ge=0.0, doc="gap tracking: position gain [1/s²]")
    ref_kv: float = param(0.8, ge=0.0, doc="gap tracking: speed gain [1/s]")
    merger_yield_brake_mps2: float = param(
        3.0, gt=0.0, doc="main road: the reference opens a gap for a merger at most this hard"
    )
    merger_standing_mps: float = param(
        1.0, ge=0.0, doc="main road: a merger slower than this waits for the ego [m/s]"
    )

    def validate(self) -> None:
        if self.distrust_threshold >= self.trust_threshold:
            raise ConfigError(
                f"GapConfig.distrust_threshold ({self.distrust_threshold}) must be below "
                f"trust_threshold ({self.trust_threshold})"
            )
        if self.ego_speed_min_mps >= self.ego_speed_max_mps:
            raise ConfigError(
                f"GapConfig.ego_speed_min_mps ({self.ego_speed_min_mps}) must be below "
                f"ego_speed_max_mps ({self.ego_speed_max_mps})"
            )
        if self.time_step_s > self.horizon_s:
            raise ConfigError(
                f"GapConfig.time_step_s ({self.time_step_s}) must not exceed horizon_s "
                f"({self.horizon_s})"
            )


def reach(v0: np.ndarray, accel: np.ndarray, v_limit: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Distance [m] covered in time ``t`` [s] from speed ``v0`` [m/s] at constant acceleration
    ``accel`` [m/s²] until the speed reaches ``v_limit`` (a cap for accel > 0, a floor for
    accel < 0), then at that speed. Broadcasts; speeds never go below 0.

    One closed form, ``d = v0·t + a·t_c²/2 + (v_lim − v0)·(t − t_c)`` with ``t_c = min(t,
    t_lim)``, ``t_lim = (v_lim − v0)/a`` (∞ for a = 0), evaluated in one pass for every row
    (:meth:`GapChooser.choose` stacks the ego's and the cars' worst cases into one call)."""
    v0 = np.maximum(np.asarray(v0, float), 0.0)
    a = np.asarray(accel, float)
    lim = np.maximum(np.asarray(v_limit, float), 0.0)
    # a speed already beyond the limit in the direction of a is held (no jump)
    lim = np.where(a > 0, np.maximum(lim, v0), np.minimum(lim, v0))
    nz = a != 0
    with np.errstate(over="ignore"):  # a tiny |a|: the limit is never reached, t_lim = inf
        t_lim = np.where(nz, (lim - v0) / np.where(nz, a, 1.0), np.inf)
    tc = np.minimum(t, t_lim)
    return v0 * t + 0.5 * a * tc * tc + (lim - v0) * (t - tc)


@dataclass(frozen=True)
class GapSet:
    """Cars in the target lane as seen by the ego (one entry per car).

    Attributes
    ----------
    s : (m,) ndarray
        Position of each car's centre along the target lane [m].
    v : (m,) ndarray
        Speed along the lane [m/s].
    rho : (m,) ndarray
        Trust ρ ∈ [−1, 1].
    ids : (m,) int ndarray
        Stable identity (vehicle id), for hysteresis.
    """

    s: np.ndarray
    v: np.ndarray
    rho: np.ndarray
    ids: np.ndarray

    @classmethod
    def build(cls, s, v, rho, ids=None) -> GapSet:
        """Validated construction (``ids`` default to 0..m-1)."""
        s = np.asarray(s, float).reshape(-1)
        m = len(s)
        v = np.asarray(v, float).reshape(-1)
        rho = np.asarray(rho, float).reshape(-1)
        ids = np.arange(m) if ids is None else np.asarray(ids, int).reshape(-1)
        for name, a in (("v", v), ("rho", rho), ("ids", ids)):
            if a.shape != (m,):
                raise ConfigError(f"GapSet.{name} needs {m} entries, got {a.shape[0]}")
        if not (np.isfinite(s).all() and np.isfinite(v).all()):
            raise ConfigError("GapSet.s and GapSet.v must be finite")
        # NaN: 0, then clipped to [-1, 1] (minimum/maximum: np.clip's values, fewer calls)
        return cls(s, v, np.minimum(np.maximum(np.where(np.isnan(rho), 0.0, rho), -1.0), 1.0), ids)

    def __len__(self) -> int:
        return len(self.s)


@dataclass(frozen=True)
class GapChoice:
    """The chosen gap of one step.

    Attributes
    ----------
    lead, lag : int
        Index of the lead / lag car in the :class:`GapSet` (−1: none).
    lead_id, lag_id : int
        Their ids (−1: none).
    feasible : bool
        The gap can be reached within the horizon under its worst case.
    merge_time_s : float
        Earliest feasible merge time T [s] (inf if infeasible).
    size_m : float
        Width of the gap's worst-case admissible interval at T [m] (at the best t if infeasible).
    lower_m, upper_m : float
        Admissible interval for the ego's centre now (t = 0) [m] (−inf / +inf without lag / lead).
    open_now : bool
        The ego is inside the admissible interval now (it may change lanes).
    order : (m,) int ndarray
        OTHER_FIRST for the lead and the cars in front of it, EGO_FIRST for the others.
    switched : bool
        A different gap than at the last step.
    cost : (m+1,) ndarray
        Cost of every candidate (inf: infeasible), front to back.
    """

    lead: int
    lag: int
    lead_id: int
    lag_id: int
    feasible: bool
    merge_time_s: float
    size_m: float
    lower_m: float
    upper_m: float
    open_now: bool
    order: np.ndarray
    switched: bool
    cost: np.ndarray


class GapChooser:
    """Scores the gaps of a target lane and keeps a choice with hysteresis (module docstring)."""

    def __init__(self, config: GapConfig | dict | None = None):
        if config is None:
            config = GapConfig()
        elif not isinstance(config, GapConfig):
            config = GapConfig.from_dict(config)
        self.config = config
        self._t = np.arange(0.0, config.horizon_s + 1e-9, config.time_step_s)
        self._tw = np.minimum(self._t, config.worst_case_s)[None, :]  # worst case lasts ...
        self._after = np.maximum(self._t - config.worst_case_s, 0.0)[None, :]  # ... then v0
        self._before = self._t[None, :] <= config.worst_case_s
        self._tt_cache: dict[int, np.ndarray] = {}
        self._last: tuple[int, int] | None = None

    def reset(self) -> None:
        self._last = None

    def _tt(self, m: int) -> np.ndarray:
        """Time of each row of the stacked reach(): the grid for the ego's two rows, the grid cut
        at ``worst_case_s`` for the 2m car rows."""
        tt = self._tt_cache.get(m)
        if tt is None:
            tt = np.vstack([np.broadcast_to(self._t, (2, len(self._t))),
                            np.broadcast_to(self._tw, (2 * m, len(self._t)))])  # fmt: skip
            self._tt_cache[m] = tt
        return tt

    @property
    def chosen_ids(self) -> tuple[int, int] | None:
        """(lead id, lag id) of the gap chosen at the last step (−1: none)."""
        return self._last

    def lag_accel(self, rho: np.ndarray) -> np.ndarray:
        """Worst-case acceleration [m/s²] of a lag car with trust ρ (trusted / neutral /
        distrusted)."""
        c = self.config
        rho = np.asarray(rho, float)
        return np.where(
            rho >= c.trust_threshold,
            c.lag_accel_trusted_mps2,
            np.where(rho <= c.distrust_threshold, c.lag_accel_distrusted_mps2,
                     c.lag_accel_neutral_mps2),
        )  # fmt: skip

    def choose(
        self, ego_s: float, ego_v: float, cars: GapSet, zone: tuple[float, float]
    ) -> GapChoice:
        """Choose a gap.

        Parameters
        ----------
        ego_s : float
            Ego centre projected onto the target lane [m].
        ego_v : float
            Ego speed [m/s].
        cars : GapSet
            Target-lane cars.
        zone : (float, float)
            ``(zone_start, zone_end)``: where along the target lane the ego may enter it [m].
        """
        c = self.config
        z0, z1 = float(zone[0]), float(zone[1])
        if not (math.isfinite(z0) and math.isfinite(z1)) or z1 < z0:
            raise ConfigError(f"GapChooser.choose: zone needs start <= end, got {zone!r}")
        v = max(float(ego_v), 0.0)
        m = len(cars)
        order_idx = np.argsort(-cars.s, kind="stable")  # front to back
        s, vv, rho, ids = cars.s[order_idx], cars.v[order_idx], cars.rho[order_idx], cars.ids[
            order_idx]  # fmt: skip
        K = len(self._t)
        L = c.car_length_m
        # one reach() for every row: ego front (accelerating), ego back (braking), each car as a
        # lead (braking) and as a lag (its trust's acceleration); the cars' worst case lasts
        # worst_case_s, then they drive on at their present speed (self._tw, self._after)
        a_lag = self.lag_accel(rho)
        vmax = np.where(rho <= c.distrust_threshold, c.lag_speed_max_mps, vv + c.lag_speed_gain_mps)
        v0 = np.concatenate(([v, v], vv, vv))
        acc = np.concatenate(([c.ego_accel_mps2, -c.ego_brake_mps2],
                              np.full(m, -c.lead_brake_mps2), a_lag))  # fmt: skip
        lim = np.concatenate(([c.ego_speed_max_mps, c.ego_speed_min_mps], np.zeros(m), vmax))
        d = reach(v0[:, None], acc[:, None], lim[:, None], self._tt(m))
        hi_e, lo_e = ego_s + d[0], ego_s + d[1]
        # speed at t, for the headway terms (held within [v0, limit], v0 after the worst case)
        v0c, ac = v0[2:, None], acc[2:, None]
        lim_c = np.maximum(lim[2:, None], 0.0)
        v_w = np.where(self._before, np.clip(v0c + ac * self._tw, np.minimum(lim_c, v0c),
                                             np.maximum(lim_c, v0c)), v0c)  # fmt: skip
        # lead of gap g is car g-1 (g = 1..m), lag is car g (g = 0..m-1)
        upper = np.full((m + 1, K), np.inf)
        lower = np.full((m + 1, K), -np.inf)
        if m:
            sc = np.concatenate((s, s))[:, None]
            pos = sc + d[2:] + v0c * self._after
            upper[1:] = pos[:m] - (L + c.front_margin_m) - c.front_headway_s * v_w[:m]
            lower[:m] = pos[m:] + (L + c.rear_margin_m) + c.rear_headway_s * v_w[m:]
        lo = np.maximum(np.maximum(lower, lo_e), z0)
        hi = np.minimum(np.minimum(upper, hi_e), z1)
        width = hi - lo  # (m+1, K)
        ok = width >= c.min_width_m
        feasible = ok.any(axis=1)
        k_first = np.where(feasible, ok.argmax(axis=1), width.argmax(axis=1))
        g_idx = np.arange(m + 1)
        T = np.where(feasible, self._t[k_first], np.inf)
        size = (upper - lower)[g_idx, k_first]
        size = np.where(np.isfinite(size), size, c.size_cap_m)
        rho_lag = np.ones(m + 1)
        rho_lag[:m] = rho
        id_list = ids.tolist()
        gap_ids = list(zip([-1, *id_list], [*id_list, -1]))  # (lead id, lag id), front to back
        cost = (c.time_weight * T - c.size_weight * np.minimum(size, c.size_cap_m)
                - c.trust_weight * rho_lag)  # fmt: skip
        if self._last is not None and self._last in gap_ids:
            for g, key in enumerate(gap_ids):
                if key == self._last:
                    cost[g] -= c.hysteresis
        cost_feasible = np.where(feasible, cost, np.inf)
        if np.count_nonzero(feasible):
            g = int(np.argmin(cost_feasible))
        else:  # the least infeasible: the widest best interval
            best_w = width.max(axis=1)
            g = int(np.argmax(best_w))
        switched = self._last is not None and gap_ids[g] != self._last
        self._last = gap_ids[g]
        lead = int(order_idx[g - 1]) if g > 0 else -1
        lag = int(order_idx[g]) if g < m else -1
        order = np.full(m, EGO_FIRST, dtype=int)
        if g > 0:
            order[order_idx[:g]] = OTHER_FIRST
        lower0, upper0 = float(lower[g, 0]), float(upper[g, 0])
        return GapChoice(
            lead=lead, lag=lag, lead_id=gap_ids[g][0], lag_id=gap_ids[g][1],
            feasible=bool(feasible[g]), merge_time_s=float(T[g]), size_m=float(size[g]),
            lower_m=lower0, upper_m=upper0, open_now=bool(lower0 <= ego_s <= upper0),
            order=order, switched=bool(switched), cost=cost_feasible,
        )  # fmt: skip


def gap_reference(
    ego_s: float, ego_v: float, cars: GapSet, choice: GapChoice, config: GapConfig
) -> tuple[float, float, float]:
    """Speed reference that follows the chosen gap: ``(a_ref [m/s²], s_target [m],
    v_target [m/s])``.

    The target is the middle of the gap's admissible interval now (t = 0); without a lead, a
    point ``open_gap_m`` ahead of the lag's bound; without a lag, the lead's bound; with no car
    at all, no target (``a_ref`` = +inf, the caller keeps its own reference). The target moves
    at the mean speed of the gap's cars. ``a_ref = k_p (s_target − s) + k_v (v_target − v)``.
    """
    lo, hi = choice.lower_m, choice.upper_m
    if choice.lead < 0 and choice.lag < 0:
        return float("inf"), float("nan"), float("nan")
    speeds = [cars.v[k] for k in (choice.lead, choice.lag) if k >= 0]
    v_t = float(np.mean(speeds))
    if choice.lead >= 0 and choice.lag >= 0:
        target = 0.5 * (lo + hi) if hi >= lo else hi  # a closing gap: stay behind its lead
    elif choice.lag >= 0:
        target = lo + config.open_gap_m
    else:
        target = hi
    a = config.ref_kp * (target - float(ego_s)) + config.ref_kv * (v_t - float(ego_v))
    return float(a), float(target), v_t


def mergers_first(
    ahead_m: np.ndarray,
    speed: np.ndarray,
    room_m: np.ndarray,
    rho: np.ndarray,
    before: np.ndarray,
    config: GapConfig,
) -> np.ndarray:
    """Main-road ego: which merging cars go first (the ego lets them in ahead of it).

    The main road has priority (docs/tactical.md, "Main road"). A merger goes first when it is
    ahead of the ego bumper to bumper (``ahead_m`` > ``car_length``), moving (speed ≥
    ``merger_standing``; a standing merger waits for the ego) and **distrusted** (ρ ≤
    ``distrust_threshold``: it may cut in whatever the ego does), and the ego has ``room_m`` ≥ 0
    to let it in — the rear-end row towards it would start satisfied (closer, the ego cannot
    yield without an emergency stop, and a merger that cuts in there is the footprint
    backstop's). A trusted or neutral merger is
    expected to take the main road's priority into account — merge behind the ego, or in front
    of it only where MOBIL's safety check lets it — and gets no row. Hysteresis: a merger that
    went first at the last step (``before``) keeps going first while it is ahead, moving and not
    trusted.

    Parameters
    ----------
    ahead_m : (n,) ndarray
        Merger's centre minus the ego's along the road [m].
    speed : (n,) ndarray
        Merger's speed [m/s].
    room_m : (n,) ndarray
        Value of the rear-end row towards it (bumper gap − headway·v_ego − standstill gap) [m].
    rho : (n,) ndarray
        Trust ρ ∈ [−1, 1].
    before : (n,) bool ndarray
        It went first at the last step.
    config : GapConfig

    Returns
    -------
    (n,) bool ndarray
    """
    c = config
    ahead = np.asarray(ahead_m, float) > c.car_length_m
    moving = np.maximum(np.asarray(speed, float), 0.0) >= c.merger_standing_mps
    rho = np.asarray(rho, float)
    first = ahead & moving & (rho <= c.distrust_threshold) & (np.asarray(room_m, float) >= 0.0)
    keep = ahead & moving & np.asarray(before, bool) & (rho < c.trust_threshold)
    return first | keep
