"""The pruned closest-lane look-up returns highway-env's own answer (scenarios/lane_lookup.py)."""

import numpy as np
import pytest
from highway_env.road.lane import CircularLane, StraightLane
from highway_env.road.road import RoadNetwork
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.scenarios.lane_lookup import ClosestLane, install_closest_lane


def _network() -> RoadNetwork:
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0, 0], [100, 0]))
    net.add_lane("a", "b", StraightLane([0, 4], [100, 4]))
    net.add_lane("b", "c", CircularLane([100, 20], 20, -np.pi / 2, 0, clockwise=True))
    net.add_lane("c", "d", StraightLane([120, 20], [120, 80]))
    net.add_lane("x", "y", StraightLane([50, -40], [50, 40]))  # crosses a–b
    return net


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-30, 150), st.floats(-50, 100),
    st.one_of(st.none(), st.floats(-7, 7)),
)  # fmt: skip
def test_same_index_as_highway_env_everywhere(x, y, heading):
    net = _network()
    fast = ClosestLane(net)
    p = np.array([x, y])
    assert fast(p, heading) == RoadNetwork.get_closest_lane_index(net, p, heading)


def test_ties_go_to_the_first_lane_and_the_boxes_follow_new_lanes():
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0, 0], [10, 0]))
    net.add_lane("c", "d", StraightLane([0, 0], [10, 0]))  # the same lane twice: a tie
    fast = ClosestLane(net)
    assert fast(np.array([5.0, 1.0]), 0.0) == ("a", "b", 0)
    net.add_lane("e", "f", StraightLane([0, 50], [10, 50]))  # added after the first call
    assert fast(np.array([5.0, 49.0]), 0.0) == ("e", "f", 0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # highway-env's own loop on inf
@pytest.mark.parametrize("p", [[np.nan, 0.0], [np.inf, 1.0]])
def test_non_finite_positions_get_highway_envs_answer(p):
    net = _network()
    p = np.array(p)
    assert ClosestLane(net)(p, 0.0) == RoadNetwork.get_closest_lane_index(net, p, 0.0)
    assert ClosestLane(net)(np.array([5.0, 1.0]), float("nan")) == (
        RoadNetwork.get_closest_lane_index(net, np.array([5.0, 1.0]), float("nan"))
    )


def test_far_lanes_are_not_evaluated(monkeypatch):
    net = _network()
    calls = []
    for to_dict in net.graph.values():
        for lanes in to_dict.values():
            for lane in lanes:
                orig = lane.distance_with_heading
                monkeypatch.setattr(lane, "distance_with_heading",
                                    lambda p, h, _o=orig, _l=lane: calls.append(_l) or _o(p, h))
    assert ClosestLane(net)(np.array([120.5, 70.0]), np.pi / 2) == ("c", "d", 0)
    assert len(calls) == 1  # every other lane's box is farther than its distance (≈ 0.5 m)


def test_install_is_idempotent_and_per_network():
    net, other = _network(), _network()
    install_closest_lane(net)
    first = net.get_closest_lane_index
    install_closest_lane(net)
    assert net.get_closest_lane_index is first and isinstance(first, ClosestLane)
    assert not isinstance(other.__dict__.get("get_closest_lane_index"), ClosestLane)


@pytest.mark.parametrize("env_id", ["trustcbf/intersection-v0", "trustcbf/merge-v0"])
def test_every_env_road_uses_it_and_agrees_on_its_vehicles(env_id):
    import gymnasium as gym

    from trustcbf_highway import register_envs

    register_envs()
    env = gym.make(env_id)
    env.reset(seed=0)
    road = env.unwrapped.road
    assert isinstance(road.network.__dict__.get("get_closest_lane_index"), ClosestLane)
    for _ in range(10):
        env.step(env.action_space.sample())
        for v in road.vehicles:
            assert road.network.get_closest_lane_index(v.position, v.heading) == (
                RoadNetwork.get_closest_lane_index(road.network, v.position, v.heading)
            )
    env.close()
