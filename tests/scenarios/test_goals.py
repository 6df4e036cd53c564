"""Goals decided geometrically (scenarios/goals.py): the intersection ego's own exit, merged."""

from __future__ import annotations

import functools
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.goals import (
    EXIT_DISTANCE_M,
    MERGED_LATERAL_M,
    exit_lane_index,
    merged,
    own_exit_reached,
)

EXITS = ("o0", "o1", "o2", "o3")


def _at(road, lane_index, s, reverse=False, lateral=0.0):
    lane = road.network.get_lane(lane_index)
    heading = float(lane.heading_at(s)) + (np.pi if reverse else 0.0)
    return SimpleNamespace(position=lane.position(s, lateral), heading=heading)


def _exit_lane(exit_node):
    k = exit_node[1]
    return (f"il{k}", exit_node, 0)


def _drive_onto(env, lane_index, s):
    """Put the env's ego on ``lane_index`` at ``s`` along it, heading along it, and step once."""
    u = env.unwrapped
    ego = u.controlled_vehicles[0]
    lane = u.road.network.get_lane(lane_index)
    ego.position = lane.position(s, 0.0)
    ego.heading = float(lane.heading_at(s))
    ego.speed = 1.0
    _, _, terminated, _, info = env.step(np.zeros(2))
    return info["trustcbf"]["egos"][0], terminated


@pytest.mark.parametrize("destination", ["o1", "o2", "o3"])
def test_only_the_egos_own_exit_is_its_goal(make_env, destination):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0, destination=destination,
                   controller="none", action_mode="reference", duration=5.0)  # fmt: skip
    for exit_node in EXITS:
        env.reset(seed=0)
        ego = env.unwrapped.controlled_vehicles[0]
        assert ego.trustcbf_route[-1] == _exit_lane(destination)
        entry, terminated = _drive_onto(env, _exit_lane(exit_node), EXIT_DISTANCE_M + 10.0)
        own = exit_node == destination
        assert entry["goal_reached"] is own, exit_node
        assert terminated is own
        assert bool(env.unwrapped.has_arrived(ego)) is own  # highway-env's reward test too


def test_own_exit_geometry(make_env):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0, destination="o1")
    env.reset(seed=0)
    road = env.unwrapped.road
    route = env.unwrapped.controlled_vehicles[0].trustcbf_route
    lane = ("il1", "o1", 0)
    assert own_exit_reached(road, _at(road, lane, 25.0), route)
    assert not own_exit_reached(road, _at(road, lane, 24.0), route)  # not far enough in
    assert not own_exit_reached(road, _at(road, lane, 40.0, reverse=True), route)  # backwards
    assert not own_exit_reached(road, _at(road, lane, 40.0, lateral=2.5), route)  # beside it
    assert not own_exit_reached(road, _at(road, ("il0", "o0", 0), 40.0), route)  # oncoming exit
    # the same test from the destination node alone, and on the bare network
    assert own_exit_reached(road.network, _at(road, lane, 30.0), destination="o1")
    assert exit_lane_index(road, destination="o1") == lane


def test_exit_lane_errors_name_the_problem(make_env):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0)
    env.reset(seed=0)
    road = env.unwrapped.road
    with pytest.raises(ConfigError, match="route or a destination"):
        exit_lane_index(road)
    with pytest.raises(ConfigError, match="route is empty"):
        exit_lane_index(road, route=[])
    with pytest.raises(ConfigError, match="'il1' must be a node exactly one lane.*found 3"):
        exit_lane_index(road, destination="il1")
    with pytest.raises(ConfigError, match="'o9' must be a node.*found 0; nodes are: il0"):
        exit_lane_index(road, destination="o9")


def test_merge_goal_is_settled_in_a_main_lane_not_a_lane_index(make_env):
    env = make_env("trustcbf/merge-v0", vehicles_count=0)
    env.reset(seed=0)
    u = env.unwrapped
    ego = u.controlled_vehicles[0]
    # in lane 1 (centre y = 4), heading along it: merged, whatever lane_index says
    ego.position, ego.heading = np.array([260.0, 4.6]), 0.0
    ego.lane_index = ("b", "c", 2)
    assert u._goal_reached(ego)
    # the brush of a fixed-α ego that steered back (tuning seed 1, attack-heavy): lane_index was
    # lane 1 for one frame (heading-weighted closest lane), the centre 2 m from lane 1's
    ego.position, ego.heading = np.array([255.81, 5.97]), -0.353
    ego.lane_index = ("b", "c", 1)
    assert not u._goal_reached(ego)
    # on the merge lane, or driving backwards in lane 1: not merged
    ego.position, ego.heading = np.array([260.0, 8.0]), 0.0
    assert not u._goal_reached(ego)
    ego.position, ego.heading = np.array([260.0, 4.0]), np.pi
    assert not u._goal_reached(ego)
    # past the merge area, in lane 0 of c→d: merged
    ego.position, ego.heading = np.array([330.0, 0.3]), 0.0
    assert u._goal_reached(ego)


@given(
    st.floats(150.0, 500.0), st.floats(-2.0, 10.0), st.floats(-np.pi / 2 + 0.01, np.pi / 2 - 0.01)
)
def test_merged_means_within_a_metre_of_a_main_lane_centre(x, y, heading):
    """Within 1 m of lane 0's or lane 1's centre from the start of the merge lane (x = 230) to
    the end of the road (x = 460); before it (a→b) or past it, not merged."""
    road = _merge_road()
    car = type("Car", (), {"position": np.array([x, y]), "heading": heading})()
    in_lane = min(abs(y - 0.0), abs(y - 4.0)) <= MERGED_LATERAL_M
    assert merged(road, car) == (in_lane and 230.0 <= x <= 460.0)


def test_main_road_lanes_are_the_roads_main_lanes():
    from trustcbf_highway.scenarios.goals import MAIN_ROAD_LANES

    net = _merge_road().network
    for index in MAIN_ROAD_LANES:
        lane = net.get_lane(index)
        assert lane.start[1] == lane.end[1] == 4.0 * index[2]  # straight, lane 0 at y = 0
    assert {(a, b) for a, b, _ in MAIN_ROAD_LANES} == {("b", "c"), ("c", "d")}


@functools.lru_cache(maxsize=1)
def _merge_road():
    import gymnasium as gym

    import trustcbf_highway

    trustcbf_highway.register_envs()

    env = gym.make("trustcbf/merge-v0", config={"vehicles_count": 0})
    env.reset(seed=0)
    return env.unwrapped.road
