"""Trust metric of Parwana, Mustafa & Panagou (CDC 2022), Section "Design of Trust Metric".

For an intact agent i and a neighbour j with barrier h_ij, ``A = ∂h_ij/∂x_j`` and the allowed
half-space ``A ẋ_j ≥ b`` (Eq. ``eq::allowed_halfspace``, ``b`` comes from the LP of Eq. ``eq::LP``,
computed elsewhere) and j's worst-case *actual motion* ``a_j`` (Eq. ``eq::actual_motion``,
:func:`trustcbf_highway.control.cbf.actual_motion`, the one implementation), this module computes

* the signed margin ``d`` of ``a_j`` from the hyperplane and the distance score
  ``ρ_d = f_d(d)`` (Eq. ``eq::rho_d``),
* the direction score ``ρ_θ`` — the paper's angle ratio (Eq. ``eq::rho_theta``) or the road form
  of docs/design.md §2 (projection of j's deviation from its nominal acceleration),
* the final trust ``ρ ∈ [−1, 1]`` (Eq. ``eq::trust``), hard or sigmoid-blended (Remark after
  Algorithm 1).

Conventions and choices (callers must know these)
-------------------------------------------------
* **Shapes.** Vectors are stacked along the *last* axis: ``A``, ``a_j``, ``n_hat`` … have shape
  ``(m, k)`` for m neighbours in a k-dimensional motion space (or ``(k,)`` for one neighbour);
  scalar quantities (``b``, ``d``, ``ρ`` …) have shape ``(m,)`` (or are scalars). All functions
  broadcast and are loop-free. A 0-d result is returned as a numpy scalar.
* **Sign of d** (docs/design.md §1.4): ``d = (A·a_j − b)/‖A‖``; ``d ≥ 0`` means j leaves i a feasible QP.
  The paper prints ``b − Av`` but its text and figure mean this signed distance.
* **ρ_d for d < 0.** The default ``tanh(β d)`` is used on the whole real line, so an incompatible
  motion gives ``ρ_d ∈ (−1, 0)`` (the paper only defines f_d on ℝ⁺); ρ is clipped to [−1, 1].
* **ρ̄_d must lie in (0, 1)**: the paper prints ρ̄_d = 1.0, outside its own range; with
  ``f_d = tanh`` that makes ρ ≤ 0 always. A :class:`~trustcbf_highway.errors.ConfigError` is raised.
* **Degenerate vectors never give NaN**: a zero vector has no direction and is taken as orthogonal
  to everything (angle π/2); ``‖A‖ = 0`` gives ``ŝ = 0``, ``a_j = ŷ_j`` and ``d = −b``; the angle
  ratio is regularised as ``(θ_n + ε)/(θ_a + ε)``.
* :func:`projected_direction_score` returns ρ_θ only; pass ``return_delta=True`` for
  ``(ρ_θ, δ)``.
* **One implementation per equation.** :func:`trust_scores` is what the controller runs
  (:class:`~trustcbf_highway.control.estimators.PaperTrust`): the angle form through the fused
  :func:`paper_trust_scores`, the projection form through the per-equation functions. Those
  functions (:func:`distance_margin`, :func:`distance_score`, :func:`direction_score`,
  :func:`trust_metric`) are the reference forms of each equation; the tests chain them as an
  oracle (``tests/control/trust_oracle.py``) and check the fused pass against it.
* The smooth trust is Lipschitz but, for ρ_θ < ½, not exactly monotone in ρ_d just above ρ̄_d
  (a bump of height ≤ 0.28/sharpness); the hard form is monotone non-decreasing in ρ_d.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.errors import ConfigError

__all__ = [
    "ANGLE_EPS",
    "TrustConfig",
    "angle_between",
    "direction_score",
    "distance_margin",
    "distance_score",
    "paper_trust_scores",
    "projected_direction_score",
    "trust_metric",
    "trust_scores",
    "unit_vector",
]

#: Regulariser of the angle ratio θ_n/θ_a in :func:`direction_score` [rad].
ANGLE_EPS = 1e-9

FloatArray = NDArray[np.float64]
ScoreFn = Callable[[FloatArray], ArrayLike]


# -- helpers ------------------------------------------------------------------------------------
_N2_LO, _N2_HI = 1e-300, 1e300  # squared norms in this range need no rescaling


def _ret(x: Any) -> Any:
    """Return ``x`` as a float ndarray, or as a numpy scalar when it is 0-d."""
    return np.asarray(x, dtype=float)[()]


def _dot(u: FloatArray, v: FloatArray) -> FloatArray:
    """Batched dot product over the last axis (broadcasting; einsum raises no FP warnings)."""
    return np.asarray(np.einsum("...k,...k->...", u, v))


def _unit(v: FloatArray) -> tuple[FloatArray, FloatArray, bool]:
    """``(v/‖v‖, ‖v‖, all_nonzero)`` for ``v`` (..., k); zero vectors map to the zero vector.

    Fast path: plain ``√(v·v)`` when every squared norm is well inside the float range. Otherwise
    ``v`` is first rescaled by ``max|v|`` so that tiny vectors keep their direction and huge ones
    do not overflow (the norm itself may then be ``inf``).
    """
    n2 = _dot(v, v)
    if n2.size and _N2_LO < n2.min() and n2.max() < _N2_HI:
        n = np.sqrt(n2)
        return v / n[..., None], n, True
    mu = np.max(np.abs(v), axis=-1)
    vs = v / np.where(mu > 0.0, mu, 1.0)[..., None]
    ns = np.sqrt(_dot(vs, vs))
    with np.errstate(over="ignore"):
        n = mu * ns
    return vs / np.where(ns > 0.0, ns, 1.0)[..., None], n, False


def unit_vector(v: ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Unit vector and norm of ``v``, overflow/underflow-safe; a zero vector maps to 0.

    Parameters
    ----------
    v : array_like, shape (..., k)

    Returns
    -------
    v_hat : ndarray, shape (..., k)
        ``v/‖v‖``, or the zero vector where ``v = 0``.
    norm : ndarray or float, shape (...)
        ``‖v‖`` (``inf`` only if it exceeds the float range).
    """
    v_hat, n, _ = _unit(np.asarray(v, dtype=float))
    return v_hat, _ret(n)


def _angle_units(uh: FloatArray, vh: FloatArray) -> FloatArray:
    """Angle between unit vectors, ``2 atan2(‖û − v̂‖, ‖û + v̂‖)`` (accurate near 0 and π)."""
    dm, dp = uh - vh, uh + vh
    return 2.0 * np.arctan2(np.sqrt(_dot(dm, dm)), np.sqrt(_dot(dp, dp)))


def _angle(
    uh: FloatArray, nu: FloatArray, fu: bool, vh: FloatArray, nv: FloatArray, fv: bool
) -> FloatArray:
    theta = _angle_units(uh, vh)
    if not (fu and fv):  # some vector is (possibly) zero: no direction -> orthogonal
        theta = np.where((nu == 0.0) | (nv == 0.0), 0.5 * np.pi, theta)
    return theta


def _check_rho_d_bar(rho_d_bar: ArrayLike, where: str = "rho_d_bar") -> None:
    if isinstance(rho_d_bar, (float, int)) and 0.0 < rho_d_bar < 1.0:
        return
    r = np.asarray(rho_d_bar, dtype=float)
    ok = (r > 0.0) & (r < 1.0)
    if not np.all(ok):
        bad = float(r[~ok].ravel()[0]) if r.ndim else float(r)
        raise ConfigError(
            f"{where} must lie in the open interval (0, 1), got {bad!r}: rho_d = f_d(d) = "
            "tanh(beta*d) < 1, so with rho_d_bar >= 1 the branch rho_d >= rho_d_bar of Eq. (trust) "
            "never fires and rho <= 0 always (trust can only fall); with rho_d_bar <= 0 every "
            "compatible motion is trusted. The paper prints rho_d_bar = 1.0, outside its own "
            "stated range (0, 1); use a value inside it (e.g. 0.5)."
        )


def _check_positive(name: str, x: Any) -> None:
    if isinstance(x, (float, int)) and x > 0.0:
        return
    if not np.all(np.asarray(x, dtype=float) > 0.0):
        raise ConfigError(f"{name} must be > 0, got {np.asarray(x).tolist()!r}")


# -- Eq. (rho_d) ----------------------------------------------------------------------------------
def distance_margin(
    A: ArrayLike, a_j: ArrayLike, b: ArrayLike, normalize: bool = True
) -> FloatArray | float:
    """Signed margin of j's motion from the allowed half-space ``A v ≥ b`` (Eq. rho_d, docs/design.md §1.4).

    ``d = (A·a_j − b)/‖A‖`` (``normalize=True``, a distance in units of ẋ_j) or ``d = A·a_j − b``
    (``normalize=False``, units of ḣ). ``d ≥ 0`` means j leaves i a feasible QP (the paper prints
    ``d = b − Av`` but means this signed distance).

    Parameters
    ----------
    A : array_like, shape (m, k) or (k,)
        Half-space normal ``∂h_ij/∂x_j``.
    a_j : array_like, shape (m, k) or (k,)
        j's (worst-case) actual motion, Eq. (actual_motion).
    b : array_like, shape (m,) or scalar
        Half-space offset ``−α h − max_{u_i} ∂h/∂x_i ẋ_i`` (Eq. allowed_halfspace).
    normalize : bool
        Divide by ‖A‖.

    Returns
    -------
    d : ndarray, shape (m,), or float
        Where ``A = 0`` (no normal: the constraint does not depend on j), ``d = A·a_j − b = −b``
        in both forms. Near ``A = 0`` the normalised margin is ill-conditioned (it scales as
        ``1/‖A‖``); it is computed overflow-safely and may saturate to ±inf but is never NaN.
    """
    A = np.asarray(A, dtype=float)
    s_hat, n, fast = _unit(A)
    return _ret(_margin(A, s_hat, n, fast, np.asarray(a_j, dtype=float), b, normalize))


def _margin(
    A: FloatArray,
    s_hat: FloatArray,
    n: FloatArray,
    fast: bool,
    a_j: FloatArray,
    b: ArrayLike,
    normalize: bool,
) -> FloatArray:
    b = np.asarray(b, dtype=float)
    if fast:  # every ‖A‖ is a normal positive number
        proj = _dot(s_hat, a_j)
        return proj - b / n if normalize else n * proj - b
    # rescaled: A = mu * As with max|As| = 1, so neither A·a_j nor ‖A‖ overflows on the way
    mu = np.max(np.abs(A), axis=-1)
    As = A / np.where(mu > 0.0, mu, 1.0)[..., None]
    ns = np.sqrt(_dot(As, As))
    proj = _dot(As, a_j)  # A·a_j / mu
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        if normalize:
            d = proj / np.where(ns > 0.0, ns, 1.0) - b / np.where(n > 0.0, n, 1.0)
        else:
            d = mu * proj - b
    return d


def distance_score(
    d: ArrayLike, beta: float | ArrayLike = 1.0, f_d: ScoreFn | None = None
) -> FloatArray | float:
    """Distance-based trust score ``ρ_d = f_d(d)``, Eq. (rho_d).

    Parameters
    ----------
    d : array_like, shape (m,) or scalar
        Margin from :func:`distance_margin` [units of ẋ_j, or of ḣ if not normalised].
    beta : float or array_like, > 0
        Scale of the default ``f_d(d) = tanh(β d)`` [1/unit of d]; ignored when ``f_d`` is given.
    f_d : callable, optional
        Custom monotonically increasing, Lipschitz map with ``f_d(0) = 0`` and values in [0, 1] on
        ℝ⁺, applied elementwise to the float array ``d``.

    Returns
    -------
    rho_d : ndarray, shape (m,), or float
        In (−1, 1) for the default (negative for an incompatible motion ``d < 0``).
    """
    d = np.asarray(d, dtype=float)
    if f_d is not None:
        return _ret(f_d(d))
    _check_positive("beta", beta)
    with np.errstate(over="ignore"):
        return _ret(np.tanh(np.multiply(beta, d)))


# -- Eq. (rho_theta) ------------------------------------------------------------------------------
def angle_between(u: ArrayLike, v: ArrayLike) -> FloatArray | float:
    """Angle between vectors, in [0, π] (the paper's inner-product angle, Preliminaries).

    Computed as ``2 atan2(‖û − v̂‖, ‖û + v̂‖)``, accurate near 0 and π and overflow-safe.

    Parameters
    ----------
    u, v : array_like, shape (..., k), broadcastable
        Vectors (any length).

    Returns
    -------
    theta : ndarray, shape (...), or float
        Angle [rad]. If either vector is zero it has no direction information, which is taken as
        orthogonal to everything: ``θ = π/2`` (neither aligned with nor opposed to the other; the
        midpoint keeps the ratio of Eq. (rho_theta) finite and neutral).
    """
    uh, nu, fu = _unit(np.asarray(u, dtype=float))
    vh, nv, fv = _unit(np.asarray(v, dtype=float))
    return _ret(_angle(uh, nu, fu, vh, nv, fv))


def direction_score(
    n_hat: ArrayLike,
    a_j: ArrayLike,
    s_hat: ArrayLike,
    f_theta: ScoreFn | None = None,
    eps: float = ANGLE_EPS,
) -> FloatArray | float:
    """Paper's direction-based trust score ``ρ_θ = f_θ(θ_n/θ_a)``, Eq. (rho_theta).

    ``θ_n = angle(n̂_j, ŝ)``, ``θ_a = angle(a_j, ŝ)``. ``θ_a < θ_n`` (j turned towards the direction
    ``ŝ`` that raises h, giving up nominal motion for safety) gives a higher score.

    Parameters
    ----------
    n_hat : array_like, shape (m, k) or (k,)
        Nominal direction of motion of j (need not be unit).
    a_j : array_like, shape (m, k) or (k,)
        Actual motion of j, Eq. (actual_motion).
    s_hat : array_like, shape (m, k) or (k,)
        Half-space normal ``ŝ = A/‖A‖`` (``A`` itself is fine: angles are scale-free).
    f_theta : callable, optional
        Monotone increasing Lipschitz map ℝ⁺ → [0, 1] with ``f_θ(0) = 0``; default ``tanh(2x)``.
    eps : float
        Regulariser [rad]: the ratio is ``(θ_n + ε)/(θ_a + ε)``, which is 1 when both angles are
        0, ``θ_n/ε`` (huge, saturating f_θ to its limit) when only θ_a = 0, and differs from
        ``θ_n/θ_a`` by a relative ``O(ε/θ_a)`` otherwise (continuous, never NaN or inf).

    Returns
    -------
    rho_theta : ndarray, shape (m,), or float
        In [0, 1) for the default f_θ. A zero vector counts as orthogonal (angle π/2).
    """
    sh, ns, fs = _unit(np.asarray(s_hat, dtype=float))
    return _ret(_direction(n_hat, np.asarray(a_j, dtype=float), sh, ns, fs, f_theta, eps))


def _direction(
    n_hat: ArrayLike,
    a_j: FloatArray,
    sh: FloatArray,
    ns: FloatArray,
    fs: bool,
    f_theta: ScoreFn | None,
    eps: float,
) -> FloatArray:
    n_hat = np.asarray(n_hat, dtype=float)
    if n_hat.shape == a_j.shape:  # one batched pass over both vectors
        vh, nv, fv = _unit(np.stack((n_hat, a_j)))
        theta_n, theta_a = _angle(vh, nv, fv, sh, ns, fs)
    else:
        nh, nn, fn = _unit(n_hat)
        ah, na, fa = _unit(a_j)
        theta_n = _angle(nh, nn, fn, sh, ns, fs)
        theta_a = _angle(ah, na, fa, sh, ns, fs)
    ratio = (theta_n + eps) / (theta_a + eps)
    if f_theta is not None:
        return np.asarray(f_theta(ratio), dtype=float)
    return np.tanh(2.0 * ratio)


def projected_direction_score(
    a_j: ArrayLike,
    a_nominal: ArrayLike,
    s_hat_a: ArrayLike,
    k: float | ArrayLike = 1.0,
    return_delta: bool = False,
) -> Any:
    """Road form of the direction score (docs/design.md §2, replacing Eq. (rho_theta) for vehicles).

    ``δ = ŝ_a·(a_j − a_j^n)`` with ``ŝ_a = (∂h/∂v_j)/‖∂h/∂v_j‖`` and ``ρ_θ = ½(1 + tanh(k δ))``.
    ``δ > 0``: j gives up its nominal acceleration for i's safety (ρ_θ > ½); a car following its
    nominal gets exactly ½.

    Parameters
    ----------
    a_j : array_like, shape (m, k) or (k,)
        j's estimated acceleration [m/s²].
    a_nominal : array_like, shape (m, k) or (k,)
        j's nominal acceleration a_j^n (what an indifferent driver would do) [m/s²].
    s_hat_a : array_like, shape (m, k) or (k,)
        ``∂h/∂v_j`` (normalised here; a zero vector gives δ = 0, ρ_θ = ½: no information).
    k : float or array_like, > 0
        Gain [s²/m].
    return_delta : bool
        Also return δ.

    Returns
    -------
    rho_theta : ndarray, shape (m,), or float
        In [0, 1].
    delta : ndarray, shape (m,), or float
        Only if ``return_delta``: the signed deviation δ [m/s²].
    """
    _check_positive("direction gain k", k)
    s, _, _ = _unit(np.asarray(s_hat_a, dtype=float))
    with np.errstate(over="ignore", invalid="ignore"):
        delta = _dot(s, np.asarray(a_j, dtype=float)) - _dot(s, np.asarray(a_nominal, dtype=float))
        if np.isnan(delta).any():  # inf - inf, only for |a| near the float maximum
            delta = np.where(np.isnan(delta), 0.0, delta)
        rho_theta = 0.5 * (1.0 + np.tanh(np.multiply(k, delta)))
    if return_delta:
        return _ret(rho_theta), _ret(delta)
    return _ret(rho_theta)


# -- Eq. (trust) ----------------------------------------------------------------------------------
def trust_metric(
    rho_d: ArrayLike,
    rho_theta: ArrayLike,
    rho_d_bar: float | ArrayLike,
    smooth: bool = True,
    sharpness: float = 20.0,
) -> FloatArray | float:
    """Final trust score, Eq. (trust), optionally sigmoid-blended (Remark after Algorithm 1).

    Hard form::

        ρ = (ρ_d − ρ̄_d) ρ_θ         if ρ_d ≥ ρ̄_d
        ρ = (ρ_d − ρ̄_d)(1 − ρ_θ)    if ρ_d < ρ̄_d

    Smooth form (Lipschitz, so α̇ = f_α(ρ) keeps Theorem 1's assumptions): the branches are blended
    with ``σ = σ(sharpness·(ρ_d − ρ̄_d))``, ``ρ = (ρ_d − ρ̄_d)(σ ρ_θ + (1 − σ)(1 − ρ_θ))``. It equals
    the hard form at ρ_d = ρ̄_d and differs from it by at most ``|ρ_d − ρ̄_d| σ(−sharpness·|ρ_d −
    ρ̄_d|)`` (< 4e-3 for |ρ_d − ρ̄_d| > 0.3 at sharpness 20).

    Parameters
    ----------
    rho_d : array_like, shape (m,) or scalar
        Distance score, Eq. (rho_d).
    rho_theta : array_like, shape (m,) or scalar
        Direction score, Eq. (rho_theta) or docs/design.md §2; clipped to [0, 1].
    rho_d_bar : float or array_like
        Desired minimum robustness ρ̄_d, must lie in (0, 1) (else :class:`ConfigError`).
    smooth : bool
        Sigmoid blend (default) or the paper's hard switch.
    sharpness : float, > 0
        Slope of the sigmoid [1/unit of ρ_d].

    Returns
    -------
    rho : ndarray, shape (m,), or float
        Trust in [−1, 1] (clipped): 1 = cooperative, −1 = adversarial.
    """
    _check_rho_d_bar(rho_d_bar)
    e = np.subtract(rho_d, rho_d_bar, dtype=float)
    rt = np.minimum(np.maximum(np.asarray(rho_theta, dtype=float), 0.0), 1.0)
    with np.errstate(over="ignore", invalid="ignore"):
        if smooth:
            _check_positive("sharpness", sharpness)
            sigma = 0.5 * (1.0 + np.tanh((0.5 * sharpness) * e))  # logistic σ, overflow-free
            weight = (1.0 - rt) + sigma * (2.0 * rt - 1.0)  # σ ρ_θ + (1 − σ)(1 − ρ_θ) ∈ [0, 1]
        else:
            weight = np.where(e >= 0.0, rt, 1.0 - rt)
        rho = e * weight  # |weight| ≤ 1: no overflow
    return _ret(np.minimum(np.maximum(rho, -1.0), 1.0))


# -- configuration ------------------------------------------------------
@dataclass(frozen=True)
class TrustConfig(ConfigBase):
    """Parameters of the trust metric (Eqs. rho_d, rho_theta, trust; docs/design.md §1.4–1.6, §2)."""

    beta: float = param(1.0, gt=0.0, doc="scale β of ρ_d = tanh(β d) [1/unit of d]")
    rho_d_bar: float = param(
        0.5, doc="desired minimum robustness ρ̄_d in (0, 1) of Eq. (trust) (paper prints 1.0)"
    )
    smooth: bool = param(True, doc="sigmoid blend of the two branches of Eq. (trust)")
    sharpness: float = param(20.0, gt=0.0, doc="slope of that sigmoid [1/unit of ρ_d]")
    normalize_margin: bool = param(True, doc="d = (A a_j - b)/||A|| (else A a_j - b)")
    direction: str = param(
        "angle",
        choices=("angle", "projection"),
        doc="ρ_θ: paper's angle ratio (Eq. rho_theta) or road projection form (docs/design.md §2)",
    )
    direction_gain: float = param(
        1.0, gt=0.0, doc="k in ρ_θ = (1 + tanh(k δ))/2 of the projection form [s²/m]"
    )

    def validate(self) -> None:
        _check_rho_d_bar(self.rho_d_bar, where="TrustConfig.rho_d_bar")


# -- the paper's metric in one fused pass (PaperTrust's hot path) ---------------------------------
#: Clamp of :func:`paper_trust_scores` for a non-finite margin: NaN -> 0, ±inf -> ±D_CLAMP.
D_CLAMP = 1e6


def paper_trust_scores(
    A: FloatArray,
    a_j: FloatArray,
    b: FloatArray,
    n_hat: FloatArray | None,
    config: TrustConfig,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(d, ρ_d, ρ_θ, ρ)`` of the paper's angle form for m neighbours, in one fused pass.

    The same numbers as the chain of the reference functions up to rounding (the dot products
    of unit vectors are summed by ``np.vecdot``, in another order than einsum, and the smooth
    blend is written as ``½ + tanh(sharpness e/2)(ρ_θ − ½)``)::

        d = distance_margin(A, a_j, b, config.normalize_margin)       # Eq. (rho_d), docs/design.md §1.4
        d = nan_to_num(d, nan=0, posinf=D_CLAMP, neginf=-D_CLAMP)
        rho_d = distance_score(d, config.beta)                         # Eq. (rho_d)
        rho_theta = direction_score(n_hat, a_j, A)                     # Eq. (rho_theta)
        rho = trust_metric(rho_d, rho_theta, config.rho_d_bar, config.smooth, config.sharpness)

    with the default score maps, but with about a third of the numpy calls: the three vectors
    ``A``, ``n̂_j``, ``a_j`` are normalised together, and both angles θ_n, θ_a come from one
    stacked ``2 atan2(‖û − ŝ‖, ‖û + ŝ‖)``. Inputs with a squared norm outside
    ``(1e-300, 1e300)`` (zero vectors, overflow), where the reference functions rescale and
    treat zero vectors as orthogonal, go through those functions.

    Parameters
    ----------
    A : ndarray, shape (m, k)
        ``∂h_ij/∂x_j``, the half-space normal.
    a_j : ndarray, shape (m, k)
        Worst-case motion of j, Eq. (actual_motion).
    b : ndarray, shape (m,)
        Allowed-half-space offset (Eq. allowed_halfspace).
    n_hat : ndarray, shape (m, k), or None
        Nominal direction of j; None assumes the paper's worst case ``x_j^r = x_i``: n̂_j along
        ``−∂h/∂p_j`` (the first two components of ``−A``, zero elsewhere).
    config : TrustConfig
        Validated parameters (``direction`` is ignored: this is the angle form).

    Returns
    -------
    d, rho_d, rho_theta, rho : ndarray, shape (m,)
    """
    m, k = A.shape
    Z = np.empty((3, m, k))  # A, n̂_j, a_j
    Z[0] = A
    if n_hat is None:  # -A on the position components, 0 elsewhere (-0.0 is as good as 0.0)
        np.multiply(A, _worst_case_mask(k), out=Z[1])
    else:
        Z[1] = n_hat
    Z[2] = a_j
    n2 = _dot(Z, Z)  # (3, m); einsum: no overflow warning for huge vectors
    if not (n2.size and _N2_LO < n2.min() and n2.max() < _N2_HI):
        if n_hat is None:  # exact zeros (0 * inf would be NaN)
            Z[1] = 0.0
            np.negative(A[:, :2], out=Z[1, :, :2])
        return _paper_trust_reference(A, a_j, b, Z[1], config)
    N = np.sqrt(n2)
    U = Z / N[..., None]  # unit vectors ŝ, n̂/‖n̂‖, a_j/‖a_j‖
    s_hat = U[0]
    proj = _vdot(s_hat, Z[2])
    b = np.asarray(b, dtype=float)
    d = proj - b / N[0] if config.normalize_margin else N[0] * proj - b
    DS = U[1:] + _SIGNS * s_hat  # û − ŝ and û + ŝ for û = n̂, a_j: (2, 2, m, k)
    q = np.sqrt(_vdot(DS, DS))
    # θ = 2 atan2(‖û − ŝ‖, ‖û + ŝ‖) (_angle_units); the rows hold 2(θ_n + ε) and θ_a + ε
    # (scalings by powers of 2 are exact), so their quotient is exactly 2 (θ_n + ε)/(θ_a + ε)
    theta = np.arctan2(q[0], q[1])
    theta *= _ANGLE_SCALE
    theta += _ANGLE_SHIFT
    # one tanh for ρ_d = tanh(β d) (row 0) and ρ_θ = tanh(2 θ_n/θ_a) (row 1, in (0, 1]:
    # trust_metric's clip changes nothing)
    np.divide(theta[0], theta[1], out=theta[1])
    beta = config.beta
    with np.errstate(over="ignore"):  # an overflow is the clamped branch's case, not a warning
        dd = float(d.dot(d))
    if math.isfinite(dd) and dd * beta * beta < _N2_HI:  # β d cannot overflow
        np.multiply(beta, d, out=theta[0])
    else:
        d = np.nan_to_num(d, nan=0.0, posinf=D_CLAMP, neginf=-D_CLAMP)
        with np.errstate(over="ignore"):
            np.multiply(beta, d, out=theta[0])
    rho_d, rho_theta = np.tanh(theta, out=theta)
    e = rho_d - config.rho_d_bar
    if config.smooth:  # σ ρ_θ + (1 − σ)(1 − ρ_θ) with σ = (1 + t)/2 is ½ + t (ρ_θ − ½)
        weight = np.tanh((0.5 * config.sharpness) * e)
        weight *= rho_theta - 0.5
        weight += 0.5
    else:
        weight = np.where(e >= 0.0, rho_theta, 1.0 - rho_theta)
    rho = e * weight  # 0 ≤ weight ≤ 1 and e ≤ 1 − ρ̄_d < 1: only the lower clip can act
    return d, rho_d, rho_theta, np.maximum(rho, -1.0, out=rho)


_MASKS: dict[int, np.ndarray] = {}
#: Batched dot product over the last axis for the fused pass (``np.vecdot`` on numpy >= 2).
_vdot = getattr(np, "vecdot", _dot)
_SIGNS = np.array([-1.0, 1.0]).reshape(2, 1, 1, 1)
_ANGLE_SCALE = np.array([[4.0], [2.0]])
_ANGLE_SHIFT = np.array([[2.0 * ANGLE_EPS], [ANGLE_EPS]])


def _worst_case_mask(k: int) -> np.ndarray:
    """``(-1, -1, 0, ..., 0)`` of length k: n̂_j = mask * ∂h/∂x_j for an unknown target."""
    mask = _MASKS.get(k)
    if mask is None:
        mask = np.zeros(k)
        mask[:2] = -1.0
        mask.flags.writeable = False
        _MASKS[k] = mask
    return mask


def _distance_scores(
    A: FloatArray, a_j: FloatArray, b: ArrayLike, config: TrustConfig
) -> tuple[FloatArray, FloatArray]:
    """``(d, ρ_d)`` by the reference functions, a non-finite ``d`` clamped (:data:`D_CLAMP`)."""
    d = np.asarray(distance_margin(A, a_j, b, config.normalize_margin), dtype=float)
    d = np.nan_to_num(d, nan=0.0, posinf=D_CLAMP, neginf=-D_CLAMP)
    return d, np.asarray(distance_score(d, config.beta), dtype=float)


def _trust(
    rho_d: FloatArray, rho_theta: ArrayLike, config: TrustConfig
) -> tuple[FloatArray, FloatArray]:
    rho_theta = np.asarray(rho_theta, dtype=float)
    rho = trust_metric(rho_d, rho_theta, config.rho_d_bar, config.smooth, config.sharpness)
    return rho_theta, np.asarray(rho, dtype=float)


def _paper_trust_reference(
    A: FloatArray, a_j: FloatArray, b: ArrayLike, n_hat: FloatArray, config: TrustConfig
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """:func:`paper_trust_scores` by the reference functions (its docstring's chain)."""
    d, rho_d = _distance_scores(A, a_j, b, config)
    rho_theta, rho = _trust(rho_d, direction_score(n_hat, a_j, A), config)
    return d, rho_d, rho_theta, rho


def trust_scores(
    A: FloatArray,
    a_j: FloatArray,
    b: FloatArray,
    config: TrustConfig,
    *,
    n_hat: FloatArray | None = None,
    accel: FloatArray | None = None,
    accel_nominal: FloatArray | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
    """``(d, ρ_d, ρ_θ, ρ)`` of m neighbours: Algorithm 1, lines 5–6 (Eqs. rho_d, rho_theta, trust).

    The angle form (``config.direction == "angle"``, or the projection form without ``accel``)
    is :func:`paper_trust_scores`; the projection form (docs/design.md §2) takes ρ_θ from
    :func:`projected_direction_score` of j's acceleration against its nominal one (zero when
    ``accel_nominal`` is None) along ``∂h/∂v_j`` (columns 2:4 of ``A`` for a 4-dimensional
    ``x_j``, else columns 0:2), with d and ρ_d as in the angle form.

    Parameters
    ----------
    A : ndarray, shape (m, k)
        ``∂h_ij/∂x_j``.
    a_j : ndarray, shape (m, k)
        Worst-case motion of j, Eq. (actual_motion).
    b : ndarray, shape (m,)
        Allowed-half-space offset (Eq. allowed_halfspace).
    config : TrustConfig
    n_hat : ndarray, shape (m, k), optional
        Nominal direction of j (None: the paper's worst case, see :func:`paper_trust_scores`).
    accel, accel_nominal : ndarray, shape (m, 2), optional
        j's estimated and nominal acceleration [m/s²] (projection form).

    Returns
    -------
    d, rho_d, rho_theta, rho : ndarray, shape (m,)
    """
    if config.direction != "projection" or accel is None:
        return paper_trust_scores(A, a_j, b, n_hat, config)
    d, rho_d = _distance_scores(A, a_j, b, config)
    nominal = accel_nominal if accel_nominal is not None else np.zeros_like(accel)
    s_a = A[:, 2:4] if A.shape[1] >= 4 else A[:, :2]
    rho_theta = projected_direction_score(accel, nominal, s_a, config.direction_gain)
    rho_theta, rho = _trust(rho_d, rho_theta, config)
    return d, rho_d, rho_theta, rho
