"""``trustcbf-highway envs``: our env IDs with their config keys, defaults and docs."""

from __future__ import annotations

import argparse
from typing import Any


# -- other commands ------------------------------------------------------------------------------
def _short_default(value: Any, width: int = 36) -> str:
    text = repr(value)
    return text if len(text) <= width else text[: width - 1] + "…"


def _cmd_envs(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.presets import SCENARIO_ALIASES, resolve_scenario
    from trustcbf_highway.scenarios.registry import ENV_IDS, describe_env

    ids = [resolve_scenario(e) for e in args.env_ids] or list(ENV_IDS)
    alias = {v: k for k, v in SCENARIO_ALIASES.items()}
    if args.ids:
        for env_id in ids:
            print(env_id)
        return 0
    from trustcbf_highway.scenarios.config import SCENARIO_KEYS

    for n, env_id in enumerate(ids):
        rows = describe_env(env_id)
        if n:
            print()
        short = f" (short name: {alias[env_id]})" if env_id in alias else ""
        print(f"{env_id}{short}")
        for title, ours in (("trustcbf keys", True), ("highway-env keys", False)):
            group = [r for r in rows if (r[0] in SCENARIO_KEYS) == ours]
            if not group:
                continue
            print(f"  {title}:")
            width = max(len(k) for k, _, _ in group)
            for key, default, doc in group:
                print(f"    {key.ljust(width)}  {_short_default(default).ljust(36)}  {doc}")
    return 0
