"""Test oracles: the paper's trust chain written equation by equation (not run by the package).

:func:`paper_trust` chains Eq. (actual_motion), Eq. (rho_d), Eq. (rho_theta) (or the projection
form of docs/design.md §2) and Eq. (trust) with the reference functions of
``trustcbf_highway.control.trust``; the package runs the fused
:func:`~trustcbf_highway.control.trust.trust_scores` and
:func:`~trustcbf_highway.control.cbf.actual_motion`, which the tests check against these.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from trustcbf_highway.control.trust import (
    ANGLE_EPS,
    FloatArray,
    ScoreFn,
    TrustConfig,
    _direction,
    _margin,
    _ret,
    _unit,
    distance_score,
    projected_direction_score,
    trust_metric,
)
from trustcbf_highway.errors import ConfigError


def actual_motion(A: ArrayLike, y_hat: ArrayLike, b_j: ArrayLike) -> FloatArray:
    """Worst-case motion of j inside its uncertainty ball, Eq. (actual_motion), docs/design.md §1.2.

    ``a_j = argmin_{‖y − ŷ_j‖ ≤ b_j} A·y = ŷ_j − b_j A/‖A‖``.

    Parameters
    ----------
    A : array_like, shape (m, k) or (k,)
        ``∂h_ij/∂x_j`` for each neighbour [units of h per unit of x_j].
    y_hat : array_like, shape (m, k) or (k,)
        Estimate ŷ_j of ẋ_j [units of ẋ_j].
    b_j : array_like, shape (m,) or scalar
        Radius of the uncertainty ball F̂_j [units of ẋ_j], ≥ 0.

    Returns
    -------
    a_j : ndarray, shape (m, k) or (k,)
        Worst-case motion; equals ``ŷ_j`` where ``A = 0`` (no direction to be worst in).

    See also
    --------
    trustcbf_highway.control.cbf.actual_motion : the implementation the controller runs, for
        its (m, n_j) batch with a mask of uncertain components; this oracle accepts any shape
        and keeps the direction of tiny and huge ``A`` (rescaled norm).
    """
    s_hat, _, _ = _unit(np.asarray(A, dtype=float))
    return _shift(y_hat, b_j, s_hat)


def _shift(y_hat: ArrayLike, b_j: ArrayLike, s_hat: FloatArray) -> FloatArray:
    """``ŷ_j − b_j ŝ`` with broadcasting of ``b_j`` (m,) against (m, k)."""
    return np.asarray(y_hat, dtype=float) - np.asarray(b_j, dtype=float)[..., None] * s_hat


@dataclass(frozen=True)
class TrustResult:
    """Per-neighbour outputs of :func:`paper_trust`: arrays of shape (m, k) and (m,).

    For a single neighbour (inputs of shape (k,)) ``a_j`` has shape (k,) and the scores are
    numpy scalars.
    """

    a_j: FloatArray
    """Worst-case actual motion, Eq. (actual_motion)."""
    d: FloatArray
    """Signed margin, Eq. (rho_d) / docs/design.md §1.4."""
    rho_d: FloatArray
    """Distance score, Eq. (rho_d)."""
    rho_theta: FloatArray
    """Direction score, Eq. (rho_theta) or docs/design.md §2."""
    rho: FloatArray
    """Trust in [−1, 1], Eq. (trust)."""


def paper_trust(
    A: ArrayLike,
    y_hat: ArrayLike,
    b_j: ArrayLike,
    b: ArrayLike,
    n_hat: ArrayLike | None,
    config: TrustConfig,
    *,
    accel: ArrayLike | None = None,
    accel_nominal: ArrayLike | None = None,
    s_hat_a: ArrayLike | None = None,
    f_d: ScoreFn | None = None,
    f_theta: ScoreFn | None = None,
) -> TrustResult:
    """Trust of every neighbour, Algorithm 1 lines 4–6.

    Chains Eq. (actual_motion), Eq. (rho_d), Eq. (rho_theta) (or docs/design.md §2) and Eq. (trust),
    vectorised over the m neighbours.

    Parameters
    ----------
    A : array_like, shape (m, k) or (k,)
        ``∂h_ij/∂x_j``; its direction ``ŝ = A/‖A‖`` is the half-space normal.
    y_hat : array_like, shape (m, k) or (k,)
        Estimate of ẋ_j.
    b_j : array_like, shape (m,) or scalar
        Uncertainty radius of the estimate (≥ 0).
    b : array_like, shape (m,) or scalar
        Allowed-half-space offset (Eq. allowed_halfspace, from the LP of Eq. LP).
    n_hat : array_like, shape (m, k) or (k,), or None
        Nominal direction of j (angle form; may be None for the projection form).
    config : TrustConfig
    accel, accel_nominal, s_hat_a : array_like, shape (m, k') or (k',), optional
        Required when ``config.direction == "projection"``: j's estimated acceleration, its
        nominal acceleration and ``∂h/∂v_j`` (see :func:`projected_direction_score`).
    f_d, f_theta : callable, optional
        Custom score maps (see :func:`distance_score`, :func:`direction_score`).

    Returns
    -------
    TrustResult
        ``a_j = ŷ_j − b_j ŝ``, ``d``, ``ρ_d``, ``ρ_θ`` (the angle form uses the worst-case
        ``a_j``), ``ρ``.
    """
    A = np.asarray(A, dtype=float)
    s_hat, n, fast = _unit(A)
    a_j = _shift(y_hat, b_j, s_hat)
    d = _ret(_margin(A, s_hat, n, fast, a_j, b, config.normalize_margin))
    rho_d = distance_score(d, config.beta, f_d)
    if config.direction == "angle":
        if n_hat is None:
            raise ConfigError("paper_trust: n_hat is required for TrustConfig.direction='angle'")
        rho_theta = _ret(_direction(n_hat, a_j, s_hat, n, fast, f_theta, ANGLE_EPS))
    else:
        given = {"accel": accel, "accel_nominal": accel_nominal, "s_hat_a": s_hat_a}
        missing = [name for name, v in given.items() if v is None]
        if missing:
            raise ConfigError(
                "paper_trust: TrustConfig.direction='projection' needs "
                f"{', '.join(missing)} (j's acceleration, its nominal and dh/dv_j)"
            )
        rho_theta = projected_direction_score(accel, accel_nominal, s_hat_a, config.direction_gain)
    rho = trust_metric(rho_d, rho_theta, config.rho_d_bar, config.smooth, config.sharpness)
    return TrustResult(a_j=_ret(a_j), d=d, rho_d=rho_d, rho_theta=rho_theta, rho=rho)
