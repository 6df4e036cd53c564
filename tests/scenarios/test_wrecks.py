"""Wrecks are cleared, traffic crashes counted, blocked episodes flagged (scenarios/wrecks.py)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.wrecks import GRIDLOCK_TIME_S, PathBlockMonitor, remaining_route

EMPTY = {"vehicles_count": 0, "controller": "none", "action_mode": "reference"}


def _traffic_car(env, lane_index, s, speed=0.0):
    u = env.unwrapped
    origin = int(lane_index[0][1])
    route = u._route(origin, f"o{(origin + 2) % 4}")  # straight on (no route: highway-env drops it)
    return u._add_traffic(lane_index, s, speed, route=route, label="indifferent")


def test_traffic_crash_is_counted_and_the_wreck_cleared(make_env):
    env = make_env("trustcbf/intersection-v0", wreck_clear_s=1.0, duration=5.0, **EMPTY)
    env.reset(seed=0)
    a = _traffic_car(env, ("o2", "ir2", 0), 50.0)
    b = _traffic_car(env, ("o2", "ir2", 0), 51.0)  # overlapping: they crash on the first frame
    _, _, _, _, info = env.step(np.zeros(2))
    road = env.unwrapped.road
    assert a.crashed and b.crashed and info["trustcbf"]["traffic_collisions"] == 1
    assert info["trustcbf"]["egos"][0]["blocked_by"] is None  # north approach: not on its path
    for _ in range(4):
        _, _, _, _, info = env.step(np.zeros(2))
    assert a in road.vehicles  # 0.8 s after the crash
    _, _, _, _, info = env.step(np.zeros(2))
    assert a not in road.vehicles and b not in road.vehicles  # 1.0 s after the crash
    assert info["trustcbf"]["traffic_collisions"] == 1


def test_none_keeps_wrecks_and_a_wreck_on_the_path_flags_the_episode(make_env):
    env = make_env("trustcbf/intersection-v0", wreck_clear_s=None, duration=5.0, **EMPTY)
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    s_ego = ego.lane.local_coordinates(ego.position)[0]
    a = _traffic_car(env, ("o0", "ir0", 0), s_ego + 20.0)
    b = _traffic_car(env, ("o0", "ir0", 0), s_ego + 21.0)
    ego.speed = 0.0
    for _ in range(10):
        _, _, _, _, info = env.step(np.array([-1.0, 0.0]))
    assert a in env.unwrapped.road.vehicles and b.crashed
    assert info["trustcbf"]["egos"][0]["blocked_by"] == "wreck"


def test_wreck_clear_s_is_validated(make_env):
    with pytest.raises(ConfigError, match="wreck_clear_s"):
        make_env("trustcbf/intersection-v0", wreck_clear_s=-1.0)


def test_gridlock_needs_standing_still_in_the_zone_on_the_path(make_env):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0, destination="o1")
    env.reset(seed=0)
    u = env.unwrapped
    net = u.road.network
    ego = u.controlled_vehicles[0]
    route = ego.trustcbf_route
    turn = net.get_lane(route[1])  # ir0 -> il1, the ego's left turn
    on_path = SimpleNamespace(position=turn.position(10.0, 0.0), speed=0.0, crashed=False)
    yielding = SimpleNamespace(position=turn.position(10.0, 0.0), speed=0.0, crashed=False,
                               acting=True)  # fmt: skip
    elsewhere = SimpleNamespace(position=net.get_lane(("o2", "ir2", 0)).position(90.0, 0.0),
                                speed=0.0, crashed=False)  # fmt: skip
    monitor = PathBlockMonitor(conflict=u._conflict_lane)
    for k in range(int(GRIDLOCK_TIME_S / 0.2)):
        assert monitor.update(net, ego, route, [yielding, elsewhere, on_path], 0.2 * k) is None
    assert monitor.update(net, ego, route, [on_path], GRIDLOCK_TIME_S) == "gridlock"
    # a car that moves in between restarts the count; merge roads have no conflict zone
    fresh = PathBlockMonitor(conflict=u._conflict_lane)
    fresh.update(net, ego, route, [on_path], 0.0)
    fresh.update(net, ego, route, [SimpleNamespace(**{**vars(on_path), "speed": 2.0})], 1.0)
    assert fresh.update(net, ego, route, [on_path], GRIDLOCK_TIME_S) is None
    assert PathBlockMonitor().update(net, ego, route, [on_path], 99.0) is None


def test_remaining_route_starts_at_the_egos_lane(make_env):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0, destination="o1")
    env.reset(seed=0)
    u = env.unwrapped
    route = u.controlled_vehicles[0].trustcbf_route
    net = u.road.network
    lanes, s = remaining_route(net, route, net.get_lane(route[1]).position(5.0, 0.0))
    assert lanes == list(route[1:]) and s == pytest.approx(5.0, abs=1e-6)
    lanes, _ = remaining_route(net, route, np.array([30.0, 30.0]))  # off route: the closest
    assert len(lanes) >= 1
