"""One benchmark episode: :func:`run_episode` and the :class:`EpisodeOutcome` it returns."""

from __future__ import annotations

import math
import time
import traceback
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.grid import EpisodeTask
from trustcbf_highway.analysis.metrics import (
    episode_metrics,
    step_records,
)
from trustcbf_highway.errors import BenchmarkError

MAX_EPISODE_STEPS = 100_000  # guard against an env that never ends
_RESERVED_ROW_KEYS = ("scenario", "controller", "mix", "seed", "error")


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
        from trustcbf_highway.scenarios.step_info import StepInfo, check_step_info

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
                record = info["trustcbf"]
                if isinstance(record, StepInfo):  # our envs: the whole contract, every step
                    check_step_info(record)
                infos.append(record)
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
