"""The ego profile of each scenario, by the env's ``SCENARIO`` name (docs/design.md §2); ``"highway"``
for highway-env's own roads (the safety filter's swapped ego)."""

from __future__ import annotations

from collections.abc import Mapping
from types import MappingProxyType

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego_profile import EgoProfile
from trustcbf_highway.vehicles.intersection_profile import INTERSECTION_PROFILE
from trustcbf_highway.vehicles.merge_profile import (
    HIGHWAY_PROFILE,
    MERGE_MAIN_PROFILE,
    MERGE_PROFILE,
)

__all__ = ["EGO_PROFILES", "ego_profile"]

EGO_PROFILES: Mapping[str, EgoProfile] = MappingProxyType(
    {
        p.name: p
        for p in (MERGE_PROFILE, MERGE_MAIN_PROFILE, INTERSECTION_PROFILE, HIGHWAY_PROFILE)
    }
)


def ego_profile(scenario: str | EgoProfile) -> EgoProfile:
    """The profile named ``scenario`` (an :class:`EgoProfile` is returned as it is)."""
    if isinstance(scenario, EgoProfile):
        return scenario
    try:
        return EGO_PROFILES[scenario]
    except (KeyError, TypeError):
        raise ConfigError(
            f"no ego profile for scenario {scenario!r}; known: {', '.join(map(repr, EGO_PROFILES))}"
            " (or pass an EgoProfile)"
        ) from None
