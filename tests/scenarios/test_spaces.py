"""A space seeded before ``reset`` keeps its generator (highway-env re-creates spaces on reset)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway

trustcbf_highway.register_envs()


def _samples(env_id: str, seed: int) -> list[np.ndarray]:
    env = gym.make(env_id, config={"vehicles_count": 2, "duration": 2.0})
    env.action_space.seed(seed)  # the usual gymnasium order: seed the space, then reset
    env.observation_space.seed(seed)
    out = []
    for episode in range(2):
        env.reset(seed=seed if episode == 0 else None)
        out += [env.action_space.sample() for _ in range(3)]
        out.append(env.observation_space.sample())
    env.close()
    return out


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/intersection-rl-v0"])
def test_seeded_spaces_survive_reset(env_id: str) -> None:
    a, b = _samples(env_id, 7), _samples(env_id, 7)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_array_equal(x, y)
    assert not all(np.array_equal(x, y) for x, y in zip(a, _samples(env_id, 8), strict=True))


def test_a_changed_space_is_rebuilt() -> None:
    env = gym.make("trustcbf/merge-v0", config={"vehicles_count": 2})
    env.reset(seed=0)
    before = env.unwrapped.observation_space
    env.reset(seed=0, options={"config": {"observation": {"type": "Kinematics", "vehicles_count": 3}}})
    assert env.unwrapped.observation_space.shape == (3, 5) != before.shape
    env.close()
