"""``trustcbf-highway envs``: our env IDs with their config keys, defaults and docs."""

from __future__ import annotations

import argparse
from typing import Any

from trustcbf_highway.errors import (
    ConfigError,
)


# -- other commands ------------------------------------------------------------------------------
def _default_lines(value: Any, width: int = 36) -> list[str]:
    """The full ``repr`` of a default, in lines of at most ``width`` characters (never cut)."""
    text = repr(value)
    return [text[i : i + width] for i in range(0, len(text), width)] or [""]


class _Name(str):
    """A default shown without quotes (its repr is itself)."""

    def __repr__(self) -> str:
        return str(self)


def _vocabulary_name(mode: str, trust_model: str | None) -> str:
    """How the env's default ``controller`` mode and ``trust_model`` read in the vocabulary."""
    name = {("trust", "road"): "trust-road", ("tactical", "road"): "tactical"}.get(
        (mode, trust_model or ""), mode
    )
    return repr(name)


def _cmd_envs(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.presets import SCENARIO_ALIASES, resolve_scenario
    from trustcbf_highway.safety_filter import DEFAULT_FILTER_CONTROLLER, RL_ENV_IDS
    from trustcbf_highway.scenarios.config import SCENARIO_KEYS
    from trustcbf_highway.scenarios.registry import ENV_IDS, describe_env

    every = [*ENV_IDS, *RL_ENV_IDS]
    ids = [e if f"trustcbf/{e}" not in every else f"trustcbf/{e}" for e in args.env_ids]
    ids = [resolve_scenario(e) for e in ids] or every
    for env_id in ids:
        if env_id not in every:
            raise ConfigError(f"{env_id!r} is not one of our env IDs ({', '.join(every)})")
    alias = {v: k for k, v in SCENARIO_ALIASES.items()}
    if args.ids:
        for env_id in ids:
            print(env_id)
        return 0
    for n, env_id in enumerate(ids):
        base = RL_ENV_IDS.get(env_id, env_id)
        rows = describe_env(base)
        if n:
            print()
        if env_id in RL_ENV_IDS:
            rows = [(k, "reference" if k == "action_mode" else d, doc) for k, d, doc in rows]
            print(f"{env_id} ({base} with action_mode='reference', wrapped in "
                  f"TrustCBFSafetyFilter(controller={DEFAULT_FILTER_CONTROLLER!r}); "
                  "docs/environments.md: observation, action, reward)")  # fmt: skip
        else:
            short = f" (short name: {alias[env_id]})" if env_id in alias else ""
            print(f"{env_id}{short}")
        for title, ours in (("trustcbf keys", True), ("highway-env keys", False)):
            group = [r for r in rows if (r[0] in SCENARIO_KEYS) == ours]
            if not group:
                continue
            print(f"  {title}:")
            width = max(len(k) for k, _, _ in group)
            defaults = dict((k, d) for k, d, _ in group)
            for key, default, doc in group:
                if key == "controller" and ours:  # the mode + trust_model pair as one name
                    default = _Name(_vocabulary_name(default, defaults.get("trust_model")))
                first, *more = _default_lines(default)
                print(f"    {key.ljust(width)}  {first.ljust(36)}  {doc}")
                for line in more:  # a long default continues under itself, never cut
                    print(f"    {' ' * width}  {line}")
    return 0
