"""Trust estimators: what turns one control step's observations into ρ for every neighbour.

The controller (Algorithm 1) asks a :class:`TrustEstimator` for ``ρ_ij`` once per step and feeds
it to the same bounded, Lipschitz ``α̇ = f_α(ρ)`` (``control/rates.py``), whatever the estimator.

* :class:`PaperTrust` — the paper's metric exactly (Eq. (rho_d), Eq. (rho_theta), Eq. (trust)):
  margin of j's worst-case motion from the allowed half-space given by the LP, and the direction
  of that motion against j's nominal direction. Memoryless: ρ depends on this step only.
* ``RoadTrust`` (``control/road_trust.py``) — a road-aware estimator that departs from the paper:
  evidence against an indifferent-driver nominal, accumulated over time.

Every estimator receives a :class:`TrustContext` built by the controller and returns a
:class:`TrustOutput` of arrays of shape (m,). Estimators may keep per-neighbour memory keyed by
neighbour id; ``reset()`` clears it.
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.trust import TrustConfig, trust_scores

__all__ = ["TrustContext", "TrustOutput", "TrustEstimator", "PaperTrust"]


@dataclass(frozen=True)
class TrustContext:
    """Everything one control step knows about the m neighbours (arrays with leading axis m).

    Attributes
    ----------
    ids : (m,) int ndarray
    dt : float
        Control step [s].
    t : float
        Time [s].
    h : (m,) ndarray
        Barrier values h_ij.
    A : (m, n_j) ndarray
        ∂h_ij/∂x_j, normal of the allowed half-space.
    b_half : (m,) ndarray
        Offset of the allowed half-space ``A ẋ_j ≥ b`` (Eq. (allowed_halfspace)) from the LP.
    a_j : (m, n_j) ndarray
        Worst-case actual motion (Eq. (actual_motion)).
    y : (m, n_j) ndarray
        Neighbour states (positions, or positions and velocities).
    y_hat : (m, n_j) ndarray
        Estimate of ẋ_j.
    n_hat : (m, n_j) ndarray or None
        Nominal direction of motion of j (paper), if known.
    accel : (m, 2) ndarray or None
        Measured acceleration of j (double-integrator traffic).
    accel_nominal : (m, 2) ndarray or None
        What an indifferent driver would do (road estimators, projection direction score).
    extras : dict
        Scenario-specific information for road-aware estimators (e.g. priority flags).
    """

    ids: np.ndarray
    dt: float
    t: float
    h: np.ndarray
    A: np.ndarray
    b_half: np.ndarray
    a_j: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    n_hat: np.ndarray | None = None
    accel: np.ndarray | None = None
    accel_nominal: np.ndarray | None = None
    extras: dict | None = None


@dataclass(frozen=True)
class TrustOutput:
    """ρ, and the paper's components when the estimator has them (NaN otherwise)."""

    rho: np.ndarray
    rho_d: np.ndarray
    rho_theta: np.ndarray
    d: np.ndarray


class TrustEstimator(abc.ABC):
    """Interface: ``evaluate(ctx) -> TrustOutput``; ``reset()`` forgets all neighbours."""

    name: str = "abstract"

    @abc.abstractmethod
    def evaluate(self, ctx: TrustContext) -> TrustOutput:
        """Trust in each of the m neighbours of ``ctx``."""

    def reset(self) -> None:  # noqa: B027 - optional hook, memoryless by default
        """Forget per-neighbour memory (default: memoryless)."""


class PaperTrust(TrustEstimator):
    """The paper's trust metric (Section "Design of Trust Metric"), memoryless.

    ``d = (A a_j − b)/‖A‖`` (docs/design.md §1.4; ``normalize_margin=False`` gives ``A a_j − b``),
    ``ρ_d = tanh(β d)`` (Eq. (rho_d)), ``ρ_θ`` from the angle ratio θ_n/θ_a (Eq. (rho_theta);
    ``direction="angle"``) or from the projection of j's deviation from its nominal acceleration
    (docs/design.md §2; ``direction="projection"``), and ρ from Eq. (trust) (sigmoid-smoothed by default).

    If the nominal direction is unknown, the paper's worst case ``x_j^r = x_i`` is assumed:
    n̂_j points from j towards i, i.e. along −∂h/∂p_j — an adversary's nominal.
    """

    name = "paper"

    def __init__(self, config: TrustConfig | None = None):
        self.config = config or TrustConfig()

    def evaluate(self, ctx: TrustContext) -> TrustOutput:
        # with n_hat None the paper's worst case (unknown target: j heads for i, n̂ ∝ −∂h/∂p_j)
        d, rho_d, rho_theta, rho = trust_scores(
            np.asarray(ctx.A, dtype=float), np.asarray(ctx.a_j, dtype=float), ctx.b_half,
            self.config, n_hat=ctx.n_hat, accel=ctx.accel, accel_nominal=ctx.accel_nominal,
        )  # fmt: skip
        return TrustOutput(rho=rho, rho_d=rho_d, rho_theta=rho_theta, d=d)
