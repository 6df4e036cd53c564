"""Fixtures for the environment tests: small, short episodes (the whole suite must stay fast).

The egos are the real ones (``trustcbf_highway.vehicles.ego.make_ego_vehicle``).
"""

from __future__ import annotations

import gymnasium as gym
import pytest

import trustcbf_highway  # noqa: F401  (registers the env IDs)
from trustcbf_highway.scenarios import ENV_IDS

#: A quick episode: few cars, 2 s at the default 5 Hz policy frequency.
SMALL = {"vehicles_count": 4, "duration": 2.0}


@pytest.fixture
def make_env():
    """``make_env(env_id, **config)`` → a gym env (closed after the test)."""
    envs = []

    def factory(env_id: str, render_mode: str | None = None, **config):
        env = gym.make(env_id, config={**SMALL, **config}, render_mode=render_mode)
        envs.append(env)
        return env

    yield factory
    for env in envs:
        env.close()


@pytest.fixture(params=ENV_IDS)
def env_id(request) -> str:
    return request.param
