"""The pruned closest-lane look-up returns highway-env's own answer (scenarios/lane_lookup.py)."""

import numpy as np
import pytest
from highway_env.road.lane import CircularLane, SineLane, StraightLane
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


@settings(max_examples=200, deadline=None)
@given(
    st.floats(0.5, 12.0), st.floats(0.05, 1.0), st.floats(-3.2, 3.2),
    st.floats(-20.0, 40.0), st.floats(-25.0, 25.0), st.one_of(st.none(), st.floats(-4, 4)),
)  # fmt: skip
def test_sine_lanes_of_any_amplitude_and_pulsation(amplitude, pulsation, phase, x, y, heading):
    net = RoadNetwork()
    net.add_lane("a", "b", SineLane([0, 0], [10, 0], amplitude, pulsation, phase))
    net.add_lane("x", "y", StraightLane([0, 8], [10, 8]))
    net.add_lane("u", "v", StraightLane([0, -13], [30, -13]))
    p = np.array([x, y])
    assert ClosestLane(net)(p, heading) == RoadNetwork.get_closest_lane_index(net, p, heading)


@pytest.mark.parametrize(
    "sine, straight, p",
    [  # a reviewer's counterexamples to a box sampled along the sine (aliasing; past the end)
        ((5.0, np.pi, 0.0), ([0, 8], [10, 8]), [0.5, 5.0]),
        ((10.0, np.pi / 10, 0.0), ([0, -13], [30, -13]), [13.0, 10 * np.sin(1.3 * np.pi)]),
    ],
)
def test_sine_lane_counterexamples(sine, straight, p):
    net = RoadNetwork()
    net.add_lane("x", "y", StraightLane(*straight))
    net.add_lane("a", "b", SineLane([0, 0], [10, 0], *sine))
    p = np.array(p)
    assert ClosestLane(net)(p, None) == RoadNetwork.get_closest_lane_index(net, p, None)
    assert ClosestLane(net)(p, None) == ("a", "b", 0)


@pytest.mark.filterwarnings("ignore::RuntimeWarning")  # highway-env on a zero-length lane
def test_a_lane_without_a_finite_box_is_always_evaluated():
    net = RoadNetwork()
    net.add_lane("a", "b", StraightLane([0, 0], [100, 0]))
    net.add_lane("z", "z", StraightLane([500, 500], [500, 500]))  # zero length: NaN distances
    p = np.array([5.0, 1.0])
    assert ClosestLane(net)(p, 0.0) == RoadNetwork.get_closest_lane_index(net, p, 0.0)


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
    from highway_env.road.partitioned_road import PartitionedRoadNetwork

    part = PartitionedRoadNetwork()
    assert not isinstance(install_closest_lane(part).__dict__.get("get_closest_lane_index"),
                          ClosestLane)  # its own look-up stays  # fmt: skip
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
