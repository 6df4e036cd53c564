"""Rate-tunable CBF parameter dynamics (Theorem 1, Eq. alpha_dot) and Theorem 2's bound.

α_ij is a state with Lipschitz dynamics ``α̇_ij = f_α(ρ_ij)`` (Eq. ``eq::alpha_dot``), with f_α
monotonically increasing: trust ρ > 0 relaxes the CBF condition ``ḣ ≥ −α h`` (α grows), distrust
tightens it. It is integrated with explicit Euler at the control step and clipped to
``[α_min, α_max]``; optionally α̇ is first raised to Theorem 2's lower bound (Eq. ``eq::alpha_cond``),
which keeps the multi-barrier QP feasible.

Conventions and choices (callers must know these)
-------------------------------------------------
* Units: α [1/s] (it multiplies h in ``ḣ ≥ −α h``), α̇ [1/s²], gains [1/s² per unit ρ].
* ρ is clipped to its domain [−1, 1] before f_α is applied.
* Asymmetric gains ("trust gained slowly, lost fast", docs/design.md §9): ``k_alpha`` for ρ ≥ 0 and
  ``k_alpha_minus`` for ρ < 0. f_α stays continuous (f_α(0) = 0), monotone and Lipschitz.
* The clip to ``[α_min, α_max]`` is applied last and wins over Theorem 2's bound: near α_max a
  bound that demands a faster rise than ``(α_max − α)/dt`` cannot be honoured.
* All functions broadcast over neighbours (shape (m,)) and accept scalars; no NaN for finite input.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.errors import ConfigError

__all__ = ["RateConfig", "alpha_rate", "theorem2_lower_bound", "update_alpha", "H_MIN"]

FloatArray = NDArray[np.float64]

#: Below this barrier value Theorem 2 gives no usable bound (:func:`theorem2_lower_bound`).
H_MIN = 1e-9


def _ret(x: Any) -> Any:
    return np.asarray(x, dtype=float)[()]


@dataclass(frozen=True)
class RateConfig(ConfigBase):
    """Parameters of α̇ = f_α(ρ) (Eq. alpha_dot) and its integration (docs/design.md §1.7)."""

    k_alpha: float = param(1.0, ge=0.0, doc="rate gain of f_α for ρ ≥ 0 [1/s² per unit ρ]")
    k_alpha_minus: float | None = param(
        None,
        ge=0.0,
        doc="rate gain for ρ < 0 (trust gained slowly, lost fast) [1/s² per unit ρ]; "
        "None = k_alpha",
    )
    alpha_min: float = param(0.05, gt=0.0, doc="lower clip of α [1/s]")
    alpha_max: float = param(20.0, gt=0.0, doc="upper clip of α [1/s]")
    theorem2: bool = param(False, doc="raise α̇ to Theorem 2's lower bound (Eq. alpha_cond)")
    f_alpha: str = param(
        "linear", choices=("linear", "tanh"), doc="f_α(ρ): 'linear' = k ρ, 'tanh' = k tanh(ρ)"
    )

    def validate(self) -> None:
        if not self.alpha_max > self.alpha_min:
            raise ConfigError(
                f"RateConfig.alpha_max ({self.alpha_max!r}) must be greater than "
                f"RateConfig.alpha_min ({self.alpha_min!r})"
            )

    @property
    def gain_minus(self) -> float:
        """Gain used for ρ < 0 (``k_alpha_minus`` or, if None, ``k_alpha``)."""
        return self.k_alpha if self.k_alpha_minus is None else self.k_alpha_minus


def alpha_rate(rho: ArrayLike, config: RateConfig) -> FloatArray | float:
    """Rate of the CBF parameter, ``α̇ = f_α(ρ)``, Eq. (alpha_dot).

    ``f_α(ρ) = k ρ`` ("linear") or ``k tanh(ρ)`` ("tanh") with ``k = k_alpha`` for ρ ≥ 0 and
    ``k = k_alpha_minus`` for ρ < 0: monotone increasing, Lipschitz, f_α(0) = 0.

    Parameters
    ----------
    rho : array_like, shape (m,) or scalar
        Trust, Eq. (trust); clipped to [−1, 1].
    config : RateConfig

    Returns
    -------
    alpha_dot : ndarray, shape (m,), or float
        [1/s²].
    """
    return _ret(_rate(_floats(rho), config))


def _floats(x: ArrayLike) -> FloatArray:
    """``x`` as a float64 array (itself when it is one: the controller's hot path)."""
    if type(x) is np.ndarray and x.dtype == np.float64:
        return x
    return np.asarray(x, dtype=float)


def _rate(rho: FloatArray, config: RateConfig) -> FloatArray:
    """f_α(clip(ρ, −1, 1)) of Eq. (alpha_dot) on a float64 array (:func:`alpha_rate`)."""
    r = np.minimum(np.maximum(rho, -1.0), 1.0)
    if config.f_alpha == "tanh":
        r = np.tanh(r)
    k_plus, k_minus = config.k_alpha, config.gain_minus
    if k_plus == k_minus:
        return k_plus * r  # type: ignore[no-any-return]
    return np.where(r >= 0.0, k_plus, k_minus) * r  # type: ignore[no-any-return]


def _nonneg(name: str, x: ArrayLike) -> FloatArray:
    x = np.asarray(x, dtype=float)
    if not np.all(x >= 0.0):
        raise ConfigError(f"theorem2_lower_bound: {name} must be >= 0, got {x.tolist()!r}")
    return x


def theorem2_lower_bound(
    d: ArrayLike,
    h: ArrayLike,
    alpha: ArrayLike,
    L_hdot: ArrayLike,
    L_F: ArrayLike,
    B: ArrayLike,
    L_h: ArrayLike,
    h_min: float = H_MIN,
) -> FloatArray | float:
    """Theorem 2 (Compatibility of Multiple CBF Constraints) lower bound on α̇, Eq. (alpha_cond).

    ``α̇_j ≥ −(d_j + L_ḣ L_F B² + α_j L_h B) / h_j``.

    Parameters
    ----------
    d : array_like, shape (m,) or scalar
        Feasibility margin ``d_j = ḣ_j + α_j h_j`` [units of ḣ].
    h : array_like, shape (m,) or scalar
        Barrier value h_j.
    alpha : array_like, shape (m,) or scalar
        Current α_j [1/s], ≥ 0.
    L_hdot, L_F, B, L_h : array_like, shape (m,) or scalar
        Lipschitz constants of ḣ_j, of the closed loop F, the bound ``B = ‖F̂‖ + b_F`` on ‖ẋ‖, and
        the Lipschitz constant of h_j; all ≥ 0 (else :class:`ConfigError`).
    h_min : float
        For ``h ≤ h_min`` (on or outside the boundary, where the theorem's guarantee has ended and
        the bound diverges) the result is ``-inf``, meaning *no bound*.

    Returns
    -------
    lower_bound : ndarray, shape (m,), or float
        [1/s²]; ``-inf`` where there is no bound. Never NaN (an ``0·inf`` product from
        overflowing constants counts as 0).
    """
    alpha, L_hdot, L_F = _nonneg("alpha", alpha), _nonneg("L_hdot", L_hdot), _nonneg("L_F", L_F)
    B, L_h = _nonneg("B", B), _nonneg("L_h", L_h)
    h = np.asarray(h, dtype=float)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        p = np.nan_to_num(L_hdot * L_F * B * B, nan=0.0, posinf=np.inf)
        q = np.nan_to_num(alpha * L_h * B, nan=0.0, posinf=np.inf)
        num = np.asarray(d, dtype=float) + p + q  # finite + (≥ 0, maybe inf): never NaN
        bound = -num / np.where(h > h_min, h, 1.0)
    return _ret(np.where(h > h_min, bound, -np.inf))


def update_alpha(
    alpha: ArrayLike,
    rho: ArrayLike,
    dt: float,
    config: RateConfig,
    lower_bound: ArrayLike | None = None,
) -> FloatArray | float:
    """One explicit-Euler step of Eq. (alpha_dot), clipped to ``[α_min, α_max]``.

    The step the controller runs (Algorithm 1, line 8): float64 arrays pass through without
    conversions.

    ``α ← clip(α + dt · max(f_α(ρ), lb), α_min, α_max)``, where the Theorem 2 bound ``lb``
    (Eq. alpha_cond, :func:`theorem2_lower_bound`) is used only when ``config.theorem2`` is True
    and ``lower_bound`` is given. Monotone non-decreasing in ρ.

    Parameters
    ----------
    alpha : array_like, shape (m,) or scalar
        Current α_ij [1/s].
    rho : array_like, shape (m,) or scalar
        Trust, Eq. (trust).
    dt : float
        Control step [s], ≥ 0.
    config : RateConfig
    lower_bound : array_like, shape (m,) or scalar, optional
        Lower bound on α̇ [1/s²]; ``-inf`` (or NaN) entries mean no bound.

    Returns
    -------
    alpha_new : ndarray, shape (m,), or float
        In ``[α_min, α_max]``.
    """
    if not (math.isfinite(dt) and dt >= 0.0):
        raise ConfigError(f"update_alpha: dt must be a finite number >= 0 [s], got {dt!r}")
    rate = _rate(_floats(rho), config)  # finite: ρ is clipped, gains are finite
    alpha = _floats(alpha)
    if config.theorem2 and lower_bound is not None:
        rate = np.fmax(rate, np.asarray(lower_bound, dtype=float))  # -inf / NaN: no bound
        if dt == 0.0:  # avoid 0 · inf when the bound is +inf
            new = alpha + np.zeros_like(rate)
        else:
            with np.errstate(over="ignore"):
                new = alpha + dt * rate
    else:  # the controller's every step: the rate is bounded, dt · rate cannot overflow
        new = alpha + dt * rate
    new = np.minimum(np.maximum(new, config.alpha_min), config.alpha_max)
    return new if new.ndim else _ret(new)
