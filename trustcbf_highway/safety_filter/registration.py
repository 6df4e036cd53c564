"""Registration of the ``trustcbf/*-rl-v0`` IDs: each scenario env with the safety filter added.

The wrapper is named by its import string, so registering loads gymnasium's registry but not the
wrapper module (gymnasium imports it on ``make``), and the package's :func:`register_envs` can call
this at any point of an import.
"""

from __future__ import annotations

from collections.abc import Mapping

from trustcbf_highway.safety_filter.vocabulary import (
    DEFAULT_FILTER_CONTROLLER,
    DEFAULT_META_ACCELERATION_MPS2,
)

#: RL variant → the scenario it wraps.
RL_ENV_IDS: Mapping[str, str] = {
    "trustcbf/merge-rl-v0": "trustcbf/merge-v0",
    "trustcbf/merge-main-rl-v0": "trustcbf/merge-main-v0",
    "trustcbf/intersection-rl-v0": "trustcbf/intersection-v0",
}

#: gymnasium entry point of the wrapper (``TrustCBFSafetyFilter.wrapper_spec`` gives the same).
WRAPPER_ENTRY_POINT = "trustcbf_highway.safety_filter.wrapper:TrustCBFSafetyFilter"
#: The wrapper's arguments in the ``-rl-`` IDs (the recorded constructor arguments).
RL_WRAPPER_KWARGS: Mapping[str, object] = {
    "controller": DEFAULT_FILTER_CONTROLLER,
    "alpha": None,
    "filter": True,
    "meta_acceleration_mps2": DEFAULT_META_ACCELERATION_MPS2,
}


def register_rl_envs() -> None:
    """Register :data:`RL_ENV_IDS` with gymnasium (idempotent: skips IDs already registered).

    Each is the scenario env with ``config={"action_mode": "reference"}`` (its default action is
    highway-env's ContinuousAction ``[a, steering]``) and :class:`TrustCBFSafetyFilter`
    (``controller="trust-road"``) added by ``additional_wrappers``, so ``env.unwrapped`` is the plain
    scenario env and ``gym.make(env.spec)`` rebuilds the same stack. Other filter settings: wrap
    the plain ID, e.g. ``TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), filter=False)``.
    """
    from gymnasium.envs.registration import WrapperSpec, register, registry

    from trustcbf_highway.scenarios.registry import ENTRY_POINTS

    wrapper = WrapperSpec(
        name="TrustCBFSafetyFilter", entry_point=WRAPPER_ENTRY_POINT, kwargs=dict(RL_WRAPPER_KWARGS)
    )
    for env_id, base_id in RL_ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=ENTRY_POINTS[base_id],
            kwargs={"config": {"action_mode": "reference"}},
            additional_wrappers=(wrapper,),
        )
