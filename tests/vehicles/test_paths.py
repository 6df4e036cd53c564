"""Lane-graph paths and conflicts on highway-env's intersection road."""

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.paths import ConflictTable


@pytest.fixture(scope="module")
def network():
    env = gym.make("trustcbf/intersection-v0", config={"vehicles_count": 0})
    env.reset(seed=0)
    net = env.unwrapped.road.network
    env.close()
    return net


EGO_LEFT = (("o0", "ir0", 0), ("ir0", "il1", 0), ("il1", "o1", 0))


def test_table_is_built_once_per_network_and_options(network):
    t1 = ConflictTable.for_network(network)
    assert ConflictTable.for_network(network) is t1
    assert ConflictTable.for_network(network, distance_m=2.5) is not t1


def test_paths_from_an_approach_are_its_three_turns(network):
    table = ConflictTable.for_network(network)
    paths = table.paths_from(("o2", "ir2", 0))
    assert len(paths) == 3
    assert {p[1][1] for p in paths} == {"il0", "il1", "il3"}
    assert all(len(p) == 3 for p in paths)


def test_left_turn_conflicts_with_oncoming_straight_and_a_merge(network):
    table = ConflictTable.for_network(network)
    straight = table.path_pair(EGO_LEFT, (("o2", "ir2", 0), ("ir2", "il0", 0), ("il0", "o0", 0)))
    assert len(straight) == 1
    # on the ego's path the crossing lies on its turn lane (100 m approach, 20.4 m turn)
    assert 100.0 - 3.5 < straight.ego_in[0] < straight.ego_out[0] < 120.4 + 3.5
    merge = table.path_pair(EGO_LEFT, (("o2", "ir2", 0), ("ir2", "il1", 0), ("il1", "o1", 0)))
    assert len(merge) == 1  # the converging turn lanes; the shared exit lane is rear-end
    assert merge.ego_out[0] == pytest.approx(120.4 + 3.5, abs=0.6)
    assert merge.other_priority[0] > merge.ego_priority[0]


def test_parallel_approaches_have_no_conflict(network):
    table = ConflictTable.for_network(network)
    # ego on the south approach; a car leaving to the south on the exit lane beside it
    exit_south = (("il0", "o0", 0),)
    assert len(table.path_pair(EGO_LEFT[:1], exit_south)) == 0


def test_car_conflicts_are_remaining_distances(network):
    table = ConflictTable.for_network(network)
    lane = ("o2", "ir2", 0)
    car = table.car_conflicts(EGO_LEFT, 50.0, 0.0, [(lane, 60.0)])
    assert len(car) >= 2
    assert np.all(car.ego_out > 0) and np.all(car.other_out > 0)
    later = table.car_conflicts(EGO_LEFT, 60.0, 0.0, [(lane, 70.0)])
    assert later.ego_in.min() == pytest.approx(car.ego_in.min() - 10.0)
    assert np.all(car.priority == -1)  # the vertical left turn has the lowest priority


def test_possible_lanes_keeps_siblings_only_near_the_start(network):
    table = ConflictTable.for_network(network)
    lane = table.lane(("ir2", "il0", 0))
    p = lane.position(1.0, 0.0)
    near = table.possible_lanes(("ir2", "il0", 0), p, float(lane.heading_at(1.0)))
    assert len(near) >= 2  # right and left turns still overlap here
    p = lane.position(15.0, 0.0)
    far = table.possible_lanes(("ir2", "il0", 0), p, float(lane.heading_at(15.0)))
    assert [li for li, _ in far] == [("ir2", "il0", 0)]


def test_bad_options(network):
    with pytest.raises(ConfigError, match="step_m"):
        ConflictTable(network, step_m=0.0)
    with pytest.raises(ConfigError, match="depth"):
        ConflictTable(network, depth=0)


def test_an_exit_lane_does_not_continue_into_the_approach_beside_it(network):
    table = ConflictTable.for_network(network)
    # il0 → o0 ends at node o0, where the approach o0 → ir0 starts 4 m away (the other side)
    assert table.next_lanes(("il0", "o0", 0)) == []
    assert table.paths_from(("il0", "o0", 0)) == ((("il0", "o0", 0),),)
    assert len(table.next_lanes(("o0", "ir0", 0))) == 3
    loose = ConflictTable(network, continuity_m=10.0)
    assert loose.next_lanes(("il0", "o0", 0)) == [("o0", "ir0", 0)]
    with pytest.raises(ConfigError, match="continuity_m"):
        ConflictTable(network, continuity_m=0.0)
