import numpy as np
import pytest

from trustcbf_highway.control.estimation import MotionTracker
from trustcbf_highway.errors import ConfigError


def test_finite_difference_acceleration_and_ball_by_hand():
    tr = MotionTracker(kind="double", c_rel=0.1, c_abs=0.2, c_new=1.0)
    first = tr.update([7], [[0.0, 0.0]], [[20.0, 0.0]], 0.1)
    np.testing.assert_allclose(first.accel, [[0.0, 0.0]])
    assert first.radius[0] == pytest.approx(0.2 + 1.0)  # new: extra radius
    second = tr.update([7], [[2.0, 0.0]], [[19.0, 0.0]], 0.1)
    np.testing.assert_allclose(second.accel, [[-10.0, 0.0]])
    np.testing.assert_allclose(second.y_hat, [[19.0, 0.0, -10.0, 0.0]])
    assert second.radius[0] == pytest.approx(0.1 * 10 + 0.2)
    assert list(second.uncertain) == [False, False, True, True]


def test_a_car_back_in_view_after_missed_steps_counts_as_new():
    """A difference spanning several steps divided by one step would be a bogus acceleration."""
    tr = MotionTracker(kind="double")
    tr.update([1, 2], [[0, 0], [10, 0]], [[20, 0], [20, 0]], 0.1)
    tr.update([2], [[12, 0]], [[20, 0]], 0.1)  # car 1 not observed
    back = tr.update([1, 2], [[6, 0], [14, 0]], [[15, 0], [20, 0]], 0.1)
    np.testing.assert_allclose(back.accel[0], [0.0, 0.0])
    assert back.radius[0] > back.radius[1]


def test_position_kind_and_errors():
    tr = MotionTracker(kind="position", c_rel=0.1, c_abs=0.0, c_new=0.0)
    tr.update([0], [[0.0, 0.0]], None, 0.05)
    est = tr.update([0], [[0.1, 0.0]], None, 0.05)
    np.testing.assert_allclose(est.y_hat, [[2.0, 0.0]])
    assert est.radius[0] == pytest.approx(0.2)
    with pytest.raises(ConfigError, match="kind must be 'position' or 'double'"):
        MotionTracker(kind="triple")
    with pytest.raises(ConfigError, match="dt must be > 0"):
        tr.update([0], [[0.0, 0.0]], None, 0.0)
    with pytest.raises(ConfigError, match="needs velocities"):
        MotionTracker(kind="double").update([0], [[0.0, 0.0]], None, 0.1)
