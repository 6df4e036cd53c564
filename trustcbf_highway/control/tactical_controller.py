"""``TacticalController``: the tactical layer in front of the worst-case CBF-QP (docs/tactical.md).

One :meth:`TacticalController.decide` per control step:

1. trust ρ_j of every neighbour — the road-aware estimator
   (:class:`~trustcbf_highway.control.road_trust.RoadTrust`, ``trust_model="road"``), or a
   constant for the ablations ``"optimistic"`` (ρ = 1: every yield trusted) and ``"pessimistic"``
   (ρ = −1: every car distrusted), or values given by the caller (``"oracle"``: ground truth,
   an upper bound no deployed car has; built by ``vehicles/oracle.py``);
2. the order of every path conflict (:class:`~trustcbf_highway.control.tactical.CrossingOrder`),
   with the liveness guard's releases;
3. rows of the CBF-QP, each with the α_ij of its car (mode ``"trust"``: the paper's rate-tunable
   α̇ = f_α(ρ), Eq. (alpha_dot); mode ``"fixed"``: constant α): stopping rows for the conflicts
   the ego takes second, a rear-end row to the car ahead on its path, and the footprint backstop
   (the package's high-order ellipse barrier with the worst-case uncertainty ball, Eq. (CBF) and
   Eq. (actual_motion)) for cars within ``backstop_range_m``, with the conservative κ against
   cars still in reach of a conflict (:func:`~trustcbf_highway.control.tactical_rows.backstop_kappas`);
   plus static rows;
4. the QP (:func:`~trustcbf_highway.control.qp.solve_safe`'s steps: QP, slack-relaxed QP,
   braking; the rows are normalised as there), then the guard's stall timer and the α update.

Per step the cars' speeds and directions of motion are computed once (``_Motion``) and shared by
the trust estimate, the order (acceleration along the motion) and the backstop.

The barrier value reported per car (``Decision.h``) is the footprint backstop's h for every car
(also those outside its range), so that ``min_h`` has one unit in every episode.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.barriers import (
    QuadraticBarrier,
    StaticEval,
    pairwise_barrier,
    rotated_ellipse_matrices,
)
from trustcbf_highway.control.cbf import static_rows, worst_case_rows
from trustcbf_highway.control.controller import (
    ControllerConfig,
    Decision,
    Neighbours,
    _build,
    _euler_step,
    _normalise_rows,
)
from trustcbf_highway.control.dynamics import Dynamics
from trustcbf_highway.control.estimators import TrustContext
from trustcbf_highway.control.qp import QPProblem, _solve_safe, _unit_problem
from trustcbf_highway.control.road_trust import RoadTrust
from trustcbf_highway.control.solvers import get_solver
from trustcbf_highway.control.tactical import (
    OTHER_FIRST,
    ConflictSet,
    CrossingOrder,
    LivenessGuard,
    OrderResult,
    TacticalConfig,
    car_orders,
    footprint_axes,
    rear_end_row,
    stopping_rows,
)
from trustcbf_highway.control.tactical_rows import backstop_kappas
from trustcbf_highway.errors import ConfigError

__all__ = [
    "TacticalScene",
    "TacticalDecision",
    "TacticalController",
    "FootprintEllipse",
    "TACTICAL_TRUST_MODELS",
]

#: trust_model values the layer accepts ("paper" is read as "road": the paper's margin needs the
#: Euclidean barrier, which the layer replaces by path conflicts).
TACTICAL_TRUST_MODELS = ("road", "optimistic", "pessimistic", "oracle", "paper")


class FootprintEllipse(QuadraticBarrier):
    """h0 = (r_∥/a_j)² + (r_⊥/b_j)² − 1 in each car's heading frame, with per-car semi-axes
    (:func:`~trustcbf_highway.control.tactical.footprint_axes`); like
    :class:`~trustcbf_highway.control.barriers.EllipseBarrier`, the derivative of the frame and
    the axes w.r.t. the headings is neglected.

    Parameters
    ----------
    semi_long, semi_lat, heading : (m,) ndarray
        a_j, b_j [m] and φ_j [rad].
    """

    def __init__(self, semi_long: np.ndarray, semi_lat: np.ndarray, heading: np.ndarray):
        self.semi_long = np.asarray(semi_long, float)
        self.semi_lat = np.asarray(semi_lat, float)
        self.heading = np.asarray(heading, float)

    def matrices(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        return rotated_ellipse_matrices(self.heading, self.semi_long, self.semi_lat, m)


@dataclass(frozen=True)
class TacticalScene:
    """Path information of one step, besides the :class:`Neighbours` observation.

    Attributes
    ----------
    conflicts : ConflictSet
        Conflicts between the ego's path and the cars' possible paths.
    other_speed : (m,) ndarray
        Each car's speed along its path [m/s].
    leader : int
        Index of the car ahead on the ego's path (−1: none).
    leader_gap_m : float
        Bumper-to-bumper distance to it along the path [m].
    degenerate : (m,) bool ndarray, optional
        Cars without a usable lane or path (footprint backstop only; counted by the ego).
    rho : (m,) ndarray, optional
        Trust given by the caller (required for ``trust_model="oracle"``).
    queue_leader : (m,) int ndarray, optional
        The car directly ahead of each car in its lane (−1: none), and ``queue_gap`` (m,) the
        distance to it [m] (:meth:`CrossingOrder.decide`).
    stop_line_m : float
        The ego's remaining distance to the junction's stop line [m] (inf: none ahead); the ego
        waits there for the cars it takes second (:func:`stopping_rows`).
    speed_limit : (m,) ndarray, optional
        Speed limit of each car's lane [m/s] (the worst-case arrival of a law-abiding car,
        :meth:`CrossingOrder.decide`).
    forced : (n,) int ndarray, optional
        Orders decided outside the layer, one per conflict (0: the layer decides), e.g. the
        peer rule between egos (:func:`~trustcbf_highway.control.tactical.peer_order`).
    obstacle_m : (m,) ndarray, optional
        Per car, the ego's remaining distance along its path to where its footprint first
        meets the car's body (inf: not on the path;
        :func:`~trustcbf_highway.control.path_obstacles.first_contact`): a stopping row before
        it whatever the order (:func:`stopping_rows`).
    """

    conflicts: ConflictSet
    other_speed: np.ndarray
    leader: int = -1
    leader_gap_m: float = float("inf")
    degenerate: np.ndarray | None = None
    rho: np.ndarray | None = None
    queue_leader: np.ndarray | None = None
    queue_gap: np.ndarray | None = None
    stop_line_m: float = float("inf")
    speed_limit: np.ndarray | None = None
    forced: np.ndarray | None = None
    obstacle_m: np.ndarray | None = None


@dataclass(frozen=True)
class TacticalDecision(Decision):
    """A :class:`Decision` plus the layer's choices.

    Attributes
    ----------
    car_order : (m,) int ndarray
        Per car: −1 the ego waits for it (some conflict other first), +1 the ego goes first
        through all its conflicts, 0 no conflict.
    order : OrderResult
        The order of every conflict (with reasons and times).
    h_stop : (m,) ndarray
        Stopping-row value per car [m] (NaN: no stopping row).
    n_rows : int
        Rows of the QP (without bounds).
    stalled : bool
        The liveness guard is in a stall.
    stalls : int
        Stalls detected so far in the episode.
    """

    car_order: np.ndarray = None  # type: ignore[assignment]
    order: OrderResult | None = None
    h_stop: np.ndarray = None  # type: ignore[assignment]
    n_rows: int = 0
    stalled: bool = False
    stalls: int = 0


class TacticalController:
    """The tactical layer and its CBF-QP for one acceleration-controlled ego.

    Parameters
    ----------
    dynamics : Dynamics
        The ego's model (KinematicBicycle: state (x, y, ψ, v), input (a, ω)).
    config : ControllerConfig or mapping, optional
        ``mode`` ("trust" or "fixed"), ``alpha`` (initial or fixed α), ``rates``, ``road``,
        ``solver``, ``input_weight``, ``slack_weight``, ``static_alpha``, ``trust_model``.
    tactical : TacticalConfig or mapping, optional
    """

    def __init__(
        self,
        dynamics: Dynamics,
        config: ControllerConfig | dict | None = None,
        tactical: TacticalConfig | dict | None = None,
    ):
        if config is None:
            config = ControllerConfig()
        elif not isinstance(config, ControllerConfig):
            config = ControllerConfig.from_dict(config)
        if tactical is None:
            tactical = TacticalConfig()
        elif not isinstance(tactical, TacticalConfig):
            tactical = TacticalConfig.from_dict(tactical)
        if config.mode not in ("trust", "fixed"):
            raise ConfigError(
                f"TacticalController: mode must be 'trust' or 'fixed', got {config.mode!r}"
            )
        if config.trust_model not in TACTICAL_TRUST_MODELS:
            raise ConfigError(
                f"TacticalController: trust_model must be one of "
                f"{', '.join(map(repr, TACTICAL_TRUST_MODELS))}, got {config.trust_model!r}"
            )
        if dynamics.relative_degree != 2:
            raise ConfigError("TacticalController needs a model with a velocity state")
        self.config = config
        self.tactical = tactical
        self.dynamics = dynamics
        self.trust_model = "road" if config.trust_model == "paper" else config.trust_model
        self.estimator = RoadTrust(config.road)
        self.order = CrossingOrder(tactical)
        self.guard = LivenessGuard(tactical)
        self._solve_fn = get_solver(config.solver)  # fails early on a missing backend
        self._u_bounds = (np.asarray(dynamics.u_min, float), np.asarray(dynamics.u_max, float))
        self._slack_weight = float(config.slack_weight)
        k = dynamics.input_dim
        w = np.asarray(config.input_weight or (1.0,) * k, dtype=float)
        if w.shape != (k,):
            raise ConfigError(
                f"ControllerConfig.input_weight needs {k} entries, got {len(config.input_weight)}"
            )
        self._H = 2.0 * np.diag(w)
        self._f_of_uref = -2.0 * w
        self._alpha: dict[int, float] = {}
        self.t = 0.0

    def reset(self) -> None:
        self._alpha.clear()
        self.estimator.reset()
        self.order.reset()
        self.guard.reset()
        self.t = 0.0

    def alpha_of(self, ids: np.ndarray) -> np.ndarray:
        if self.config.mode == "fixed":
            return np.full(len(ids), self.config.alpha)
        a0, get = self.config.alpha, self._alpha.get
        return np.array([get(int(i), a0) for i in np.asarray(ids).tolist()], dtype=float)

    # -- trust --------------------------------------------------------------------------------
    def _trust(
        self, nb: Neighbours, scene: TacticalScene, dt: float, motion: _Motion | None = None
    ) -> np.ndarray:
        m = len(nb)
        if self.trust_model == "optimistic":
            return np.ones(m)
        if self.trust_model == "pessimistic":
            return -np.ones(m)
        if self.trust_model == "oracle":
            if scene.rho is None or np.shape(scene.rho) != (m,):
                raise ConfigError("trust_model='oracle' needs TacticalScene.rho, one per car")
            r = np.asarray(scene.rho, float)  # NaN: 0, ±inf: ±1 (as nan_to_num, then the clip)
            return np.minimum(np.maximum(np.where(np.isnan(r), 0.0, r), -1.0), 1.0)
        if m == 0:
            return np.zeros(0)
        if motion is None:
            motion = _Motion.of(nb)
        y = motion.y
        extras = dict(nb.extras or {})
        extras["direction"] = self.give_way_direction(nb, motion.unit)
        zeros = np.zeros((m, y.shape[1]))
        ctx = _build(
            TrustContext,
            ids=np.asarray(nb.ids, int), dt=dt, t=self.t, h=np.zeros(m), A=zeros,
            b_half=np.zeros(m), a_j=zeros, y=y, y_hat=np.asarray(nb.y_hat, float), n_hat=None,
            accel=nb.accel, accel_nominal=nb.accel_nominal, extras=extras,
        )  # fmt: skip
        return np.asarray(self.estimator.evaluate(ctx).rho, float)

    def give_way_direction(self, nb: Neighbours, heading: np.ndarray) -> np.ndarray:
        """(m, 2) direction along which acceleration above the indifferent nominal counts as
        giving way (road trust): braking, ``−heading`` (unit, along each car's motion); the
        merge ego's controller turns it round for cars ahead of the gap (vehicles/merge_gaps.py)."""
        return -heading

    # -- one step -----------------------------------------------------------------------------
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
        u_min, u_max = self._u_bounds  # the (frozen) model's bounds, read once
        lb = u_min.copy() if lb is None else np.maximum(np.asarray(lb, float), u_min)
        ub = u_max if ub is None else np.minimum(np.asarray(ub, float), u_max)
        ub = np.maximum(ub, lb)
        m = len(neighbours)
        ids = np.asarray(neighbours.ids, dtype=int)
        other_speed = np.asarray(scene.other_speed, float).reshape(-1)
        if other_speed.shape != (m,):
            raise ConfigError(f"TacticalScene.other_speed needs {m} entries")
        for name in ("degenerate", "obstacle_m"):
            value = getattr(scene, name)
            if value is not None and np.shape(value) != (m,):
                raise ConfigError(f"TacticalScene.{name} needs {m} entries")
        conflicts = scene.conflicts
        n = len(conflicts.car)
        if n:
            car_list = conflicts.car.tolist()
            if min(car_list) < 0 or max(car_list) >= m:
                raise ConfigError("TacticalScene.conflicts.car must index the m neighbours")
        v = max(float(x[3]), 0.0)  # bicycle state (x, y, ψ, v)
        motion = _Motion.of(neighbours) if m else None  # shared by trust, order and backstop

        rho = self._trust(neighbours, scene, dt, motion)
        alpha = self.alpha_of(ids)
        released = self.guard.released_mask(ids) if m else None
        res = self.order.decide(conflicts, v, other_speed, rho, released, scene.queue_leader,
                                scene.queue_gap, scene.speed_limit, scene.forced,
                                None if motion is None else motion.along(neighbours))  # fmt: skip
        per_car = car_orders(conflicts, res.order, m)

        # rows in their order: stopping rows, rear-end row, backstop, static rows
        k_in = dyn.input_dim
        blocks: list[tuple[np.ndarray | None, np.ndarray, np.ndarray]] = []
        behind = None
        if n:  # the ego passes behind a car that is inside and moving
            behind = ((conflicts.other_in <= 0.0) & (conflicts.other_out > 0.0)
                      & (other_speed[conflicts.car] >= tac.stall_speed_mps))  # fmt: skip
        obstacle = scene.obstacle_m
        cars, a_coef, b_stop, h_stop_rows = stopping_rows(
            conflicts, res.order, v, alpha, tac, res.committed, scene.stop_line_m, behind,
            obstacle,
        )
        nan = np.full(m, np.nan)
        h_stop = nan.copy()
        if len(cars):
            h_stop[cars] = h_stop_rows
            blocks.append((None, a_coef, b_stop))
        if 0 <= scene.leader < m and math.isfinite(scene.leader_gap_m):
            ac, bb, _ = rear_end_row(
                scene.leader_gap_m, v, other_speed[scene.leader], alpha[scene.leader], tac
            )
            blocks.append((None, np.array([ac]), np.array([bb])))
        # footprint backstop (every car, rows only for the near ones)
        f_x = g_x = None
        h_all = nan
        if m:
            y = motion.y
            heading = np.arctan2(y[:, 3], y[:, 2])
            if neighbours.extras and neighbours.extras.get("heading") is not None:
                still = motion.speed < 0.1
                heading = np.where(still, np.asarray(neighbours.extras["heading"], float), heading)
            shape = FootprintEllipse(*footprint_axes(heading, float(x[2]), tac), heading)
            bar = pairwise_barrier(shape, dyn, x, y, order=2, kappa=tac.backstop_kappa)
            kappa = backstop_kappas(conflicts, res, m, tac, scene.degenerate)
            low = kappa != tac.backstop_kappa
            if np.count_nonzero(low):  # cars in reach: the conservative κ (backstop_kappas)
                bar = _with_kappa(bar, low, pairwise_barrier(
                    shape, dyn, x, y, order=2, kappa=tac.backstop_kappa_reach))  # fmt: skip
            h_all = bar.h
            dist = np.hypot(y[:, 0] - x[0], y[:, 1] - x[1])
            near = dist <= tac.backstop_range_m
            if scene.degenerate is not None:
                near |= np.asarray(scene.degenerate, bool) & (dist <= 2.0 * tac.backstop_range_m)
            n_near = np.count_nonzero(near)
            if n_near:
                f_x, g_x = dyn.f(x), dyn.g(x)
                y_hat = np.asarray(neighbours.y_hat, float)
                radius = np.asarray(neighbours.radius, float)
                if n_near == m:  # the same arrays as their subsets (the same shapes, too)
                    sub, a_near = bar, alpha
                else:
                    sub = type(bar)(bar.h[near], bar.h0[near], bar.dh_dxi[near], bar.dh_dyj[near])
                    y_hat, radius, a_near = y_hat[near], radius[near], alpha[near]
                wc = worst_case_rows(sub, f_x, g_x, y_hat, radius, a_near, neighbours.uncertain)
                blocks.append((wc.A, None, wc.b))
        if static:
            if f_x is None:
                f_x, g_x = dyn.f(x), dyn.g(x)
            for s in static:
                A, b = static_rows(s, f_x, g_x, cfg.static_alpha)
                blocks.append((A, None, b))
        A_all, b_all = _stack_rows(blocks, k_in)
        t_qp = time.perf_counter()
        problem = _unit_problem(
            QPProblem._unchecked(self._H, self._f_of_uref * u_ref, A_all, b_all, lb, ub)
        )
        sol = _solve_safe(self._solve_fn, cfg.solver, problem, self._slack_weight,
                          np.asarray(dyn.safe_fallback(x), dtype=float))  # fmt: skip
        qp_time = time.perf_counter() - t_qp

        # liveness guard: stall timer, releases; a released car that moves again is forgotten
        self.guard.update(dt, v, ids, conflicts, res, other_speed, rho)
        if m and self.guard.has_released:
            self.guard.forget(ids[other_speed > 2.0 * tac.stall_speed_mps])
        alpha_next = alpha
        if cfg.mode == "trust" and m:
            alpha_next = _euler_step(alpha, rho, dt, cfg.rates)
            self._alpha.update(zip(ids.tolist(), alpha_next.tolist()))
        self.t += dt
        return _build(
            TacticalDecision,
            u=sol.u, u_ref=u_ref, mode=cfg.mode, status=sol.status, slack=float(sol.slack),
            solve_time_s=time.perf_counter() - t0, qp_time_s=qp_time, ids=ids, h=h_all,
            h0=nan if not m else bar.h0, alpha=alpha, alpha_next=np.asarray(alpha_next, float),
            rho=rho, rho_d=nan, rho_theta=nan, d=nan, lp_infeasible=0, car_order=per_car,
            order=res, h_stop=h_stop, n_rows=len(b_all), stalled=self.guard.stalled,
            stalls=self.guard.stalls,
        )  # fmt: skip

    @property
    def waiting_for(self) -> int:
        """Number of conflicts of the last step the ego took second (diagnostics)."""
        last = self.order._last
        return sum(1 for o in last.values() if o == OTHER_FIRST)


@dataclass(frozen=True)
class _Motion:
    """Per-frame quantities of the observed cars that trust, order and backstop all use: their
    states ``y`` (m, 4), speeds and unit directions of motion (computed once per step)."""

    y: np.ndarray
    speed: np.ndarray
    unit: np.ndarray

    @classmethod
    def of(cls, nb: Neighbours) -> _Motion:
        y = np.asarray(nb.y, float)
        speed = np.hypot(y[:, 2], y[:, 3])
        return cls(y, speed, y[:, 2:4] / np.maximum(speed, 1e-6)[:, None])

    def along(self, nb: Neighbours) -> np.ndarray | None:
        """Each car's measured acceleration along its velocity [m/s²] (None without ``accel``)."""
        if nb.accel is None:
            return None
        acc = np.asarray(nb.accel, float).reshape(len(nb), -1)
        return np.where(self.speed > 1e-6, (acc[:, :2] * self.unit).sum(axis=1), 0.0)


def _with_kappa(bar, low: np.ndarray, bar_low):
    """``bar`` with the cars ``low`` taken from ``bar_low`` (the same barrier at another κ)."""
    col = low[:, None]
    return type(bar)(np.where(low, bar_low.h, bar.h), bar.h0,
                     np.where(col, bar_low.dh_dxi, bar.dh_dxi),
                     np.where(col, bar_low.dh_dyj, bar.dh_dyj))  # fmt: skip


def _stack_rows(blocks: list, k: int) -> tuple[np.ndarray, np.ndarray]:
    """The QP's rows ``A u ≥ b`` from blocks ``(A, a_coef, b)`` in order (``a_coef``: rows on the
    acceleration alone, ``A = [a_coef, 0]``), each scaled to unit norm (``_normalise_rows``)."""
    if not blocks:
        return np.zeros((0, k)), np.zeros(0)
    if len(blocks) == 1 and blocks[0][0] is not None:
        return _normalise_rows(blocks[0][0], blocks[0][2])
    rows = sum(len(b) for _, _, b in blocks)
    A = np.zeros((rows, k))
    b_all = np.empty(rows)
    r = 0
    for A_k, a_coef, b_k in blocks:
        q = r + len(b_k)
        if A_k is None:
            A[r:q, 0] = a_coef
        else:
            A[r:q] = A_k
        b_all[r:q] = b_k
        r = q
    return _normalise_rows(A, b_all)
