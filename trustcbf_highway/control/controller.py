"""``TrustCBFController`` — Algorithm 1 of the paper for one ego and any number of neighbours.

Read beside Algorithm 1 ("Trust-based Multi-agent CBF"); one call of :meth:`decide` is one pass of
its outer loop::

    for j in V \\ i:                                          # vectorised over all m neighbours
        predict a_j^i                    -> cbf.worst_case_rows      (Eq. (actual_motion))
        compute ρ_θ, ρ_d                 -> LP (Eq. (LP)) + estimator (Eq. (rho_d), (rho_theta))
        compute ρ                        -> estimator                 (Eq. (trust))
    nominal input u_r                    -> given by the caller       (Eq. (CLF) or any nominal)
    implement u_i from the CBF-QP        -> qp.solve_safe             (Eq. (CBF))
    update α_ij                          -> rates.update_alpha        (Eq. (alpha_dot), Thm. 2)

Modes
-----
``"trust"``  α_ij is a state, adapted with α̇ = f_α(ρ) (rate-tunable CBF, Theorem 1); an
             optional scene-level alert caps every α_ij once the ego has distrusted enough
             cars (``scene``, :mod:`~trustcbf_highway.control.scene`; off by default).
``"fixed"``  α_ij = ``alpha`` for every neighbour (standard CBF); trust is still evaluated for
             diagnostics when ``diagnose_fixed`` is set, but never changes α.
``"none"``   the reference input is applied unfiltered (clipped to the input bounds); h is still
             reported so that metrics compare like with like.

Infeasibility never raises: the QP is solved, then a slack-relaxed QP, then the model's
documented safe fallback (maximum braking for vehicles); the decision reports which one.

Choices that depart from the paper's reference code (docs/design.md §1):
* the LP of Eq. (LP) maximises ``∂h_ij/∂x_i ẋ_i`` over u_i subject to the other barrier rows
  (k ≠ j), the static rows and **input bounds** (without bounds it is often unbounded); if those
  rows are infeasible, the bounds alone are used;
* every QP/LP row is normalised by its norm (same feasible set, better conditioning).

Speed: the m LPs of Eq. (LP) share one stacked row matrix and are solved in one batch
(:func:`~trustcbf_highway.control.qp.solve_lp_max_many`, LP j leaves out row j), for egos with
one or two inputs by one vectorised vertex enumeration (``lp_method="auto"`` with DAQP;
``"solver"`` calls DAQP once per LP, as the cvxpy reference path always does); the QP cost
matrices are built once. ``benchmarks/controller_speed.py`` times one decision.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.barriers import QuadraticBarrier, StaticEval, pairwise_barrier
from trustcbf_highway.control.cbf import _row_norm, static_rows, worst_case_rows
from trustcbf_highway.control.dynamics import Dynamics
from trustcbf_highway.control.estimators import PaperTrust, TrustContext, TrustEstimator
from trustcbf_highway.control.lp import LP_METHODS, _lp_batch
from trustcbf_highway.control.qp import ProblemError, QPProblem, _solve_safe
from trustcbf_highway.control.rates import RateConfig, theorem2_lower_bound, update_alpha
from trustcbf_highway.control.road_trust import RoadTrust, RoadTrustConfig
from trustcbf_highway.control.scene import SceneAlert, SceneConfig
from trustcbf_highway.control.solvers import get_solver
from trustcbf_highway.control.trust import TrustConfig
from trustcbf_highway.errors import ConfigError

__all__ = ["ControllerConfig", "Neighbours", "Decision", "TrustCBFController"]

_TINY = 1e-9
#: trust_model values only the tactical layer understands (control/tactical_controller.py).
TACTICAL_ONLY_TRUST = ("optimistic", "pessimistic", "oracle")


@dataclass(frozen=True)
class ControllerConfig(ConfigBase):
    """Configuration of :class:`TrustCBFController` (all rates in 1/s)."""

    mode: Literal["trust", "fixed", "none"] = param("trust", doc="trust | fixed | none")
    alpha: float = param(0.8, gt=0.0, doc="initial (trust) or constant (fixed) α_ij [1/s]")
    solver: str = param("daqp", choices=("daqp", "cvxpy"), doc="QP/LP backend")
    lp_method: str = param(
        "auto",
        choices=LP_METHODS,
        doc="LPs of Eq. (LP): auto | solver | vertices (auto: vertices for ≤ 2 inputs with daqp)",
    )
    kappa: float = param(1.0, gt=0.0, doc="κ of the high-order barrier h = ḣ0 + κ h0 [1/s]")
    input_weight: tuple[float, ...] = param((), doc="diagonal QP cost weights on u (empty: ones)")
    slack_weight: float = param(1e4, gt=0.0, doc="cost of the slack of the relaxed QP")
    static_alpha: float = param(1.0, gt=0.0, doc="α of static barriers (road edges, lane end)")
    trust_model: Literal["paper", "road", "optimistic", "pessimistic", "oracle"] = param(
        "paper",
        doc="trust estimator: paper | road; the tactical layer's ablations (only with the "
        "tactical controllers, docs/tactical.md): optimistic | pessimistic | oracle",
    )
    trust: TrustConfig = field(default_factory=TrustConfig)
    rates: RateConfig = field(default_factory=RateConfig)
    road: RoadTrustConfig = field(default_factory=RoadTrustConfig)
    scene: SceneConfig = field(default_factory=SceneConfig)
    diagnose_fixed: bool = param(False, doc="evaluate trust (LPs) in fixed mode, for diagnostics")
    theorem2_constants: tuple[float, float, float] = param(
        (1.0, 1.0, 1.0), ge=0.0, doc="(L_ḣ, L_F, L_h) of Theorem 2, used if rates.theorem2"
    )

    def validate(self) -> None:
        if self.input_weight and any(w <= 0 for w in self.input_weight):
            raise ConfigError(
                f"ControllerConfig.input_weight must be positive, got {self.input_weight}"
            )
        if self.rates.alpha_min > self.alpha or self.alpha > self.rates.alpha_max:
            if self.mode == "trust":
                raise ConfigError(
                    f"ControllerConfig.alpha = {self.alpha} must lie in [rates.alpha_min, "
                    f"rates.alpha_max] = [{self.rates.alpha_min}, {self.rates.alpha_max}]"
                )
        if (
            self.mode == "trust"
            and self.scene.distrust_count
            and not (self.rates.alpha_min <= self.scene.alpha_alert <= self.rates.alpha_max)
        ):
            raise ConfigError(
                f"ControllerConfig.scene.alpha_alert = {self.scene.alpha_alert} must lie in "
                f"[rates.alpha_min, rates.alpha_max] = [{self.rates.alpha_min}, "
                f"{self.rates.alpha_max}]"
            )


@dataclass(frozen=True)
class Neighbours:
    """What the ego observes about m neighbours at one step (never their labels or controllers).

    Attributes
    ----------
    ids : (m,) int ndarray
        Stable identifiers (α_ij and estimator memory are keyed by them).
    y : (m, n_j) ndarray
        States: positions (m, 2) or positions and velocities (m, 4).
    y_hat : (m, n_j) ndarray
        Estimate of ẋ_j (velocities, or velocities and accelerations).
    radius : (m,) ndarray
        Radius b_j ≥ 0 of the uncertainty ball F̂_j.
    uncertain : (n_j,) bool ndarray, optional
        Components of ẋ_j the ball covers (default all).
    n_hat : (m, n_j) ndarray, optional
        Nominal motion direction of j (paper's n̂_j), if known.
    accel : (m, 2) ndarray, optional
        Measured acceleration of j.
    accel_nominal : (m, 2) ndarray, optional
        Indifferent-driver nominal acceleration (road-aware trust).
    shape : QuadraticBarrier, optional
        Barrier shape for this step (e.g. an ellipse in the current road frame); defaults to the
        controller's.
    extras : dict, optional
        Passed to the trust estimator.
    """

    ids: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    radius: np.ndarray
    uncertain: np.ndarray | None = None
    n_hat: np.ndarray | None = None
    accel: np.ndarray | None = None
    accel_nominal: np.ndarray | None = None
    shape: QuadraticBarrier | None = None
    extras: dict | None = None

    @classmethod
    def empty(cls, n_j: int = 4) -> Neighbours:
        return cls(np.zeros(0, int), np.zeros((0, n_j)), np.zeros((0, n_j)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Decision:
    """Result of one controller step: input, reference and all per-neighbour diagnostics.

    Per-neighbour arrays have shape (m,) and follow ``ids``; trust fields are NaN when not
    evaluated (modes ``none`` and ``fixed``).
    """

    u: np.ndarray
    u_ref: np.ndarray
    mode: str
    status: str
    slack: float
    solve_time_s: float
    qp_time_s: float
    ids: np.ndarray
    h: np.ndarray
    h0: np.ndarray
    alpha: np.ndarray
    alpha_next: np.ndarray
    rho: np.ndarray
    rho_d: np.ndarray
    rho_theta: np.ndarray
    d: np.ndarray
    lp_infeasible: int = 0
    #: Neighbours with a NaN/inf reading in this frame (the frame then falls back).
    nonfinite_inputs: int = 0

    @property
    def fallback(self) -> bool:
        return self.status == "fallback"

    def neighbour_records(self) -> list[dict]:
        """One dict per neighbour with id, h, α, ρ, ρ_d, ρ_θ, d (plain floats)."""
        return [
            {
                "id": int(self.ids[k]),
                "h": float(self.h[k]),
                "h0": float(self.h0[k]),
                "alpha": float(self.alpha[k]),
                "rho": float(self.rho[k]),
                "rho_d": float(self.rho_d[k]),
                "rho_theta": float(self.rho_theta[k]),
                "d": float(self.d[k]),
            }
            for k in range(len(self.ids))
        ]


class TrustCBFController:
    """Algorithm 1 for one ego (see the module docstring).

    Parameters
    ----------
    dynamics : Dynamics
        The ego's control-affine abstraction (input bounds included).
    shape : QuadraticBarrier
        Default pairwise barrier shape (per-step shapes can come with :class:`Neighbours`).
    config : ControllerConfig or mapping, optional
    estimator : TrustEstimator, optional
        Default: :class:`PaperTrust` for ``trust_model="paper"``, the road-aware estimator for
        ``"road"``.
    order : int, optional
        Barrier order (default: the ego's relative degree).
    """

    def __init__(
        self,
        dynamics: Dynamics,
        shape: QuadraticBarrier,
        config: ControllerConfig | dict | None = None,
        estimator: TrustEstimator | None = None,
        order: int | None = None,
    ):
        if config is None:
            config = ControllerConfig()
        elif not isinstance(config, ControllerConfig):
            config = ControllerConfig.from_dict(config)
        self.config = config
        self.dynamics = dynamics
        self.shape = shape
        self.order = dynamics.relative_degree if order is None else order
        self._solve_fn = get_solver(config.solver)  # fail early on a missing backend
        if estimator is None:
            estimator = make_estimator(config)
        self.estimator = estimator
        k = dynamics.input_dim
        w = np.asarray(config.input_weight or (1.0,) * k, dtype=float)
        if w.shape != (k,):
            raise ConfigError(
                f"ControllerConfig.input_weight needs {k} entries for {type(dynamics).__name__}, "
                f"got {len(config.input_weight)}"
            )
        self._W = np.diag(w)
        # QP cost of Eq. (CBF), ‖u - u_r‖²_W = ½ uᵀ H u + fᵀ u + const: H = 2W, f = -2W u_r
        self._H = 2.0 * self._W
        self._f_of_uref = -2.0 * w  # f = -2 W u_r for the diagonal W, elementwise
        self._alpha: dict[int, float] = {}
        self.scene = SceneAlert(config.scene)
        self.t = 0.0

    # -- state ------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget all α_ij and estimator memory."""
        self._alpha.clear()
        self.estimator.reset()
        self.scene.reset()
        self.t = 0.0

    def alpha_of(self, ids: np.ndarray) -> np.ndarray:
        """Current α_ij for the given neighbour ids (new neighbours start at ``config.alpha``, or
        at the scene alert's cap once it is raised, :mod:`~trustcbf_highway.control.scene`)."""
        a0, get = self.scene.initial_alpha(self.config.alpha), self._alpha.get
        return np.array([get(i, a0) for i in np.asarray(ids).tolist()], dtype=float)

    # -- Algorithm 1 --------------------------------------------------------------------------
    def decide(
        self,
        x: np.ndarray,
        u_ref: np.ndarray,
        neighbours: Neighbours,
        dt: float,
        static: list[StaticEval] | None = None,
        lb: np.ndarray | None = None,
        ub: np.ndarray | None = None,
    ) -> Decision:
        """One control step: trust for every neighbour, the CBF-QP, then the α update.

        Parameters
        ----------
        x : (n_i,) ndarray
            Ego state.
        u_ref : (k,) ndarray
            Reference input u_r (Eq. (CLF) or any nominal controller).
        neighbours : Neighbours
            Observations of the m neighbours.
        dt : float
            Control step [s] (integration step of α̇).
        static : list of StaticEval, optional
            Static barriers (fixed α = ``static_alpha``, no trust).
        lb, ub : (k,) ndarray, optional
            Input bounds for this step (default: the model's), e.g. a ≥ −v/dt (no reversing);
            intersected with the model's bounds.

        Returns
        -------
        Decision
            ``u_ref`` is the reference clipped to ``[lb, ub]`` (what the QP tracks).

        Raises
        ------
        ConfigError
            A malformed call, checked once here: ``x`` not of shape ``(state_dim,)`` or not
            finite; ``u_ref`` not of shape ``(input_dim,)`` or not finite; ``dt`` not a positive
            finite number [s]; ``lb``/``ub`` not of shape ``(input_dim,)``, not finite, ``lb >
            ub``, or an empty intersection with the model's ``[u_min, u_max]``; neighbour
            arrays whose shapes do not agree (``ids`` (m,), ``y`` and ``y_hat`` (m, n_j),
            ``radius`` (m,), ``n_hat`` (m, n_j), ``accel`` and ``accel_nominal`` (m, 2),
            ``uncertain`` (n_j,)); ``ids`` that are not unique integers.
        ProblemError
            A negative uncertainty radius (it would switch the barrier off).

        Notes
        -----
        A NaN or ±inf in a neighbour's ``y``, ``y_hat``, ``radius``, ``n_hat``, ``accel`` or
        ``accel_nominal`` is a bad reading of *this frame*, not a malformed call: the decision
        is the model's safe fallback (clipped to ``[lb, ub]``, status ``"fallback"``), no α_ij,
        trust-estimator or scene memory is updated, and :attr:`Decision.nonfinite_inputs`
        counts the neighbours with such a reading. The next clean frame decides normally from
        the memory as it was before the bad frame.
        """
        t_start = time.perf_counter()
        cfg = self.config
        dyn = self.dynamics
        x, u_ref, lb, ub, ids, bad = _checked_inputs(dyn, x, u_ref, neighbours, dt, lb, ub)
        m = len(ids)
        shape = neighbours.shape or self.shape
        if bad:  # a non-finite reading: this frame falls back, memory untouched (see Raises)
            return self._nonfinite_frame(t_start, x, u_ref, neighbours, dt, lb, ub, ids, bad)
        if m:
            bar = pairwise_barrier(shape, dyn, x, neighbours.y, order=self.order, kappa=cfg.kappa)
            h, h0 = bar.h, bar.h0
        else:
            bar = None
            h = h0 = np.zeros(0)
        alpha = self.alpha_of(ids) if cfg.mode == "trust" else np.full(m, cfg.alpha)

        if cfg.mode == "none":
            nan = np.full(m, np.nan)
            u = u_ref.copy()  # already clipped to [lb, ub] by _checked_inputs
            self.t += dt
            return Decision(
                u=u, u_ref=u_ref, mode="none", status="none", slack=0.0,
                solve_time_s=time.perf_counter() - t_start, qp_time_s=0.0, ids=ids, h=h, h0=h0,
                alpha=nan, alpha_next=nan, rho=nan, rho_d=nan, rho_theta=nan, d=nan,
                lp_infeasible=0, nonfinite_inputs=0,
            )  # fmt: skip

        f_x, g_x = dyn.f(x), dyn.g(x)
        rows = None
        if m:
            rows = worst_case_rows(
                bar, f_x, g_x, neighbours.y_hat, neighbours.radius, alpha, neighbours.uncertain
            )
            A_rows, b_rows = rows.A, rows.b
        else:
            A_rows, b_rows = np.zeros((0, dyn.input_dim)), np.zeros(0)
        if static:  # neighbour rows first, then the static rows
            parts = [static_rows(s, f_x, g_x, cfg.static_alpha) for s in static]
            A_rows = np.vstack([A_rows, *(p[0] for p in parts)])
            b_rows = np.concatenate([b_rows, *(p[1] for p in parts)])
        A_all, b_all = _normalise_rows(A_rows, b_rows)

        fq = self._f_of_uref * u_ref
        t_qp = time.perf_counter()
        # the arrays are float64 and shaped here (H is the validated 2W): no checks needed;
        # solve_safe clips the fallback to [lb, ub] itself
        sol = _solve_safe(  # solve_safe without re-normalising the rows normalised above
            self._solve_fn, cfg.solver, QPProblem._unchecked(self._H, fq, A_all, b_all, lb, ub),
            cfg.slack_weight, np.asarray(dyn.safe_fallback(x), dtype=float),
        )  # fmt: skip
        qp_time = time.perf_counter() - t_qp

        alpha_next = alpha
        lp_bad = 0
        evaluate_trust = m and (cfg.mode == "trust" or cfg.diagnose_fixed)
        if not evaluate_trust:
            rho = rho_d = rho_theta = d = np.full(m, np.nan)
        else:
            lp_max, lp_bad = self._lp_max(rows, A_all, b_all, lb, ub)
            # allowed half-space A ẋ_j ≥ b (Eq. (allowed_halfspace))
            b_half = -alpha * h - lp_max
            ctx = _build(
                TrustContext,
                ids=ids, dt=dt, t=self.t, h=h, A=bar.dh_dyj, b_half=b_half, a_j=rows.a_j,
                y=np.asarray(neighbours.y, float), y_hat=np.asarray(neighbours.y_hat, float),
                n_hat=neighbours.n_hat, accel=neighbours.accel,
                accel_nominal=neighbours.accel_nominal, extras=neighbours.extras,
            )  # fmt: skip
            out = self.estimator.evaluate(ctx)
            rho, rho_d, rho_theta, d = out.rho, out.rho_d, out.rho_theta, out.d
            if cfg.mode == "trust":
                lower = None
                if cfg.rates.theorem2:
                    L_hdot, L_F, L_h = cfg.theorem2_constants
                    B = np.linalg.norm(neighbours.y_hat, axis=1) + neighbours.radius
                    margin = rows.worst + alpha * h + lp_max  # d_j = ḣ_j + α_j h_j at best u
                    lower = theorem2_lower_bound(margin, h, alpha, L_hdot, L_F, B, L_h)
                alpha_next = np.asarray(
                    update_alpha(alpha, rho, dt, cfg.rates, lower_bound=lower), dtype=float
                )
                if self.scene.enabled:
                    self.scene.observe(ids, rho)
                    alpha_next = self.scene.cap(alpha, alpha_next, dt)
                    if self.scene.raised and len(self._alpha) > m:  # cars out of sight too
                        here = set(ids.tolist())
                        away = [k for k in self._alpha if k not in here]
                        old = np.array([self._alpha[k] for k in away])
                        self._alpha.update(zip(away, self.scene.cap(old, old, dt).tolist()))
                self._alpha.update(zip(ids.tolist(), alpha_next.tolist()))
        self.t += dt
        return _build(
            Decision,
            u=sol.u, u_ref=u_ref, mode=cfg.mode, status=sol.status, slack=float(sol.slack),
            solve_time_s=time.perf_counter() - t_start, qp_time_s=qp_time, ids=ids, h=h, h0=h0,
            alpha=alpha, alpha_next=np.asarray(alpha_next, float), rho=np.asarray(rho, float),
            rho_d=np.asarray(rho_d, float), rho_theta=np.asarray(rho_theta, float),
            d=np.asarray(d, float), lp_infeasible=lp_bad, nonfinite_inputs=0,
        )  # fmt: skip

    def _nonfinite_frame(self, t_start, x, u_ref, neighbours, dt, lb, ub, ids, bad) -> Decision:
        """The decision of a frame with ``bad`` neighbours whose readings are not finite.

        Mode ``"none"`` passes the clipped reference through as usual; the other modes apply
        the model's safe fallback clipped to ``[lb, ub]``. h is reported for the neighbours
        whose position is finite (NaN for the others); α is the stored one, unchanged.
        """
        cfg, dyn, m = self.config, self.dynamics, len(ids)
        nan = np.full(m, np.nan)
        h, h0 = nan.copy(), nan.copy()
        y = np.asarray(neighbours.y, float)
        ok = np.isfinite(y).all(axis=1)
        if ok.any():  # the bad rows are replaced by zeros so that a per-step shape still fits
            bar = pairwise_barrier(
                neighbours.shape or self.shape, dyn, x, np.where(ok[:, None], y, 0.0),
                order=self.order, kappa=cfg.kappa,
            )  # fmt: skip
            h[ok], h0[ok] = bar.h[ok], bar.h0[ok]
        alpha = self.alpha_of(ids) if cfg.mode == "trust" else np.full(m, cfg.alpha)
        if cfg.mode == "none":
            u, status, alpha = np.minimum(np.maximum(u_ref, lb), ub), "none", nan
        else:
            fallback = np.asarray(dyn.safe_fallback(x), dtype=float)
            u, status = np.minimum(np.maximum(fallback, lb), ub), "fallback"
        self.t += dt
        return _build(
            Decision,
            u=u, u_ref=u_ref, mode=cfg.mode, status=status, slack=0.0,
            solve_time_s=time.perf_counter() - t_start, qp_time_s=0.0, ids=ids, h=h, h0=h0,
            alpha=alpha, alpha_next=alpha.copy(), rho=nan, rho_d=nan, rho_theta=nan, d=nan,
            lp_infeasible=0, nonfinite_inputs=bad,
        )  # fmt: skip

    def _lp_max(self, rows, A_all, b_all, lb, ub) -> tuple[np.ndarray, int]:
        """max_u ∂h_ij/∂x_i ẋ_i s.t. rows k ≠ j, static rows, bounds — Eq. (LP), for every j.

        ``A_all, b_all`` are the normalised rows, the m neighbour rows first, then the static
        rows; LP j uses all of them but row j (one batch, no per-LP array building). The LP
        objective uses the unnormalised L_g h_ij (``rows.A``) so that its value is in units of
        ḣ; returns ``L_f h_ij + max_u L_g h_ij u`` and the number of non-optimal LPs.
        """
        m = len(rows.b)
        cfg = self.config
        # solve_lp_max_many(rows.A, A_all, b_all, lb, ub, cfg.solver, exclude=arange(m),
        # method=cfg.lp_method) without its argument checks (the arrays are built here)
        value, _, status = _lp_batch(
            self._solve_fn, cfg.solver, rows.A, A_all, b_all, lb, ub, None, cfg.lp_method, True
        )
        return rows.Lf + value, m - status.count("optimal")


def _euler_step(alpha: np.ndarray, rho: np.ndarray, dt: float, rates: RateConfig) -> np.ndarray:
    """The α step of Eq. (alpha_dot) without Theorem 2's bound: :func:`~.rates.update_alpha`
    (its one implementation), as a float array; the name control/tactical_controller.py uses."""
    return np.asarray(update_alpha(alpha, rho, dt, rates), dtype=float)


def _build(cls: type, **fields: object) -> Any:
    """``cls(**fields)`` for a frozen dataclass given *every* field, without its ``__init__``
    (which sets each field through ``object.__setattr__``); for the per-step results."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj


def _bad_bounds(name: str, value: Any, k: int) -> ConfigError:
    return ConfigError(
        f"TrustCBFController.decide: {name} must be a finite array of shape ({k},), got {value!r}"
    )


def _checked_inputs(
    dyn: Dynamics,
    x: Any,
    u_ref: Any,
    nb: Neighbours,
    dt: Any,
    lb: Any,
    ub: Any,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
    """The checks of :meth:`TrustCBFController.decide` (its Raises section), done once.

    Returns ``x``, ``u_ref`` clipped to the bounds, ``lb``, ``ub`` (float64, intersected with
    the model's bounds), the integer ``ids`` and the number of neighbours with a non-finite
    reading (0 on a clean frame). Cheap on the clean path: shape tests and one dot product per
    array.
    """
    where = "TrustCBFController.decide"
    k = dyn.input_dim
    x = np.asarray(x, dtype=float)
    u_ref = np.asarray(u_ref, dtype=float)
    if x.shape != (dyn.state_dim,):
        raise ConfigError(
            f"{where}: x must have shape ({dyn.state_dim},) for {type(dyn).__name__}, got {x.shape}"
        )
    if u_ref.shape != (k,):
        raise ConfigError(
            f"{where}: u_ref must have shape ({k},) for {type(dyn).__name__}, got {u_ref.shape}"
        )
    if not _finite(x, u_ref):
        raise ConfigError(f"{where}: x and u_ref must be finite, got x={x}, u_ref={u_ref}")
    if type(dt) is not float and (isinstance(dt, bool) or not isinstance(dt, (int, float))):
        raise ConfigError(f"{where}: dt must be a positive number [s], got {dt!r}")
    if not 0.0 < dt < math.inf:
        raise ConfigError(f"{where}: dt must be a positive finite number [s], got {dt!r}")
    lo, hi = dyn.u_min, dyn.u_max
    if lb is not None:
        given = np.asarray(lb, dtype=float)
        if given.shape != (k,) or not _finite(given):
            raise _bad_bounds("lb", lb, k)
        lo = np.maximum(given, lo)
    if ub is not None:
        given = np.asarray(ub, dtype=float)
        if given.shape != (k,) or not _finite(given):
            raise _bad_bounds("ub", ub, k)
        hi = np.minimum(given, hi)
    if lb is not None or ub is not None:
        for i, (a, b) in enumerate(zip(lo.tolist(), hi.tolist())):
            if a > b:
                raise ConfigError(
                    f"{where}: input {i} has no admissible value: lb={lb!r} and ub={ub!r} "
                    f"intersected with the model's bounds [{dyn.u_min[i]:g}, {dyn.u_max[i]:g}] "
                    f"give [{a:g}, {b:g}]"
                )
    u_ref = np.minimum(np.maximum(u_ref, lo), hi)
    ids, bad = _checked_neighbours(nb, where)
    return x, u_ref, lo, hi, ids, bad


def _checked_neighbours(nb: Neighbours, where: str) -> tuple[np.ndarray, int]:
    """Shapes, ids and radii of ``nb``; returns the int ids and the count of bad readings."""
    raw = np.asarray(nb.ids)
    if raw.ndim != 1:
        raise ConfigError(f"{where}: Neighbours.ids must be 1-D, got shape {raw.shape}")
    m = raw.shape[0]
    if raw.dtype.kind in "iu":
        ids = raw.astype(int, copy=False)
    elif (
        raw.dtype.kind == "f"
        and m
        and bool((np.isfinite(raw) & (raw == np.round(raw)) & (np.abs(raw) < 2.0**63)).all())
    ):
        ids = raw.astype(int)
    elif m == 0:
        ids = np.zeros(0, dtype=int)
    else:
        raise ConfigError(f"{where}: Neighbours.ids must be finite integers, got {raw.tolist()!r}")
    if m and len(set(ids.tolist())) != m:
        seen, dup = set(), []
        for i in ids.tolist():
            (dup.append(i) if i in seen else seen.add(i))
        raise ConfigError(f"{where}: Neighbours.ids must be unique, got {dup} twice")
    y = np.asarray(nb.y, dtype=float)
    if y.ndim != 2 or y.shape[0] != m:
        raise ConfigError(f"{where}: Neighbours.y must have shape ({m}, n_j), got {y.shape}")
    n_j = y.shape[1]
    arrays = [y]
    for name, want in (
        ("y_hat", (m, n_j)), ("radius", (m,)), ("n_hat", (m, n_j)), ("accel", (m, 2)),
        ("accel_nominal", (m, 2)),
    ):  # fmt: skip
        value = getattr(nb, name)
        if value is None:
            if name in ("y_hat", "radius"):
                raise ConfigError(f"{where}: Neighbours.{name} is required")
            continue
        arr = np.asarray(value, dtype=float)
        if arr.shape != want:
            raise ConfigError(
                f"{where}: Neighbours.{name} must have shape {want} (m = {m} ids), got {arr.shape}"
            )
        arrays.append(arr)
    if nb.uncertain is not None and np.shape(nb.uncertain) != (n_j,):
        raise ConfigError(
            f"{where}: Neighbours.uncertain must have shape ({n_j},), got {np.shape(nb.uncertain)}"
        )
    radius = arrays[2]
    if m and (min(radius.tolist()) if m <= 32 else float(radius.min())) < 0.0:
        k = int(np.flatnonzero(radius < 0.0)[0])
        raise ProblemError(
            f"{where}: the uncertainty radius of neighbour {ids[k]} is {float(radius[k])!r}; radii "
            "must be >= 0 (a negative radius would switch its barrier off)"
        )
    if not m:
        return ids, 0
    flat = np.concatenate([a.ravel() for a in arrays])  # one dot product: finite or not
    if math.isfinite(flat.dot(flat)):
        return ids, 0
    bad = np.zeros(m, dtype=bool)
    for arr in arrays:
        bad |= ~np.isfinite(arr.reshape(m, -1)).all(axis=1)
    return ids, int(bad.sum())  # 0 when the dot product merely overflowed


def _finite(*arrays: np.ndarray) -> bool:
    """True if every entry is finite (exact: plain floats for small vectors, else one dot product
    per array and the elementwise check only if that is not finite)."""
    if all(a.ndim == 1 and a.shape[0] <= 16 for a in arrays):
        return all(map(math.isfinite, [v for a in arrays for v in a.tolist()]))
    total = 0.0
    for a in arrays:
        flat = a.ravel()
        total += flat.dot(flat)
    return math.isfinite(total) or all(bool(np.isfinite(a).all()) for a in arrays)


def _normalise_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Scale each row of ``A u ≥ b`` to unit norm (same feasible set, better conditioning).

    Rows with A ≈ 0 (the input cannot change ḣ) are left as ``0 ≥ b``: satisfied or not
    whatever u is, so an honest infeasibility reaches the slack-relaxed QP."""
    norm = np.hypot(A[:, 0], A[:, 1]) if A.shape[1] == 2 else _row_norm(A)
    scale = np.where(norm > _TINY, norm, 1.0)
    return A / scale[:, None], b / scale


def make_estimator(config: ControllerConfig) -> TrustEstimator:
    """The trust estimator named by ``config.trust_model`` ("paper" or "road"; the tactical
    layer's "optimistic", "pessimistic" and "oracle" are not estimators of this controller)."""
    if config.trust_model in TACTICAL_ONLY_TRUST:
        raise ConfigError(
            f"trust_model {config.trust_model!r} exists only in the tactical layer (controllers "
            f"'tactical-optimistic', 'tactical-pessimistic', 'tactical-oracle'); "
            f"TrustCBFController takes 'paper' or 'road'"
        )
    if config.trust_model == "paper":
        return PaperTrust(config.trust)
    return RoadTrust(config.road)
