"""The regulated road's priority pass with one trajectory prediction per vehicle decides what
highway-env's pass decides (scenarios/contacts.ContactRecordingRegulatedRoad)."""

import copy

import gymnasium as gym
import pytest
from highway_env.road.regulation import RegulatedRoad

from trustcbf_highway import register_envs
from trustcbf_highway.scenarios.contacts import ContactRecordingRegulatedRoad


def _state(road):
    return [(getattr(v, "vid", i), v.target_speed, getattr(v, "is_yielding", False),
             getattr(v, "yield_timer", None)) for i, v in enumerate(road.vehicles)]  # fmt: skip


@pytest.mark.parametrize("seed", [0, 1])
def test_same_yielding_vehicles_as_highway_envs_pass(seed):
    register_envs()
    env = gym.make("trustcbf/intersection-v0", config={"vehicles_count": 8})
    env.reset(seed=seed)
    passes = 0
    for _ in range(30):
        env.step(env.action_space.sample())
        road = env.unwrapped.road
        assert isinstance(road, ContactRecordingRegulatedRoad)
        ours, theirs = copy.deepcopy(road), copy.deepcopy(road)
        ContactRecordingRegulatedRoad.enforce_road_rules(ours)
        RegulatedRoad.enforce_road_rules(theirs)
        assert _state(ours) == _state(theirs)
        passes += any(y for _, _, y, _ in _state(theirs))
        # the memo is gone after the pass
        assert all("predict_trajectory_constant_speed" not in v.__dict__ for v in ours.vehicles)
    env.close()
    assert passes > 0  # some vehicle yielded in the frames compared: the test can fail


def test_each_vehicle_is_predicted_once_per_pass(monkeypatch):
    from highway_env.vehicle.controller import ControlledVehicle

    register_envs()
    env = gym.make("trustcbf/intersection-v0", config={"vehicles_count": 8})
    env.reset(seed=1)
    for _ in range(5):
        env.step(env.action_space.sample())
    road = env.unwrapped.road
    counted = []
    real = ControlledVehicle.predict_trajectory_constant_speed

    def spy(self, times):
        counted.append(self)
        return real(self, times)

    monkeypatch.setattr(ControlledVehicle, "predict_trajectory_constant_speed", spy)
    road.enforce_road_rules()
    ours = len(counted)
    counted.clear()
    RegulatedRoad.enforce_road_rules(road)
    n = len(road.vehicles)
    assert n >= 4
    assert ours <= n  # once per vehicle
    assert len(counted) > ours  # highway-env's pass predicts each vehicle once per pair
    env.close()
