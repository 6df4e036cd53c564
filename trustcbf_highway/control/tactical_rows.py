"""Rows of the tactical layer's CBF-QP that follow from the order: stopping rows before the
conflicts the ego takes second, the rear-end row, and the footprint backstop's ellipse axes
(docs/tactical.md).

Rows (each with its own α_ij, the paper's trust-tuned rate of car j)
--------------------------------------------------------------------
* ego second → stopping-distance barrier at the nearest entry of the car's other-first
  conflicts, ``h = ego_in − v²/(2 b_stop) − stop_margin`` (relative degree 1 in a):
  ``ḣ = −v − (v/b) a ≥ −α h``. At standstill ḣ does not depend on a; the row uses
  ``max(v, creep_speed)`` in its gradient so that a standing ego near its stop point may only creep.
* a car's body on the ego's path (a slow car whose rectangle the ego's swept footprint meets,
  :mod:`~trustcbf_highway.control.path_obstacles`) → the same stopping-distance barrier at that
  point, whatever the order: unlike the backstop's ellipse it respects the braking limit
  (``b_stop`` < the ego's hardest braking), so a car creeping into the path is stopped for.
* same path, car ahead → rear-end barrier with time headway τ (Xiao & Cassandras' OCBF):
  ``h = gap − τ v − d₀``, ``ḣ = v_l − v − τ a ≥ −α h``.
* ego first → no path row; the footprint backstop (short range) stays for every near car: an
  ellipse around the car, aligned with its heading, sized by the two bodies' relative heading
  (:func:`footprint_axes`), as a high-order barrier with the worst-case acceleration ball;
  its κ per car from :func:`backstop_kappas` (conservative against cars still in reach).
"""

from __future__ import annotations

import numpy as np

from trustcbf_highway.control.conflicts import ConflictSet
from trustcbf_highway.control.crossing_order import OrderResult
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST, REASONS, TacticalConfig

_QUEUED, _PEER = REASONS.index("queued"), REASONS.index("peer")

__all__ = ["footprint_axes", "backstop_kappas", "stopping_rows", "rear_end_row"]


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


def backstop_kappas(
    conflicts: ConflictSet,
    result: OrderResult,
    m: int,
    config: TacticalConfig,
    degenerate: np.ndarray | None = None,
) -> np.ndarray:
    """κ [1/s] of the footprint backstop's high-order barrier ``h = ḣ0 + κ h0``, one per car.

    A car gets the conservative ``backstop_kappa_reach`` when one of its conflicts is

    * **in reach**: the car could still arrive there before the ego has cleared it, were it to
      accelerate now — its worst-case arrival (the order's ``t_arrive``: ``other_accel`` from its
      measured speed, 0 inside) is earlier than the ego's ``t_clear`` plus ``time_margin_s``,
      i.e. the order's gap-acceptance test (docs/tactical.md §2) is not passed; and
    * **guarded by the backstop alone**: the ego goes first there (on a promise: trust,
      priority, a release) or is committed (no stopping row any more), and the car is not held
      behind another car or the ego by the order's own kinematic reasons (``"queued"``: it
      cannot overtake its leader; ``"peer"``: another ego under the same rule, or a car whose
      lane leader is the ego).

    Such a car breaking its promise (the fake yield: stand or roll at the zone's edge,
    accelerate once the ego is committed; held-out seeds 9004 / 9008) is met only by the
    backstop; with κ small the ego may close on it only slowly (ḣ0 ≥ −κ h0), so it brakes
    earlier. Every other car — out of the game (no conflict left: behind the ego, past its
    conflicts, paths that never meet the ego's; or arriving only after the ego cleared), or
    one the ego waits for behind its stopping row — gets ``backstop_kappa`` (the ego does not
    crawl past it). A degenerate car (no usable path) is taken as in reach.
    ``backstop_kappa_reach`` None: ``backstop_kappa`` for every car.

    Parameters
    ----------
    conflicts : ConflictSet
    result : OrderResult
        The order of the same conflicts (order, reasons, committed, t_clear, t_arrive).
    m : int
        Number of cars.
    config : TacticalConfig
    degenerate : (m,) bool ndarray, optional
    """
    kappa = np.full(m, config.backstop_kappa)
    low = config.backstop_kappa_reach
    if low is None or low >= config.backstop_kappa or m == 0:
        return kappa
    reach = np.zeros(m, bool)
    if len(conflicts.car):
        close = result.t_arrive < result.t_clear + config.time_margin_s
        guard = (result.order == EGO_FIRST) | result.committed
        held = (result.reason == _QUEUED) | (result.reason == _PEER)
        reach[conflicts.car[close & guard & ~held]] = True
    if degenerate is not None:
        reach |= np.asarray(degenerate, bool)
    kappa[reach] = low
    return kappa


def stopping_rows(
    conflicts: ConflictSet,
    order: np.ndarray,
    ego_speed: float,
    alpha: np.ndarray,
    config: TacticalConfig,
    committed: np.ndarray | None = None,
    stop_line_m: float = float("inf"),
    behind: np.ndarray | None = None,
    obstacle: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Stopping-distance rows for the cars the ego takes second (one per car, nearest entry)
    and for the cars whose body is on its path (``obstacle``).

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
    obstacle : (m,) ndarray, optional
        Per car, the ego's remaining distance along its path to the point where its footprint
        first meets the car's body (:func:`~trustcbf_highway.control.path_obstacles.first_contact`;
        inf: not on the path). A finite entry is a stopping point whatever the order, also when
        the ego is committed (a body on the path is an obstacle, not a question of order); the
        stop line does not move it.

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
    blocked = None
    if obstacle is not None:
        obstacle = np.asarray(obstacle, float)
        blocked = np.flatnonzero(np.isfinite(obstacle))
        if not len(blocked):
            blocked = None
    if not np.count_nonzero(sel) and blocked is None:
        z = np.zeros(0)
        return np.zeros(0, int), z, z, z
    cars = conflicts.car[sel]
    entry = conflicts.ego_in[sel]
    if 0.0 <= stop_line_m < np.inf:
        if behind is None:
            entry = np.minimum(entry, stop_line_m)
        else:
            entry = np.where(np.asarray(behind, bool)[sel], entry, np.minimum(entry, stop_line_m))
    if blocked is not None:
        cars = np.concatenate((cars, blocked))
        entry = np.concatenate((entry, obstacle[blocked]))
    if len(cars) > 1:  # nearest entry per car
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
