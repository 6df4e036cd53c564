"""Contract test every dynamics model passes (dm_env-style), plus model-specific checks."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.dynamics import (
    DoubleIntegrator,
    KinematicBicycle,
    KinematicUnicycle,
    SingleIntegrator,
    omega_from_steering,
    steering_from_omega,
)
from trustcbf_highway.errors import ConfigError

MODELS = [SingleIntegrator(), DoubleIntegrator(), KinematicUnicycle(), KinematicBicycle()]


def _state(model, rng):
    x = rng.normal(size=model.state_dim)
    if isinstance(model, KinematicBicycle):
        x[3] = abs(x[3]) * 10
    return x


@pytest.mark.parametrize("model", MODELS, ids=lambda m: type(m).__name__)
class TestDynamicsContract:
    def test_shapes_and_bounds(self, model):
        x = _state(model, np.random.default_rng(0))
        assert model.f(x).shape == (model.state_dim,)
        assert model.g(x).shape == (model.state_dim, model.input_dim)
        assert model.u_min.shape == model.u_max.shape == (model.input_dim,)
        assert np.all(model.u_min <= model.u_max) and np.all(np.isfinite(model.u_min))
        assert model.position(x).shape == (2,)
        assert model.position_jacobian(x).shape == (2, model.state_dim)
        assert model.velocity_jacobian(x).shape == (2, model.state_dim)

    def test_jacobians_match_finite_differences(self, model):
        rng = np.random.default_rng(1)
        x = _state(model, rng)
        eps = 1e-6
        for fn, jac in (
            (model.position, model.position_jacobian),
            (model.velocity, model.velocity_jacobian),
        ):
            num = np.column_stack(
                [(fn(x + eps * e) - fn(x - eps * e)) / (2 * eps) for e in np.eye(model.state_dim)]
            )
            np.testing.assert_allclose(jac(x), num, atol=1e-6)

    def test_position_rate_is_consistent_with_xdot(self, model):
        """d/dt position = J_p ẋ; for relative degree 1 the input must act on it."""
        rng = np.random.default_rng(2)
        x = _state(model, rng)
        u = rng.uniform(model.u_min, model.u_max)
        dt = 1e-6
        p_rate = (model.position(x + dt * model.xdot(x, u)) - model.position(x)) / dt
        np.testing.assert_allclose(p_rate, model.position_jacobian(x) @ model.xdot(x, u), atol=1e-4)
        if model.relative_degree == 1:
            assert np.linalg.matrix_rank(model.position_jacobian(x) @ model.g(x)) == 2
        else:
            assert np.allclose(model.position_jacobian(x) @ model.g(x), 0)
            assert np.linalg.matrix_rank(model.velocity_jacobian(x) @ model.g(x)) >= 1

    def test_step_is_deterministic_and_clips(self, model):
        x = _state(model, np.random.default_rng(3))
        big = np.full(model.input_dim, 1e6)
        a = model.step(x, big, 0.1)
        b = model.step(x, model.u_max, 0.1)
        np.testing.assert_array_equal(a, b)

    def test_fallback_within_bounds(self, model):
        x = _state(model, np.random.default_rng(4))
        u = model.safe_fallback(x)
        assert np.all(u >= model.u_min - 1e-12) and np.all(u <= model.u_max + 1e-12)


def test_bicycle_fallback_is_max_braking():
    assert KinematicBicycle(a_min=-6).safe_fallback(np.array([0, 0, 0, 20.0]))[0] == -6


def test_bad_bounds_raise():
    with pytest.raises(ConfigError, match="u_min <= u_max"):
        KinematicBicycle(a_min=3.0, a_max=-1.0)
    with pytest.raises(ConfigError, match="lookahead must be > 0"):
        KinematicUnicycle(lookahead=0.0)


@given(st.floats(-0.3, 0.3), st.floats(1.0, 40.0))
def test_steering_map_round_trip(omega, speed):
    delta = steering_from_omega(omega, speed)
    if abs(omega * 5.0 / (2 * speed)) < 0.99:
        assert omega_from_steering(delta, speed) == pytest.approx(omega, abs=1e-9)
    assert np.isfinite(delta)


def test_steering_at_zero_speed_is_finite():
    assert np.isfinite(steering_from_omega(0.3, 0.0))
