"""Merge glue of the tactical layer: the gap choice as the layer's order, and the merge egos."""

import gymnasium as gym
import numpy as np
import pytest

from trustcbf_highway.control.gaps import GapConfig
from trustcbf_highway.control.tactical import EGO_FIRST, OTHER_FIRST, ConflictSet, TacticalConfig
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.registry import register_envs
from trustcbf_highway.vehicles.merge_gaps import GapOrder, MergeTacticalEgoVehicle


def _conflicts(cars, other_in):
    n = len(cars)
    return ConflictSet.build(car=cars, ego_in=np.full(n, 30.0), ego_out=np.full(n, 37.0),
                             other_in=other_in, other_out=np.asarray(other_in) + 7.0)  # fmt: skip


def test_gap_order_sets_the_order_of_target_lane_cars_from_the_chosen_gap():
    go = GapOrder(TacticalConfig(), GapConfig())
    # neighbours 0..2: 0 and 2 in the target lane (lead 20 m ahead, lag 15 m behind), 1 elsewhere
    go.prepare(210.0, [0, 2], [230.0, 195.0], [20.0, 20.0], [10, 11], (230.0, 300.0))
    c = _conflicts([0, 1, 2], [5.0, 40.0, 40.0])
    trusted = go.decide(c, 20.0, np.full(3, 20.0), np.array([0.0, 0.0, 0.9]))
    assert go.last_choice.lead_id == 10 and go.last_choice.lag_id == 11
    assert trusted.order[0] == OTHER_FIRST and trusted.order[2] == EGO_FIRST
    # the car outside the target lane keeps the layer's own order
    plain = GapOrder(TacticalConfig()).crossing.decide(c, 20.0, np.full(3, 20.0),
                                                       np.array([0.0, 0.0, 0.9]))  # fmt: skip
    assert trusted.order[1] == plain.order[1]
    # a distrusted gap-closer as lag: the ego goes behind it
    go.reset()
    go.prepare(210.0, [0, 2], [230.0, 195.0], [20.0, 20.0], [10, 11], (230.0, 300.0))
    distrusted = go.decide(c, 20.0, np.full(3, 20.0), np.array([0.0, 0.0, -0.9]))
    assert distrusted.order[2] == OTHER_FIRST
    assert go.last_choice.lead_id == 11


def test_gap_order_without_preparation_is_the_layers_order():
    go = GapOrder(TacticalConfig())
    c = _conflicts([0], [5.0])
    res = go.decide(c, 10.0, np.array([10.0]), np.array([0.0]))
    ref = GapOrder(TacticalConfig()).crossing.decide(c, 10.0, np.array([10.0]), np.array([0.0]))
    assert res.order.tolist() == ref.order.tolist()
    assert go.last_choice is None


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/merge-main-v0"])
def test_merge_envs_build_the_merge_ego_and_report_stalls(env_id):
    register_envs()
    env = gym.make(env_id, config={"controller": "tactical", "duration": 1.0,
                                   "controller_config": {"gaps": {"hysteresis": 2.0}}})  # fmt: skip
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    assert isinstance(ego, MergeTacticalEgoVehicle)
    assert ego.gap_config.hysteresis == 2.0
    _, _, _, _, info = env.step(None)
    assert "stalls" in ego.last_info
    if env_id == "trustcbf/merge-v0":
        assert isinstance(ego.controller.order, GapOrder)
        assert "gap" in ego.last_info
    env.close()


def test_bad_gap_key_is_named():
    register_envs()
    cfg = {"controller": "tactical", "duration": 1.0,
           "controller_config": {"gaps": {"hystersis": 1}}}  # fmt: skip
    with pytest.raises(ConfigError, match="unknown key 'hystersis' in GapConfig"):
        gym.make("trustcbf/merge-v0", config=cfg).reset(seed=0)
