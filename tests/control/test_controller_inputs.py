"""TrustCBFController.decide at its API boundary: malformed calls refused once, bad readings of
one frame handled in that frame only (memory untouched, recovery on the next clean frame)."""

import numpy as np
import pytest

from trustcbf_highway.control.barriers import DiscBarrier, EllipseBarrier
from trustcbf_highway.control.controller import Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import KinematicBicycle, SingleIntegrator
from trustcbf_highway.control.qp import ProblemError
from trustcbf_highway.errors import ConfigError

DT = 1.0 / 15.0
UNCERTAIN = np.array([False, False, True, True])


def _highway(trust_model="paper"):
    cfg = {"mode": "trust", "alpha": 1.0, "input_weight": (1.0, 625.0), "trust_model": trust_model}
    return TrustCBFController(KinematicBicycle(), EllipseBarrier(10.0, 3.0), cfg)


def _ahead(k, gap=40.0, spoil=None, value=np.nan):
    """The ego at 20 m/s, one car ``gap`` m ahead at 18 m/s, frame ``k``; ``spoil`` names the
    field that gets ``value`` in one entry."""
    x = np.array([20.0 * DT * k, 0.0, 0.0, 20.0])
    y = np.array([[x[0] + gap - 2.0 * DT * k, 0.0, 18.0, 0.0]])
    y_hat = np.array([[18.0, 0.0, 0.0, 0.0]])
    radius = np.array([0.3])
    accel = np.zeros((1, 2))
    fields = {"y": y, "y_hat": y_hat, "radius": radius, "accel": accel}
    if spoil is not None:
        fields[spoil] = fields[spoil].copy()
        fields[spoil].flat[0] = value
    nb = Neighbours(
        ids=np.array([7]), uncertain=UNCERTAIN, accel_nominal=np.zeros((1, 2)), **fields
    )
    return x, np.array([0.5, 0.0]), nb


@pytest.mark.parametrize("trust_model", ["paper", "road"])
@pytest.mark.parametrize(
    "spoil, value",
    [("y", np.nan), ("y_hat", np.inf), ("radius", np.nan), ("radius", np.inf), ("accel", np.nan)],
)
def test_one_nonfinite_reading_costs_one_frame_and_leaves_memory_untouched(
    trust_model, spoil, value
):
    ctrl, clean = _highway(trust_model), _highway(trust_model)
    first = ctrl.decide(*_ahead(0), DT)
    clean.decide(*_ahead(0), DT)
    assert first.status == "optimal"
    alpha_before = ctrl.alpha_of(np.array([7]))
    memory_before = repr(vars(ctrl.estimator))
    bad = ctrl.decide(*_ahead(1, spoil=spoil, value=value), DT)
    assert bad.status == "fallback" and bad.nonfinite_inputs == 1
    dyn = ctrl.dynamics
    np.testing.assert_array_equal(bad.u, np.clip(dyn.safe_fallback(_ahead(1)[0]), dyn.u_min,
                                                 dyn.u_max))  # fmt: skip
    np.testing.assert_array_equal(ctrl.alpha_of(np.array([7])), alpha_before)
    np.testing.assert_array_equal(bad.alpha_next, alpha_before)
    assert repr(vars(ctrl.estimator)) == memory_before  # road-trust evidence untouched
    if spoil != "y":
        assert np.isfinite(bad.h).all()  # the position was fine: h still reported
    fallbacks = 0
    for k in range(2, 102):  # 100 clean frames: the same decisions as without the bad frame
        dec = ctrl.decide(*_ahead(k), DT)
        ref = clean.decide(*_ahead(k), DT)
        fallbacks += dec.fallback
        assert dec.nonfinite_inputs == 0
        np.testing.assert_allclose(dec.alpha_next, ref.alpha_next, rtol=1e-12)
        np.testing.assert_allclose(dec.u, ref.u, rtol=1e-9, atol=1e-12)
    assert fallbacks == 0


def test_nonfinite_reading_in_mode_none_passes_the_reference_through():
    ctrl = TrustCBFController(KinematicBicycle(), EllipseBarrier(10.0, 3.0), {"mode": "none"})
    dec = ctrl.decide(*_ahead(1, spoil="y"), DT)
    assert dec.status == "none" and dec.nonfinite_inputs == 1
    np.testing.assert_allclose(dec.u, [0.5, 0.0])


def test_a_negative_radius_is_refused():
    """Ego 12 m behind a car, closing at 10 m/s: radius -100 used to give a = +4, 'optimal'."""
    ctrl = TrustCBFController(KinematicBicycle(), EllipseBarrier(10.0, 3.0), {"mode": "fixed"})
    x = np.array([0.0, 0.0, 0.0, 20.0])
    nb = Neighbours(
        ids=np.array([3]), y=np.array([[12.0, 0.0, 10.0, 0.0]]),
        y_hat=np.array([[10.0, 0.0, 0.0, 0.0]]), radius=np.array([-100.0]), uncertain=UNCERTAIN,
    )  # fmt: skip
    with pytest.raises(ProblemError, match=r"radius of neighbour 3 is -100.0.*>= 0"):
        ctrl.decide(x, np.array([4.0, 0.0]), nb, DT)


def _si_call(**change):
    ids = change.pop("ids", np.array([0, 1]))
    nb_fields = dict(
        ids=ids, y=np.array([[2.0, 0.0], [0.0, 2.0]]), y_hat=np.zeros((2, 2)),
        radius=np.array([0.1, 0.1]),
    )  # fmt: skip
    for key in ("y", "y_hat", "radius", "n_hat", "accel", "uncertain"):
        if key in change:
            nb_fields[key] = change.pop(key)
    args = dict(x=np.zeros(2), u_ref=np.zeros(2), neighbours=Neighbours(**nb_fields), dt=0.05)
    args.update(change)
    return args


@pytest.mark.parametrize(
    "change, match",
    [
        ({"x": np.zeros(3)}, r"x must have shape \(2,\)"),
        ({"x": np.zeros((2, 1))}, r"x must have shape \(2,\)"),
        ({"x": np.array([np.nan, 0.0])}, "x and u_ref must be finite"),
        ({"u_ref": np.array([np.inf, 0.0])}, "x and u_ref must be finite"),
        ({"u_ref": np.zeros(3)}, r"u_ref must have shape \(2,\)"),
        ({"dt": 0.0}, "dt must be a positive finite number"),
        ({"dt": np.nan}, "dt must be a positive finite number"),
        ({"dt": "0.1"}, "dt must be a positive number"),
        ({"y": np.zeros((3, 2))}, r"Neighbours.y must have shape \(2, n_j\)"),
        ({"y_hat": np.zeros((2, 4))}, r"Neighbours.y_hat must have shape \(2, 2\)"),
        ({"radius": np.zeros(1)}, r"Neighbours.radius must have shape \(2,\)"),
        ({"radius": np.zeros(3)}, r"Neighbours.radius must have shape \(2,\)"),
        ({"n_hat": np.zeros((1, 2))}, r"Neighbours.n_hat must have shape \(2, 2\)"),
        ({"accel": np.zeros((2, 3))}, r"Neighbours.accel must have shape \(2, 2\)"),
        ({"uncertain": np.ones(3, bool)}, r"Neighbours.uncertain must have shape \(2,\)"),
        ({"ids": np.array([4, 4])}, r"ids must be unique, got \[4\] twice"),
        ({"ids": np.array([1.5, 2.0])}, "ids must be finite integers"),
        ({"ids": np.array([np.nan, 2.0])}, "ids must be finite integers"),
        ({"ids": np.array(["a", "b"])}, "ids must be finite integers"),
        ({"ids": np.array([[0, 1]])}, "ids must be 1-D"),
        ({"lb": np.array([np.nan, -1.0])}, "lb must be a finite array of shape"),
        ({"ub": np.array([1.0])}, "ub must be a finite array of shape"),
        ({"lb": np.array([0.5, 0.0]), "ub": np.array([0.2, 1.0])}, "input 0 has no admissible"),
        ({"lb": np.array([3.0, 0.0])}, r"input 0 has no admissible.*model's bounds \[-2, 2\]"),
        ({"ub": np.array([-3.0, 0.0])}, r"input 0 has no admissible"),
    ],
)
@pytest.mark.parametrize("mode", ["trust", "none"])
def test_malformed_calls_are_refused_with_a_named_error(change, match, mode):
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), {"mode": mode})
    with pytest.raises(ConfigError, match=match):
        ctrl.decide(**_si_call(**change))


def test_integral_float_ids_are_accepted_as_integers():
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), {"mode": "trust"})
    dec = ctrl.decide(**_si_call(ids=np.array([3.0, 8.0])))
    assert dec.ids.dtype.kind == "i" and dec.ids.tolist() == [3, 8]


def test_bounds_and_reference_are_clipped_to_the_model():
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), {"mode": "fixed"})
    far = {"y": np.array([[50.0, 0.0], [0.0, 50.0]])}
    # u_ref = 1e100 used to fail the QP and brake fully; it is the bound now
    dec = ctrl.decide(**_si_call(u_ref=np.array([1e100, 0.0]), **far))
    assert dec.status == "optimal"
    np.testing.assert_allclose(dec.u, [2.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(dec.u_ref, [2.0, 0.0])
    # a bound wider than the model's is intersected with it (and never widens it)
    dec = ctrl.decide(**_si_call(u_ref=np.array([5.0, -5.0]), lb=np.array([-9.0, -1.0]),
                                 ub=np.array([9.0, 9.0]), **far))  # fmt: skip
    np.testing.assert_allclose(dec.u, [2.0, -1.0], atol=1e-9)
