"""Barrier functions h_ij with gradients w.r.t. both agents (paper §III, Eq. (cbf_condition)).

Pairwise barriers are written for **m neighbours at once** (arrays with a leading axis m), on the
position and velocity that every :class:`~trustcbf_highway.control.dynamics.Dynamics` exposes, so
one implementation serves the unicycle, the bicycle and the integrators.

Position barriers are quadratic forms of the relative position ``r = p_i - p_j``:

    h0(r) = rᵀ M r - c,   ∂h0/∂p_i = 2 M r = -∂h0/∂p_j,

``DiscBarrier``: M = I, c = R² (collision discs of combined radius R).
``EllipseBarrier``: M = R(φ) diag(1/a², 1/b²) R(φ)ᵀ, c = 1 — an ellipse with semi-axes a (along
the road or the other car's heading φ) and b (across): long along the lane, narrow across, so
side-by-side driving in adjacent lanes is safe (docs/design.md §2). φ can differ per neighbour; it is a
parameter of the barrier (its derivative w.r.t. the other car's heading is neglected).

For an ego of relative degree 2 (bicycle, double integrator) and a double-integrator neighbour
``y_j = (p_j, v_j)`` the high-order barrier (docs/design.md §2)

    h = ḣ0 + κ h0 = 2 (M r)·(v_i - v_j) + κ h0

is used, and the trust-tuned α_ij acts on ``ḣ ≥ -α h``. Its gradients:

    ∂h/∂p_i = 2 M (v_i - v_j) + 2 κ M r,   ∂h/∂v_i = 2 M r,   and the negatives for p_j, v_j.

Static barriers (no trust, fixed α): :class:`HalfPlaneBarrier` (road edges, nᵀp ≥ c) and
:class:`StoppingDistanceBarrier` (end of a merge lane: the ego can still stop before it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from trustcbf_highway.control.dynamics import Dynamics
from trustcbf_highway.errors import ConfigError

__all__ = [
    "BarrierEval",
    "StaticEval",
    "QuadraticBarrier",
    "DiscBarrier",
    "EllipseBarrier",
    "pairwise_barrier",
    "HalfPlaneBarrier",
    "StoppingDistanceBarrier",
    "Kinematics",
    "kinematics",
]


@dataclass(frozen=True)
class BarrierEval:
    """Barrier values and gradients for m neighbours.

    Attributes
    ----------
    h : (m,) ndarray
        Barrier value used in the CBF condition (h0 for first order, ḣ0 + κ h0 for high order).
    h0 : (m,) ndarray
        The underlying position barrier (h0 ≥ 0 ⇔ no overlap of the safety shapes).
    dh_dxi : (m, n_i) ndarray
        ∂h/∂x_i w.r.t. the ego state.
    dh_dyj : (m, n_j) ndarray
        ∂h/∂y_j w.r.t. each neighbour's state (positions, or positions and velocities).
    """

    h: np.ndarray
    h0: np.ndarray
    dh_dxi: np.ndarray
    dh_dyj: np.ndarray


@dataclass(frozen=True)
class StaticEval:
    """Values and gradients of k static barriers: ``h (k,)``, ``dh_dxi (k, n_i)``."""

    h: np.ndarray
    dh_dxi: np.ndarray


class QuadraticBarrier:
    """h0(r) = rᵀ M r - c for relative positions r; M (2,2) or (m,2,2), c scalar or (m,)."""

    def matrices(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        """Return ``M (m,2,2)`` and ``c (m,)``."""
        raise NotImplementedError

    def compact(self, m: int) -> tuple[np.ndarray, float | np.ndarray]:
        """``M`` and ``c`` as :meth:`matrices`, but ``M (2, 2)`` and ``c`` a float when all m
        neighbours share them (no (m, 2, 2) tensor to build); the default is :meth:`matrices`."""
        return self.matrices(m)

    def h0(self, r: np.ndarray) -> np.ndarray:
        M, c = self.matrices(len(r))
        return np.einsum("mi,mij,mj->m", r, M, r) - c


@dataclass(frozen=True)
class DiscBarrier(QuadraticBarrier):
    """h0 = |p_i - p_j|² - R²; R [m] the sum of both agents' radii (plus margin)."""

    radius: float

    def __post_init__(self) -> None:
        if not self.radius > 0:
            raise ConfigError(f"DiscBarrier.radius must be > 0 m, got {self.radius}")

    def matrices(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        return np.broadcast_to(np.eye(2), (m, 2, 2)), np.full(m, self.radius**2)

    def compact(self, m: int) -> tuple[np.ndarray, float]:
        return np.eye(2), self.radius**2


def rotated_ellipse_matrices(
    heading: float | np.ndarray, semi_long: float | np.ndarray, semi_lat: float | np.ndarray, m: int
) -> tuple[np.ndarray, np.ndarray]:
    """``(M, c)`` of the ellipse ``rᵀ M r − 1`` with semi-axes a, b [m] (scalars or (m,)) whose
    long axis points along φ [rad]: M = R(φ) diag(1/a², 1/b²) R(φ)ᵀ, shape (m, 2, 2); c = 1."""
    phi = np.asarray(heading, dtype=float)
    if phi.shape != (m,):  # one heading for all: a filled array (np.broadcast_to costs ~20 µs)
        phi = np.full(m, phi) if phi.ndim == 0 else np.broadcast_to(phi, (m,))
    c, s = np.cos(phi), np.sin(phi)
    ia = 1.0 / np.asarray(semi_long, dtype=float) ** 2
    ib = 1.0 / np.asarray(semi_lat, dtype=float) ** 2
    M = np.empty((m, 2, 2))
    M[:, 0, 0] = ia * c * c + ib * s * s
    M[:, 1, 1] = ia * s * s + ib * c * c
    M[:, 0, 1] = M[:, 1, 0] = (ia - ib) * c * s
    return M, np.ones(m)


class EllipseBarrier(QuadraticBarrier):
    """h0 = (r_∥/a)² + (r_⊥/b)² - 1 in the frame rotated by φ (road or other car heading).

    Parameters
    ----------
    semi_long, semi_lat : float
        a, b [m]: e.g. a = length + margin, b = width + margin.
    heading : float or (m,) ndarray
        φ [rad], the direction of the long axis.
    """

    def __init__(self, semi_long: float, semi_lat: float, heading: float | np.ndarray = 0.0):
        if not (semi_long > 0 and semi_lat > 0):
            raise ConfigError(
                f"EllipseBarrier semi-axes must be > 0 m, got ({semi_long}, {semi_lat})"
            )
        self.semi_long = float(semi_long)
        self.semi_lat = float(semi_lat)
        self.heading = np.asarray(heading, dtype=float)

    def matrices(self, m: int) -> tuple[np.ndarray, np.ndarray]:
        return rotated_ellipse_matrices(self.heading, self.semi_long, self.semi_lat, m)

    def compact(self, m: int) -> tuple[np.ndarray, float | np.ndarray]:
        if self.heading.ndim:  # one heading per neighbour
            return self.matrices(m)
        key = (self.semi_long, self.semi_lat, float(self.heading))  # attributes may be reassigned
        cached = self.__dict__.get("_compact")
        if cached is not None and cached[0] == key:
            return cached[1], 1.0
        c, s = float(np.cos(self.heading)), float(np.sin(self.heading))
        ia, ib = 1.0 / self.semi_long**2, 1.0 / self.semi_lat**2
        m01 = (ia - ib) * c * s  # the same expressions as in matrices()
        M = np.array([[ia * c * c + ib * s * s, m01], [m01, ia * s * s + ib * c * c]])
        M.flags.writeable = False  # shared by every call with this heading
        self._compact = (key, M)
        return M, 1.0


def pairwise_barrier(
    shape: QuadraticBarrier,
    dynamics: Dynamics,
    x_i: np.ndarray,
    y_j: np.ndarray,
    *,
    order: int | None = None,
    kappa: float = 1.0,
) -> BarrierEval:
    """Evaluate h_ij and its gradients for one ego and m neighbours.

    Parameters
    ----------
    shape : QuadraticBarrier
        The position barrier h0.
    dynamics : Dynamics
        The ego's model (gives position, velocity and their Jacobians).
    x_i : (n_i,) ndarray
        Ego state.
    y_j : (m, 2) or (m, 4) ndarray
        Neighbour states: positions (single integrators) or positions and velocities.
    order : {1, 2}, optional
        1: h = h0 on the ego's barrier point. 2: high-order h = ḣ0 + κ h0 (needs velocities in
        ``y_j``). Default: the ego's relative degree.
    kappa : float
        κ [1/s] of the high-order form.

    Returns
    -------
    BarrierEval
    """
    y_j = np.asarray(y_j, dtype=float)
    if y_j.ndim != 2:
        y_j = np.atleast_2d(y_j)
    m, n_j = y_j.shape
    order = dynamics.relative_degree if order is None else order
    if order not in (1, 2):
        raise ConfigError(f"barrier order must be 1 or 2, got {order}")
    if order == 2:
        if n_j < 4:
            raise ConfigError(
                "a high-order (order=2) barrier needs neighbour velocities: y_j (m, 4)"
            )
        if not kappa > 0:
            raise ConfigError(f"high-order barrier kappa must be > 0 1/s, got {kappa}")
    p_i = dynamics.position(x_i)
    J_p = dynamics.position_jacobian(x_i)
    M, c = shape.compact(m)
    if order == 2 and M.ndim == 2 and n_j == 4:
        return _high_order_shared(M, c, kappa, dynamics, x_i, p_i, J_p, y_j)
    # M is (2, 2) (shared) or (m, 2, 2); M[..., k] is its column k. Products are written out
    # for 2-D vectors, in the order einsum would sum them (the values are identical).
    M0, M1 = M[..., 0], M[..., 1]
    r = p_i - y_j[:, :2]  # r = p_i - p_j
    Mr = r[:, 0:1] * M0 + r[:, 1:2] * M1
    h0 = r[:, 0] * Mr[:, 0] + r[:, 1] * Mr[:, 1] - c  # h0 = rᵀ M r - c
    g0 = 2.0 * Mr  # ∂h0/∂p_i = 2 M r
    if order == 1:
        return BarrierEval(h=h0, h0=h0, dh_dxi=g0 @ J_p, dh_dyj=_pad(-g0, n_j))
    v_i = dynamics.velocity(x_i)
    J_v = dynamics.velocity_jacobian(x_i)
    v_rel = v_i - y_j[:, 2:4]
    h0_dot = g0[:, 0] * v_rel[:, 0] + g0[:, 1] * v_rel[:, 1]  # ḣ0 = 2 (M r)·(v_i - v_j)
    h = h0_dot + kappa * h0  # h = ḣ0 + κ h0
    d_dp = 2.0 * (v_rel[:, 0:1] * M0 + v_rel[:, 1:2] * M1) + kappa * g0  # ∂h/∂p_i
    dh_dxi = d_dp @ J_p + g0 @ J_v
    dh_dyj = np.concatenate((d_dp, g0), axis=1)
    np.negative(dh_dyj, out=dh_dyj)  # ∂h/∂p_j = -∂h/∂p_i, ∂h/∂v_j = -∂h/∂v_i
    return BarrierEval(h=h, h0=h0, dh_dxi=dh_dxi, dh_dyj=_pad(dh_dyj, n_j))


_vecdot = getattr(np, "vecdot", lambda a, b: np.einsum("...k,...k->...", a, b))
_GRAD_CACHE: dict[tuple[bytes, float], np.ndarray] = {}


def _gradient_matrix(M: np.ndarray, kappa: float) -> np.ndarray:
    """Q (4, 4) with ``[r, v_rel] @ Q = ∂h/∂y_j = -[2 M v_rel + 2 κ M r, 2 M r]`` (cached)."""
    key = (M.tobytes(), kappa)
    Q = _GRAD_CACHE.get(key)
    if Q is None:
        Q = np.zeros((4, 4))
        Q[:2, :2] = -2.0 * kappa * M.T  # r -> ∂h/∂p_j
        Q[2:, :2] = -2.0 * M.T  # v_rel -> ∂h/∂p_j
        Q[:2, 2:] = -2.0 * M.T  # r -> ∂h/∂v_j
        Q.flags.writeable = False
        if len(_GRAD_CACHE) < 256:
            _GRAD_CACHE[key] = Q
    return Q


def _high_order_shared(
    M: np.ndarray,
    c: float | np.ndarray,
    kappa: float,
    dynamics: Dynamics,
    x_i: np.ndarray,
    p_i: np.ndarray,
    J_p: np.ndarray,
    y_j: np.ndarray,
) -> BarrierEval:
    """:func:`pairwise_barrier` for order 2 with one M for all neighbours, in a few products.

    With ``D = [r, v_rel]`` (m, 4): ``∂h/∂y_j = D Q`` (:func:`_gradient_matrix`), whose last two
    columns are ``-2 M r``, so ``h0 = rᵀ M r - c = -½ r·(∂h/∂v_j) - c`` and
    ``ḣ0 = 2 (M r)·v_rel = -v_rel·(∂h/∂v_j)``; ``∂h/∂x_i = -(D Q) [J_p; J_v]``. The same values
    as the explicit form up to rounding (a few ulps).
    """
    x4 = np.concatenate((p_i, dynamics.velocity(x_i)))
    D = x4 - y_j  # [r, v_rel] = [p_i - p_j, v_i - v_j]
    dh_dyj = D @ _gradient_matrix(M, float(kappa))
    g_v = dh_dyj[:, 2:]  # ∂h/∂v_j = -2 M r
    rg, vg = _vecdot(D.reshape(-1, 2, 2), g_v[:, None, :]).T  # r·∂h/∂v_j, v_rel·∂h/∂v_j
    h0 = -0.5 * rg - c  # h0 = rᵀ M r - c
    h = kappa * h0
    h -= vg  # h = ḣ0 + κ h0
    J = np.concatenate((J_p, dynamics.velocity_jacobian(x_i)))  # (4, n_i)
    dh_dxi = dh_dyj @ J
    np.negative(dh_dxi, out=dh_dxi)  # ∂h/∂p_i = -∂h/∂p_j, ∂h/∂v_i = -∂h/∂v_j
    return BarrierEval(h=h, h0=h0, dh_dxi=dh_dxi, dh_dyj=dh_dyj)


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` (m, k) with zero columns appended up to n (components the barrier ignores)."""
    if a.shape[1] == n:
        return a
    return np.hstack((a, np.zeros((a.shape[0], n - a.shape[1]))))


class Kinematics(NamedTuple):
    """The ego's position p, ∂p/∂x, velocity v and ∂v/∂x at one state (v, ∂v/∂x None for
    relative degree 1): what every static barrier reads, computed once for all of them."""

    p: np.ndarray
    dp: np.ndarray
    v: np.ndarray | None
    dv: np.ndarray | None


def kinematics(dynamics: Dynamics, x_i: np.ndarray) -> Kinematics:
    """:class:`Kinematics` of ``dynamics`` at ``x_i`` (the velocity only for relative degree 2)."""
    p, dp = dynamics.position(x_i), dynamics.position_jacobian(x_i)
    if dynamics.relative_degree == 1:
        return Kinematics(p, dp, None, None)
    return Kinematics(p, dp, dynamics.velocity(x_i), dynamics.velocity_jacobian(x_i))


def _unit(barrier: object, field: str, what: str) -> np.ndarray:
    """The barrier's direction ``field`` normalised, computed once per barrier object."""
    cached = barrier.__dict__.get("_unit")
    if cached is None:
        n = np.asarray(getattr(barrier, field), dtype=float)
        norm = np.linalg.norm(n)
        if norm == 0:
            raise ConfigError(f"{what} must be non-zero")
        cached = n / norm
        object.__setattr__(barrier, "_unit", cached)  # frozen: a cache, not a field
    return cached


@dataclass(frozen=True)
class HalfPlaneBarrier:
    """Static half-plane ``h0 = nᵀ p - c ≥ 0`` (a road edge), first or high order.

    Parameters
    ----------
    normal : (2,) array-like
        Direction into the safe side (normalised internally).
    offset : float
        c [m].
    kappa : float
        κ [1/s] used when the ego has relative degree 2: h = nᵀ v + κ h0.
    """

    normal: tuple[float, float]
    offset: float
    kappa: float = 1.0

    def evaluate(
        self, dynamics: Dynamics, x_i: np.ndarray, kin: Kinematics | None = None
    ) -> StaticEval:
        """h and ∂h/∂x_i at ``x_i``; ``kin``: the state's :func:`kinematics`, if already known."""
        n = _unit(self, "normal", "HalfPlaneBarrier.normal")
        kin = kin or kinematics(dynamics, x_i)
        h0 = float(n @ kin.p - self.offset)
        grad = n @ kin.dp
        if kin.v is None:
            return StaticEval(h=np.array([h0]), dh_dxi=grad[None, :])
        h = float(n @ kin.v) + self.kappa * h0
        dh = n @ kin.dv + self.kappa * grad
        return StaticEval(h=np.array([h]), dh_dxi=dh[None, :])


@dataclass(frozen=True)
class StoppingDistanceBarrier:
    """End of a lane: ``h = (s_end - margin - s) - max(v_s, 0)² / (2 b_max) ≥ 0`` (docs/design.md §7).

    s = eᵀ p and v_s = eᵀ v along the lane direction e. The ego can always stop before the lane
    end when h ≥ 0; the barrier has relative degree 1 in the acceleration. It is only meaningful
    for models with a velocity state (bicycle, double integrator).
    """

    direction: tuple[float, float]
    s_end: float
    b_max: float = 5.0
    margin: float = 2.0

    def evaluate(
        self, dynamics: Dynamics, x_i: np.ndarray, kin: Kinematics | None = None
    ) -> StaticEval:
        """h and ∂h/∂x_i at ``x_i``; ``kin``: the state's :func:`kinematics`, if already known."""
        if dynamics.relative_degree != 2:
            raise ConfigError("StoppingDistanceBarrier needs a model with a velocity state")
        if not self.b_max > 0:
            raise ConfigError(f"StoppingDistanceBarrier.b_max must be > 0, got {self.b_max}")
        e = np.asarray(self.direction, dtype=float)
        e = e / np.linalg.norm(e)
        kin = kin or kinematics(dynamics, x_i)
        s = float(e @ kin.p)
        v_s = float(e @ kin.v)
        v_pos = max(v_s, 0.0)
        h = (self.s_end - self.margin - s) - v_pos**2 / (2.0 * self.b_max)
        dh = -(e @ kin.dp) - (v_pos / self.b_max) * (e @ kin.dv)
        return StaticEval(h=np.array([h]), dh_dxi=dh[None, :])
