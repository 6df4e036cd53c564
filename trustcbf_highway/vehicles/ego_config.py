"""An ego's settings: :class:`EgoConfig` and the split of an env's ``controller_config`` into controller and ego settings under the scenario profile's defaults (docs/design.md §2)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.config import ConfigBase, check_keys, param
from trustcbf_highway.control.controller import ControllerConfig
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego_profile import EgoProfile
from trustcbf_highway.vehicles.profiles import EGO_PROFILES, ego_profile

__all__ = ["EgoConfig", "ego_settings", "ROAD_TRUST_DEFAULTS", "Scenario"]

#: A scenario's name (a key of ``vehicles.profiles.EGO_PROFILES``) or its profile.
Scenario = str | EgoProfile

#: Defaults of ``trust_model="road"`` per scenario: each profile's ``road_trust`` (the values and
#: their reasons are in ``vehicles/merge_profile.py`` and ``vehicles/intersection_profile.py``).
ROAD_TRUST_DEFAULTS: dict[str, Any] = {
    name: {key: dict(value) for key, value in p.road_trust.items()}
    for name, p in EGO_PROFILES.items()
}  # plain-dict copies (JSON-serialisable; editing them changes no profile)


@dataclass(frozen=True)
class EgoConfig(ConfigBase):
    """Settings of an ego vehicle (the ``"ego"`` entry of the env's ``controller_config``).

    ``None`` means the scenario profile's value (merge / intersection in brackets).
    """

    target_speed_mps: float | None = param(None, gt=0.0, doc="desired speed [m/s] (22 / 9)")
    sensing_range_m: float = param(80.0, gt=0.0, doc="neighbours within this distance [m]")
    semi_long_m: float | None = param(None, gt=0.0, doc="barrier ellipse along [m] (10 / 5.5)")
    semi_lat_m: float | None = param(None, gt=0.0, doc="barrier ellipse across [m] (3 / 3.8)")
    a_min_mps2: float = param(-6.0, lt=0.0, doc="acceleration lower bound [m/s²]")
    a_max_mps2: float = param(4.0, gt=0.0, doc="acceleration upper bound [m/s²]")
    omega_max_radps: float | None = param(None, gt=0.0, doc="turn-rate bound [rad/s] (0.3 / 1.5)")
    c_rel: float = param(0.1, ge=0.0, doc="uncertainty ball: relative part of |â| [-]")
    c_abs: float | None = param(
        None, ge=0.0, doc="uncertainty ball: absolute part [m/s²] (0.2/0.5)"
    )
    lane_end_margin_m: float = param(2.0, ge=0.0, doc="stop this far before the merge-lane end [m]")
    lane_end_brake_mps2: float = param(5.0, gt=0.0, doc="braking assumed by the lane-end barrier")
    ignore_following: bool = param(True, doc="no barrier rows for cars behind in the same lane")


def ego_settings(
    scenario: Scenario, mapping: dict | None, overrides: dict | None = None
) -> tuple[ControllerConfig, EgoConfig]:
    """Split an env's ``controller_config`` mapping into controller and ego settings.

    ``overrides`` (the env's top-level ``controller``, ``alpha``, ``solver``, ``trust_model``) win
    over the same keys in the mapping and are validated together with it; the scenario profile
    gives the defaults under both (``input_weight``, ``road_trust``)."""
    profile = ego_profile(scenario)
    mapping = dict(mapping or {})
    overrides = dict(overrides or {})
    ego = EgoConfig.from_dict(mapping.pop("ego", {}) or {})
    defaults: dict[str, Any] = {"input_weight": tuple(profile.input_weight)}
    check_keys(mapping, {f[0] for f in ControllerConfig.describe()} | {"ego"}, "controller_config")
    for key in ("alpha", "solver", "trust_model", "mode"):
        if key in mapping and key in overrides and mapping[key] != overrides[key]:
            top = "controller" if key == "mode" else key
            raise ConfigError(
                f"controller_config[{key!r}] = {mapping[key]!r} would be overridden by the env's "
                f"top-level {top!r} = {overrides[key]!r}; set the top-level key instead"
            )
    if overrides.get("trust_model", mapping.get("trust_model")) == "road":
        for key, value in profile.road_trust.items():
            mapping[key] = {**value, **dict(mapping.get(key) or {})}
        rates = mapping.get("rates", {})
        mode = overrides.get("mode", mapping.get("mode", "trust"))
        if mode == "trust" and "alpha" in overrides and "alpha_min" in rates:  # start in range
            lo, hi = rates["alpha_min"], rates.get("alpha_max", overrides["alpha"])
            overrides["alpha"] = float(np.clip(overrides["alpha"], lo, hi))
    ctrl = ControllerConfig.from_dict({**defaults, **mapping, **overrides})
    return ctrl, ego
