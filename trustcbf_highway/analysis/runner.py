"""Benchmark grids: scenarios × controllers × traffic mixes × seeds, in parallel and resumable.

A :class:`BenchmarkSpec` names the grid; :meth:`BenchmarkSpec.tasks` expands it into
:class:`EpisodeTask` s (cartesian product, in the order scenarios → controllers → mixes → seeds);
:func:`run_benchmark` runs them with ``episode_fn`` (default :func:`run_episode`) through joblib —
loky on one machine, Dask or Ray for clusters (docs/design.md §5) — and returns a :class:`BenchmarkResult`
(tidy pandas tables, one row per episode and ego).

Guarantees
----------
* **Same output for any number of workers.** Episodes finish in any order; results are put back in
  task order, and an episode's seed alone determines it (the runner draws no random numbers). The
  only columns that differ between runs are the timing metrics (``solve_time_us_*``).
* **One failing episode never loses the others.** Any exception of ``episode_fn`` becomes an
  ``error`` string (type, message, last frames of the traceback) in that episode's row.
* **Streaming and resume.** With ``out_dir``, every finished episode is written at once (in the main
  process, atomically: a temporary file in the same folder, then :func:`os.replace`); re-running with
  the same ``out_dir`` skips the tasks already on disk. A folder written for a different spec is
  refused unless ``overwrite=True``. One run per ``out_dir`` at a time: a second run into a
  folder in use fails at once with a :class:`BenchmarkError` naming the other run's pid (lock
  file ``.lock``, released by the OS when its owner dies, so a killed run's folder resumes).

Layout of ``out_dir``
---------------------
::

    .lock                      pid, host and start time of the run using the folder (flock)
    spec.yaml                  the BenchmarkSpec (BenchmarkSpec.from_file reads it back)
    episodes/<key>.json        one per finished task: {"format", "key", "task", "rows", "error",
                               "wall_time_s"}; rows = metric dicts, one per ego (Python JSON: NaN
                               and Infinity are written as such)
    steps/<key>.parquet        per-step ego records (record_steps=True; ".csv.gz" with
                               steps_format="csv.gz"), columns of metrics.EGO_STEP_DTYPES
    pairs/<key>.parquet        per-step ego–neighbour records, columns of metrics.PAIR_STEP_DTYPES

``<key>`` is :attr:`EpisodeTask.key`, e.g. ``trustcbf-merge-v0__fixed-0.5__mixed__seed3``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import difflib
import json
import math
import os
import re
import shutil
import sys
import time
import traceback
import warnings
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.files import (
    LOCK_NAME,
    FolderLock,
    atomic_write,
    remove_stale_temp_files,
    write_text,
)
from trustcbf_highway.analysis.metrics import (
    EGO_STEP_DTYPES,
    METRIC_DOCS,
    METRIC_DTYPES,
    PAIR_STEP_DTYPES,
    TRAFFIC_LABELS,
    cast_frame,
    episode_metrics,
    step_records,
)
from trustcbf_highway.analysis.seeds import parse_seeds
from trustcbf_highway.analysis.stats import wilson_interval
from trustcbf_highway.config import ConfigBase, did_you_mean, param
from trustcbf_highway.controllers import CONTROLLER_KINDS, ControllerChoice, parse_controller
from trustcbf_highway.errors import BenchmarkError, ConfigError

__all__ = [
    "CONTROLLER_KINDS",
    "MIX_PRESETS",
    "BACKENDS",
    "ControllerChoice",
    "parse_controller",
    "scenario_env_config",
    "resolve_mix",
    "resolve_mixes",
    "BenchmarkSpec",
    "EpisodeTask",
    "EpisodeOutcome",
    "run_episode",
    "run_benchmark",
    "BenchmarkResult",
]

#: Traffic mixes by name: label -> fraction of the non-ego vehicles.
MIX_PRESETS: dict[str, dict[str, float]] = {
    "mostly_cooperative": {"cooperative": 0.7, "aggressive": 0.1, "indifferent": 0.2},
    "mixed": {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3},
    "mostly_aggressive": {"cooperative": 0.1, "aggressive": 0.7, "indifferent": 0.2},
}
BACKENDS = ("loky", "dask", "ray", "sequential")
#: Env config keys the runner sets from the spec (env_config may not set them).
RESERVED_ENV_KEYS = ("controller", "alpha", "traffic_mix", "vehicles_count", "duration")
MAX_EPISODE_STEPS = 100_000  # guard against an env that never ends
ID_COLUMNS = ("episode", "scenario", "controller", "mix", "seed", "ego")
_RESERVED_ROW_KEYS = ("scenario", "controller", "mix", "seed", "error")
_RECORD_FORMAT = 1
_SAFE = re.compile(r"[^A-Za-z0-9._-]+")
_NAME = re.compile(r"[A-Za-z0-9][A-Za-z0-9._-]*")  # fullmatch: no trailing newline
#: Limits of a grid (a spec asking for more is a typo or a hostile file, not a benchmark).
MAX_SEED = 2**63 - 1  # seeds are stored as int64
MAX_EPISODES = 100_000
MAX_TASKS = 1_000_000
MAX_VEHICLES = 200
MAX_DURATION_S = 24 * 3600.0
_HEADLINE_METRICS = (
    "success",
    "collided",
    "ego_at_fault",
    "stuck",
    "time_to_goal_s",
    "min_ttc_s",
    "intervention_mean",
    "trust_accuracy",
    "trust_false_alarm_indifferent",
    "solve_time_us_p50",
)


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


@dataclass
class EpisodeOutcome:
    """What one episode produced.

    Attributes
    ----------
    task : EpisodeTask
    rows : list of dict
        One metric dict per ego (``{"ego": 0, "collided": False, ...}``); empty on error.
    error : str or None
        ``"<Type>: <message>"`` and the last traceback frames when the episode failed.
    ego_steps, pair_steps : DataFrame or None
        Per-step frames of :func:`~trustcbf_highway.analysis.metrics.step_records` when
        ``task.record_steps``.
    wall_time_s : float
        Wall-clock time of the episode [s] (kept in its JSON file, not in the tables).
    """

    task: EpisodeTask
    rows: list[dict[str, Any]] = field(default_factory=list)
    error: str | None = None
    ego_steps: pd.DataFrame | None = None
    pair_steps: pd.DataFrame | None = None
    wall_time_s: float = math.nan


def format_error(exc: BaseException, frames: int = 3) -> str:
    """``"<Type>: <message>"`` and the last ``frames`` frames of its traceback."""
    tb = traceback.extract_tb(exc.__traceback__)[-frames:]
    text = f"{type(exc).__name__}: {exc}"
    if tb:
        text += "\n" + "".join(traceback.format_list(tb)).rstrip()
    return text


def zero_action(space: Any) -> Any:
    """The zero element of a gymnasium space (the lowest index for discrete spaces)."""
    from gymnasium import spaces

    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
    if isinstance(space, spaces.Discrete):
        return int(space.start)
    if isinstance(space, spaces.MultiDiscrete):
        return np.array(getattr(space, "start", np.zeros_like(space.nvec)), dtype=space.dtype)
    if isinstance(space, spaces.MultiBinary):
        return np.zeros(space.shape, dtype=space.dtype)
    if isinstance(space, spaces.Tuple):
        return tuple(zero_action(s) for s in space.spaces)
    if isinstance(space, spaces.Dict):
        return {k: zero_action(s) for k, s in space.spaces.items()}
    raise BenchmarkError(f"no zero action for action space {space!r}")


def _policy_dt_s(env: Any) -> float | None:
    config = getattr(env.unwrapped, "config", None)
    frequency = config.get("policy_frequency") if isinstance(config, Mapping) else None
    return 1.0 / float(frequency) if frequency else None


#: Env config key that switches highway-env's observation off (scenarios.config.ScenarioConfig).
OBSERVATION_KEY = "compute_observation"


def _without_observation(env_id: str, config: dict[str, Any]) -> dict[str, Any]:
    """``config`` with ``compute_observation=False`` when ``env_id``'s env has that key.

    The runner's policy is the zero action, which reads no observation; envs without the key
    (other gymnasium IDs) and an explicit ``env_config`` value are left alone.
    """
    if OBSERVATION_KEY in config:
        return config
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    try:
        creator = gym.spec(env_id).entry_point
        if isinstance(creator, str):
            creator = load_env_creator(creator)
        defaults = creator.default_config()  # type: ignore[union-attr]
    except Exception:  # not a highway-env style env: keep its observation
        return config
    if isinstance(defaults, Mapping) and OBSERVATION_KEY in defaults:
        return {**config, OBSERVATION_KEY: False}
    return config


def run_episode(task: EpisodeTask) -> EpisodeOutcome:
    """Run one episode of a registered env and compute its metrics (the default ``episode_fn``).

    ``gym.make(task.scenario, config=task.make_config())``, ``reset(seed=task.seed)``, then
    ``step(zero action)`` until terminated or truncated, collecting ``info["trustcbf"]``
    (``docs/contracts.md``); metrics by
    :func:`~trustcbf_highway.analysis.metrics.episode_metrics` with ``dt_s = 1/policy_frequency``.
    Never raises: any exception becomes :attr:`EpisodeOutcome.error`.

    Our envs run with ``compute_observation=False`` unless ``env_config`` sets it: the zero action
    reads no observation, and the episode is the same without it (tested).
    """
    start = time.perf_counter()
    try:
        import gymnasium as gym

        from trustcbf_highway import register_envs

        register_envs()
        config = _without_observation(task.scenario, task.make_config())
        env = gym.make(task.scenario, config=config)
        try:
            env.reset(seed=task.seed)
            action = zero_action(env.action_space)
            infos = []
            for _ in range(MAX_EPISODE_STEPS):
                _, _, terminated, truncated, info = env.step(action)
                if "trustcbf" not in info:
                    raise BenchmarkError(
                        f"{task.scenario} does not report info['trustcbf'] (docs/contracts.md)"
                    )
                infos.append(info["trustcbf"])
                if terminated or truncated:
                    break
            else:
                raise BenchmarkError(
                    f"episode did not end within {MAX_EPISODE_STEPS} steps; set duration_s"
                )
            dt_s = _policy_dt_s(env)
        finally:
            env.close()
        ego_steps, pair_steps = step_records(infos, task.key)
        metrics = episode_metrics(ego_steps, pair_steps, dt_s)
        if not len(metrics):
            raise BenchmarkError(f"{task.scenario} reported no controlled ego in info['trustcbf']")
        keep = task.record_steps
        return EpisodeOutcome(
            task,
            rows=_rows(metrics),
            ego_steps=ego_steps if keep else None,
            pair_steps=pair_steps if keep else None,
            wall_time_s=time.perf_counter() - start,
        )
    except Exception as exc:  # one failing episode must not lose the others
        return EpisodeOutcome(
            task, error=format_error(exc), wall_time_s=time.perf_counter() - start
        )


# -- JSON-safe records ---------------------------------------------------------------------------
def _scalar(value: Any) -> Any:
    if value is None or value is pd.NA or value is pd.NaT:
        return None
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, (bool, int, float, str)):
        return value
    raise BenchmarkError(f"metric values must be numbers, strings, bools or None, got {value!r}")


def _rows(frame: pd.DataFrame) -> list[dict[str, Any]]:
    cols = [c for c in frame.columns if c != "episode"]
    return [
        {c: _scalar(v) for c, v in zip(cols, values)}
        for values in frame[cols].itertuples(index=False, name=None)
    ]


def _as_outcome(task: EpisodeTask, result: Any) -> EpisodeOutcome:
    """Accept what an ``episode_fn`` may return: an outcome, a frame, a dict or a list of dicts."""
    if isinstance(result, EpisodeOutcome):
        outcome = result
    elif isinstance(result, pd.DataFrame):
        outcome = EpisodeOutcome(task, rows=_rows(result))
    elif isinstance(result, Mapping):
        outcome = EpisodeOutcome(task, rows=[dict(result)])
    elif isinstance(result, Sequence) and all(isinstance(r, Mapping) for r in result):
        outcome = EpisodeOutcome(task, rows=[dict(r) for r in result])
    else:
        raise BenchmarkError(
            "episode_fn must return an EpisodeOutcome, a DataFrame, a dict or a list of dicts, "
            f"got {type(result).__name__}"
        )
    rows = []
    for row in outcome.rows:
        clean: dict[str, Any] = {}
        for k, v in row.items():
            if k == "episode":
                continue
            if k in _RESERVED_ROW_KEYS:
                raise BenchmarkError(f"episode_fn rows may not set {k!r} (the runner does)")
            clean[str(k)] = _scalar(v)
        clean.setdefault("ego", 0)
        rows.append(clean)
    outcome.rows = rows
    if not rows and outcome.error is None:
        outcome.error = "BenchmarkError: the episode returned no metric rows"
    return outcome


_WATCHED: list[int] = []  # the parent pid a worker process watches (set once per process)


def _watch_parent(pid: int, period_s: float = 0.5) -> None:
    """In a worker process: exit as soon as process ``pid`` (the run's main process) is gone.

    The main process may die without any clean-up (SIGKILL, the OOM killer); loky's workers
    would then idle for minutes, each keeping its resource tracker alive. A daemon thread polls
    ``pid`` every ``period_s`` seconds and ends the worker with ``os._exit`` when it has died
    (or when the worker was re-parented away from it). Started once per process; a no-op in the
    main process itself.
    """
    if pid == os.getpid() or _WATCHED:
        return
    _WATCHED.append(pid)
    import threading

    from trustcbf_highway.analysis.files import pid_alive

    child_of_main = os.getppid() == pid

    def watch() -> None:
        while True:
            time.sleep(period_s)
            if not pid_alive(pid) or (child_of_main and os.getppid() != pid):
                os._exit(70)  # EX_SOFTWARE: the parent run is gone

    threading.Thread(target=watch, name="trustcbf-parent-watch", daemon=True).start()


def _run_task(
    index: int,
    task: EpisodeTask,
    episode_fn: Callable[[EpisodeTask], Any],
    parent_pid: int | None = None,
) -> tuple[int, EpisodeOutcome]:
    """Worker side: run one task and never raise (an Exception becomes the outcome's error).

    With ``parent_pid`` (loky: workers on this machine), the worker exits when that process
    dies (:func:`_watch_parent`)."""
    if parent_pid is not None:
        _watch_parent(parent_pid)
    start = time.perf_counter()
    try:
        outcome = _as_outcome(task, episode_fn(task))
    except Exception as exc:
        outcome = EpisodeOutcome(task, error=format_error(exc))
    if not task.record_steps:
        outcome.ego_steps = outcome.pair_steps = None
    if math.isnan(outcome.wall_time_s):
        outcome.wall_time_s = time.perf_counter() - start
    return index, outcome


def _record(outcome: EpisodeOutcome) -> tuple[dict[str, Any], str]:
    """The episode's JSON record, as a dict equal to what reading its file gives, and its text."""
    raw = {
        "format": _RECORD_FORMAT,
        "key": outcome.task.key,
        "task": outcome.task.to_dict(),
        "rows": outcome.rows,
        "error": outcome.error,
        "wall_time_s": outcome.wall_time_s,
    }
    text = json.dumps(raw, indent=1)
    return json.loads(text), text


# -- files ---------------------------------------------------------------------------------------
def _write_frame(path: Path, frame: pd.DataFrame, fmt: str) -> None:
    if fmt == "parquet":
        atomic_write(path, lambda tmp: frame.to_parquet(tmp, index=False))
    else:
        atomic_write(path, lambda tmp: frame.to_csv(tmp, index=False, compression="gzip"))


def _read_frame(path: Path, fmt: str, dtypes: Mapping[str, str | None]) -> pd.DataFrame:
    if fmt == "parquet":
        frame = pd.read_parquet(path)
    else:
        frame = pd.read_csv(path, compression="gzip")
    return cast_frame(frame, dtypes)


def _suffix(fmt: str) -> str:
    return ".parquet" if fmt == "parquet" else ".csv.gz"


def _read_record(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BenchmarkError(f"cannot read episode file {str(path)!r}: {exc}") from exc
    if not isinstance(record, dict) or record.get("format") != _RECORD_FORMAT:
        raise BenchmarkError(f"{str(path)!r} is not an episode file of this version")
    return record


def _read_or_set_aside(path: Path, move: bool = True) -> dict[str, Any] | None:
    """The episode record at ``path``, or ``None`` (with a warning) when it cannot be read — a
    file truncated by a crash or a full disk. With ``move`` (a resuming run) the file is renamed
    to ``<name>.corrupt`` so that its episode runs again and the bad bytes stay for inspection;
    a report (``move=False``) only counts the episode as missing."""
    try:
        return _read_record(path)
    except BenchmarkError as exc:
        if move:
            aside = path.with_name(path.name + ".corrupt")
            os.replace(path, aside)
            where = f"moved to {aside.name}; its episode runs again"
        else:
            where = "its episode is counted as missing; re-run the benchmark to redo it"
        warnings.warn(f"{exc} — {where}", RuntimeWarning, stacklevel=3)
        return None


_OWN_ENTRIES = ("spec.yaml", "episodes", "steps", "pairs")


def _clear(out: Path) -> None:
    for name in _OWN_ENTRIES:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


def _spec_diff(a: BenchmarkSpec, b: BenchmarkSpec) -> list[str]:
    return [f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)]


def _write_spec(path: Path, spec: BenchmarkSpec) -> None:
    import yaml

    text = yaml.safe_dump(_plain(spec.to_dict(), "spec"), sort_keys=False)
    write_text(path, text)


def _prepare_out_dir(out: Path, spec: BenchmarkSpec, overwrite: bool) -> None:
    spec_path = out / "spec.yaml"
    if spec_path.exists():
        try:
            old = BenchmarkSpec.from_file(spec_path)
        except ConfigError as exc:
            if not overwrite:
                raise BenchmarkError(
                    f"cannot read {str(spec_path)!r} ({exc}); pass overwrite=True to start over"
                ) from exc
            old = None
        if old != spec:
            if not overwrite:
                diff = ", ".join(_spec_diff(old, spec)) if old is not None else "?"
                raise BenchmarkError(
                    f"{str(out)!r} holds results of a different BenchmarkSpec (differs in: {diff});"
                    " use another out_dir, or overwrite=True to discard them"
                )
            _clear(out)
        elif overwrite:
            _clear(out)
    elif out.is_dir() and any(p.name != LOCK_NAME for p in out.iterdir()):
        if not overwrite:
            raise BenchmarkError(
                f"out_dir {str(out)!r} is not empty and holds no spec.yaml; use a new folder, "
                "or overwrite=True to replace its episodes/, steps/ and pairs/"
            )
        _clear(out)
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    if spec.record_steps:
        (out / "steps").mkdir(exist_ok=True)
        (out / "pairs").mkdir(exist_ok=True)
    for sub in (".", "episodes", "steps", "pairs"):
        remove_stale_temp_files(out / sub)  # left by killed runs; a live writer's are kept
    if not spec_path.exists():
        _write_spec(spec_path, spec)


# -- execution -----------------------------------------------------------------------------------
def _joblib_return_as() -> str:
    import joblib

    major, minor = (int(x) for x in joblib.__version__.split(".")[:2])
    return "generator_unordered" if (major, minor) >= (1, 4) else "generator"


def _check_backend(backend: str, n_jobs: int) -> None:
    if backend not in BACKENDS:
        close = difflib.get_close_matches(str(backend), BACKENDS, n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else ""
        raise BenchmarkError(
            f"unknown backend {backend!r}{hint} (valid: {', '.join(map(repr, BACKENDS))})"
        )
    if isinstance(n_jobs, bool) or not isinstance(n_jobs, int) or n_jobs == 0:
        raise BenchmarkError(f"n_jobs must be a non-zero integer (-1 = all cores), got {n_jobs!r}")
    if backend == "dask":
        try:
            import distributed  # noqa: F401
        except ImportError as exc:
            raise BenchmarkError(
                "backend='dask' needs dask.distributed: pip install 'dask[distributed]'"
            ) from exc
    if backend == "ray":
        try:
            import ray  # noqa: F401
        except ImportError as exc:
            raise BenchmarkError(
                "backend='ray' needs ray: pip install 'trustcbf-highway[dist]' (or 'ray')"
            ) from exc


def _iter_outcomes(
    pending: Sequence[tuple[int, EpisodeTask]],
    episode_fn: Callable[[EpisodeTask], Any],
    n_jobs: int,
    backend: str,
    dask_client: Any,
) -> Iterator[tuple[int, EpisodeOutcome]]:
    if not pending:
        return
    if backend == "sequential":
        for index, task in pending:
            yield _run_task(index, task, episode_fn)
        return
    from joblib import Parallel, delayed, parallel_config

    main = os.getpid() if backend == "loky" else None  # loky workers die with this process
    calls = (delayed(_run_task)(index, task, episode_fn, main) for index, task in pending)
    return_as = _joblib_return_as()
    if backend == "loky":
        yield from Parallel(n_jobs=n_jobs, backend="loky", return_as=return_as)(calls)
    elif backend == "dask":
        client, cluster = dask_client, None
        if client is None:
            from dask.distributed import Client, LocalCluster

            workers = n_jobs if n_jobs > 0 else (os.cpu_count() or 1)
            cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            client = Client(cluster)
        try:
            with parallel_config(backend="dask", client=client):
                yield from Parallel(n_jobs=-1, return_as=return_as)(calls)
        finally:
            if cluster is not None:
                client.close()
                cluster.close()
    else:
        yield from _ray_outcomes(pending, episode_fn, n_jobs)


def _ray_outcomes(
    pending: Sequence[tuple[int, EpisodeTask]],
    episode_fn: Callable[[EpisodeTask], Any],
    n_jobs: int,
) -> Iterator[tuple[int, EpisodeOutcome]]:
    """Run the tasks as ray tasks and yield them as they finish (at most 2 per CPU in flight).

    Ray's joblib backend cannot stream (it refuses joblib's ``return_as="generator*"``), so the
    runner submits :func:`_run_task` with ``ray.remote`` itself and collects with ``ray.wait``:
    every episode is written as soon as it finishes, as with loky and dask. Uses the ray
    instance of the process if one is running (``ray.init`` before the call, e.g. a cluster);
    otherwise starts a local one with ``n_jobs`` CPUs (all cores for -1) and shuts it down.
    """
    import ray

    started = not ray.is_initialized()
    if started:
        _start_ray(ray, n_jobs if n_jobs > 0 else (os.cpu_count() or 1))
    try:
        remote = ray.remote(num_cpus=1, max_retries=0)(_run_task)
        limit = 2 * max(1, int(ray.available_resources().get("CPU", 1)))
        queue = list(pending)[::-1]
        running: list[Any] = []
        while queue or running:
            while queue and len(running) < limit:
                index, task = queue.pop()
                running.append(remote.remote(index, task, episode_fn))
            done, running = ray.wait(running, num_returns=1)
            yield ray.get(done[0])
    finally:
        if started:
            ray.shutdown()


def _start_ray(ray: Any, cpus: int, attempts: int = 3) -> None:
    """``ray.init`` of a local instance with ``cpus`` CPUs; retried, since ray gives its node
    30 s to register and a busy machine can miss that; BenchmarkError if it never starts."""
    for attempt in range(1, attempts + 1):
        try:
            ray.init(
                num_cpus=cpus,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
                # the driver's import path, so workers find episode functions of its modules
                runtime_env={"env_vars": {"PYTHONPATH": os.pathsep.join(p for p in sys.path if p)}},
            )
            return
        except Exception as exc:  # ray raises bare Exceptions for start-up time-outs
            ray.shutdown()
            if attempt == attempts:
                raise BenchmarkError(
                    f"backend='ray' could not start a local ray instance ({attempts} attempts): "
                    f"{type(exc).__name__}: {exc}; start one yourself (ray.init() or "
                    "`ray start --head`) and run again"
                ) from exc


def _check_scenarios(scenarios: Iterable[str]) -> None:
    import gymnasium as gym

    from trustcbf_highway import register_envs

    register_envs()
    for s in scenarios:
        if ":" in s or s in gym.registry:  # "module:id" imports its module on make
            continue
        close = difflib.get_close_matches(s, list(gym.registry), n=1, cutoff=0.6)
        hint = f"; did you mean {close[0]!r}?" if close else " (see `trustcbf-highway envs`)"
        raise BenchmarkError(f"unknown scenario {s!r}: no such gymnasium env ID{hint}")


def run_benchmark(
    spec: BenchmarkSpec | Mapping[str, Any] | str | os.PathLike[str],
    *,
    out_dir: str | os.PathLike[str] | None = None,
    n_jobs: int = 1,
    backend: str = "loky",
    episode_fn: Callable[[EpisodeTask], Any] = run_episode,
    progress: bool = True,
    dask_client: Any = None,
    overwrite: bool = False,
    retry_errors: bool = False,
) -> BenchmarkResult:
    """Run every task of ``spec`` and return the tables.

    Parameters
    ----------
    spec
        The grid, a mapping (:meth:`BenchmarkSpec.from_dict`) or a YAML/JSON file of one.
    out_dir
        Folder to stream results into and resume from (layout in the module docstring); ``None``
        keeps everything in memory.
    n_jobs
        Worker processes (``-1``: all cores) for ``"loky"``, the LocalCluster size for ``"dask"``
        without ``dask_client``; ignored by ``"sequential"``.
    backend
        ``"loky"`` (joblib, one machine), ``"dask"`` (joblib's dask backend on ``dask_client`` or
        on a LocalCluster it starts and stops), ``"ray"`` (ray tasks, on a running ray instance or a local one it starts and stops) or
        ``"sequential"`` (in this process, no pickling).
    episode_fn
        Top-level (picklable) function of an :class:`EpisodeTask` returning an
        :class:`EpisodeOutcome`, a metrics DataFrame, a dict or a list of dicts (one per ego).
    progress
        Show a tqdm bar with ETA over completed episodes.
    dask_client
        An existing ``distributed.Client`` for ``backend="dask"``.
    overwrite
        Discard results already in ``out_dir`` (even of the same spec) and start again.
    retry_errors
        On resume, run again the tasks whose stored episode failed.

    Raises
    ------
    BenchmarkError
        Bad backend/n_jobs, missing optional packages, unknown env IDs (default ``episode_fn``),
        or an ``out_dir`` written for a different spec.
    """
    if isinstance(spec, (str, os.PathLike)):
        spec = BenchmarkSpec.from_file(spec)
    elif not isinstance(spec, BenchmarkSpec):
        spec = BenchmarkSpec.from_dict(spec)
    _check_backend(backend, n_jobs)
    if spec.record_steps and spec.steps_format == "parquet" and out_dir is not None:
        try:
            import pyarrow  # noqa: F401
        except ImportError as exc:
            raise BenchmarkError(
                "steps_format='parquet' needs pyarrow (pip install pyarrow), or use 'csv.gz'"
            ) from exc
    if episode_fn is run_episode:
        _check_scenarios(spec.scenarios)
    tasks = spec.tasks()
    out = Path(out_dir) if out_dir is not None else None
    records: dict[int, dict[str, Any]] = {}
    frames: dict[int, tuple[pd.DataFrame | None, pd.DataFrame | None]] = {}
    with contextlib.ExitStack() as owned:
        if out is not None:  # one run per folder: BenchmarkError naming the other run's pid
            owned.enter_context(FolderLock(out, "benchmark output folder"))
        return _run_locked(
            spec, tasks, out, records, frames, n_jobs, backend, episode_fn, progress,
            dask_client, overwrite, retry_errors,
        )  # fmt: skip


def _run_locked(
    spec: BenchmarkSpec,
    tasks: Sequence[EpisodeTask],
    out: Path | None,
    records: dict[int, dict[str, Any]],
    frames: dict[int, tuple[pd.DataFrame | None, pd.DataFrame | None]],
    n_jobs: int,
    backend: str,
    episode_fn: Callable[[EpisodeTask], Any],
    progress: bool,
    dask_client: Any,
    overwrite: bool,
    retry_errors: bool,
) -> BenchmarkResult:
    """The body of :func:`run_benchmark`, with ``out`` (if any) locked by this process."""
    if out is not None:
        _prepare_out_dir(out, spec, overwrite)
        for index, task in enumerate(tasks):
            path = out / "episodes" / f"{task.key}.json"
            if path.exists():
                record = _read_or_set_aside(path)
                if record is not None and not (retry_errors and record.get("error")):
                    records[index] = record
    pending = [(i, t) for i, t in enumerate(tasks) if i not in records]
    resumed = len(records)
    suffix = _suffix(spec.steps_format)

    from tqdm.auto import tqdm

    errors = sum(1 for r in records.values() if r.get("error"))
    with tqdm(
        total=len(tasks), initial=len(records), disable=not progress, unit="ep", desc="benchmark"
    ) as bar:
        for index, outcome in _iter_outcomes(pending, episode_fn, n_jobs, backend, dask_client):
            record, text = _record(outcome)
            key = outcome.task.key
            if out is not None:
                if spec.record_steps:
                    for sub, frame in (("steps", outcome.ego_steps), ("pairs", outcome.pair_steps)):
                        if frame is not None:
                            _write_frame(out / sub / f"{key}{suffix}", frame, spec.steps_format)
                write_text(out / "episodes" / f"{key}.json", text)
            elif spec.record_steps:
                frames[index] = (outcome.ego_steps, outcome.pair_steps)
            records[index] = record
            errors += bool(record["error"])
            bar.update(1)
            if errors:
                bar.set_postfix(errors=errors)
    ordered = [(tasks[i], records[i]) for i in sorted(records)]
    steps = pairs = None
    if out is None and spec.record_steps:
        steps = _concat([frames[i][0] for i in sorted(frames)], EGO_STEP_DTYPES)
        pairs = _concat([frames[i][1] for i in sorted(frames)], PAIR_STEP_DTYPES)
    return BenchmarkResult(
        spec=spec, episodes=_episodes_frame(ordered), out_dir=out, _steps=steps, _pairs=pairs,
        resumed=resumed,
    )  # fmt: skip


# -- tables --------------------------------------------------------------------------------------
def _infer_dtype(values: list[Any]) -> str | None:
    present = [v for v in values if v is not None]
    if not present:
        return None
    if all(isinstance(v, bool) for v in present):
        return "boolean"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "Int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float64"
    return None


def _episodes_frame(ordered: Sequence[tuple[EpisodeTask, Mapping[str, Any]]]) -> pd.DataFrame:
    """One row per (episode, ego) in task order; a failed episode is one row with NA metrics."""
    rows: list[dict[str, Any]] = []
    for task, record in ordered:
        ids = {
            "episode": task.key,
            "scenario": task.scenario,
            "controller": task.controller,
            "mix": task.mix,
            "seed": task.seed,
        }
        metric_rows = record.get("rows") or [{"ego": None}]
        for metric_row in metric_rows:
            rows.append({**ids, **metric_row, "error": record.get("error")})
    extra: dict[str, None] = {}
    for row in rows:
        for k in row:
            if k not in ID_COLUMNS and k != "error" and k not in METRIC_DTYPES:
                extra.setdefault(k)
    present = {k for row in rows for k in row}
    metric_cols = [m for m in METRIC_DTYPES if m in present] + list(extra)
    columns = [*ID_COLUMNS, *metric_cols, "error"]
    data = {c: [row.get(c) for row in rows] for c in columns}
    dtypes: dict[str, str | None] = {"seed": "int64", "ego": "Int64", "error": "object"}
    for c in metric_cols:
        dtypes[c] = METRIC_DTYPES[c] if c in METRIC_DTYPES else _infer_dtype(data[c])
    frame = pd.DataFrame({c: pd.Series(v, dtype=object) for c, v in data.items()}, columns=columns)
    frame = frame.infer_objects()
    return cast_frame(frame, dtypes).reset_index(drop=True)


def _concat(
    frames: Sequence[pd.DataFrame | None], dtypes: Mapping[str, str | None]
) -> pd.DataFrame:
    kept = [f for f in frames if f is not None and len(f)]
    if not kept:
        return cast_frame(pd.DataFrame({c: [] for c in dtypes}), dtypes)
    return cast_frame(pd.concat(kept, ignore_index=True), dtypes)


def _numeric_metric_columns(frame: pd.DataFrame) -> list[str]:
    out = []
    for c in frame.columns:
        if c in ID_COLUMNS or c == "error":
            continue
        dtype = frame[c].dtype
        if pd.api.types.is_bool_dtype(dtype) or pd.api.types.is_numeric_dtype(dtype):
            out.append(c)
    return out


def _mean_ci95(values: np.ndarray) -> tuple[float, float]:
    values = values[np.isfinite(values)]
    n = values.size
    if n == 0:
        return math.nan, math.nan
    mean = float(values.mean())
    if n < 2:
        return mean, math.nan
    return mean, float(1.96 * values.std(ddof=1) / math.sqrt(n))


@dataclass
class BenchmarkResult:
    """Tables of a benchmark run.

    Attributes
    ----------
    spec : BenchmarkSpec or None
    episodes : DataFrame
        One row per (episode, ego): ``episode`` (task key), ``scenario``, ``controller``, ``mix``,
        ``seed``, ``ego``, the metrics (:data:`~trustcbf_highway.analysis.metrics.METRIC_DOCS`)
        and ``error`` (None when the episode ran; a failed episode is one row with NA metrics).
    out_dir : Path or None
        Where the run was streamed (``steps``/``pairs`` are read from there on first access).
    missing : tuple of str
        Keys of tasks without a stored result (:meth:`load` of an interrupted run).
    resumed : int
        Episodes :func:`run_benchmark` took from ``out_dir`` instead of running them.
    unreadable : dict of str to str
        Per-step files of ``out_dir`` that could not be read when :attr:`steps` / :attr:`pairs`
        were loaded (e.g. truncated by a full disk): path relative to ``out_dir`` → error. They
        are left out of those frames, and reports name them.
    """

    spec: BenchmarkSpec | None
    episodes: pd.DataFrame
    out_dir: Path | None = None
    _steps: pd.DataFrame | None = field(default=None, repr=False)
    _pairs: pd.DataFrame | None = field(default=None, repr=False)
    missing: tuple[str, ...] = ()
    resumed: int = 0
    unreadable: dict[str, str] = field(default_factory=dict)

    # -- frames ---------------------------------------------------------------------------------
    def _load_steps(self, sub: str, dtypes: Mapping[str, str | None]) -> pd.DataFrame | None:
        if self.out_dir is None or self.spec is None or not (self.out_dir / sub).is_dir():
            return None
        suffix = _suffix(self.spec.steps_format)
        frames = []
        for key in dict.fromkeys(self.episodes["episode"]):
            path = self.out_dir / sub / f"{key}{suffix}"
            if path.exists():
                try:
                    frames.append(_read_frame(path, self.spec.steps_format, dtypes))
                except Exception as exc:  # one bad file must not hide all the others
                    self.unreadable[f"{sub}/{path.name}"] = f"{type(exc).__name__}: {exc}"
        return _concat(frames, dtypes)

    @property
    def steps(self) -> pd.DataFrame | None:
        """Per-step ego records of all episodes (``record_steps=True``), else None."""
        if self._steps is None:
            self._steps = self._load_steps("steps", EGO_STEP_DTYPES)
        return self._steps

    @property
    def pairs(self) -> pd.DataFrame | None:
        """Per-step ego–neighbour records of all episodes (``record_steps=True``), else None."""
        if self._pairs is None:
            self._pairs = self._load_steps("pairs", PAIR_STEP_DTYPES)
        return self._pairs

    @property
    def errors(self) -> pd.DataFrame:
        """The rows of episodes that failed."""
        return self.episodes[self.episodes["error"].notna()]

    def to_pandas(self) -> pd.DataFrame:
        """A copy of :attr:`episodes`."""
        return self.episodes.copy()

    # -- summaries ------------------------------------------------------------------------------
    def summary(
        self,
        by: Sequence[str] = ("scenario", "controller", "mix"),
        metrics: Sequence[str] | None = None,
    ) -> pd.DataFrame:
        """Grouped means with 95 % confidence intervals.

        For each numeric or boolean metric: ``<m>_mean`` and ``<m>_ci95`` = 1.96·sd/√k (normal
        approximation; sd with ddof = 1; k = number of finite values of the metric in the group,
        NaN and ±inf left out; NaN CI when k < 2). Booleans are fractions and also get the 95 %
        Wilson interval ``<m>_lo``, ``<m>_hi`` (inside [0, 1], valid at 0 or k events), which the
        tables print. ``n`` counts the rows
        of episodes that ran, ``n_errors`` the failed episodes. Groups keep the task order.
        """
        by = [by] if isinstance(by, str) else list(by)
        frame = self.episodes
        for col in by:
            if col not in frame.columns:
                raise BenchmarkError(
                    f"cannot group by {col!r}{did_you_mean(col, map(str, frame.columns))}"
                )
        names = _numeric_metric_columns(frame) if metrics is None else list(metrics)
        for m in names:
            if m not in frame.columns:
                raise BenchmarkError(f"unknown metric {m!r}{did_you_mean(m, map(str, frame))}")
        failed = frame["error"].notna()
        # rates (boolean metrics) also get a Wilson interval, which stays inside [0, 1] and is
        # valid at 0 or n events, unlike mean ± 1.96·sd/√k
        rates = {m for m in names if pd.api.types.is_bool_dtype(frame[m])}
        out_rows = []
        for key, group in frame.groupby(by, sort=False, dropna=False):
            key = key if isinstance(key, tuple) else (key,)
            ok = group[~failed.loc[group.index]]
            row: dict[str, Any] = dict(zip(by, key))
            row["n"] = len(ok)
            row["n_errors"] = int(group.loc[failed.loc[group.index], "episode"].nunique())
            for m in names:
                values = ok[m].to_numpy(dtype=float, na_value=np.nan)
                row[f"{m}_mean"], row[f"{m}_ci95"] = _mean_ci95(values)
                if m in rates:
                    finite = values[np.isfinite(values)]
                    if finite.size:
                        iv = wilson_interval(float(finite.sum()), float(finite.size))
                        row[f"{m}_lo"], row[f"{m}_hi"] = iv.low, iv.high
                    else:
                        row[f"{m}_lo"] = row[f"{m}_hi"] = math.nan
            out_rows.append(row)
        columns = [*by, "n", "n_errors"]
        for m in names:
            columns += [f"{m}_mean", f"{m}_ci95"] + ([f"{m}_lo", f"{m}_hi"] if m in rates else [])
        return pd.DataFrame(out_rows, columns=columns)

    def to_markdown(
        self,
        by: Sequence[str] = ("scenario", "controller", "mix"),
        metrics: Sequence[str] | None = None,
        digits: int = 3,
    ) -> str:
        """A markdown table of :meth:`summary` ("mean ± ci95"), then the metric definitions."""
        by = [by] if isinstance(by, str) else list(by)
        if metrics is None:
            available = _numeric_metric_columns(self.episodes)
            metrics = [m for m in _HEADLINE_METRICS if m in available] or available
        table = self.summary(by, metrics)
        header = [*by, "n", *metrics]
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for _, row in table.iterrows():
            cells = [str(row[c]) for c in by] + [str(row["n"])]
            for m in metrics:
                mean, ci = row[f"{m}_mean"], row[f"{m}_ci95"]
                if not np.isfinite(mean):
                    cells.append("–")
                elif np.isfinite(ci):
                    cells.append(f"{mean:.{digits}g} ± {ci:.{digits}g}")
                else:
                    cells.append(f"{mean:.{digits}g}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(
            "mean ± 95 % CI (1.96·sd/√n) over episode rows (one per ego); booleans are fractions."
        )
        for m in metrics:
            if m in METRIC_DOCS:
                lines.append(f"- `{m}`: {METRIC_DOCS[m]}")
        n_failed = self.errors["episode"].nunique()
        if n_failed:
            lines.append(f"\n{n_failed} episode(s) failed; see BenchmarkResult.errors.")
        return "\n".join(lines) + "\n"

    def to_csv(self, directory: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``episodes.csv``, ``summary.csv`` and, if recorded, ``steps.csv.gz`` and
        ``pairs.csv.gz``; returns name → path."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths = {"episodes": d / "episodes.csv", "summary": d / "summary.csv"}
        self.episodes.to_csv(paths["episodes"], index=False)
        self.summary().to_csv(paths["summary"], index=False)
        for name, frame in (("steps", self.steps), ("pairs", self.pairs)):
            if frame is not None:
                paths[name] = d / f"{name}.csv.gz"
                frame.to_csv(paths[name], index=False, compression="gzip")
        return paths

    def plot(
        self, metric: str = "success", by: Sequence[str] = ("controller", "mix"), ax: Any = None
    ) -> Any:
        """Bar chart of one metric's group means with 95 % CI error bars; returns the Axes."""
        import matplotlib.pyplot as plt

        table = self.summary(by, [metric])
        if ax is None:
            _, ax = plt.subplots(figsize=(max(4.0, 0.6 * len(table)), 3.5))
        labels = [
            " / ".join(str(row[c]) for c in table.columns[: len(by)]) for _, row in table.iterrows()
        ]
        ci = table[f"{metric}_ci95"].fillna(0.0)
        ax.bar(range(len(table)), table[f"{metric}_mean"], yerr=ci, capsize=3)
        ax.set_xticks(range(len(table)), labels, rotation=45, ha="right")
        ax.set_ylabel(metric)
        ax.set_title(METRIC_DOCS.get(metric, metric), fontsize=8)
        return ax

    # -- disk -----------------------------------------------------------------------------------
    @classmethod
    def load(cls, out_dir: str | os.PathLike[str]) -> BenchmarkResult:
        """Rebuild the result of a run (finished or not) from its ``out_dir``."""
        out = Path(out_dir)
        spec_path = out / "spec.yaml"
        if not spec_path.exists():
            raise BenchmarkError(f"{str(out)!r} holds no spec.yaml: not a benchmark folder")
        spec = BenchmarkSpec.from_file(spec_path)
        ordered, missing = [], []
        for task in spec.tasks():
            path = out / "episodes" / f"{task.key}.json"
            record = _read_or_set_aside(path, move=False) if path.exists() else None
            if record is not None:
                ordered.append((task, record))
            else:
                missing.append(task.key)
        return cls(
            spec=spec, episodes=_episodes_frame(ordered), out_dir=out, missing=tuple(missing)
        )
