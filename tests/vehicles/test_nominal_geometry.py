"""The nominal model's per-frame lane geometry on plain floats gives highway-env's numpy values bit for bit."""

from __future__ import annotations

import math

import numpy as np
from highway_env.road.lane import SineLane, StraightLane
from hypothesis import given
from hypothesis import strategies as st
from stand_ins import StandIn

from trustcbf_highway.vehicles.frame_geometry import _FrameGeometry
from trustcbf_highway.vehicles.nominal import _lane_role
from trustcbf_highway.vehicles.traffic_shared import merge_lane_role

coords = st.floats(-2000.0, 2000.0, allow_nan=False)
angles = st.floats(-4.0, 4.0, allow_nan=False)
speeds = st.floats(-5.0, 60.0, allow_nan=False)


@given(coords, coords, coords, coords, coords, coords)
def test_straight_lane_coordinates_are_highway_envs_bit_for_bit(x0, y0, x1, y1, px, py):
    if math.hypot(x1 - x0, y1 - y0) < 1e-3:
        return  # a degenerate lane has no direction
    lane = StraightLane([x0, y0], [x1, y1])
    obj = StandIn(px, py)
    got = _FrameGeometry(None).local(lane, obj)
    want = lane.local_coordinates(obj.position)
    assert got == want
    assert [math.copysign(1.0, g) for g in got] == [math.copysign(1.0, w) for w in want]


def test_zero_offsets_keep_numpys_zero_sign():
    lane = StraightLane([0.0, 0.0], [-100.0, -100.0])  # negative direction components
    obj = StandIn(0.0, 0.0)
    got, want = _FrameGeometry(None).local(lane, obj), lane.local_coordinates(obj.position)
    assert [math.copysign(1.0, g) for g in got] == [math.copysign(1.0, w) for w in want]


def test_other_lanes_use_highway_envs_own_coordinates():
    lane = SineLane([0.0, 0.0], [100.0, 0.0], amplitude=3.0, pulsation=0.1, phase=0.2)
    obj = StandIn(37.3, 2.1)
    assert _FrameGeometry(None).local(lane, obj) == lane.local_coordinates(obj.position)


def test_coordinates_are_memoised_per_lane_and_object():
    lane = StraightLane([0.0, 0.0], [100.0, 0.0])
    obj = StandIn(10.0, 1.0)
    geo = _FrameGeometry(None)
    first = geo.local(lane, obj)
    obj.position = np.array([50.0, 0.0])  # the frame's value stays (nothing moves within a frame)
    assert geo.local(lane, obj) == first


@given(angles, speeds, angles, speeds)
def test_closing_speed_is_the_numpy_dot_bit_for_bit(h_v, s_v, h_f, s_f):
    v, front = StandIn(0.0, 0.0, h_v, s_v), StandIn(5.0, 0.0, h_f, s_f)
    got = _FrameGeometry(None).closing(v, front)
    want = float(np.dot(v.velocity - front.velocity, v.direction))
    assert got == want
    assert math.copysign(1.0, got) == math.copysign(1.0, want)
    assert _FrameGeometry(None).closing(v, None) == 0.0


def test_lane_roles_are_merge_lane_roles():
    for index in [("j", "k", 0), ("b", "c", 1), ("c", "d", 0), ("b", "c", 2), ("x", "y", 0), None]:
        assert _lane_role(index) == merge_lane_role(index)
        assert _lane_role(index) == merge_lane_role(index)  # memoised: the same again
