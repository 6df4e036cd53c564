"""The ``-rl-`` IDs: registered by name, without loading the wrapper, and equal to its own spec."""

from __future__ import annotations

import gymnasium as gym

import trustcbf_highway
from trustcbf_highway.safety_filter import TrustCBFSafetyFilter
from trustcbf_highway.safety_filter.registration import (
    RL_ENV_IDS,
    RL_WRAPPER_KWARGS,
    WRAPPER_ENTRY_POINT,
)

trustcbf_highway.register_envs()


def test_registered_wrapper_is_the_wrappers_own_spec() -> None:
    """The string entry point and kwargs are what gymnasium records for a constructed wrapper,
    so ``gym.make(env.spec)`` and the registered spec agree."""
    from gymnasium.envs.registration import registry

    own = TrustCBFSafetyFilter.wrapper_spec(**RL_WRAPPER_KWARGS)
    assert own.entry_point == WRAPPER_ENTRY_POINT
    for env_id in RL_ENV_IDS:
        assert registry[env_id].additional_wrappers == (own,)
    env = gym.make("trustcbf/merge-rl-v0")
    try:
        assert env.spec.additional_wrappers == (own,)
    finally:
        env.close()



def test_registering_loads_neither_the_wrapper_nor_highway_env(fresh_python) -> None:
    out = fresh_python(
        "import sys, gymnasium, trustcbf_highway\n"
        "from gymnasium.envs.registration import registry\n"
        "print('trustcbf/merge-rl-v0' in registry,\n"
        "      'trustcbf_highway.safety_filter.wrapper' in sys.modules,\n"
        "      'highway_env' in sys.modules)"
    )
    assert out == "True False False"


def test_importing_the_filter_first_registers_every_id(fresh_python) -> None:
    """The old partial-import guard is gone: importing the filter module first (which imports
    gymnasium through the package's hook) still registers the ``-rl-`` IDs."""
    out = fresh_python(
        "from trustcbf_highway.safety_filter import TrustCBFSafetyFilter\n"
        "from gymnasium.envs.registration import registry\n"
        "print(all(i in registry for i in ('trustcbf/merge-v0', 'trustcbf/merge-rl-v0',"
        " 'trustcbf/intersection-rl-v0')))"
    )
    assert out == "True"
