"""Scenario configuration: the keys our environments add to highway-env's own config.

An env's config (``gym.make(id, config={...})``) is highway-env's ``default_config()`` plus the
fields of :class:`ScenarioConfig`; a key that is neither raises :class:`ConfigError` naming it
(with the closest valid key). The ScenarioConfig part is validated before any simulation.

Example
-------
>>> cfg = ScenarioConfig.from_dict({"controller": "fixed", "alpha": 5})
>>> cfg.alpha
5.0
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any

from trustcbf_highway.config import ConfigBase, did_you_mean, param
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.behaviors import (
    ALL_ATTACKS,
    ATTACKS,
    INDIFFERENT_BEHAVIORS,
    TRAFFIC_LABELS,
    suggest,
)

__all__ = [
    "ScenarioConfig",
    "CONTROLLERS",
    "SOLVERS",
    "TRUST_MODELS",
    "ACTION_MODES",
    "TRAFFIC_LABELS",
    "DEFAULT_TRAFFIC_MIX",
    "SCENARIO_KEYS",
]

CONTROLLERS = ("trust", "fixed", "none", "idm", "tactical", "tactical-fixed")
SOLVERS = ("daqp", "cvxpy")
TRUST_MODELS = ("paper", "road", "optimistic", "pessimistic", "oracle")
#: trust models only the tactical layer has (docs/tactical.md); "oracle" reads ground truth.
TACTICAL_TRUST_MODELS = ("optimistic", "pessimistic", "oracle")
ACTION_MODES = ("autonomous", "reference")
DEFAULT_TRAFFIC_MIX: Mapping[str, float] = {
    "cooperative": 0.25,
    "aggressive": 0.25,
    "indifferent": 0.5,
}
MIX_TOLERANCE = 1e-6


@dataclass(frozen=True)
class ScenarioConfig(ConfigBase):
    """Our keys of an environment config (see the module docstring)."""

    controller: str = param(
        "trust",
        choices=CONTROLLERS,
        doc="ego controller, any name of the vocabulary (trustcbf_highway/controllers.py): "
        "'trust-road' (default), 'trust', 'fixed:<α>', 'tactical', 'tactical-optimistic', "
        "'tactical-pessimistic', 'tactical-oracle', 'tactical-fixed:<α>', 'none', 'idm'; or a "
        "mode ('trust', 'fixed', 'none', 'idm', 'tactical', 'tactical-fixed') with alpha and "
        "trust_model",
    )
    alpha: float = param(1.0, gt=0.0, doc="initial (trust) or fixed (fixed) CBF rate α [1/s]")
    traffic_mix: Mapping[str, float] = param(
        default_factory=lambda: dict(DEFAULT_TRAFFIC_MIX),
        doc="fraction of traffic per label (cooperative/aggressive/indifferent), sums to 1",
    )
    vehicles_count: int = param(8, ge=0, le=200, doc="number of traffic vehicles at reset")
    controlled_vehicles: int = param(1, ge=1, doc="number of egos (vids 0..n-1)")
    duration: float = param(
        20.0,
        gt=0.0,
        le=86400.0,
        doc="episode length [s] (at most a day); the env truncates after it",
    )
    settle_time: float = param(
        0.0,
        ge=0.0,
        doc="[s] the episode goes on this long after every ego reached its goal (merge-v0: 3, so "
        "that attacks right after the merge play out)",
    )
    solver: str = param("daqp", choices=SOLVERS, doc="QP backend of the ego controller")
    trust_model: str = param(
        "road",
        choices=TRUST_MODELS,
        doc="trust estimator: 'road' (road-aware, default) or 'paper' (the paper's metric); "
        "the tactical layer also takes 'optimistic', 'pessimistic', 'oracle'",
    )
    controller_config: Mapping[str, Any] = param(
        default_factory=dict,
        doc="passed untouched to the ego factory (controller and 'ego' settings)",
    )
    action_mode: str = param(
        "autonomous",
        choices=ACTION_MODES,
        doc="autonomous: step's action is ignored; reference: it is the ego's [a, steering] reference",
    )
    aggressive_behaviors: tuple[str, ...] = param(
        (),
        choices=ALL_ATTACKS,
        doc="attacks aggressive cars draw from (empty: all of the scenario's)",
    )
    wreck_clear_s: float | None = param(
        5.0,
        gt=0.0,
        doc="[s] a crashed traffic car is removed from the road this long after its crash "
        "(None: wrecks stay, highway-env's behaviour)",
    )
    indifferent_behaviors: tuple[str, ...] = param(
        ("idm",),
        choices=INDIFFERENT_BEHAVIORS,
        doc="behaviours indifferent cars draw from: idm (IDM/MOBIL) or constant (speed)",
    )
    compute_observation: bool = param(
        True,
        doc="compute highway-env's observation in reset/step; False: an all-zero observation "
        "of observation_space instead (the benchmark runner's setting: autonomous egos read none)",
    )

    def validate(self) -> None:
        if self.trust_model in TACTICAL_TRUST_MODELS and not self.controller.startswith("tactical"):
            raise ConfigError(
                f"ScenarioConfig.trust_model {self.trust_model!r} needs a tactical controller "
                f"('tactical' or 'tactical-fixed'), got controller {self.controller!r}"
            )
        mix = self.traffic_mix
        for label, fraction in mix.items():
            if label not in TRAFFIC_LABELS:
                raise ConfigError(
                    f"unknown traffic label {label!r} in ScenarioConfig.traffic_mix"
                    f"{did_you_mean(label, TRAFFIC_LABELS)}"
                )
            if not math.isfinite(fraction) or fraction < 0:
                raise ConfigError(
                    f"ScenarioConfig.traffic_mix[{label!r}] must be a fraction >= 0, got {fraction!r}"
                )
        total = sum(mix.values())
        if abs(total - 1.0) > MIX_TOLERANCE:
            shown = ", ".join(f"{k}: {v:g}" for k, v in mix.items())
            raise ConfigError(
                f"ScenarioConfig.traffic_mix fractions must sum to 1, got sum {total:.6g} ({shown})"
            )
        if not self.indifferent_behaviors:
            raise ConfigError(
                "ScenarioConfig.indifferent_behaviors must list at least one behaviour"
            )
        if not isinstance(self.controller_config, Mapping):  # pragma: no cover - coerced above
            raise ConfigError("ScenarioConfig.controller_config must be a mapping")

    def fractions(self) -> tuple[tuple[str, ...], tuple[float, ...]]:
        """Labels in a fixed order and their probabilities (normalised), for seeded sampling."""
        p = [float(self.traffic_mix.get(label, 0.0)) for label in TRAFFIC_LABELS]
        total = sum(p)
        return TRAFFIC_LABELS, tuple(x / total for x in p)

    def attacks_for(self, scenario: str) -> tuple[str, ...]:
        """Allowed attacks in ``scenario``; ConfigError if one listed is not available there."""
        available = ATTACKS[scenario]
        for name in self.aggressive_behaviors:
            if name not in available:
                raise ConfigError(
                    f"aggressive behavior {name!r} is not available in scenario {scenario!r}; "
                    f"available: {', '.join(available)}{suggest(name, available)}"
                )
        return self.aggressive_behaviors or available


SCENARIO_KEYS: tuple[str, ...] = tuple(f.name for f in fields(ScenarioConfig))
