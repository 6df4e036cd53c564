import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from tactical_oracle import OracleRoadTrust

from trustcbf_highway.control.estimators import TrustContext
from trustcbf_highway.control.road_trust import RoadTrust, RoadTrustConfig
from trustcbf_highway.errors import ConfigError


def _ctx(accel, nominal, ids=(0,), dt=0.1, A=None, extras=None):
    m = len(ids)
    A = np.tile([0.0, 0.0, 1.0, 0.0], (m, 1)) if A is None else A
    z = np.zeros((m, 4))
    return TrustContext(
        ids=np.asarray(ids), dt=dt, t=0.0, h=np.ones(m), A=A, b_half=np.zeros(m), a_j=z, y=z,
        y_hat=z, accel=np.asarray(accel, float).reshape(m, 2),
        accel_nominal=np.asarray(nominal, float).reshape(m, 2), extras=extras,
    )  # fmt: skip


def test_evidence_sign_and_leaky_accumulation_by_hand():
    est = RoadTrust(RoadTrustConfig(tau_s=1.0, evidence_scale=1.0, dead_zone_mps2=0.5))
    # ŝ_a = +x; j accelerates 2 m/s² more than the nominal in the direction that raises h
    out = est.evaluate(_ctx([2.0, 0.0], [0.0, 0.0]))
    e1 = (2.0 - 0.5) * 0.1
    assert out.rho[0] == pytest.approx(np.tanh(e1))
    out = est.evaluate(_ctx([2.0, 0.0], [0.0, 0.0]))
    assert out.rho[0] == pytest.approx(np.tanh(e1 * np.exp(-0.1) + e1))
    assert np.isnan(out.rho_d).all() and np.isnan(out.d).all()


def test_trust_is_lost_faster_than_gained_and_dead_zone():
    cfg = RoadTrustConfig(gain_positive=1.0, gain_negative=2.0, dead_zone_mps2=0.5)
    up = RoadTrust(cfg).evaluate(_ctx([1.5, 0.0], [0.0, 0.0])).rho[0]
    down = RoadTrust(cfg).evaluate(_ctx([-1.5, 0.0], [0.0, 0.0])).rho[0]
    assert down < 0 < up and abs(down) > abs(up)
    assert RoadTrust(cfg).evaluate(_ctx([0.4, 0.0], [0.0, 0.0])).rho[0] == 0.0


def test_banked_evidence_is_capped_so_an_attack_takes_trust_back_quickly():
    """With E_max, a long cooperative phase banks at most E_max: the same attack then drives ρ
    negative within a few steps, where the uncapped estimator still trusts the car."""
    capped = RoadTrust(RoadTrustConfig(max_evidence=0.5, tau_s=100.0, dead_zone_mps2=0.0))
    free = RoadTrust(RoadTrustConfig(tau_s=100.0, dead_zone_mps2=0.0))
    for _ in range(50):  # 5 s at +2 m/s² beyond the nominal: E would reach ≈ 10 m/s
        rho_c = capped.evaluate(_ctx([2.0, 0.0], [0.0, 0.0])).rho[0]
        rho_f = free.evaluate(_ctx([2.0, 0.0], [0.0, 0.0])).rho[0]
    assert rho_c == pytest.approx(np.tanh(0.5 / 0.5)) and rho_f > 0.999
    for _ in range(3):  # 0.3 s of a −4 m/s² attack (k₋ = 2): −2.4 m/s of evidence
        rho_c = capped.evaluate(_ctx([-4.0, 0.0], [0.0, 0.0])).rho[0]
        rho_f = free.evaluate(_ctx([-4.0, 0.0], [0.0, 0.0])).rho[0]
    assert rho_c < -0.9 and rho_f > 0.999
    with pytest.raises(ConfigError, match="max_evidence"):
        RoadTrustConfig(max_evidence=0.0)


def test_explicit_direction_and_lateral_evidence():
    est = RoadTrust()
    # direction −x given explicitly: accelerating along +x is then hostile
    out = est.evaluate(_ctx([2.0, 0.0], [0.0, 0.0], extras={"direction": np.array([[-1.0, 0.0]])}))
    assert out.rho[0] < 0
    est.reset()
    out = est.evaluate(_ctx([0.0, 0.0], [0.0, 0.0], extras={"lateral_mps2": np.array([-3.0])}))
    assert out.rho[0] < 0


def test_extra_radius_modes():
    untrusted = RoadTrust(RoadTrustConfig(radius_gain_mps2=2.0))
    distrusted = RoadTrust(RoadTrustConfig(radius_gain_mps2=2.0, radius_for="distrusted"))
    deviating = RoadTrust(RoadTrustConfig(radius_gain_mps2=2.0, radius_for="deviating"))
    ids = np.array([0, 1])
    for est in (untrusted, distrusted, deviating):
        est.evaluate(_ctx([[3.0, 0.0], [-3.0, 0.0]], np.zeros((2, 2)), ids=(0, 1)))
    r_u, r_d = untrusted.extra_radius(ids), distrusted.extra_radius(ids)
    rho = untrusted.trust_of(ids)
    assert rho[0] > 0.0 > rho[1]
    np.testing.assert_allclose(r_u, 2.0 * (1 - np.maximum(rho, 0)))
    np.testing.assert_allclose(r_d, 2.0 * np.maximum(-rho, 0))
    assert r_d[0] == 0.0 and r_d[1] > 0.0
    np.testing.assert_allclose(deviating.extra_radius(ids), 2.0 * np.abs(rho))  # both ways
    assert np.all(RoadTrust(RoadTrustConfig(radius_gain_mps2=0.0)).extra_radius(ids) == 0)
    with pytest.raises(ConfigError, match="radius_for must be one of 'untrusted', 'distrusted'"):
        RoadTrustConfig(radius_for="everyone")


def test_unknown_motion_gives_no_evidence():
    ctx = _ctx([1.0, 0.0], [0.0, 0.0])
    ctx = TrustContext(**{**ctx.__dict__, "accel_nominal": None})
    assert RoadTrust().evaluate(ctx).rho[0] == 0.0


@given(st.lists(st.floats(-20, 20), min_size=1, max_size=30))
def test_rho_bounded_and_never_nan(devs):
    est = RoadTrust()
    for d in devs:
        out = est.evaluate(_ctx([d, 0.0], [0.0, 0.0]))
        assert -1.0 <= out.rho[0] <= 1.0 and np.isfinite(out.rho[0])


def test_parallel_lane_cars_give_only_adversarial_evidence_beyond_the_margin():
    """A car in a lane that does not meet the ego's path cannot yield: opening the gap earns it
    no trust, pacing (or closing) beyond dead zone + margin counts against it; ``as-conflict``
    scores it like any other car."""
    par = {"parallel": np.array([True]), "pacing_mps2": np.array([0.0])}
    cfg = RoadTrustConfig(dead_zone_mps2=0.2, parallel_margin_mps2=0.3)
    assert RoadTrust(cfg).evaluate(_ctx([2.0, 0.0], [0.0, 0.0], extras=par)).rho[0] == 0.0
    old = RoadTrust(RoadTrustConfig(parallel_lanes="as-conflict"))
    assert old.evaluate(_ctx([2.0, 0.0], [0.0, 0.0], extras=par)).rho[0] > 0.0
    pacing = {"parallel": np.array([True]), "pacing_mps2": np.array([-2.0])}
    out = RoadTrust(cfg).evaluate(_ctx([2.0, 0.0], [0.0, 0.0], extras=pacing))
    # δ = min(2, 0, −2) + 0.3 = −1.7 → g = −2·(1.7 − 0.2) = −3 → E = −0.3
    assert out.rho[0] == pytest.approx(np.tanh(-0.3 / 0.5))
    closing = RoadTrust(cfg).evaluate(_ctx([-2.0, 0.0], [0.0, 0.0], extras=par)).rho[0]
    assert closing == pytest.approx(np.tanh(-0.3 / 0.5))
    weak = {"parallel": np.array([True]), "pacing_mps2": np.array([-0.4])}
    assert RoadTrust(cfg).evaluate(_ctx([0.0, 0.0], [0.0, 0.0], extras=weak)).rho[0] == 0.0
    # a car in a conflict lane keeps its cooperative evidence
    conflict = {"parallel": np.array([False]), "pacing_mps2": np.array([0.0])}
    assert RoadTrust(cfg).evaluate(_ctx([2.0, 0.0], [0.0, 0.0], extras=conflict)).rho[0] > 0.0
    with pytest.raises(ConfigError, match="parallel_lanes must be one of 'pacing', 'as-conflict'"):
        RoadTrustConfig(parallel_lanes="ignore")
    with pytest.raises(ConfigError, match="parallel_margin_mps2"):
        RoadTrustConfig(parallel_margin_mps2=-1.0)


def test_parallel_extras_of_the_wrong_length_are_refused():
    bad = {"parallel": np.array([True, False]), "pacing_mps2": np.array([0.0, 0.0])}
    with pytest.raises(ConfigError, match=r"one entry per neighbour \(1\); got \(2,\) and \(2,\)"):
        RoadTrust().evaluate(_ctx([0.0, 0.0], [0.0, 0.0], extras=bad))


def _deviation_numpy(s, accel, nominal):
    """δ_j as before the column form: np.linalg.norm and np.einsum (its reference)."""
    norm = np.linalg.norm(s, axis=1)
    s_hat = np.where(norm[:, None] > 1e-12, s / np.maximum(norm, 1e-12)[:, None], 0.0)
    delta = np.einsum("mi,mi->m", s_hat, accel - nominal)
    return np.where(np.isfinite(delta), delta, 0.0)


_entries = st.one_of(st.floats(-50.0, 50.0), st.sampled_from([0.0, -0.0, 1e-13, -1e-13]))


@given(st.lists(st.tuples(*[_entries] * 6), min_size=1, max_size=8))
def test_deviation_is_the_einsum_of_unit_directions_bit_for_bit(rows):
    data = np.array(rows, float)
    s, accel, nominal = data[:, 0:2], data[:, 2:4], data[:, 4:6]
    ctx = _ctx(accel, nominal, ids=tuple(range(len(rows))), extras={"direction": s})
    got = RoadTrust(RoadTrustConfig()).deviation(ctx)
    want = _deviation_numpy(s, accel, nominal)
    assert got.tolist() == want.tolist()
    assert np.signbit(got).tolist() == np.signbit(want).tolist()


_special = st.sampled_from([0.0, -0.0, 0.2, -0.2, 0.3, -0.3, 1e-300, float("nan")])
_values = st.one_of(st.floats(-20.0, 20.0), _special)


@given(
    st.lists(
        st.tuples(*[_values] * 7, st.booleans(), st.floats(-5.0, 5.0)), min_size=1, max_size=12
    ),  # fmt: skip
    st.sampled_from([float("inf"), 0.5]),
    st.booleans(),
)
def test_evaluate_on_floats_is_the_array_form_bit_for_bit(rows, max_evidence, with_h0):
    m = len(rows)
    data = np.array([r[:7] for r in rows], float)
    s, accel, nominal, lateral = data[:, 0:2], data[:, 2:4], data[:, 4:6], data[:, 6]
    parallel = np.array([r[7] for r in rows])
    extras = {"direction": s, "lateral_mps2": lateral, "parallel": parallel,
              "pacing_mps2": np.minimum(data[:, 2], 0.0)}  # fmt: skip
    if with_h0:
        extras["h0"] = np.array([r[8] for r in rows])
    cfg = RoadTrustConfig(max_evidence=max_evidence)
    est = RoadTrust(cfg)
    est._evidence.update({k: 0.1 * k - 0.3 for k in range(0, m, 2)})  # some memory
    before = dict(est._evidence)
    ctx = _ctx(accel, nominal, ids=tuple(range(m)), extras=extras)
    oracle = OracleRoadTrust(cfg)  # the array form (tests/control/tactical_oracle.py)
    oracle._evidence.update(before)
    want = oracle.evaluate(ctx)
    want_rho, want_theta = want.rho, want.rho_theta
    want_e = np.array([oracle._evidence[k] for k in range(m)])
    out = est.evaluate(ctx)
    for got, want in ((out.rho, want_rho), (out.rho_theta, want_theta),
                      (np.array([est._evidence[k] for k in range(m)]), want_e)):  # fmt: skip
        assert np.array_equal(got, want, equal_nan=True)
        assert np.signbit(got).tolist() == np.signbit(want).tolist()


def test_deviation_of_negative_zeros_keeps_einsums_positive_zero():
    s = np.array([[1.0, 1.0]])
    ctx = _ctx([-0.0, -0.0], [0.0, 0.0], extras={"direction": s})
    got = RoadTrust(RoadTrustConfig()).deviation(ctx)
    want = _deviation_numpy(s, ctx.accel, ctx.accel_nominal)
    assert np.signbit(want).tolist() == [False]  # einsum's sum starts at +0
    assert np.signbit(got).tolist() == np.signbit(want).tolist()


def test_float_max_and_min_are_numpys_on_ties_of_zeros_and_nan():
    from trustcbf_highway.control.road_trust import _np_max, _np_min

    special = [float("nan"), -0.0, 0.0, 1.0, -1.0, float("inf")]
    for a in special:
        for b in special:
            for ours, theirs in ((_np_max, np.maximum), (_np_min, np.minimum)):
                got, want = ours(a, b), float(theirs(np.array([a] * 8), np.array([b] * 8))[0])
                assert (got == want or (got != got and want != want)) and (
                    math.copysign(1.0, got) == math.copysign(1.0, want) or got != got
                ), (ours.__name__, a, b, got, want)
