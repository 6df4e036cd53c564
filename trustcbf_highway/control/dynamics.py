"""Control-affine dynamics abstractions ``ẋ = f(x) + g(x) u`` with input bounds (Eq. (dynamics)).

The CBF-QP of the paper (Eq. (CBF)) needs, for the controlled agent i, the drift ``f(x)``, the
input matrix ``g(x)`` and the input bounds, and — for a pairwise barrier on positions — the
position and velocity of the agent together with their Jacobians w.r.t. the state. Every model
here exposes exactly that (:class:`Dynamics`), so barriers (``control/barriers.py``) are written
once for all models.

Models
------
``SingleIntegrator``   x = (p_x, p_y),            u = (v_x, v_y)          — the paper's adversary.
``DoubleIntegrator``   x = (p_x, p_y, v_x, v_y),  u = (a_x, a_y)          — other vehicles as seen
                                                                           by the ego (docs/design.md §2).
``KinematicUnicycle``  x = (p_x, p_y, θ),         u = (v, ω)              — the paper's intact
                       agents. A look-ahead point ``q = p + ℓ(cos θ, sin θ)`` is used as the
                       agent's "position" so that ω appears in ḣ (docs/design.md §2; the paper's code
                       uses a σ term instead).
``KinematicBicycle``   x = (p_x, p_y, ψ, v),      u = (a, ω), ω = ψ̇       — highway-env vehicles.
                       Velocity-level relative degree 1 for ω, 2 for a: position barriers are
                       used in high-order form (``control/barriers.py``). ``steering_from_omega``
                       maps ω to highway-env's front-wheel angle: sin β = ωL/(2v),
                       δ = atan(2 tan β) (docs/design.md §2).

All states and inputs are 1-D float arrays; units are SI (m, s, rad).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.errors import ConfigError

__all__ = [
    "Dynamics",
    "SingleIntegrator",
    "DoubleIntegrator",
    "KinematicUnicycle",
    "KinematicBicycle",
    "steering_from_omega",
    "omega_from_steering",
]


def _bounds(lo: tuple[float, ...], hi: tuple[float, ...], name: str) -> None:
    if len(lo) != len(hi):
        raise ConfigError(f"{name}: u_min and u_max must have the same length")
    for k, (a, b) in enumerate(zip(lo, hi)):
        if not (np.isfinite(a) and np.isfinite(b)) or a > b:
            raise ConfigError(
                f"{name}: input bound {k} must be finite with u_min <= u_max, got [{a}, {b}]"
            )


class Dynamics(abc.ABC):
    """Interface of a control-affine model ``ẋ = f(x) + g(x) u``, ``u_min <= u <= u_max``.

    Attributes
    ----------
    state_dim, input_dim : int
    u_min, u_max : (input_dim,) ndarray
        Input bounds. They are required: the LP of Eq. (LP) is unbounded without them.
    """

    state_dim: int
    input_dim: int
    u_min: np.ndarray
    u_max: np.ndarray

    @abc.abstractmethod
    def f(self, x: np.ndarray) -> np.ndarray:
        """Drift, shape (state_dim,)."""

    @abc.abstractmethod
    def g(self, x: np.ndarray) -> np.ndarray:
        """Input matrix, shape (state_dim, input_dim)."""

    @abc.abstractmethod
    def position(self, x: np.ndarray) -> np.ndarray:
        """Point the barriers act on [m], shape (2,)."""

    @abc.abstractmethod
    def position_jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂position/∂x, shape (2, state_dim)."""

    def velocity(self, x: np.ndarray) -> np.ndarray:
        """d(position)/dt under the drift alone [m/s], shape (2,) (zero for velocity-input models)."""
        return self.position_jacobian(x) @ self.f(x)

    def velocity_jacobian(self, x: np.ndarray) -> np.ndarray:
        """∂velocity/∂x, shape (2, state_dim)."""
        return np.zeros((2, self.state_dim))

    @property
    def relative_degree(self) -> int:
        """Relative degree of a position barrier: 1 if ``u`` acts on the position rate, else 2."""
        return 1

    def xdot(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``f(x) + g(x) u``."""
        return self.f(x) + self.g(x) @ u

    def step(self, x: np.ndarray, u: np.ndarray, dt: float) -> np.ndarray:
        """One explicit-Euler step with ``u`` clipped to the bounds."""
        u = np.clip(u, self.u_min, self.u_max)
        return x + dt * self.xdot(x, u)

    def safe_fallback(self, x: np.ndarray) -> np.ndarray:
        """Input used when the CBF-QP and its slack relaxation both fail: stop (zero input)."""
        return np.clip(np.zeros(self.input_dim), self.u_min, self.u_max)

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(u, self.u_min, self.u_max)


@dataclass(frozen=True)
class SingleIntegrator(Dynamics):
    """ṗ = u, |u_k| ≤ v_max [m/s]."""

    v_max: float = 2.0

    state_dim = 2
    input_dim = 2

    def __post_init__(self) -> None:
        if not self.v_max > 0:
            raise ConfigError(f"SingleIntegrator.v_max must be > 0, got {self.v_max}")

    @property
    def u_min(self) -> np.ndarray:  # type: ignore[override]
        return -np.full(2, self.v_max)

    @property
    def u_max(self) -> np.ndarray:  # type: ignore[override]
        return np.full(2, self.v_max)

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(2)

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.eye(2)

    def position(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[:2], dtype=float)

    def position_jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.eye(2)


@dataclass(frozen=True)
class DoubleIntegrator(Dynamics):
    """ṗ = v, v̇ = u, |u_k| ≤ a_max [m/s²]."""

    a_max: float = 6.0

    state_dim = 4
    input_dim = 2

    def __post_init__(self) -> None:
        if not self.a_max > 0:
            raise ConfigError(f"DoubleIntegrator.a_max must be > 0, got {self.a_max}")

    @property
    def u_min(self) -> np.ndarray:  # type: ignore[override]
        return -np.full(2, self.a_max)

    @property
    def u_max(self) -> np.ndarray:  # type: ignore[override]
        return np.full(2, self.a_max)

    @property
    def relative_degree(self) -> int:
        return 2

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.array([x[2], x[3], 0.0, 0.0])

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.vstack([np.zeros((2, 2)), np.eye(2)])

    def position(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[:2], dtype=float)

    def position_jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.hstack([np.eye(2), np.zeros((2, 2))])

    def velocity(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[2:4], dtype=float)

    def velocity_jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.hstack([np.zeros((2, 2)), np.eye(2)])

    def safe_fallback(self, x: np.ndarray) -> np.ndarray:
        """Brake: maximal deceleration opposite to the velocity."""
        v = np.asarray(x[2:4], dtype=float)
        speed = float(np.hypot(*v))
        if speed < 1e-9:
            return np.zeros(2)
        return self.clip(-self.a_max * v / speed)


@dataclass(frozen=True)
class KinematicUnicycle(Dynamics):
    """ṗ = v (cos θ, sin θ), θ̇ = ω; barriers act on the look-ahead point p + ℓ(cos θ, sin θ).

    Parameters
    ----------
    lookahead : float
        ℓ [m] > 0. With ℓ = 0, ω would not appear in ḣ of a position barrier.
    v_min, v_max : float
        Speed bounds [m/s].
    omega_max : float
        Turn-rate bound [rad/s].
    """

    lookahead: float = 0.25
    v_min: float = -2.0
    v_max: float = 2.0
    omega_max: float = 3.0

    state_dim = 3
    input_dim = 2

    def __post_init__(self) -> None:
        if not self.lookahead > 0:
            raise ConfigError(f"KinematicUnicycle.lookahead must be > 0 m, got {self.lookahead}")
        _bounds((self.v_min, -self.omega_max), (self.v_max, self.omega_max), "KinematicUnicycle")

    @property
    def u_min(self) -> np.ndarray:  # type: ignore[override]
        return np.array([self.v_min, -self.omega_max])

    @property
    def u_max(self) -> np.ndarray:  # type: ignore[override]
        return np.array([self.v_max, self.omega_max])

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.zeros(3)

    def g(self, x: np.ndarray) -> np.ndarray:
        c, s = np.cos(x[2]), np.sin(x[2])
        return np.array([[c, 0.0], [s, 0.0], [0.0, 1.0]])

    def position(self, x: np.ndarray) -> np.ndarray:
        c, s = np.cos(x[2]), np.sin(x[2])
        return np.array([x[0] + self.lookahead * c, x[1] + self.lookahead * s])

    def position_jacobian(self, x: np.ndarray) -> np.ndarray:
        c, s = np.cos(x[2]), np.sin(x[2])
        return np.array([[1.0, 0.0, -self.lookahead * s], [0.0, 1.0, self.lookahead * c]])


@dataclass(frozen=True)
class KinematicBicycle(Dynamics):
    """highway-env's vehicle on the (a, ω) abstraction: ṗ = v (cos ψ, sin ψ), ψ̇ = ω, v̇ = a.

    highway-env integrates a kinematic bicycle with slip β = atan(tan δ / 2) and
    ψ̇ = v sin β / (L/2); its velocity points along ψ + β. The abstraction neglects β in the
    position rate (|β| ≤ 0.1 rad at the turn rates used here) and treats ω = ψ̇ as the input;
    :func:`steering_from_omega` converts ω back to δ exactly.

    Parameters
    ----------
    a_min, a_max : float
        Acceleration bounds [m/s²] (highway-env clips to ±ACC_MAX = 6 m/s²).
    omega_max : float
        Turn-rate bound [rad/s].
    length : float
        Vehicle length L [m] (highway-env: 5 m), used by the steering map.
    """

    a_min: float = -6.0
    a_max: float = 4.0
    omega_max: float = 0.3
    length: float = 5.0

    state_dim = 4
    input_dim = 2

    def __post_init__(self) -> None:
        _bounds((self.a_min, -self.omega_max), (self.a_max, self.omega_max), "KinematicBicycle")
        if not self.length > 0:
            raise ConfigError(f"KinematicBicycle.length must be > 0 m, got {self.length}")

    @property
    def u_min(self) -> np.ndarray:  # type: ignore[override]
        return np.array([self.a_min, -self.omega_max])

    @property
    def u_max(self) -> np.ndarray:  # type: ignore[override]
        return np.array([self.a_max, self.omega_max])

    @property
    def relative_degree(self) -> int:
        return 2

    def f(self, x: np.ndarray) -> np.ndarray:
        return np.array([x[3] * np.cos(x[2]), x[3] * np.sin(x[2]), 0.0, 0.0])

    def g(self, x: np.ndarray) -> np.ndarray:
        return np.array([[0.0, 0.0], [0.0, 0.0], [0.0, 1.0], [1.0, 0.0]])

    def position(self, x: np.ndarray) -> np.ndarray:
        return np.asarray(x[:2], dtype=float)

    def position_jacobian(self, x: np.ndarray) -> np.ndarray:
        return np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])

    def velocity(self, x: np.ndarray) -> np.ndarray:
        return np.array([x[3] * np.cos(x[2]), x[3] * np.sin(x[2])])

    def velocity_jacobian(self, x: np.ndarray) -> np.ndarray:
        c, s, v = np.cos(x[2]), np.sin(x[2]), x[3]
        return np.array([[0.0, 0.0, -v * s, c], [0.0, 0.0, v * c, s]])

    def safe_fallback(self, x: np.ndarray) -> np.ndarray:
        """Maximum braking, straight ahead (docs/design.md §2: "else brake at maximum")."""
        return np.array([self.a_min, 0.0])


def steering_from_omega(omega: float | np.ndarray, speed: float | np.ndarray, length: float = 5.0):
    """Front-wheel angle δ [rad] that yields turn rate ω at speed v (docs/design.md §2).

    highway-env: ψ̇ = v sin β / (L/2), β = atan(tan δ / 2), so sin β = ωL/(2v) and
    δ = atan(2 tan β). sin β is clipped to [-0.99, 0.99] (low speed); at v ≈ 0 the map returns 0.
    """
    speed = np.maximum(np.abs(speed), 1e-3)
    sin_beta = np.clip(omega * length / (2.0 * speed), -0.99, 0.99)
    beta = np.arcsin(sin_beta)
    return np.arctan(2.0 * np.tan(beta))


def omega_from_steering(delta: float | np.ndarray, speed: float | np.ndarray, length: float = 5.0):
    """Inverse of :func:`steering_from_omega`: ω = v sin(atan(tan δ / 2)) / (L/2)."""
    beta = np.arctan(0.5 * np.tan(delta))
    return speed * np.sin(beta) / (length / 2.0)
