"""Gymnasium registration of our environments, and their config keys for the CLI.

``register_envs()`` is idempotent (it checks gymnasium's registry first);
:func:`trustcbf_highway.register_envs` calls it with the safety-filter IDs, and
``import trustcbf_highway`` arranges that call (docs/design.md §4). gymnasium 1.x loads no
plugins by itself, so in a fresh interpreter use ``gym.make("trustcbf_highway:trustcbf/merge-v0")``
(gymnasium imports the package first) or import the package. Registering imports neither
highway-env nor the env modules.
"""

from __future__ import annotations

import importlib
from typing import Any

from trustcbf_highway.errors import ConfigError

__all__ = ["ENV_IDS", "ENTRY_POINTS", "register_envs", "env_class", "describe_env"]

ENTRY_POINTS: dict[str, str] = {
    "trustcbf/merge-v0": "trustcbf_highway.scenarios.merge:TrustMergeEnv",
    "trustcbf/merge-main-v0": "trustcbf_highway.scenarios.merge:TrustMergeMainEnv",
    "trustcbf/intersection-v0": "trustcbf_highway.scenarios.intersection:TrustIntersectionEnv",
}
ENV_IDS: tuple[str, ...] = tuple(ENTRY_POINTS)


def register_envs() -> None:
    """Register every ID of :data:`ENV_IDS` with gymnasium, skipping those already registered."""
    from gymnasium.envs.registration import register, registry

    for env_id, entry_point in ENTRY_POINTS.items():
        if env_id not in registry:
            register(id=env_id, entry_point=entry_point)


def _check_id(env_id: str) -> None:
    if env_id not in ENTRY_POINTS:
        from trustcbf_highway.vehicles.behaviors import suggest

        raise ConfigError(
            f"unknown environment id {env_id!r}{suggest(env_id, ENV_IDS)}; "
            f"available: {', '.join(ENV_IDS)}"
        )


def env_class(env_id: str) -> type[Any]:
    """The environment class registered under ``env_id``."""
    _check_id(env_id)
    module, name = ENTRY_POINTS[env_id].split(":")
    return getattr(importlib.import_module(module), name)  # type: ignore[no-any-return]


def describe_env(env_id: str) -> list[tuple[str, Any, str]]:
    """``(key, default, doc)`` for every config key of ``env_id``: our keys first, then highway-env's.

    Example
    -------
    >>> rows = describe_env("trustcbf/merge-v0")
    >>> rows[0][0]
    'controller'
    """
    from trustcbf_highway.scenarios.base import HIGHWAY_KEY_DOCS
    from trustcbf_highway.scenarios.config import SCENARIO_KEYS, ScenarioConfig

    defaults = env_class(env_id).default_config()
    docs = {name: doc for name, _, doc in ScenarioConfig.describe()}
    rows = [(key, defaults[key], docs[key]) for key in SCENARIO_KEYS]
    for key in sorted(k for k in defaults if k not in SCENARIO_KEYS):
        rows.append((key, defaults[key], HIGHWAY_KEY_DOCS.get(key, "highway-env setting")))
    return rows
