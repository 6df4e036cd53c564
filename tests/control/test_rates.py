"""Tests of the α dynamics (Eq. alpha_dot) and Theorem 2's bound (Eq. alpha_cond)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from trustcbf_highway.control.rates import (
    RateConfig,
    alpha_rate,
    theorem2_lower_bound,
    update_alpha,
)
from trustcbf_highway.errors import ConfigError


def test_alpha_rate_linear_and_tanh():
    cfg = RateConfig(k_alpha=2.0)
    np.testing.assert_allclose(alpha_rate([-1.0, -0.5, 0.0, 0.5, 1.0], cfg), [-2, -1, 0, 1, 2])
    assert alpha_rate(3.0, cfg) == pytest.approx(2.0)  # ρ clipped to [-1, 1]
    cfg = RateConfig(k_alpha=2.0, f_alpha="tanh")
    assert alpha_rate(0.5, cfg) == pytest.approx(2.0 * math.tanh(0.5))
    assert alpha_rate(-0.5, cfg) == pytest.approx(-2.0 * math.tanh(0.5))


def test_asymmetric_gains():
    cfg = RateConfig(k_alpha=0.5, k_alpha_minus=4.0)
    np.testing.assert_allclose(alpha_rate([-0.5, 0.0, 0.5], cfg), [-2.0, 0.0, 0.25])
    assert cfg.gain_minus == 4.0 and RateConfig(k_alpha=3.0).gain_minus == 3.0


def test_update_alpha_hand_values():
    cfg = RateConfig(k_alpha=1.0, alpha_min=0.1, alpha_max=2.0)
    np.testing.assert_allclose(
        update_alpha([1.0, 1.0, 1.95, 0.12], [0.5, -0.5, 1.0, -1.0], 0.1, cfg),
        [1.05, 0.95, 2.0, 0.1],
    )
    assert update_alpha(1.0, 0.5, 0.0, cfg) == 1.0
    with pytest.raises(ConfigError, match="dt"):
        update_alpha(1.0, 0.5, -0.1, cfg)


def test_theorem2_bound_hand_values():
    # -(d + L_ḣ L_F B² + α L_h B)/h = -(1 + 2·3·4 + 0.5·5·2)/2 = -15
    assert theorem2_lower_bound(1.0, 2.0, 0.5, 2.0, 3.0, 2.0, 5.0) == pytest.approx(-15.0)
    lb = theorem2_lower_bound([1.0, 1.0, 1.0], [2.0, 0.0, -1.0], 0.5, 2.0, 3.0, 2.0, 5.0)
    assert lb[0] == pytest.approx(-15.0) and np.all(np.isneginf(lb[1:]))
    # infeasible margin d < 0 gives a positive bound
    assert theorem2_lower_bound(-10.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0) == pytest.approx(10.0)
    with pytest.raises(ConfigError, match="L_F"):
        theorem2_lower_bound(1.0, 1.0, 1.0, 1.0, -1.0, 1.0, 1.0)


def test_theorem2_applied_only_when_enabled():
    off = RateConfig(k_alpha=1.0)
    on = off.replace(theorem2=True)
    assert update_alpha(1.0, -1.0, 0.1, off, lower_bound=-0.5) == pytest.approx(0.9)
    assert update_alpha(1.0, -1.0, 0.1, on, lower_bound=-0.5) == pytest.approx(0.95)
    assert update_alpha(1.0, -1.0, 0.1, on) == pytest.approx(0.9)
    assert update_alpha(1.0, -1.0, 0.1, on, lower_bound=-np.inf) == pytest.approx(0.9)
    assert update_alpha(1.0, 0.5, 0.1, on, lower_bound=-0.5) == pytest.approx(1.05)


def test_rate_config_validation():
    with pytest.raises(ConfigError, match=r"alpha_max \(0\.01\).*alpha_min \(0\.05\)"):
        RateConfig(alpha_max=0.01)
    with pytest.raises(ConfigError, match="alpha_max"):
        RateConfig(alpha_min=1.0, alpha_max=1.0)
    with pytest.raises(ConfigError, match="f_alpha"):
        RateConfig(f_alpha="cubic")
    with pytest.raises(ConfigError, match="k_alpha_minus"):
        RateConfig(k_alpha_minus=-1.0)
    cfg = RateConfig.from_dict({"k_alpha_minus": 8, "theorem2": True})
    assert cfg.k_alpha_minus == 8.0 and RateConfig.from_dict(cfg.to_dict()) == cfg


finite = st.floats(-1e9, 1e9, allow_nan=False, allow_infinity=False)
any_finite = st.floats(allow_nan=False, allow_infinity=False)
nonneg = st.floats(0.0, 1e9)
configs = st.builds(
    RateConfig,
    k_alpha=st.floats(0.0, 50.0),
    k_alpha_minus=st.one_of(st.none(), st.floats(0.0, 50.0)),
    alpha_min=st.floats(0.01, 1.0),
    alpha_max=st.floats(1.5, 100.0),
    theorem2=st.booleans(),
    f_alpha=st.sampled_from(["linear", "tanh"]),
)


@given(
    configs,
    hnp.arrays(np.float64, 4, elements=any_finite),
    hnp.arrays(np.float64, 4, elements=any_finite),
    st.floats(0.0, 1e3),
    st.one_of(st.none(), hnp.arrays(np.float64, 4, elements=any_finite)),
)
def test_update_alpha_stays_in_bounds(cfg, alpha, rho, dt, lb):
    new = update_alpha(alpha, rho, dt, cfg, lower_bound=lb)
    assert not np.any(np.isnan(new))
    assert np.all((new >= cfg.alpha_min) & (new <= cfg.alpha_max))


@given(configs, st.floats(0.05, 100.0), finite, finite, st.floats(0.0, 1.0), finite)
def test_update_alpha_monotone_in_rho(cfg, alpha, r1, r2, dt, lb):
    lo, hi = sorted((r1, r2))
    assert alpha_rate(lo, cfg) <= alpha_rate(hi, cfg)
    assert update_alpha(alpha, lo, dt, cfg, lb) <= update_alpha(alpha, hi, dt, cfg, lb)


@given(configs, st.floats(-1, 1), st.floats(-1, 1))
def test_alpha_rate_lipschitz(cfg, r1, r2):
    k = max(cfg.k_alpha, cfg.gain_minus)
    assert abs(alpha_rate(r1, cfg) - alpha_rate(r2, cfg)) <= k * abs(r1 - r2) * (1 + 1e-9) + 1e-12


@given(any_finite, any_finite, nonneg, nonneg, any_finite.map(abs), any_finite.map(abs), nonneg)
def test_theorem2_bound_never_nan(d, h, alpha, L_hdot, L_F, B, L_h):
    lb = theorem2_lower_bound(d, h, alpha, L_hdot, L_F, B, L_h)
    assert not np.isnan(lb)
    if h <= 1e-9:
        assert lb == -np.inf
