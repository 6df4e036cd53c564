"""Scenarios: our gymnasium environments on highway-env roads, and their configuration.

IDs (registered on ``import trustcbf_highway``): ``trustcbf/merge-v0`` (ego merges from the
on-ramp), ``trustcbf/merge-main-v0`` (ego on the main road while ramp traffic merges),
``trustcbf/intersection-v0`` (ego crosses a four-way intersection). See ``registry`` for
:func:`register_envs`, :data:`ENV_IDS` and :func:`describe_env`; env classes are imported lazily so
that registering does not import highway-env.
"""

from __future__ import annotations

from trustcbf_highway.lazy import lazy_exports
from trustcbf_highway.scenarios.registry import ENV_IDS, describe_env, env_class, register_envs

__all__ = [
    "ENV_IDS",
    "register_envs",
    "describe_env",
    "env_class",
    "ScenarioConfig",
    "TrustMergeEnv",
    "TrustMergeMainEnv",
    "TrustIntersectionEnv",
]

_LAZY = {
    "ScenarioConfig": "trustcbf_highway.scenarios.config",
    "TrustMergeEnv": "trustcbf_highway.scenarios.merge",
    "TrustMergeMainEnv": "trustcbf_highway.scenarios.merge",
    "TrustIntersectionEnv": "trustcbf_highway.scenarios.intersection",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
