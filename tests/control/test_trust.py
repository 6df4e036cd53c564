"""Tests of the trust metric (Eqs. actual_motion, rho_d, rho_theta, trust; docs/design.md §1.4-6, §2)."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp
from trust_oracle import TrustResult, actual_motion, paper_trust

from trustcbf_highway.control import cbf
from trustcbf_highway.control.trust import (
    TrustConfig,
    angle_between,
    direction_score,
    distance_margin,
    distance_score,
    paper_trust_scores,
    projected_direction_score,
    trust_metric,
    trust_scores,
    unit_vector,
)
from trustcbf_highway.errors import ConfigError

# -- hand-computed values ---------------------------------------------------------------------


def test_actual_motion_and_margin_hand_values():
    A, y_hat, b_j = np.array([1.0, 0.0]), np.array([2.0, 0.0]), 0.5
    a_j = actual_motion(A, y_hat, b_j)
    np.testing.assert_allclose(a_j, [1.5, 0.0])
    assert distance_margin(A, a_j, 1.0) == pytest.approx(0.5)
    # normalisation: A = (2, 0) gives A·a_j - b = 2, /||A|| = 1
    assert distance_margin([2.0, 0.0], a_j, 1.0) == pytest.approx(1.0)
    assert distance_margin([2.0, 0.0], a_j, 1.0, normalize=False) == pytest.approx(2.0)
    assert distance_score(0.5) == pytest.approx(math.tanh(0.5))
    assert distance_score(0.5, beta=2.0) == pytest.approx(math.tanh(1.0))
    assert distance_score(0.5, f_d=lambda d: d / (1 + d)) == pytest.approx(1 / 3)


def test_margin_sign_convention_and_vectorised():
    A = np.array([[1.0, 0.0], [0.0, 3.0], [3.0, 4.0]])
    a_j = np.array([[0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    b = np.array([1.0, 0.0, 2.0])
    d = distance_margin(A, a_j, b)
    np.testing.assert_allclose(d, [-1.0, 1.0, (7.0 - 2.0) / 5.0])
    np.testing.assert_allclose(distance_margin(A, a_j, b, normalize=False), [-1.0, 3.0, 5.0])
    assert d.shape == (3,)


def test_zero_normal_margin_is_minus_b():
    d = distance_margin(np.zeros((3, 2)), np.ones((3, 2)), [1.0, -2.0, 0.0])
    np.testing.assert_array_equal(d, [-1.0, 2.0, 0.0])
    d = distance_margin(np.zeros(2), [5.0, 5.0], 1.0, normalize=False)
    assert d == -1.0
    np.testing.assert_array_equal(actual_motion(np.zeros(2), [2.0, 1.0], 3.0), [2.0, 1.0])


def test_angle_between_values():
    assert angle_between([1.0, 0.0], [0.0, 2.0]) == pytest.approx(math.pi / 2)
    assert angle_between([1.0, 0.0], [-3.0, 0.0]) == pytest.approx(math.pi)
    assert angle_between([1.0, 1.0], [5.0, 0.0]) == pytest.approx(math.pi / 4)
    assert angle_between([1.0, 0.0], [1.0, 1e-9]) == pytest.approx(1e-9, rel=1e-6)
    assert angle_between([0.0, 0.0], [1.0, 0.0]) == pytest.approx(math.pi / 2)
    assert angle_between([0.0, 0.0], [0.0, 0.0]) == pytest.approx(math.pi / 2)
    # tiny and huge vectors do not under/overflow
    assert angle_between([1e-300, 1e-300], [1e300, 0.0]) == pytest.approx(math.pi / 4)
    th = angle_between(np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([1.0, 0.0]))
    np.testing.assert_allclose(th, [0.0, math.pi / 2], atol=1e-15)


def test_direction_score_hand_values():
    s = np.array([1.0, 0.0])
    # θ_n = π/4, θ_a = π/2: ratio 1/2
    assert direction_score([1.0, 1.0], [0.0, 1.0], s) == pytest.approx(math.tanh(1.0))
    # θ_n = π/2, θ_a = π/4: ratio 2
    assert direction_score([0.0, 1.0], [1.0, 1.0], s) == pytest.approx(math.tanh(4.0))
    # following the nominal exactly: ratio 1
    assert direction_score([1.0, 2.0], [2.0, 4.0], s) == pytest.approx(math.tanh(2.0))
    custom = direction_score([1.0, 1.0], [0.0, 1.0], s, f_theta=lambda x: x / (1 + x))
    assert custom == pytest.approx(1 / 3)


def test_direction_score_theta_a_zero():
    s = np.array([1.0, 0.0])
    # both angles 0: ratio 1
    assert direction_score([1.0, 0.0], [3.0, 0.0], s) == pytest.approx(math.tanh(2.0))
    # θ_a = 0, θ_n > 0: saturates
    assert direction_score([1.0, 1.0], [3.0, 0.0], s) == pytest.approx(1.0)
    # zero vectors count as orthogonal
    assert direction_score([0.0, 0.0], [0.0, 0.0], s) == pytest.approx(math.tanh(2.0))
    assert np.isfinite(direction_score([0.0, 0.0], [0.0, 0.0], [0.0, 0.0]))


def test_trust_hand_branches():
    # ρ_d ≥ ρ̄_d: (ρ_d - ρ̄_d) ρ_θ ; ρ_d < ρ̄_d: (ρ_d - ρ̄_d)(1 - ρ_θ)
    rho = trust_metric([0.9, 0.1, 0.5], [0.8, 0.8, 0.3], 0.5, smooth=False)
    np.testing.assert_allclose(rho, [0.4 * 0.8, -0.4 * 0.2, 0.0])
    assert trust_metric(0.9, 0.8, 0.5, smooth=False) == pytest.approx(0.32)
    assert trust_metric(-1.0, 0.0, 0.5, smooth=False) == -1.0  # clipped from -1.5


def test_rho_d_bar_out_of_range_raises():
    with pytest.raises(ConfigError, match=r"rho_d_bar.*\(0, 1\).*rho <= 0 always"):
        trust_metric(0.5, 0.5, 1.0)
    with pytest.raises(ConfigError, match="rho_d_bar"):
        trust_metric(0.5, 0.5, 0.0)
    with pytest.raises(ConfigError, match=r"TrustConfig\.rho_d_bar.*paper prints"):
        TrustConfig(rho_d_bar=1.0)
    with pytest.raises(ConfigError, match="direction"):
        TrustConfig(direction="angel")
    with pytest.raises(ConfigError, match="beta"):
        distance_score(1.0, beta=0.0)


def test_smooth_matches_hard_away_from_switch_and_is_continuous():
    rho_d = np.linspace(-1.0, 1.0, 2001)
    for rt in (0.0, 0.2, 0.5, 0.96, 1.0):
        hard = trust_metric(rho_d, rt, 0.5, smooth=False)
        soft = trust_metric(rho_d, rt, 0.5, smooth=True)
        far = np.abs(rho_d - 0.5) > 0.3
        np.testing.assert_allclose(soft[far], hard[far], atol=1e-2)
        # continuity (Lipschitz): neighbouring samples 1e-3 apart differ by O(1e-3)
        assert np.max(np.abs(np.diff(soft))) < 1e-2
        at = trust_metric(0.5, rt, 0.5, smooth=True)
        assert at == pytest.approx(0.0, abs=1e-15)


# -- docs/design.md §2 worked example ---------------------------------------------------------------------


def _merge_example():
    """j 15 m behind and 4 m beside the ego, both at 25 m/s, ego closing laterally at 1 m/s.

    HOCBF ``h = ḣ0 + κ h0`` with the ellipse ``h0 = (Δx/10)² + (Δy/3)² − 1``, Δ = p_j − p_i,
    κ = 1. j is a double integrator with state (p_j, v_j), motion (v_j, a_j), nominal a_j^n = 0.
    """
    dx, dy, dvx, dvy = -15.0, -4.0, 0.0, 1.0
    Dx, Dy, kappa = 10.0, 3.0, 1.0
    dh_dv = np.array([2 * dx / Dx**2, 2 * dy / Dy**2])
    dh_dp = np.array([2 * dvx / Dx**2, 2 * dvy / Dy**2]) + kappa * dh_dv
    return np.concatenate([dh_dp, dh_dv]), dh_dv


def test_design_worked_example_angle_vs_projection():
    A, dh_dv = _merge_example()
    n_hat = np.array([25.0, 0.0, 0.0, 0.0])
    motions = np.array([[25.0, 0.0, -2.0, 0.0], [25.0, 0.0, 2.0, 0.0]])  # brake, accelerate
    rho_angle = direction_score(n_hat, motions, A)
    np.testing.assert_allclose(rho_angle, [0.966, 0.963], atol=2e-3)
    assert abs(rho_angle[0] - rho_angle[1]) < 0.01  # angle form barely moves
    rho_proj, delta = projected_direction_score(
        motions[:, 2:], np.zeros(2), dh_dv, k=1.0, return_delta=True
    )
    np.testing.assert_allclose(delta, [0.64, -0.64], atol=5e-3)
    np.testing.assert_allclose(rho_proj, 0.5 * (1 + np.tanh(delta)))
    assert rho_proj[0] > 0.75 and rho_proj[1] < 0.25  # projection separates them
    assert projected_direction_score([1.0, 2.0], [1.0, 2.0], dh_dv) == pytest.approx(0.5)
    assert projected_direction_score([3.0, 0.0], [0.0, 0.0], [0.0, 0.0]) == pytest.approx(0.5)


# -- paper_trust pipeline ---------------------------------------------------------------------------


def test_paper_trust_hand_values():
    cfg = TrustConfig(rho_d_bar=0.4, smooth=False)
    r = paper_trust([1.0, 0.0], [2.0, 0.0], 0.5, 1.0, [1.0, 0.0], cfg)
    assert isinstance(r, TrustResult)
    np.testing.assert_allclose(r.a_j, [1.5, 0.0])
    assert r.d == pytest.approx(0.5)
    assert r.rho_d == pytest.approx(math.tanh(0.5))
    assert r.rho_theta == pytest.approx(math.tanh(2.0))  # both angles 0
    assert r.rho == pytest.approx((math.tanh(0.5) - 0.4) * math.tanh(2.0))


def test_paper_trust_vectorised_matches_single():
    rng = np.random.default_rng(0)
    m, k = 5, 4
    A, y, n = rng.normal(size=(m, k)), rng.normal(size=(m, k)), rng.normal(size=(m, k))
    bj, b = rng.uniform(0, 1, m), rng.normal(size=m)
    A[2] = 0.0
    cfg = TrustConfig()
    r = paper_trust(A, y, bj, b, n, cfg)
    assert r.a_j.shape == (m, k) and r.rho.shape == (m,)
    for i in range(m):
        ri = paper_trust(A[i], y[i], bj[i], b[i], n[i], cfg)
        for f in ("a_j", "d", "rho_d", "rho_theta", "rho"):
            np.testing.assert_allclose(getattr(r, f)[i], getattr(ri, f), rtol=1e-12, atol=1e-15)
    assert r.d[2] == pytest.approx(-b[2])


def test_paper_trust_scores_with_a_margin_that_overflows_warn_nothing_and_clamp():
    """d·d overflowing (|b| ~ 1e200, e.g. from a diverging estimate) takes the clamped branch
    silently: finite scores, ρ_d = −1 (the standard run's log showed the dot's RuntimeWarning)."""
    import warnings

    A = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    a_j = np.array([[1.0, 0.0, 0.0, 0.0], [0.0, 1.0, 0.0, 0.0]])
    b = np.array([1e200, 0.5])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        d, rho_d, rho_theta, rho = paper_trust_scores(A, a_j, b, None, TrustConfig())
    assert np.isfinite(rho).all() and np.isfinite(rho_theta).all()
    assert rho_d[0] == pytest.approx(-1.0)
    ref = paper_trust_scores(A[1:], a_j[1:], b[1:], None, TrustConfig())
    assert rho[1] == pytest.approx(ref[3][0], rel=1e-12)


def test_paper_trust_projection_mode():
    A, dh_dv = _merge_example()
    cfg = TrustConfig(direction="projection", direction_gain=2.0)
    y = np.array([25.0, 0.0, -2.0, 0.0])
    with pytest.raises(ConfigError, match="accel_nominal"):
        paper_trust(A, y, 0.1, 0.0, None, cfg, accel=[-2.0, 0.0])
    r = paper_trust(
        A, y, 0.1, 0.0, None, cfg, accel=[-2.0, 0.0], accel_nominal=[0.0, 0.0], s_hat_a=dh_dv
    )
    assert r.rho_theta == pytest.approx(0.5 * (1 + math.tanh(2.0 * 0.6395572883)))
    with pytest.raises(ConfigError, match="n_hat"):
        paper_trust(A, y, 0.1, 0.0, None, TrustConfig())


# -- the package's one implementation against the oracle chain ----------------------------------
@given(st.data(), st.integers(1, 6), st.sampled_from([2, 4]))
def test_actual_motion_of_the_controller_equals_the_oracle(data, m, k):
    A = data.draw(vecs(m, k, st.floats(-1e3, 1e3)))
    y = data.draw(vecs(m, k, st.floats(-1e3, 1e3)))
    bj = data.draw(hnp.arrays(np.float64, m, elements=st.floats(0, 10)))
    want = actual_motion(A, y, bj)
    got = cbf.actual_motion(A, y, bj)
    small = np.linalg.norm(A, axis=1) <= cbf._EPS  # the controller's ε: no direction, a_j = ŷ_j
    np.testing.assert_allclose(got[~small], want[~small], rtol=1e-12, atol=1e-9)
    np.testing.assert_array_equal(got[small], y[small])


@given(st.data(), st.integers(1, 6))
def test_trust_scores_equal_the_oracle_chain(data, m):
    proj = data.draw(st.booleans())
    cfg = TrustConfig(
        direction="projection" if proj else "angle",
        rho_d_bar=data.draw(rho_bar),
        smooth=data.draw(st.booleans()),
        direction_gain=data.draw(st.floats(0.1, 5.0)),
    )
    A = data.draw(vecs(m, 4, st.floats(0.1, 10.0)))
    y = data.draw(vecs(m, 4, st.floats(-30.0, 30.0)))
    # no subnormal radii: a_j ≈ 0 there, whose direction the two actual-motion forms round apart
    radius = st.one_of(st.just(0.0), st.floats(1e-6, 2.0))
    bj = data.draw(hnp.arrays(np.float64, m, elements=radius))
    b = data.draw(hnp.arrays(np.float64, m, elements=st.floats(-5, 5)))
    n_hat = data.draw(vecs(m, 4, st.floats(0.1, 10.0)))
    accel = data.draw(vecs(m, 2, st.floats(-5, 5)))
    nominal = data.draw(vecs(m, 2, st.floats(-5, 5)))
    a_j = cbf.actual_motion(A, y, bj)
    got = trust_scores(A, a_j, b, cfg, n_hat=n_hat, accel=accel, accel_nominal=nominal)
    want = paper_trust(A, y, bj, b, n_hat, cfg, accel=accel, accel_nominal=nominal,
                       s_hat_a=A[:, 2:4])  # fmt: skip
    for g, w, name in zip(got, (want.d, want.rho_d, want.rho_theta, want.rho), "d ρd ρθ ρ".split()):
        np.testing.assert_allclose(g, w, rtol=1e-9, atol=1e-9, err_msg=name)


def test_trust_config_roundtrip():
    cfg = TrustConfig.from_dict({"beta": 2, "rho_d_bar": 0.7, "direction": "projection"})
    assert cfg.beta == 2.0 and TrustConfig.from_dict(cfg.to_dict()) == cfg


# -- properties -------------------------------------------------------------------------------------

finite = st.floats(-1e9, 1e9, allow_nan=False, allow_infinity=False)
any_finite = st.floats(allow_nan=False, allow_infinity=False)
unit_interval = st.floats(0.0, 1.0)
rho_bar = st.floats(0.01, 0.99)


def vecs(m: int, k: int, elements=finite):
    return hnp.arrays(np.float64, (m, k), elements=elements)


@given(st.data(), st.integers(1, 6), st.integers(1, 4))
def test_pipeline_never_nan(data, m, k):
    zero_or = st.one_of(st.just(0.0), finite)
    A = data.draw(vecs(m, k, zero_or))
    y = data.draw(vecs(m, k, zero_or))
    n = data.draw(vecs(m, k, zero_or))
    bj = data.draw(hnp.arrays(np.float64, m, elements=st.floats(0, 1e6)))
    b = data.draw(hnp.arrays(np.float64, m, elements=finite))
    cfg = TrustConfig(
        rho_d_bar=data.draw(rho_bar),
        smooth=data.draw(st.booleans()),
        normalize_margin=data.draw(st.booleans()),
    )
    r = paper_trust(A, y, bj, b, n, cfg)
    for f in ("a_j", "d", "rho_d", "rho_theta", "rho"):
        assert not np.any(np.isnan(getattr(r, f))), f
    assert np.all((r.rho >= -1.0) & (r.rho <= 1.0))
    assert np.all((r.rho_theta >= 0.0) & (r.rho_theta <= 1.0))


@given(vecs(3, 3, any_finite), vecs(3, 3, any_finite))
def test_angle_never_nan_full_float_range(u, v):
    th = angle_between(u, v)
    assert np.all((th >= 0.0) & (th <= math.pi))
    uh, _ = unit_vector(u)
    assert not np.any(np.isnan(uh))
    assert not np.any(np.isnan(direction_score(u, v, u)))
    assert not np.any(np.isnan(projected_direction_score(u, v, u)))


@given(any_finite, any_finite, any_finite, st.booleans())
def test_trust_metric_in_range_any_finite(rho_d, rho_theta, s, smooth):
    rho = trust_metric(rho_d, rho_theta, 0.5, smooth=smooth, sharpness=abs(s) + 1e-3)
    assert -1.0 <= rho <= 1.0


@given(finite, finite, unit_interval, rho_bar)
def test_hard_trust_monotone_in_rho_d(x1, x2, rho_theta, rbar):
    lo, hi = sorted((math.tanh(x1), math.tanh(x2)))
    assert trust_metric(lo, rho_theta, rbar, smooth=False) <= trust_metric(
        hi, rho_theta, rbar, smooth=False
    )


@given(st.floats(-1, 1), unit_interval, rho_bar, st.floats(1.0, 100.0))
def test_smooth_trust_continuous_and_close_to_hard(rho_d, rho_theta, rbar, sharpness):
    h = 1e-7
    a = trust_metric(rho_d, rho_theta, rbar, sharpness=sharpness)
    b = trust_metric(rho_d + h, rho_theta, rbar, sharpness=sharpness)
    # Lipschitz: |dρ/dρ_d| ≤ 1 + sharpness·|e|/4 ≤ 1 + sharpness/2
    assert abs(b - a) <= (1.0 + sharpness / 2) * h * 1.01 + 1e-15
    hard = trust_metric(rho_d, rho_theta, rbar, smooth=False)
    e = abs(rho_d - rbar)
    assert abs(a - hard) <= e / (1.0 + math.exp(sharpness * e)) + 1e-12
    # smooth form is monotone up to a bump ≤ 0.28/sharpness
    c = trust_metric(min(rho_d + 0.1, 1.0), rho_theta, rbar, sharpness=sharpness)
    assert c >= a - 0.28 / sharpness - 1e-12


# -- the fused pass of PaperTrust = the reference chain -------------------------------------------
def _reference_scores(A, a_j, b, n_hat, cfg):
    """Eqs. (rho_d), (rho_theta), (trust) by the public functions, as PaperTrust used to."""
    d = np.nan_to_num(
        np.asarray(distance_margin(A, a_j, b, cfg.normalize_margin), float),
        nan=0.0,
        posinf=1e6,
        neginf=-1e6,
    )
    rho_d = np.asarray(distance_score(d, cfg.beta), float)
    rho_theta = np.asarray(direction_score(n_hat, a_j, A), float)
    rho = np.asarray(trust_metric(rho_d, rho_theta, cfg.rho_d_bar, cfg.smooth, cfg.sharpness))
    return d, rho_d, rho_theta, rho


@given(st.data(), st.integers(1, 8), st.sampled_from([2, 4]))
def test_fused_paper_trust_equals_reference_functions(data, m, k):
    special = st.sampled_from([0.0, 1e-160, -1e-160, 1e155, 1.0, -1.0])
    elements = st.one_of(special, finite)
    A = data.draw(vecs(m, k, elements))
    a_j = data.draw(vecs(m, k, elements))
    if data.draw(st.booleans()):  # θ_a = 0: a_j parallel to A in some rows
        rows = data.draw(hnp.arrays(bool, m))
        a_j[rows] = A[rows] * data.draw(st.floats(1e-3, 1e3))
    b = data.draw(hnp.arrays(np.float64, m, elements=st.one_of(finite, st.just(np.inf))))
    given_n = data.draw(st.booleans())
    n_hat = data.draw(vecs(m, k, elements)) if given_n else None
    cfg = TrustConfig(
        beta=data.draw(st.floats(0.01, 100.0)),
        rho_d_bar=data.draw(rho_bar),
        smooth=data.draw(st.booleans()),
        sharpness=data.draw(st.floats(1.0, 100.0)),
        normalize_margin=data.draw(st.booleans()),
    )
    worst_case = np.zeros_like(A)
    worst_case[:, :2] = -A[:, :2]  # unknown target: j heads for i (paper)
    want = _reference_scores(A, a_j, b, worst_case if n_hat is None else n_hat, cfg)
    got = paper_trust_scores(A, a_j, b, n_hat, cfg)
    for g in got:
        assert g.shape == (m,)
    # d = ŝ·a_j − b/‖A‖ (or ‖A‖ ŝ·a_j − b) up to rounding of its terms (dot products summed
    # in another order)
    with np.errstate(all="ignore"):
        norm_A = np.linalg.norm(A, axis=1)
        if cfg.normalize_margin:
            terms = np.abs(a_j).sum(axis=1) + np.abs(b) / norm_A
        else:
            terms = norm_A * np.abs(a_j).sum(axis=1) + np.abs(b)
    d_tol = 1e-14 * (1.0 + np.where(np.isfinite(terms), terms, 0.0))
    assert np.all(np.abs(got[0] - want[0]) <= d_tol), "d"
    assert np.all(np.abs(got[1] - want[1]) <= cfg.beta * d_tol + 1e-15), "rho_d"
    np.testing.assert_allclose(got[2], want[2], rtol=0, atol=1e-12, err_msg="rho_theta")
    rho_tol = cfg.beta * d_tol * (1.0 + cfg.sharpness) + 1e-12
    assert np.all(np.abs(got[3] - want[3]) <= rho_tol), "rho"


def test_fused_paper_trust_edge_cases_by_hand():
    cfg = TrustConfig(rho_d_bar=0.5, smooth=False)
    A = np.array([[1.0, 0.0], [0.0, 0.0], [2.0, 0.0]])
    a_j = np.array([[1.5, 0.0], [1.0, 1.0], [0.0, 0.0]])  # θ_a = 0; A = 0; a_j = 0
    b = np.array([1.0, 2.0, 1.0])
    d, rho_d, rho_theta, rho = paper_trust_scores(A, a_j, b, np.array([[1.0, 0.0]] * 3), cfg)
    np.testing.assert_allclose(d, [0.5, -2.0, -0.5])  # A = 0: d = -b
    # θ_n = θ_a = 0: ratio 1; A = 0 or a_j = 0: orthogonal (π/2), ratio (π/2 + ε)/(π/2 + ε) or
    # (0 + ε)/(π/2 + ε)
    eps = 1e-9
    np.testing.assert_allclose(
        rho_theta, np.tanh(2.0 * np.array([1.0, 1.0, eps / (np.pi / 2 + eps)])), rtol=1e-12
    )
    np.testing.assert_allclose(rho_d, np.tanh(d))
    np.testing.assert_allclose(
        rho, (rho_d - 0.5) * np.where(rho_d >= 0.5, rho_theta, 1 - rho_theta)
    )
