"""Bad configs raise ConfigError with a message naming the key, before any simulation."""

from __future__ import annotations

import gymnasium as gym
import pytest

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios import describe_env
from trustcbf_highway.scenarios.config import ScenarioConfig


def make(env_id="trustcbf/merge-v0", **config):
    return gym.make(env_id, config={"vehicles_count": 0, **config})


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"alpah": 1.0}, r"unknown key 'alpah' in TrustMergeEnv config; did you mean 'alpha'\?"),
        ({"vehicle_count": 3}, r"did you mean 'vehicles_count'\?"),
        ({"simulation_frequncy": 15}, r"did you mean 'simulation_frequency'\?"),
        ({"controller": "trsut"}, r"unknown controller 'trsut'; did you mean 'trust'\?"),
        ({"alpha": -1.0}, r"ScenarioConfig.alpha must be in \(0.0, inf\), got -1.0"),
        ({"alpha": 0}, r"alpha must be in \(0.0, inf\)"),
        ({"controlled_vehicles": 0}, r"controlled_vehicles must be in \[1, inf\), got 0"),
        ({"controlled_vehicles": 4}, r"supports at most 3 controlled vehicles"),
        ({"vehicles_count": -1}, r"vehicles_count must be in \[0, 200\]"),
        ({"duration": 0}, r"duration must be in \(0.0, 86400.0\]"),
        ({"solver": "osqp"}, r"solver must be one of 'daqp', 'cvxpy'"),
        ({"trust_model": "roads"}, r"trust_model must be one of 'paper', 'road'.*did you mean 'road'"),
        ({"action_mode": "manual"}, r"action_mode must be one of 'autonomous', 'reference'"),
        ({"traffic_mix": {"cooperative": 0.5, "aggressive": 0.4}}, r"traffic_mix fractions must sum to 1, got sum 0.9 \(cooperative: 0.5, aggressive: 0.4\)"),
        ({"traffic_mix": {"cooperativ": 1.0}}, r"unknown traffic label 'cooperativ' in ScenarioConfig.traffic_mix; did you mean 'cooperative'\?"),
        ({"traffic_mix": {"cooperative": 1.5, "aggressive": -0.5}}, r"traffic_mix\['aggressive'\] must be a fraction >= 0"),
        ({"traffic_mix": [0.5, 0.5]}, r"traffic_mix must be a mapping"),
        ({"aggressive_behaviors": ["timed"]}, r"aggressive behavior 'timed' is not available in scenario 'merge'; available: gap_close"),
        ({"aggressive_behaviors": ["brake-check"]}, r"aggressive_behaviors\[0\] must be one of .*did you mean 'brake_check'"),
        ({"indifferent_behaviors": []}, r"indifferent_behaviors must list at least one"),
        ({"controller_config": 3}, r"controller_config must be a mapping"),
        ({"action_mode": "reference", "action": {"type": "DiscreteMetaAction"}}, r"action_mode='reference' needs a ContinuousAction"),
        ({"other_vehicles_type": "highway_env.vehicle.behavior.AggressiveVehicle"}, r"other_vehicles_type is not used"),
        ({"policy_frequency": 30}, r"policy_frequency \(30\) must not exceed simulation_frequency \(15\)"),
    ],
)  # fmt: skip
def test_bad_merge_configs_raise(config, match):
    with pytest.raises(ConfigError, match=match):
        make(**config)


@pytest.mark.parametrize(
    ("config", "match"),
    [
        ({"initial_vehicle_count": 5}, r"'initial_vehicle_count' is not a key of TrustIntersectionEnv: use 'vehicles_count'"),
        ({"destination": "o7"}, r"destination must be one of 'o0', 'o1', 'o2', 'o3' or None"),
        ({"aggressive_behaviors": ["block"]}, r"'block' is not available in scenario 'intersection'; available: timed, fake_yield"),
        ({"controlled_vehicles": 5}, r"at most 4 controlled vehicles"),
        ({"spawn_probability": 2.0}, r"spawn_probability must be in \[0, 1\]"),
    ],
)  # fmt: skip
def test_bad_intersection_configs_raise(config, match):
    with pytest.raises(ConfigError, match=match):
        make("trustcbf/intersection-v0", **config)


def test_merge_main_has_its_own_attacks():
    with pytest.raises(ConfigError, match="'gap_close' is not available in scenario 'merge-main'"):
        make("trustcbf/merge-main-v0", aggressive_behaviors=["gap_close"])


def test_reconfiguring_on_reset_is_validated_too():
    env = make()
    with pytest.raises(ConfigError, match="did you mean 'alpha'"):
        env.reset(options={"config": {"alpah": 2.0}})
    env.reset(seed=0, options={"config": {"alpha": 2.0}})
    assert env.unwrapped.scenario_config.alpha == 2.0
    env.close()


def test_config_is_validated_before_any_simulation(monkeypatch):
    from trustcbf_highway.scenarios.merge import TrustMergeEnv

    calls = []
    monkeypatch.setattr(TrustMergeEnv, "_reset", lambda self: calls.append(1))
    with pytest.raises(ConfigError):
        TrustMergeEnv(config={"traffic_mix": {"aggressive": 2.0}})
    assert calls == []


def test_valid_config_round_trips_into_the_env():
    env = make(
        controller="fixed",
        alpha=5,
        traffic_mix={"aggressive": 0.5, "indifferent": 0.5},
        aggressive_behaviors=["cut_in"],
        controller_config={"ego": {"sensing_range_m": 60.0}},
    )
    sc = env.unwrapped.scenario_config
    assert sc.alpha == 5.0 and sc.controller == "fixed" and sc.aggressive_behaviors == ("cut_in",)
    assert sc.controller_config == {"ego": {"sensing_range_m": 60.0}}
    assert env.unwrapped.config["alpha"] == 5.0
    env.close()


def test_controller_config_is_validated_by_the_ego_factory():
    with pytest.raises(ConfigError, match="unknown key 'kapa'.*did you mean 'kappa'"):
        make(controller_config={"kapa": 1.0})


def test_scenario_config_defaults_and_describe():
    cfg = ScenarioConfig()
    assert cfg.controller == "trust" and cfg.trust_model == "road"  # = 'trust-road', the default
    assert cfg.action_mode == "autonomous" and cfg.controlled_vehicles == 1
    assert abs(sum(cfg.traffic_mix.values()) - 1.0) < 1e-12
    labels, p = ScenarioConfig(traffic_mix={"aggressive": 1.0}).fractions()
    assert dict(zip(labels, p)) == {"cooperative": 0.0, "aggressive": 1.0, "indifferent": 0.0}
    assert ScenarioConfig(traffic_mix={"aggressive": 1.0 - 1e-7, "cooperative": 0}).traffic_mix
    docs = dict((k, doc) for k, _, doc in describe_env("trustcbf/merge-main-v0"))
    assert "fraction" in docs["traffic_mix"]
