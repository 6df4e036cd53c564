import numpy as np
import pytest

from trustcbf_highway.control.estimators import PaperTrust, TrustContext
from trustcbf_highway.control.trust import TrustConfig


def _ctx(n_hat):
    return TrustContext(
        ids=np.array([0]), dt=0.1, t=0.0, h=np.ones(1), A=np.array([[1.0, 0.0]]),
        b_half=np.array([1.0]), a_j=np.array([[1.5, 0.0]]), y=np.zeros((1, 2)),
        y_hat=np.array([[2.0, 0.0]]), n_hat=n_hat,
    )  # fmt: skip


def test_paper_trust_by_hand():
    """A = (1, 0), a_j = (1.5, 0), b = 1 -> d = 0.5, ρ_d = tanh(0.5); n̂ ∥ ŝ ∥ a_j -> ratio 1."""
    out = PaperTrust(TrustConfig(rho_d_bar=0.5, smooth=False)).evaluate(
        _ctx(np.array([[1.0, 0.0]]))
    )
    assert out.d[0] == pytest.approx(0.5)
    assert out.rho_d[0] == pytest.approx(np.tanh(0.5))
    assert out.rho_theta[0] == pytest.approx(np.tanh(2.0))
    assert out.rho[0] == pytest.approx((np.tanh(0.5) - 0.5) * (1 - np.tanh(2.0)))


def test_unknown_nominal_assumes_the_worst_case_heading_for_the_ego():
    """Paper: without j's target assume x_j^r = x_i, i.e. n̂_j along −∂h/∂p_j = (−1, 0)."""
    est = PaperTrust(TrustConfig(rho_d_bar=0.5, smooth=False))
    unknown = est.evaluate(_ctx(None))
    explicit = est.evaluate(_ctx(np.array([[-1.0, 0.0]])))
    assert unknown.rho_theta[0] == pytest.approx(explicit.rho_theta[0])
    assert unknown.rho_theta[0] == pytest.approx(np.tanh(2 * (np.pi + 1e-9) / 1e-9), abs=1e-12)
