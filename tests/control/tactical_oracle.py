"""Test oracle: the tactical layer's order and controller step as they were before the speed-up
of issue 14 (third stop), kept verbatim only to check that the package decides the same.

Not run by the package. :class:`OracleCrossingOrder` and :class:`OracleTacticalController` are
subclasses whose ``decide`` is the old code (``control/tactical.py`` and
``control/tactical_controller.py`` at ``458bb17``); the helper functions it called are copied
below under their old names. :class:`OracleRoadTrust` is the road-aware estimator with its old
``deviation`` and ``evaluate`` (``control/road_trust.py`` at ``458bb17``).
"""

from __future__ import annotations

import time

import numpy as np

from trustcbf_highway.control.barriers import StaticEval, pairwise_barrier
from trustcbf_highway.control.cbf import static_rows, worst_case_rows
from trustcbf_highway.control.controller import (
    Neighbours,
    _build,
    _euler_step,
    _normalise_rows,
)
from trustcbf_highway.control.estimators import TrustContext, TrustOutput
from trustcbf_highway.control.qp import QPProblem, solve_safe
from trustcbf_highway.control.road_trust import RoadTrust
from trustcbf_highway.control.tactical import (
    EGO_FIRST,
    OTHER_FIRST,
    REASONS,
    ConflictSet,
    CrossingOrder,
    OrderResult,
    TacticalConfig,
)
from trustcbf_highway.control.tactical_controller import (
    FootprintEllipse,
    TacticalController,
    TacticalDecision,
    TacticalScene,
)
from trustcbf_highway.errors import ConfigError

_R = {name: k for k, name in enumerate(REASONS)}

__all__ = [
    "OracleCrossingOrder",
    "OracleTacticalController",
    "OracleRoadTrust",
    "travel_time",
    "footprint_axes",
    "car_orders",
    "stopping_rows",
    "rear_end_row",
]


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


class OracleCrossingOrder(CrossingOrder):
    """:class:`CrossingOrder` with the old ``decide``."""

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


class OracleTacticalController(TacticalController):
    """:class:`TacticalController` with the old ``decide`` (and the old order, see
    :func:`as_oracle`)."""

    def decide(
        self,
        x: np.ndarray,
        u_ref: np.ndarray,
        neighbours: Neighbours,
        scene: TacticalScene,
        dt: float,
        static: list[StaticEval] | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> TacticalDecision:
        """One control step (module docstring); never raises for numerical trouble.

        Parameters
        ----------
        x : (4,) ndarray
            Ego state (x, y, ψ, v).
        u_ref : (2,) ndarray
            Reference input (a, ω).
        neighbours : Neighbours
            Observed cars (positions and velocities, y (m, 4)).
        scene : TacticalScene
            Conflicts and path information of the same m cars.
        dt : float
            Control step [s].
        static : list of StaticEval, optional
        lb, ub : (2,) ndarray, optional
            Input bounds of this step.
        """
        t0 = time.perf_counter()
        cfg, tac, dyn = self.config, self.tactical, self.dynamics
        x = np.asarray(x, float)
        u_ref = np.asarray(u_ref, float)
        lb = dyn.u_min if lb is None else np.maximum(np.asarray(lb, float), dyn.u_min)
        ub = dyn.u_max if ub is None else np.minimum(np.asarray(ub, float), dyn.u_max)
        ub = np.maximum(ub, lb)
        m = len(neighbours)
        ids = np.asarray(neighbours.ids, dtype=int)
        other_speed = np.asarray(scene.other_speed, float).reshape(-1)
        if other_speed.shape != (m,):
            raise ConfigError(f"TacticalScene.other_speed needs {m} entries")
        conflicts = scene.conflicts
        if len(conflicts) and (conflicts.car.min() < 0 or conflicts.car.max() >= m):
            raise ConfigError("TacticalScene.conflicts.car must index the m neighbours")
        v = max(float(x[3]), 0.0)  # bicycle state (x, y, ψ, v)

        rho = self._trust(neighbours, scene, dt)
        alpha = self.alpha_of(ids)
        released = self.guard.released_mask(ids) if m else None
        res = self.order.decide(conflicts, v, other_speed, rho, released, scene.queue_leader,
                                scene.queue_gap, scene.speed_limit, scene.forced,
                                _along_motion(neighbours))  # fmt: skip
        per_car = car_orders(conflicts, res.order, m)

        f_x, g_x = dyn.f(x), dyn.g(x)
        rows_A: list[np.ndarray] = []
        rows_b: list[np.ndarray] = []
        # stopping rows (ego second)
        behind = None
        if len(conflicts):  # the ego passes behind a car that is inside and moving
            behind = ((conflicts.other_in <= 0.0) & (conflicts.other_out > 0.0)
                      & (other_speed[conflicts.car] >= tac.stall_speed_mps))  # fmt: skip
        cars, a_coef, b_stop, h_stop_rows = stopping_rows(
            conflicts, res.order, v, alpha, tac, res.committed, scene.stop_line_m, behind
        )
        h_stop = np.full(m, np.nan)
        if len(cars):
            h_stop[cars] = h_stop_rows
            A = np.zeros((len(cars), dyn.input_dim))
            A[:, 0] = a_coef
            rows_A.append(A)
            rows_b.append(b_stop)
        # rear-end row (same path)
        if 0 <= scene.leader < m and np.isfinite(scene.leader_gap_m):
            ac, bb, _ = rear_end_row(
                scene.leader_gap_m, v, other_speed[scene.leader], alpha[scene.leader], tac
            )
            A = np.zeros((1, dyn.input_dim))
            A[0, 0] = ac
            rows_A.append(A)
            rows_b.append(np.array([bb]))
        # footprint backstop (every car, rows only for the near ones)
        h_all = np.full(m, np.nan)
        if m:
            y = np.asarray(neighbours.y, float)
            heading = np.arctan2(y[:, 3], y[:, 2])
            still = np.hypot(y[:, 2], y[:, 3]) < 0.1
            if neighbours.extras and neighbours.extras.get("heading") is not None:
                heading = np.where(still, np.asarray(neighbours.extras["heading"], float), heading)
            shape = FootprintEllipse(*footprint_axes(heading, float(x[2]), tac), heading)
            bar = pairwise_barrier(shape, dyn, x, y, order=2, kappa=tac.backstop_kappa)
            # issue 14, third stop part 2 (a deliberate rule change, mirrored here): a car that
            # could still reach one of its conflicts before the ego clears it, where only the
            # backstop guards it (ego first or committed; not queued / peer), or has no usable
            # path, gets the conservative κ, backstop_kappa_reach; written as a loop over cars
            low_k = tac.backstop_kappa_reach
            if low_k is not None and low_k < tac.backstop_kappa:
                in_reach = [False] * m
                for k in range(len(conflicts.car)):
                    close = res.t_arrive[k] < res.t_clear[k] + tac.time_margin_s
                    guard = res.order[k] == EGO_FIRST or bool(res.committed[k])
                    held = REASONS[int(res.reason[k])] in ("queued", "peer")
                    if close and guard and not held:
                        in_reach[int(conflicts.car[k])] = True
                if scene.degenerate is not None:
                    in_reach = [r or bool(d) for r, d in zip(in_reach, scene.degenerate)]
                if any(in_reach):
                    bar_low = pairwise_barrier(shape, dyn, x, y, order=2, kappa=low_k)
                    h_new, dxi, dyj = bar.h.copy(), bar.dh_dxi.copy(), bar.dh_dyj.copy()
                    for j in range(m):
                        if in_reach[j]:
                            h_new[j], dxi[j], dyj[j] = bar_low.h[j], bar_low.dh_dxi[j], bar_low.dh_dyj[j]
                    bar = type(bar)(h_new, bar.h0, dxi, dyj)
            h_all = bar.h
            dist = np.hypot(y[:, 0] - x[0], y[:, 1] - x[1])
            near = dist <= tac.backstop_range_m
            if scene.degenerate is not None:
                near |= np.asarray(scene.degenerate, bool) & (dist <= 2.0 * tac.backstop_range_m)
            if near.any():
                sub = type(bar)(bar.h[near], bar.h0[near], bar.dh_dxi[near], bar.dh_dyj[near])
                wc = worst_case_rows(
                    sub, f_x, g_x, np.asarray(neighbours.y_hat, float)[near],
                    np.asarray(neighbours.radius, float)[near], alpha[near],
                    neighbours.uncertain,
                )  # fmt: skip
                rows_A.append(wc.A)
                rows_b.append(wc.b)
        if static:
            for s in static:
                A, b = static_rows(s, f_x, g_x, cfg.static_alpha)
                rows_A.append(A)
                rows_b.append(b)
        if rows_A:
            A_all, b_all = _normalise_rows(np.vstack(rows_A), np.concatenate(rows_b))
        else:
            A_all, b_all = np.zeros((0, dyn.input_dim)), np.zeros(0)
        t_qp = time.perf_counter()
        sol = solve_safe(
            QPProblem._unchecked(self._H, self._f_of_uref * u_ref, A_all, b_all, lb, ub),
            solver=cfg.solver,
            slack_weight=cfg.slack_weight,
            fallback_u=dyn.safe_fallback(x),
        )
        qp_time = time.perf_counter() - t_qp

        # liveness guard: stall timer, releases; a released car that moves again is forgotten
        self.guard.update(dt, v, ids, conflicts, res, other_speed, rho)
        if m:
            self.guard.forget(ids[other_speed > 2.0 * tac.stall_speed_mps])
        alpha_next = alpha
        if cfg.mode == "trust" and m:
            alpha_next = _euler_step(alpha, rho, dt, cfg.rates)
            self._alpha.update(zip(ids.tolist(), alpha_next.tolist()))
        self.t += dt
        nan = np.full(m, np.nan)
        return _build(
            TacticalDecision,
            u=sol.u, u_ref=u_ref, mode=cfg.mode, status=sol.status, slack=float(sol.slack),
            solve_time_s=time.perf_counter() - t0, qp_time_s=qp_time, ids=ids, h=h_all,
            h0=nan if not m else bar.h0, alpha=alpha, alpha_next=np.asarray(alpha_next, float),
            rho=rho, rho_d=nan, rho_theta=nan, d=nan, lp_infeasible=0, car_order=per_car,
            order=res, h_stop=h_stop, n_rows=len(b_all), stalled=self.guard.stalled,
            stalls=self.guard.stalls,
        )  # fmt: skip


def _along_motion(nb: Neighbours) -> np.ndarray | None:
    """Each car's measured acceleration along its velocity [m/s²] (None without ``accel``)."""
    if nb.accel is None or not len(nb):
        return None
    y = np.asarray(nb.y, float)
    acc = np.asarray(nb.accel, float).reshape(len(nb), -1)
    speed = np.hypot(y[:, 2], y[:, 3])
    unit = y[:, 2:4] / np.maximum(speed, 1e-6)[:, None]
    return np.where(speed > 1e-6, (acc[:, :2] * unit).sum(axis=1), 0.0)


class OracleRoadTrust(RoadTrust):
    """:class:`RoadTrust` with the old ``deviation`` and ``evaluate``."""

    def deviation(self, ctx: TrustContext) -> np.ndarray:
        """δ_j = ŝ_a · (a_j − a_j^n) [m/s²]; 0 where j's acceleration or nominal is unknown.

        ŝ_a is ∂h/∂v_j unless ``ctx.extras["direction"]`` (m, 2) gives the direction explicitly —
        on multi-lane roads the ego passes the along-lane direction away from itself (a car ahead
        that speeds up or a car behind that brakes opens the gap), because for a car in the next
        lane the ellipse's gradient is dominated by the lateral offset the ego intends to close."""
        m = len(ctx.ids)
        if ctx.accel is None or ctx.accel_nominal is None or ctx.A.shape[1] < 4:
            return np.zeros(m)
        s = ctx.A[:, 2:4]
        if ctx.extras and ctx.extras.get("direction") is not None:
            s = np.asarray(ctx.extras["direction"], dtype=float)
        norm = np.linalg.norm(s, axis=1)
        s_hat = np.where(norm[:, None] > 1e-12, s / np.maximum(norm, 1e-12)[:, None], 0.0)
        dev = np.asarray(ctx.accel, float) - np.asarray(ctx.accel_nominal, float)
        delta = np.einsum("mi,mi->m", s_hat, dev)
        return np.nan_to_num(delta, nan=0.0, posinf=0.0, neginf=0.0)

    def evaluate(self, ctx: TrustContext) -> TrustOutput:
        cfg = self.config
        delta = self.deviation(ctx)
        if cfg.parallel_lanes == "pacing" and ctx.extras and ctx.extras.get("parallel") is not None:
            parallel = np.asarray(ctx.extras["parallel"], dtype=bool)
            pacing = np.asarray(ctx.extras.get("pacing_mps2", np.zeros(len(parallel))), float)
            if parallel.shape != delta.shape or pacing.shape != delta.shape:
                raise ConfigError(
                    f"extras['parallel'] and extras['pacing_mps2'] need one entry per neighbour "
                    f"({delta.shape[0]}); got {parallel.shape} and {pacing.shape}"
                )
            adverse = np.minimum(np.minimum(delta, 0.0), pacing) + cfg.parallel_margin_mps2
            delta = np.where(parallel, np.minimum(adverse, 0.0), delta)
        if ctx.extras and "lateral_mps2" in ctx.extras:
            delta = delta + np.asarray(ctx.extras["lateral_mps2"], dtype=float)
        d0 = cfg.dead_zone_mps2
        g = cfg.gain_positive * np.maximum(delta - d0, 0.0) - cfg.gain_negative * np.maximum(
            -delta - d0, 0.0
        )
        h0 = ctx.extras.get("h0") if ctx.extras else None
        if h0 is None:
            weight = np.ones(len(ctx.ids))
        else:
            weight = 1.0 / (1.0 + np.maximum(np.asarray(h0, float), 0.0) / cfg.relevance_h0)
        decay = np.exp(-ctx.dt / cfg.tau_s)
        rho = np.empty(len(ctx.ids))
        for k, i in enumerate(ctx.ids):
            i = int(i)
            e = self._evidence.get(i, 0.0) * decay + weight[k] * g[k] * ctx.dt
            e = min(e, cfg.max_evidence)
            self._evidence[i] = e
            rho[k] = np.tanh(e / cfg.evidence_scale)
            self._rho[i] = float(rho[k])
        rho_theta = 0.5 * (1.0 + np.tanh(cfg.direction_gain * delta))
        nan = np.full(len(ctx.ids), np.nan)
        return TrustOutput(rho=rho, rho_d=nan, rho_theta=rho_theta, d=nan)


def as_oracle(ctrl: TacticalController) -> TacticalController:
    """Turn ``ctrl`` (a copy) into one that runs the old code: its class, its order's class (a
    :class:`CrossingOrder`, or the merge's ``GapOrder`` around one) and its estimator's are
    swapped in place."""
    if type(ctrl) is TacticalController:
        ctrl.__class__ = OracleTacticalController
    else:  # e.g. MergeTacticalController: the old decide on the subclass's other methods
        ctrl.__class__ = type("Oracle" + type(ctrl).__name__, (type(ctrl),),
                              {"decide": OracleTacticalController.decide})  # fmt: skip
    order = ctrl.order
    target = getattr(order, "crossing", order)
    target.__class__ = OracleCrossingOrder
    if type(ctrl.estimator) is RoadTrust:
        ctrl.estimator.__class__ = OracleRoadTrust
    return ctrl
