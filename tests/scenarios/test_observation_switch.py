"""``compute_observation``: the benchmark runner's switch that skips highway-env's observation.

With the key on (the default) every env returns highway-env's observation as before; with it off,
reset/step return zeros of the same space and everything else (trajectories, info) is identical.
"""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces
from gymnasium.utils.env_checker import check_env
from highway_env.envs.common.observation import observation_factory

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.safety_filter import RL_ENV_IDS
from trustcbf_highway.scenarios import describe_env
from trustcbf_highway.scenarios.base import SkippedObservation, zero_observation


def _strip_timing(info: dict) -> dict:
    # info["trustcbf"] (a StepInfo) compares without its timings; arrays become lists
    return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in info.items()}


def _run(env_id: str, on: bool, steps: int, **config) -> tuple[list, list]:
    env = gym.make(env_id, config={"compute_observation": on, **config})
    obs, info = env.reset(seed=3)
    info.pop("action")  # highway-env's reset info holds a random action_space.sample()
    observations, records = [obs], [_strip_timing(info)]
    for _ in range(steps):
        obs, reward, terminated, truncated, info = env.step(np.zeros(env.action_space.shape))
        positions = [tuple(np.round(v.position, 12)) for v in env.unwrapped.road.vehicles]
        observations.append(obs)
        records.append((_strip_timing(info), reward, terminated, truncated, positions))
        if terminated or truncated:
            break
    env.close()
    return observations, records


def test_default_observation_is_highway_envs(env_id, make_env):
    env = make_env(env_id)
    obs, _ = env.reset(seed=1)
    u = env.unwrapped
    assert not isinstance(u.observation_type, SkippedObservation)
    fresh = observation_factory(u, u.config["observation"])  # highway-env's own, built anew
    np.testing.assert_array_equal(obs, fresh.observe())
    obs, *_ = env.step(np.zeros(env.action_space.shape))
    np.testing.assert_array_equal(obs, fresh.observe())
    assert np.abs(obs).sum() > 0


@pytest.mark.parametrize("controller", ["trust", "idm"])
def test_skipped_observation_changes_nothing_else(env_id, controller):
    kw = {"vehicles_count": 5, "duration": 2.0, "controller": controller}
    obs_on, rec_on = _run(env_id, True, 10, **kw)
    obs_off, rec_off = _run(env_id, False, 10, **kw)
    assert rec_on == rec_off  # info, reward, flags and every vehicle's position
    env = gym.make(env_id)
    space = env.observation_space
    env.close()
    for real, zero in zip(obs_on, obs_off):
        assert zero.shape == real.shape and zero.dtype == real.dtype
        assert space.contains(zero) and not zero.any()
    assert any(np.abs(o).sum() > 0 for o in obs_on)


def test_skipped_observation_with_several_egos():
    kw = {
        "vehicles_count": 4, "duration": 1.0, "controlled_vehicles": 2,
        "observation": {
            "type": "MultiAgentObservation", "observation_config": {"type": "Kinematics"},
        },
    }  # fmt: skip
    obs_on, rec_on = _run("trustcbf/intersection-v0", True, 5, **kw)
    obs_off, rec_off = _run("trustcbf/intersection-v0", False, 5, **kw)
    assert rec_on == rec_off
    assert isinstance(obs_off[-1], tuple) and len(obs_off[-1]) == 2
    assert all(not o.any() and o.shape == r.shape for o, r in zip(obs_off[-1], obs_on[-1]))


def test_skipped_observation_is_a_fresh_copy(make_env):
    env = make_env("trustcbf/merge-v0", compute_observation=False)
    obs, _ = env.reset(seed=0)
    obs[:] = 7.0  # a caller writing into it must not change the next one
    obs, *_ = env.step(np.zeros(2))
    assert not obs.any()


def test_check_env_passes_without_observation(env_id, make_env):
    env = make_env(env_id, compute_observation=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)


def test_rl_envs_keep_their_observation():
    for env_id in RL_ENV_IDS:
        env = gym.make(env_id, config={"vehicles_count": 3, "duration": 1.0})
        obs, _ = env.reset(seed=0)
        u = env.unwrapped
        assert not isinstance(u.observation_type, SkippedObservation)
        np.testing.assert_array_equal(obs, u.observation_type.observe())
        assert np.abs(obs).sum() > 0
        env.close()


def test_switch_is_validated_and_documented(make_env):
    with pytest.raises(ConfigError, match="compute_observation"):
        make_env("trustcbf/merge-v0", compute_observation="no")
    docs = {key: (default, doc) for key, default, doc in describe_env("trustcbf/merge-v0")}
    default, doc = docs["compute_observation"]
    assert default is True and "zero" in doc


def test_reset_options_can_switch_it(make_env):
    env = make_env("trustcbf/merge-v0")
    obs, _ = env.reset(seed=0, options={"config": {"compute_observation": False}})
    assert not obs.any()
    obs, _ = env.reset(seed=0, options={"config": {"compute_observation": True}})
    assert obs.any()


def test_zero_observation_of_composite_spaces():
    space = spaces.Dict(
        {
            "box": spaces.Box(low=1.0, high=2.0, shape=(2,)),
            "pair": spaces.Tuple((spaces.Discrete(3, start=1), spaces.MultiBinary(2))),
        }
    )
    zero = zero_observation(space)
    assert space.contains(zero)
    np.testing.assert_array_equal(zero["box"], [1.0, 1.0])  # zeros clipped into the bounds
    assert zero["pair"][0] == 1
    with pytest.raises(ConfigError, match="no zero observation"):
        zero_observation(spaces.Text(3))
