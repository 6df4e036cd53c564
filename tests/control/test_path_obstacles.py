"""Bodies on the ego's path (control/path_obstacles.first_contact): hand-built geometry and the
separating-axis test against highway-env's polygon intersection."""

import numpy as np
import pytest
from highway_env import utils
from hypothesis import example, given, settings
from hypothesis import strategies as st

from trustcbf_highway.control.path_obstacles import first_contact

EGO = (2.5, 1.0)  # half length, half width [m]
CAR = (2.5, 1.0)


def _straight(length=30.0, step=0.1):
    s = np.arange(0.0, length, step)
    return np.c_[s, np.zeros_like(s)], np.zeros_like(s), s


def test_a_car_standing_on_a_straight_path_is_met_where_the_bumpers_touch():
    xy, hd, s = _straight()
    hit = first_contact(xy, hd, s, EGO, np.array([[10.0, 0.0]]), np.array([0.0]), CAR, 0.3)
    # ego front (s + 2.5 + 0.3) reaches the car's rear (10 - 2.5)
    assert hit[0] == pytest.approx(4.7, abs=0.1 + 1e-9)


def test_a_car_beside_the_path_is_no_obstacle_and_one_across_it_is():
    xy, hd, s = _straight()
    cars = np.array([[10.0, 3.5], [10.0, 2.5]])
    heading = np.array([0.0, np.pi / 2])
    hit = first_contact(xy, hd, s, EGO, cars, heading, CAR, 0.3)
    assert np.isinf(hit[0])  # 3.5 m off the centre line: 1.3 + 1.0 < 3.5
    # across the path, reaching from y = 0 to 5: ego front s + 2.8 meets x = 9
    assert hit[1] == pytest.approx(6.2, abs=0.1 + 1e-9)


def test_margin_decides_a_near_miss():
    xy, hd, s = _straight()
    car = np.array([[10.0, -3.2]])
    heading = np.array([np.pi / 2])
    # the car spans y in [-5.7, -0.7]: the bare ego (|y| <= 1) overlaps it, and so does a
    # grown one; a car 0.5 m further out (y <= -1.2) overlaps only the grown ego
    assert np.isfinite(first_contact(xy, hd, s, EGO, car, heading, CAR, 0.0)[0])
    far = np.array([[10.0, -3.7]])
    assert np.isinf(first_contact(xy, hd, s, EGO, far, heading, CAR, 0.0)[0])
    assert np.isfinite(first_contact(xy, hd, s, EGO, far, heading, CAR, 0.3)[0])


def test_no_cars_or_no_path():
    xy, hd, s = _straight()
    assert first_contact(xy, hd, s, EGO, np.zeros((0, 2)), np.zeros(0), CAR).shape == (0,)
    out = first_contact(np.zeros((0, 2)), np.zeros(0), np.zeros(0), EGO, np.ones((2, 2)),
                        np.zeros(2), CAR)  # fmt: skip
    assert np.isinf(out).all()


def _corners(c, heading, half):
    return utils.rect_corners(np.asarray(c, float), 2 * half[0], 2 * half[1], heading)


def _first_intersecting(xy, hd, s, car, grown):
    for k in range(len(s)):
        ego = _corners(xy[k], hd[k], grown)
        inter, _, _ = utils.are_polygons_intersecting(  # closed polygons
            np.vstack([ego, ego[:1]]), np.vstack([car, car[:1]]), np.zeros(2), np.zeros(2)
        )
        if inter:
            return s[k]
    return np.inf


@settings(max_examples=150, deadline=None)
@given(
    x=st.floats(-5.0, 30.0), y=st.floats(-8.0, 8.0), psi=st.floats(-np.pi, np.pi),
    curv=st.floats(-0.08, 0.08), margin=st.floats(0.0, 0.5),
)  # fmt: skip
@example(x=10.0, y=2.0, psi=np.pi, curv=0.0, margin=0.0)  # bodies exactly touching
def test_first_contact_is_the_first_sample_whose_rectangles_intersect(x, y, psi, curv, margin):
    """Between the polygon test on the ego grown and shrunk by 1e-6 m (exact touching is a
    measure-zero case on which the two tests may disagree)."""
    s = np.arange(0.0, 25.0, 0.25)
    hd = curv * s  # an arc (or a straight line) starting along +x
    xy = np.c_[np.cumsum(np.cos(hd)) * 0.25, np.cumsum(np.sin(hd)) * 0.25]
    hit = first_contact(xy, hd, s, EGO, np.array([[x, y]]), np.array([psi]), CAR, margin)[0]
    car = _corners((x, y), psi, CAR)
    early = _first_intersecting(xy, hd, s, car, (EGO[0] + margin + 1e-6, EGO[1] + margin + 1e-6))
    late = _first_intersecting(xy, hd, s, car, (EGO[0] + margin - 1e-6, EGO[1] + margin - 1e-6))
    assert early <= hit <= late


def test_a_bad_reading_is_no_contact_and_no_warning():
    import warnings

    xy, hd, s = _straight()
    cars = np.array([[np.nan, 0.0], [10.0, 0.0], [10.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hit = first_contact(xy, hd, s, EGO, cars, np.array([0.0, np.nan, np.inf]), CAR)
    assert np.isinf(hit).all()
