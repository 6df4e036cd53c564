"""The scalar IDM of the nominal model gives numpy's values bit for bit (math instead of numpy)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.vehicles.nominal import (
    ACC_MAX,
    HIGHWAY_IDM,
    INTERSECTION_IDM,
    idm_acceleration,
    idm_desired_speed,
)

speeds = st.floats(-5.0, 60.0, allow_nan=False)
gaps = st.one_of(st.floats(-5.0, 500.0, allow_nan=False), st.just(math.inf))
closing = st.floats(-40.0, 40.0, allow_nan=False)


def _numpy_idm(speed, v0, gap, closing_speed, p):
    """The former numpy implementation (np.isfinite, np.sqrt, np.clip)."""
    acc = p.a * (1.0 - (max(speed, 0.0) / max(v0, 1e-2)) ** 4)
    if np.isfinite(gap):
        s_star = p.s0 + speed * p.T + speed * closing_speed / (2.0 * np.sqrt(p.a * p.b))
        acc -= p.a * (s_star / max(gap, 1e-3)) ** 2
    return float(np.clip(acc, -ACC_MAX, ACC_MAX))


@given(
    speeds, st.floats(0.0, 40.0), gaps, closing, st.sampled_from([HIGHWAY_IDM, INTERSECTION_IDM])
)
def test_idm_acceleration_is_numpys_bit_for_bit(speed, v0, gap, closing_speed, p):
    got = idm_acceleration(speed, v0, gap, closing_speed, p)
    want = _numpy_idm(speed, v0, gap, closing_speed, p)
    assert got == want or (math.isnan(got) and math.isnan(want))
    assert math.copysign(1.0, got) == math.copysign(1.0, want)


@given(speeds, st.floats(-10.0, 10.0), gaps, closing)
def test_idm_desired_speed_inverts_idm(speed, accel, gap, closing_speed):
    v0 = idm_desired_speed(speed, accel, gap, closing_speed)
    if v0 is not None:
        assert abs(idm_acceleration(speed, v0, gap, closing_speed) - accel) < 1e-6 * (
            1 + abs(accel)
        )


def test_a_clipped_acceleration_identifies_no_desired_speed():
    # hypothesis found it: -9 m/s² is beyond IDM's ±6 clip, so no v0 reproduces it
    assert idm_desired_speed(1.0, -9.0, 6.0, 0.0) is None
    assert idm_desired_speed(10.0, 6.0, math.inf, 0.0) is None
