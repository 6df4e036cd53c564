"""Scenario names: short names, our IDs with or without their namespace, gymnasium IDs."""

from __future__ import annotations

import pytest

from trustcbf_highway.analysis.presets import SCENARIO_ALIASES, resolve_scenario
from trustcbf_highway.errors import ConfigError


@pytest.mark.parametrize("short, env_id", sorted(SCENARIO_ALIASES.items()))
def test_every_spelling_of_our_scenarios_resolves(short, env_id):
    assert resolve_scenario(short) == env_id
    assert resolve_scenario(env_id) == env_id
    assert resolve_scenario(env_id.removeprefix("trustcbf/")) == env_id
    assert resolve_scenario(f"  {short} ") == env_id


def test_gymnasium_ids_pass_and_unknown_names_are_named():
    import highway_env  # noqa: F401  (registers highway-env's IDs)

    assert resolve_scenario("highway-v0") == "highway-v0"
    assert resolve_scenario("highway_env:merge-v0") == "highway_env:merge-v0"
    with pytest.raises(ConfigError, match="unknown scenario 'intersection-v9'; did you mean"):
        resolve_scenario("intersection-v9")
