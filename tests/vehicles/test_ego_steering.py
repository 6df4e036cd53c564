"""The ego's lane-following steering on plain floats gives highway-env's numpy values bit for bit."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
from highway_env import utils
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.vehicle.controller import ControlledVehicle
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.control.dynamics import steering_from_omega
from trustcbf_highway.vehicles.ego import TrustCBFVehicle, _clip, _steering_angle

LANES = [
    StraightLane([0.0, 0.0], [300.0, 0.0]),
    StraightLane([10.0, -4.0], [-200.0, 150.0]),
    SineLane([0.0, 8.0], [200.0, 8.0], amplitude=3.25, pulsation=2 * np.pi / 160, phase=np.pi / 2),
    CircularLane([0.0, 0.0], 25.0, 0.0, np.pi, clockwise=False),
    CircularLane([50.0, 10.0], 40.0, np.pi / 2, -np.pi / 3, clockwise=True),
]


def _car(lane, x, y, heading, speed):
    network = SimpleNamespace(get_lane=lambda index: lane)
    car = SimpleNamespace(position=np.array([x, y], float), heading=heading, speed=speed,
                          road=SimpleNamespace(network=network))  # fmt: skip
    for name in ("TAU_PURSUIT", "KP_LATERAL", "KP_HEADING", "LENGTH", "MAX_STEERING_ANGLE"):
        setattr(car, name, getattr(ControlledVehicle, name))
    return car


@settings(max_examples=400, deadline=None)
@given(
    st.sampled_from(range(len(LANES))),
    st.floats(-300.0, 300.0),
    st.floats(-60.0, 60.0),
    st.floats(-7.0, 7.0),
    st.one_of(st.floats(-5.0, 40.0), st.sampled_from([0.0, -0.0, 1e-3, 0.01, -0.01])),
)
def test_steering_is_highway_envs_bit_for_bit(k, x, y, heading, speed):
    car = _car(LANES[k], x, y, heading, speed)
    got = TrustCBFVehicle.steering_control(car, ("a", "b", 0))
    want = ControlledVehicle.steering_control(car, ("a", "b", 0))
    assert type(got) is float
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)


@settings(max_examples=400, deadline=None)
@given(st.floats(-50.0, 50.0))
def test_wrap_to_pi_on_floats_is_numpys(x):
    assert utils.wrap_to_pi(x) == utils.wrap_to_pi(np.float64(x))


def test_clip_is_np_clip_on_scalars_nan_included():
    for x in (-2.0, -1.0, -0.5, 0.0, -0.0, 0.5, 1.0, 2.0, math.inf, -math.inf):
        assert _clip(x, -1.0, 1.0) == float(np.clip(x, -1.0, 1.0))
    assert math.isnan(_clip(math.nan, -1.0, 1.0)) and math.isnan(float(np.clip(math.nan, -1, 1)))


@settings(max_examples=400, deadline=None)
@given(
    st.one_of(st.floats(-3.0, 3.0), st.sampled_from([0.0, -0.0])),
    st.one_of(st.floats(-40.0, 40.0), st.sampled_from([0.0, -0.0, 1e-3, -1e-3, 1e-4])),
)
def test_steering_angle_is_steering_from_omega_bit_for_bit(omega, speed):
    got = _steering_angle(omega, speed, 5.0)
    want = float(steering_from_omega(omega, speed, 5.0))
    assert got == want and math.copysign(1.0, got) == math.copysign(1.0, want)
    assert math.isnan(_steering_angle(omega, math.nan, 5.0))
