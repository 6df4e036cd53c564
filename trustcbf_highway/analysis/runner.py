"""Benchmark grids: scenarios × controllers × traffic mixes × seeds, in parallel and resumable.

This module is the public face of the runner; the parts live in one module each:
:mod:`~trustcbf_highway.analysis.grid` (mixes, :class:`BenchmarkSpec`, :class:`EpisodeTask`),
:mod:`~trustcbf_highway.analysis.episode` (:func:`run_episode`, :class:`EpisodeOutcome`),
:mod:`~trustcbf_highway.analysis.store` (the ``out_dir`` files),
:mod:`~trustcbf_highway.analysis.execution` (:func:`run_benchmark` and its backends) and
:mod:`~trustcbf_highway.analysis.results` (:class:`BenchmarkResult`).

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

from trustcbf_highway.analysis.episode import (
    MAX_EPISODE_STEPS,
    OBSERVATION_KEY,
    EpisodeOutcome,
    _without_observation,  # noqa: F401  (re-exported for tests)
    format_error,
    run_episode,
    zero_action,
)
from trustcbf_highway.analysis.execution import BACKENDS, run_benchmark
from trustcbf_highway.analysis.grid import (
    MAX_DURATION_S,
    MAX_EPISODES,
    MAX_SEED,
    MAX_TASKS,
    MAX_VEHICLES,
    MIX_PRESETS,
    RESERVED_ENV_KEYS,
    BenchmarkSpec,
    EpisodeTask,
    resolve_mix,
    resolve_mixes,
    scenario_env_config,
)
from trustcbf_highway.analysis.results import ID_COLUMNS, BenchmarkResult
from trustcbf_highway.controllers import CONTROLLER_KINDS, ControllerChoice, parse_controller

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
    "ID_COLUMNS",
    "RESERVED_ENV_KEYS",
    "MAX_EPISODE_STEPS",
    "OBSERVATION_KEY",
    "MAX_SEED",
    "MAX_EPISODES",
    "MAX_TASKS",
    "MAX_VEHICLES",
    "MAX_DURATION_S",
    "format_error",
    "zero_action",
]
