"""Running a grid: :func:`run_benchmark` over loky, dask, ray or in-process, streaming to disk."""

from __future__ import annotations

import contextlib
import difflib
import math
import os
import sys
import time
from collections.abc import Callable, Iterable, Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

import pandas as pd

from trustcbf_highway.analysis.episode import EpisodeOutcome, _as_outcome, format_error, run_episode
from trustcbf_highway.analysis.files import (
    FolderLock,
    write_text,
)
from trustcbf_highway.analysis.grid import BenchmarkSpec, EpisodeTask
from trustcbf_highway.analysis.metrics import (
    EGO_STEP_DTYPES,
    PAIR_STEP_DTYPES,
)
from trustcbf_highway.analysis.results import BenchmarkResult, _concat, _episodes_frame
from trustcbf_highway.analysis.store import (
    _prepare_out_dir,
    _read_or_set_aside,
    _record,
    _suffix,
    _write_frame,
)
from trustcbf_highway.errors import BenchmarkError

BACKENDS = ("loky", "dask", "ray", "sequential")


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
