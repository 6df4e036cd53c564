"""``TrustCBFController`` — Algorithm 1 of the paper for one ego and any number of neighbours.

Read beside Algorithm 1 ("Trust-based Multi-agent CBF"). One call of :meth:`decide` is one pass
of its outer loop, vectorised over all m neighbours j, in four named steps after the argument
checks (:mod:`~trustcbf_highway.control.decision_inputs`) and the barriers h_ij, h0_ij
(:meth:`~TrustCBFController._barriers`)::

    Algorithm 1                              decide                  runs
    α_ij ← current CBF parameters            alpha_of(ids)           the stored α_ij
    nominal input u_r (Eq. (CLF))            u_ref                   given by the caller
    predict a_j^i (Eq. (actual_motion))      1. _rows                cbf.worst_case_rows
    implement u_i from Eq. (CBF)             2. _qp                  qp.solve_safe (slack, fallback)
    ρ_θ, ρ_d (Eqs. (rho_theta), (rho_d))     3. _trust               lp (Eq. (LP)) + estimator
    ρ (Eq. (trust))                          3. _trust               estimator
    update α_ij (Eq. (alpha_dot), Thm. 2)    4. _rates               rates.update_alpha

**Why the QP comes before trust.** The paper lists ρ before u_i, but ρ enters only α̇, and the
QP of this step uses the α_ij the step started with (as the paper's: α is updated last). So u
is the same in either order. Solving the QP first lets modes ``fixed`` and ``none`` stop there,
and lets the LPs of step 3 reuse the rows of step 1, normalised once. Step 4 writes the new
α_ij, which the next call's QP uses.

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

import time
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.barriers import QuadraticBarrier, StaticEval, pairwise_barrier
from trustcbf_highway.control.cbf import _row_norm, static_rows, worst_case_rows
from trustcbf_highway.control.decision_inputs import checked_inputs as _checked_inputs
from trustcbf_highway.control.decision_records import Decision, Neighbours, _build
from trustcbf_highway.control.dynamics import Dynamics
from trustcbf_highway.control.estimators import PaperTrust, TrustContext, TrustEstimator
from trustcbf_highway.control.lp import LP_METHODS, _lp_batch
from trustcbf_highway.control.qp import QPProblem, _solve_safe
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


class _Trust(NamedTuple):
    """Step 3's result: ρ, ρ_d, ρ_θ, d per neighbour, the LP values (None when skipped) and the
    number of non-optimal LPs."""

    rho: np.ndarray
    rho_d: np.ndarray
    rho_theta: np.ndarray
    d: np.ndarray
    lp_max: np.ndarray | None
    lp_bad: int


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
        x, u_ref, lb, ub, ids, bad = _checked_inputs(
            self.dynamics, x, u_ref, neighbours, dt, lb, ub
        )
        if bad:  # a non-finite reading: this frame falls back, memory untouched (see Raises)
            return self._nonfinite_frame(t_start, x, u_ref, neighbours, dt, lb, ub, ids, bad)
        bar = self._barriers(x, neighbours, len(ids))
        alpha = self.alpha_of(ids) if cfg.mode == "trust" else np.full(len(ids), cfg.alpha)
        if cfg.mode == "none":
            return self._unfiltered(t_start, u_ref, ids, bar, dt)
        rows, A_all, b_all = self._rows(x, bar, neighbours, alpha, static)  # 1. rows
        sol, qp_time = self._qp(x, u_ref, A_all, b_all, lb, ub)  # 2. QP, Eq. (CBF)
        trust = self._trust(ids, bar, rows, A_all, b_all, lb, ub, alpha, neighbours, dt)  # 3.
        alpha_next = self._rates(ids, bar, rows, alpha, trust, neighbours, dt)  # 4. α update
        self.t += dt
        h = bar.h if bar is not None else np.zeros(0)
        return _build(
            Decision,
            u=sol.u, u_ref=u_ref, mode=cfg.mode, status=sol.status, slack=float(sol.slack),
            solve_time_s=time.perf_counter() - t_start, qp_time_s=qp_time, ids=ids, h=h,
            h0=bar.h0 if bar is not None else h, alpha=alpha,
            alpha_next=np.asarray(alpha_next, float), rho=np.asarray(trust.rho, float),
            rho_d=np.asarray(trust.rho_d, float), rho_theta=np.asarray(trust.rho_theta, float),
            d=np.asarray(trust.d, float), lp_infeasible=trust.lp_bad, nonfinite_inputs=0,
        )  # fmt: skip

    # -- the steps of decide, in their order (module docstring) -------------------------------
    def _barriers(self, x: np.ndarray, neighbours: Neighbours, m: int):
        """h_ij, h0_ij and their gradients for every neighbour (None without neighbours), with
        this step's shape (``neighbours.shape``) or the controller's."""
        if not m:
            return None
        shape = neighbours.shape or self.shape
        cfg = self.config
        return pairwise_barrier(shape, self.dynamics, x, neighbours.y, order=self.order,
                                kappa=cfg.kappa)  # fmt: skip

    def _unfiltered(self, t_start: float, u_ref: np.ndarray, ids, bar, dt: float) -> Decision:
        """Mode ``"none"``: the reference (already clipped to [lb, ub]) with h for the metrics."""
        m = len(ids)
        h = h0 = np.zeros(0)
        if bar is not None:
            h, h0 = bar.h, bar.h0
        nan = np.full(m, np.nan)
        self.t += dt
        return Decision(
            u=u_ref.copy(), u_ref=u_ref, mode="none", status="none", slack=0.0,
            solve_time_s=time.perf_counter() - t_start, qp_time_s=0.0, ids=ids, h=h, h0=h0,
            alpha=nan, alpha_next=nan, rho=nan, rho_d=nan, rho_theta=nan, d=nan,
            lp_infeasible=0, nonfinite_inputs=0,
        )  # fmt: skip

    def _rows(self, x, bar, neighbours: Neighbours, alpha: np.ndarray, static):
        """Step 1 — the rows A u ≥ b of Eq. (CBF): per neighbour the worst case over the ball
        (Eq. (actual_motion)), then the static rows at ``static_alpha``; all normalised.

        Returns the neighbour rows (``None`` without neighbours: the LPs and trust need their
        L_f h, L_g h and a_j) and the normalised stacked ``A_all, b_all``."""
        dyn = self.dynamics
        f_x, g_x = dyn.f(x), dyn.g(x)
        rows = None
        if bar is not None:
            rows = worst_case_rows(
                bar, f_x, g_x, neighbours.y_hat, neighbours.radius, alpha, neighbours.uncertain
            )
            A_rows, b_rows = rows.A, rows.b
        else:
            A_rows, b_rows = np.zeros((0, dyn.input_dim)), np.zeros(0)
        if static:  # neighbour rows first, then the static rows
            parts = [static_rows(s, f_x, g_x, self.config.static_alpha) for s in static]
            A_rows = np.vstack([A_rows, *(p[0] for p in parts)])
            b_rows = np.concatenate([b_rows, *(p[1] for p in parts)])
        A_all, b_all = _normalise_rows(A_rows, b_rows)
        return rows, A_all, b_all

    def _qp(self, x, u_ref, A_all, b_all, lb, ub):
        """Step 2 — u = argmin ‖u − u_r‖²_W s.t. the rows and [lb, ub] (Eq. (CBF)); then the
        slack-relaxed QP; then the model's safe fallback clipped to [lb, ub]."""
        cfg = self.config
        fq = self._f_of_uref * u_ref
        t_qp = time.perf_counter()
        # the arrays are float64 and shaped here (H is the validated 2W): no checks needed;
        # solve_safe clips the fallback to [lb, ub] itself
        sol = _solve_safe(  # solve_safe without re-normalising the rows normalised above
            self._solve_fn, cfg.solver, QPProblem._unchecked(self._H, fq, A_all, b_all, lb, ub),
            cfg.slack_weight, np.asarray(self.dynamics.safe_fallback(x), dtype=float),
        )  # fmt: skip
        return sol, time.perf_counter() - t_qp

    def _trust(self, ids, bar, rows, A_all, b_all, lb, ub, alpha, neighbours, dt) -> _Trust:
        """Step 3 — ρ_j for every neighbour: the LPs of Eq. (LP) (best ḣ_ij over the other rows),
        the allowed half-space Eq. (allowed_halfspace), then the estimator (Eqs. (rho_d),
        (rho_theta), (trust)). Skipped (NaN) in mode ``fixed`` unless ``diagnose_fixed``."""
        cfg, m = self.config, len(ids)
        if not (m and (cfg.mode == "trust" or cfg.diagnose_fixed)):
            nan = np.full(m, np.nan)
            return _Trust(nan, nan, nan, nan, None, 0)
        lp_max, lp_bad = self._lp_max(rows, A_all, b_all, lb, ub)
        b_half = -alpha * bar.h - lp_max  # allowed half-space A ẋ_j ≥ b
        ctx = _build(
            TrustContext,
            ids=ids, dt=dt, t=self.t, h=bar.h, A=bar.dh_dyj, b_half=b_half, a_j=rows.a_j,
            y=np.asarray(neighbours.y, float), y_hat=np.asarray(neighbours.y_hat, float),
            n_hat=neighbours.n_hat, accel=neighbours.accel,
            accel_nominal=neighbours.accel_nominal, extras=neighbours.extras,
        )  # fmt: skip
        out = self.estimator.evaluate(ctx)
        return _Trust(out.rho, out.rho_d, out.rho_theta, out.d, lp_max, lp_bad)

    def _rates(self, ids, bar, rows, alpha, trust: _Trust, neighbours, dt) -> np.ndarray:
        """Step 4 — α_ij ← α_ij + dt·f_α(ρ_j) (Eq. (alpha_dot); Theorem 2's lower bound if
        ``rates.theorem2``), the scene alert's cap, stored for the next step. Mode ``trust``
        only; otherwise α is unchanged."""
        cfg, m = self.config, len(ids)
        if not (m and cfg.mode == "trust"):
            return alpha
        lower = None
        if cfg.rates.theorem2:
            L_hdot, L_F, L_h = cfg.theorem2_constants
            B = np.linalg.norm(neighbours.y_hat, axis=1) + neighbours.radius
            margin = rows.worst + alpha * bar.h + trust.lp_max  # d_j = ḣ_j + α_j h_j at best u
            lower = theorem2_lower_bound(margin, bar.h, alpha, L_hdot, L_F, B, L_h)
        alpha_next = np.asarray(
            update_alpha(alpha, trust.rho, dt, cfg.rates, lower_bound=lower), dtype=float
        )
        if self.scene.enabled:
            self.scene.observe(ids, trust.rho)
            alpha_next = self.scene.cap(alpha, alpha_next, dt)
            if self.scene.raised and len(self._alpha) > m:  # cars out of sight too
                here = set(ids.tolist())
                away = [k for k in self._alpha if k not in here]
                old = np.array([self._alpha[k] for k in away])
                self._alpha.update(zip(away, self.scene.cap(old, old, dt).tolist()))
        self._alpha.update(zip(ids.tolist(), alpha_next.tolist()))
        return alpha_next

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
