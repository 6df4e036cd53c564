"""The benchmark grid: traffic mixes, :class:`BenchmarkSpec` and its :class:`EpisodeTask` s."""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from trustcbf_highway.analysis.metrics import (
    TRAFFIC_LABELS,
)
from trustcbf_highway.analysis.seeds import parse_seeds
from trustcbf_highway.config import ConfigBase, did_you_mean, param
from trustcbf_highway.controllers import ControllerChoice, parse_controller
from trustcbf_highway.errors import ConfigError

#: Traffic mixes by name: label -> fraction of the non-ego vehicles.
MIX_PRESETS: dict[str, dict[str, float]] = {
    "mostly_cooperative": {"cooperative": 0.7, "aggressive": 0.1, "indifferent": 0.2},
    "mixed": {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3},
    "mostly_aggressive": {"cooperative": 0.1, "aggressive": 0.7, "indifferent": 0.2},
}
#: Env config keys the runner sets from the spec (env_config may not set them).
RESERVED_ENV_KEYS = ("controller", "alpha", "traffic_mix", "vehicles_count", "duration")
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")  # fullmatch: no trailing newline
#: Limits of a grid (a spec asking for more is a typo or a hostile file, not a benchmark).
MAX_SEED = 2**63 - 1  # seeds are stored as int64
MAX_EPISODES = 100_000
MAX_TASKS = 1_000_000
MAX_VEHICLES = 200
MAX_DURATION_S = 24 * 3600.0


# -- mixes -------------------------------------------------------------------------------------
def resolve_mix(mix: str | Mapping[str, float], name: str = "") -> dict[str, float]:
    """Fractions of a mix: a preset name of :data:`MIX_PRESETS` or a label → fraction mapping.

    Labels must be in ``("cooperative", "aggressive", "indifferent")``, fractions ≥ 0 summing to 1.
    """
    where = f"mix {name!r}" if name else "mix"
    if isinstance(mix, str):
        if mix not in MIX_PRESETS:
            raise ConfigError(f"unknown traffic mix {mix!r}{did_you_mean(mix, MIX_PRESETS)}")
        return dict(MIX_PRESETS[mix])
    if not isinstance(mix, Mapping):
        raise ConfigError(f"{where} must be a preset name or a mapping label -> fraction")
    out: dict[str, float] = {}
    for label, fraction in mix.items():
        if label not in TRAFFIC_LABELS:
            raise ConfigError(
                f"unknown traffic label {label!r} in {where}{did_you_mean(str(label), TRAFFIC_LABELS)}"
            )
        if isinstance(fraction, bool) or not isinstance(fraction, (int, float)):
            raise ConfigError(f"{where}: fraction of {label!r} must be a number, got {fraction!r}")
        if not (math.isfinite(fraction) and fraction >= 0):
            raise ConfigError(f"{where}: fraction of {label!r} must be >= 0, got {fraction!r}")
        out[str(label)] = float(fraction)
    total = sum(out.values())
    if abs(total - 1.0) > 1e-6:
        raise ConfigError(f"{where}: fractions must sum to 1, got {total:g}")
    return out


def resolve_mixes(
    mixes: Mapping[str, str | Mapping[str, float] | None] | Sequence[str],
) -> dict[str, dict[str, float]]:
    """Name → fractions for a sequence of preset names or a mapping name → fractions/preset/None.

    ``None`` (or the name itself) as value means the preset of that name.
    """
    if isinstance(mixes, str):
        mixes = (mixes,)
    items = mixes.items() if isinstance(mixes, Mapping) else ((m, m) for m in mixes)
    out: dict[str, dict[str, float]] = {}
    for name, value in items:
        if not isinstance(name, str) or not _NAME.fullmatch(name):
            raise ConfigError(
                f"mix name {name!r} must be letters, digits, '.', '_' or '-' (it names files)"
            )
        if name in out:
            raise ConfigError(f"mix {name!r} is listed twice")
        out[name] = resolve_mix(name if value is None else value, name)
    if not out:
        raise ConfigError("BenchmarkSpec.mixes must name at least one traffic mix")
    return out


def _plain(value: Any, where: str) -> Any:
    """A YAML/JSON-safe copy (tuples -> lists, mappings -> dicts); ConfigError for other objects."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v, f"{where}[{k!r}]") for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, np.generic):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise ConfigError(f"{where} must hold plain data (numbers, strings, lists, mappings)")


def _safe(text: str) -> str:
    return _SAFE.sub("-", text).lstrip(".-").rstrip("-") or "x"  # no hidden or ".." names


# -- the grid ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class BenchmarkSpec(ConfigBase):
    """A benchmark grid: every scenario × controller × mix × seed is one episode.

    Example
    -------
    >>> spec = BenchmarkSpec(scenarios=("trustcbf-merge-v0",), controllers=("trust", "fixed:5"),
    ...                      mixes=("mixed",), episodes=2)
    >>> [t.key for t in spec.tasks()][:1]
    ['trustcbf-merge-v0__trust__mixed__seed0']
    """

    scenarios: tuple[str, ...] = param(doc="gymnasium env IDs")
    controllers: tuple[str, ...] = param(
        ("trust", "fixed:5", "none"),
        doc="'trust[:<alpha0>]', 'trust-road[:<alpha0>]', 'fixed:<alpha [1/s]>', 'none', 'idm'",
    )
    mixes: Mapping[str, Any] | tuple[str, ...] = param(
        ("mixed",), doc="preset names or name -> {label: fraction}"
    )
    seeds: tuple[int, ...] = param(
        (), ge=0, le=MAX_SEED, doc="episode seeds (or give episodes), 0 <= seed < 2**63"
    )
    episodes: int | None = param(
        None, ge=1, le=MAX_EPISODES, doc="seeds 0..episodes-1 when seeds is empty"
    )
    duration_s: float | None = param(
        None, gt=0.0, le=MAX_DURATION_S, doc="episode length [s] (env 'duration'), finite"
    )
    vehicles_count: int | None = param(
        None, ge=1, le=MAX_VEHICLES, doc="vehicles per episode (env default if None)"
    )
    env_config: Mapping[str, Any] = param(default_factory=dict, doc="extra env config keys")
    record_steps: bool = param(False, doc="also store the per-step frames")
    steps_format: str = param(
        "csv.gz", choices=("csv.gz", "parquet"), doc="per-step file format (parquet needs pyarrow)"
    )

    @classmethod
    def from_dict(cls, data: Mapping[str, Any] | None = None, **overrides: Any) -> BenchmarkSpec:
        """As :meth:`ConfigBase.from_dict`; ``seeds`` may also be a seed set such as
        ``"100-139"`` or ``[0, "10-12"]`` (:func:`~trustcbf_highway.analysis.seeds.parse_seeds`)."""
        if not isinstance(data, Mapping) or isinstance(data, ConfigBase):
            return super().from_dict(data, **overrides)
        merged = {**dict(data), **overrides}
        if "seeds" in merged and merged["seeds"] not in ((), []):
            merged["seeds"] = parse_seeds(merged["seeds"])
        return super().from_dict(merged)

    def validate(self) -> None:
        if not self.scenarios:
            raise ConfigError("BenchmarkSpec.scenarios must name at least one env ID")
        for s in self.scenarios:
            if not s:
                raise ConfigError("BenchmarkSpec.scenarios: an env ID is empty")
        _no_duplicates(self.scenarios, "scenarios")
        if not self.controllers:
            raise ConfigError("BenchmarkSpec.controllers must name at least one controller")
        parsed = [parse_controller(c) for c in self.controllers]
        _no_duplicates([(p.kind, p.alpha) for p in parsed], "controllers", self.controllers)
        object.__setattr__(self, "mixes", resolve_mixes(self.mixes))
        if not self.seeds:
            if self.episodes is None:
                raise ConfigError("BenchmarkSpec needs seeds=(...) or episodes=N")
            object.__setattr__(self, "seeds", tuple(range(self.episodes)))
        elif self.episodes is not None and self.seeds != tuple(range(self.episodes)):
            raise ConfigError("give BenchmarkSpec.seeds or BenchmarkSpec.episodes, not both")
        _no_duplicates(self.seeds, "seeds")
        total = len(self.scenarios) * len(self.controllers) * len(self.mixes) * len(self.seeds)
        if total > MAX_TASKS:
            raise ConfigError(
                f"BenchmarkSpec has {total} episodes (scenarios x controllers x mixes x seeds); "
                f"at most MAX_TASKS = {MAX_TASKS} per grid: split it into several runs"
            )
        for scenario in self.scenarios:
            scenario_env_config(self.env_config, scenario, self.scenarios)
        for key in (k.rpartition(".")[2] for k in self.env_config):
            if key in RESERVED_ENV_KEYS:
                raise ConfigError(
                    f"BenchmarkSpec.env_config may not set {key!r}: the runner sets it from "
                    "controllers / mixes / vehicles_count / duration_s"
                )
        object.__setattr__(self, "env_config", _plain(self.env_config, "BenchmarkSpec.env_config"))
        keys: dict[str, str] = {}
        for s in self.scenarios:
            other = keys.setdefault(_safe(s), s)
            if other != s:
                raise ConfigError(f"scenarios {other!r} and {s!r} give the same file name")

    def controller_choices(self) -> tuple[ControllerChoice, ...]:
        """The parsed :attr:`controllers`."""
        return tuple(parse_controller(c) for c in self.controllers)

    def tasks(self) -> tuple[EpisodeTask, ...]:
        """All episodes of the grid, scenarios → controllers → mixes → seeds (row-major)."""
        assert isinstance(self.mixes, dict)  # resolved by validate()
        return tuple(
            EpisodeTask(
                scenario=scenario,
                controller=controller,
                mix=mix,
                fractions=dict(fractions),
                seed=seed,
                duration_s=self.duration_s,
                vehicles_count=self.vehicles_count,
                env_config=scenario_env_config(self.env_config, scenario, self.scenarios),
                record_steps=self.record_steps,
            )
            for scenario in self.scenarios
            for controller in self.controllers
            for mix, fractions in self.mixes.items()
            for seed in self.seeds
        )

    def __len__(self) -> int:
        assert isinstance(self.mixes, dict)
        return len(self.scenarios) * len(self.controllers) * len(self.mixes) * len(self.seeds)


def scenario_env_config(
    env_config: Mapping[str, Any], scenario: str, scenarios: Sequence[str] = ()
) -> dict[str, Any]:
    """The env config keys of ``env_config`` that apply to ``scenario``.

    A plain key (``"destination"``) applies to every scenario of the grid; a scoped key
    ``"<scenario>.<key>"`` (``"intersection.destination"``, or with the full ID,
    ``"trustcbf/intersection-v0.destination"``) only to that scenario, and wins over a plain key of
    the same name. A scope that names no scenario of the grid raises :class:`ConfigError`.
    """
    from trustcbf_highway.analysis.presets import resolve_scenario

    plain: dict[str, Any] = {}
    scoped: dict[str, Any] = {}
    for key, value in env_config.items():
        scope, dot, name = key.rpartition(".")
        if not dot:
            plain[key] = value
            continue
        if not scope or not name:
            raise ConfigError(f"env config key {key!r}: write a scoped key as '<scenario>.<key>'")
        target = resolve_scenario(scope)
        if scenarios and target not in scenarios:
            raise ConfigError(
                f"env config key {key!r} is scoped to {target!r}, which is not in this grid "
                f"(scenarios: {', '.join(scenarios)})"
            )
        if target == scenario:
            scoped[name] = value
    return {**plain, **scoped}


def _no_duplicates(values: Sequence[Any], what: str, names: Sequence[Any] | None = None) -> None:
    seen: dict[Any, int] = {}
    for i, v in enumerate(values):
        if v in seen:
            shown = names if names is not None else values
            raise ConfigError(
                f"BenchmarkSpec.{what} lists {shown[seen[v]]!r} and {shown[i]!r}: the same twice"
            )
        seen[v] = i


@dataclass(frozen=True)
class EpisodeTask:
    """One episode of a grid; picklable, and :attr:`key` names its files.

    ``fractions`` is the traffic mix (label → fraction) of the mix named ``mix``.
    """

    scenario: str
    controller: str
    mix: str
    fractions: Mapping[str, float]
    seed: int
    duration_s: float | None = None
    vehicles_count: int | None = None
    env_config: Mapping[str, Any] = field(default_factory=dict)
    record_steps: bool = False

    def __hash__(self) -> int:
        return hash(self.key)

    @property
    def key(self) -> str:
        """Stable, file-name-safe id: ``<scenario>__<controller>__<mix>__seed<seed>``."""
        return f"{_safe(self.scenario)}__{_safe(self.controller)}__{self.mix}__seed{self.seed}"

    def make_config(self) -> dict[str, Any]:
        """The ``config`` passed to ``gym.make``: env_config + controller, alpha, traffic_mix,
        vehicles_count and duration (the last two only when set)."""
        cfg: dict[str, Any] = dict(self.env_config)
        cfg.update(parse_controller(self.controller).env_config())
        cfg["traffic_mix"] = dict(self.fractions)
        if self.vehicles_count is not None:
            cfg["vehicles_count"] = self.vehicles_count
        if self.duration_s is not None:
            cfg["duration"] = self.duration_s
        return cfg

    def to_dict(self) -> dict[str, Any]:
        """Plain-python form (stored in the episode's JSON file)."""
        out = dataclasses.asdict(self)
        out["fractions"] = dict(self.fractions)
        out["env_config"] = dict(self.env_config)
        return out
