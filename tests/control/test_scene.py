import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.barriers import DiscBarrier
from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import SingleIntegrator
from trustcbf_highway.control.estimators import TrustEstimator, TrustOutput
from trustcbf_highway.control.scene import SceneAlert, SceneConfig
from trustcbf_highway.errors import ConfigError


def test_off_by_default_and_never_raised():
    alert = SceneAlert()
    alert.observe(np.array([1, 2]), np.array([-1.0, -1.0]))
    assert not alert.enabled and not alert.raised and alert.n_distrusted == 0
    np.testing.assert_array_equal(alert.cap(np.array([5.0]), np.array([6.0]), 1.0), [6.0])
    assert alert.initial_alpha(5.0) == 5.0


def test_latched_after_enough_distinct_distrusted_cars_and_reset():
    alert = SceneAlert(SceneConfig(distrust_count=2, distrust_threshold=-0.2))
    alert.observe(np.array([1, 2]), np.array([-0.3, -0.1]))  # only 1 is below -0.2
    alert.observe(np.array([1]), np.array([-0.9]))  # the same car again
    assert alert.n_distrusted == 1 and not alert.raised
    alert.observe(np.array([3, 4]), np.array([np.nan, -0.5]))  # NaN never counts
    assert alert.raised and alert.n_distrusted == 2
    alert.observe(np.array([1, 4]), np.array([0.9, 0.9]))  # trust regained: still latched
    assert alert.raised
    alert.reset()
    assert not alert.raised and alert.n_distrusted == 0


def test_cap_falls_at_the_rate_and_stops_at_alpha_alert():
    alert = SceneAlert(SceneConfig(distrust_count=1, alpha_alert=1.0, rate=2.0))
    alert.observe(np.array([7]), np.array([-1.0]))
    alpha = np.array([2.0, 1.05, 0.5, 0.9, 3.0])
    update = np.array([2.0, 1.05, 0.5, 1.4, 2.5])  # the step's own update: 0.9 -> 1.4 by trust
    np.testing.assert_allclose(alert.cap(alpha, update, 0.2), [1.6, 1.0, 0.5, 1.0, 2.5])
    assert alert.initial_alpha(2.0) == 1.0 and alert.initial_alpha(0.5) == 0.5


@given(
    st.lists(st.floats(0.05, 20.0), min_size=1, max_size=6),
    st.floats(0.0, 1.0),
    st.floats(0.1, 5.0),
    st.floats(0.1, 10.0),
)
def test_cap_never_raises_alpha_and_moves_at_most_rate_dt(alphas, dt, alpha_alert, rate):
    alert = SceneAlert(SceneConfig(distrust_count=1, alpha_alert=alpha_alert, rate=rate))
    alert.observe(np.array([0]), np.array([-1.0]))
    alpha = np.array(alphas)
    out = alert.cap(alpha, alpha, dt)
    assert np.all(out <= alpha)
    assert np.all(alpha - out <= rate * dt + 1e-12)
    assert np.all((out >= alpha_alert - 1e-12) | (out == alpha))
    rising = alert.cap(alpha, alpha + 5.0, dt)  # trust asks for more: the cap still holds
    assert np.all(rising <= np.maximum(alpha - rate * dt, alpha_alert) + 1e-12)


def test_config_errors_name_the_key():
    with pytest.raises(ConfigError, match="distrust_count"):
        SceneConfig.from_dict({"distrust_count": -1})
    with pytest.raises(ConfigError, match="distrust_threshold"):
        SceneConfig.from_dict({"distrust_threshold": 0.5})
    with pytest.raises(ConfigError, match="did you mean 'alpha_alert'"):
        SceneConfig.from_dict({"alpha_alrt": 1.0})
    with pytest.raises(ConfigError, match="scene.alpha_alert"):
        ControllerConfig.from_dict({"scene": {"distrust_count": 1, "alpha_alert": 50.0}})
    with pytest.raises(ConfigError, match=r"SceneConfig.rate must be in \(0.0, inf\)"):
        SceneConfig.from_dict({"rate": float("inf")})
    with pytest.raises(ConfigError, match="distrust_threshold"):
        SceneConfig.from_dict({"distrust_threshold": -1.0})  # ρ never falls below −1
    # the alert acts in trust mode only: elsewhere its cap is not checked against the α range
    ControllerConfig.from_dict(
        {"mode": "fixed", "scene": {"distrust_count": 1, "alpha_alert": 50.0}}
    )


class _FixedTrust(TrustEstimator):
    """Returns the ρ given per neighbour id (an estimator stub for the controller)."""

    name = "fixed-rho"

    def __init__(self, rho_of):
        self.rho_of = rho_of

    def evaluate(self, ctx):
        rho = np.array([self.rho_of.get(int(i), 0.0) for i in ctx.ids])
        nan = np.full(len(rho), np.nan)
        return TrustOutput(rho=rho, rho_d=nan, rho_theta=nan, d=nan)


def _neighbours(ids):
    n = len(ids)
    pos = np.array([[4.0 + 3 * k, 0.0] for k in range(n)])
    return Neighbours(ids=np.array(ids), y=pos, y_hat=np.zeros((n, 2)), radius=np.zeros(n))


def _alert_controller(k_alpha, alpha_max, rho_of):
    """Trust-mode controller from α = 2 with the alert after 1 distrusted car (cap 1, 2 1/s²)."""
    cfg = {
        "mode": "trust",
        "alpha": 2.0,
        "rates": {"k_alpha": k_alpha, "alpha_min": 0.5, "alpha_max": alpha_max},
        "scene": {"distrust_count": 1, "alpha_alert": 1.0, "rate": 2.0},
    }
    return TrustCBFController(SingleIntegrator(), DiscBarrier(1.0), cfg, _FixedTrust(rho_of))


def test_controller_caps_every_pair_after_the_alert_and_starts_new_cars_there():
    ctrl = _alert_controller(0.0, 5.0, {1: 0.8, 2: 0.0})
    x, u = np.zeros(2), np.zeros(2)
    for _ in range(5):  # nobody distrusted: α stays at 2 (k_alpha = 0)
        dec = ctrl.decide(x, u, _neighbours([1, 2]), 0.1)
    np.testing.assert_allclose(dec.alpha_next, [2.0, 2.0])
    ctrl.estimator.rho_of[2] = -0.5  # car 2 turns hostile: every α falls, 0.2 per 0.1 s step
    dec = ctrl.decide(x, u, _neighbours([1, 2]), 0.1)
    np.testing.assert_allclose(dec.alpha_next, [1.8, 1.8])
    for _ in range(10):
        dec = ctrl.decide(x, u, _neighbours([1, 2]), 0.1)
    np.testing.assert_allclose(dec.alpha_next, [1.0, 1.0])
    dec = ctrl.decide(x, u, _neighbours([1, 2, 3]), 0.1)  # a new car starts at the cap
    np.testing.assert_allclose(dec.alpha, [1.0, 1.0, 1.0])
    ctrl.reset()
    dec = ctrl.decide(x, u, _neighbours([3]), 0.1)
    np.testing.assert_allclose(dec.alpha, [2.0])


def test_controller_without_scene_is_unchanged():
    cfg = {"mode": "trust", "alpha": 2.0, "rates": {"k_alpha": 0.0}}
    ctrl = TrustCBFController(
        SingleIntegrator(), DiscBarrier(1.0), cfg, estimator=_FixedTrust({1: -1.0})
    )
    for _ in range(5):
        dec = ctrl.decide(np.zeros(2), np.zeros(2), _neighbours([1]), 0.1)
    np.testing.assert_allclose(dec.alpha_next, [2.0])


def test_controller_cap_holds_against_trust_and_for_cars_out_of_sight():
    ctrl = _alert_controller(5.0, 10.0, {1: 1.0, 5: 1.0})
    est = ctrl.estimator
    x, u = np.zeros(2), np.zeros(2)
    ctrl.decide(x, u, _neighbours([1, 5]), 0.1)  # both trusted: 2 -> 2.5
    np.testing.assert_allclose(ctrl.alpha_of(np.array([1, 5])), [2.5, 2.5])
    est.rho_of[2] = -1.0  # a third car is distrusted while car 5 is out of sight
    dec = ctrl.decide(x, u, _neighbours([1, 2]), 0.1)
    # car 1: trust asks for 3.0, the cap allows 2.5 - 0.2; car 2 starts at 2, falls (k₋) to 1.5
    np.testing.assert_allclose(dec.alpha_next, [2.3, 1.5])
    for _ in range(20):
        dec = ctrl.decide(x, u, _neighbours([1, 2]), 0.1)
    np.testing.assert_allclose(dec.alpha_next, [1.0, 0.5])  # trusted car 1 stays at the cap
    dec = ctrl.decide(x, u, _neighbours([5]), 0.1)  # car 5 is back: its α fell while away
    np.testing.assert_allclose(dec.alpha, [1.0])
