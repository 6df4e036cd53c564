"""Benchmark throughput: episodes per second with 1 and 2 workers, and the standard preset's wall time.

Usage::

    python benchmarks/sweep.py                      # small grid, 1 vs 2 workers
    python benchmarks/sweep.py --seeds 4 --duration 10
    python benchmarks/sweep.py --standard           # + wall time of the 'standard' preset (2 workers)
    python benchmarks/sweep.py --dask               # + the grid on a Dask LocalCluster of 2 workers
    python benchmarks/sweep.py --no-sweep --standard --standard-seeds 0 --save eps.csv
                                                    # the standard grid on seed 0 only (54 episodes)

The small grid (default: merge-v0 × {trust, fixed:5, idm} × mixed × 8 seeds, 15 s, 8 vehicles) runs
three times in one process: ``n_jobs=1`` (joblib runs it in this process), ``n_jobs=2`` cold (loky
starts its 2 workers, which import highway-env etc.) and ``n_jobs=2`` warm (the same pool again).
One warm-up episode runs first so that imports are not charged to the 1-worker run. Episode CPU
time is measured in the workers too: unlike wall time it does not grow when other processes share
the cores. Both runs must give the same metrics (timing columns aside): the script checks it.
The load average is printed because other processes on the machine skew the numbers.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
import warnings

import pandas as pd

from trustcbf_highway.analysis.presets import preset_spec, resolve_scenario
from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark, run_episode

TIMING_COLUMNS = ("solve_time_us_p50", "solve_time_us_p99", "cpu_time_s")


def cpu_timed_episode(task):
    """:func:`run_episode` plus the CPU time it took in its worker [s] (an extra metric column),
    which, unlike wall time, does not grow when other processes share the cores."""
    start = time.process_time()
    outcome = run_episode(task)
    cpu = time.process_time() - start
    for row in outcome.rows:
        row["cpu_time_s"] = cpu
    return outcome


def _cpu_line(result, jobs: int) -> str:
    cpu = result.episodes.drop_duplicates("episode")["cpu_time_s"].astype(float)
    return (
        f"episode CPU time: {cpu.sum():.0f} s in total, {cpu.mean():.2f} s per episode -> "
        f"{cpu.sum() / jobs:.0f} s ({cpu.sum() / jobs / 60:.1f} min) of work per core on "
        f"{jobs} idle cores"
    )


def _load() -> str:
    try:
        return " / ".join(f"{x:.2f}" for x in os.getloadavg())
    except OSError:  # pragma: no cover - not on every platform
        return "n/a"


def _same(x, y) -> bool:
    if pd.isna(x) and pd.isna(y):
        return True
    return bool(x == y)


def _comparable(frame: pd.DataFrame) -> pd.DataFrame:
    return frame.drop(columns=[c for c in TIMING_COLUMNS if c in frame.columns])


def sweep(args: argparse.Namespace) -> None:
    spec = BenchmarkSpec(
        scenarios=tuple(resolve_scenario(s) for s in args.scenarios.split(",")),
        controllers=tuple(args.controllers.split(",")),
        mixes=("mixed",),
        episodes=args.seeds,
        duration_s=args.duration,
        vehicles_count=args.vehicles,
    )
    print(
        f"grid: {', '.join(spec.scenarios)} x {', '.join(spec.controllers)} x mixed x "
        f"{args.seeds} seeds = {len(spec)} episodes, {args.duration:g} s, {args.vehicles} vehicles"
    )
    print(f"cpus: {os.cpu_count()}, load average before: {_load()}")
    warm = run_episode(spec.tasks()[0])
    if warm.error:
        sys.exit(f"warm-up episode failed:\n{warm.error}")
    rates, frames = {}, {}
    # "2 workers (cold)" starts the loky pool (each worker imports highway-env etc.); the warm
    # run reuses it, as every run after the first one in a session does.
    for jobs, label in ((1, "1 worker        "), (2, "2 workers (cold)"), (2, "2 workers (warm)")):
        start = time.perf_counter()
        result = run_benchmark(
            spec, n_jobs=jobs, backend="loky", progress=False, episode_fn=cpu_timed_episode
        )
        wall = time.perf_counter() - start
        failed = result.errors["episode"].nunique()
        rates[label.strip()] = len(spec) / wall
        frames[jobs] = result.episodes
        print(
            f"{label}: {len(spec)} episodes in {wall:6.1f} s = "
            f"{len(spec) / wall:.2f} episodes/s ({failed} failed)"
        )
    if args.dask:
        # Dask LocalCluster of 2 workers (processes) through joblib, started outside the timing
        from dask.distributed import Client, LocalCluster

        with LocalCluster(n_workers=2, threads_per_worker=1, processes=True) as cluster:
            with Client(cluster) as client:
                for label in ("dask 2 workers (cold)", "dask 2 workers (warm)"):
                    start = time.perf_counter()
                    result = run_benchmark(
                        spec, n_jobs=2, backend="dask", dask_client=client, progress=False,
                        episode_fn=cpu_timed_episode,
                    )  # fmt: skip
                    wall = time.perf_counter() - start
                    rates[label] = len(spec) / wall
                    same = _comparable(result.episodes).equals(_comparable(frames[1]))
                    print(
                        f"{label}: {len(spec)} episodes in {wall:6.1f} s = "
                        f"{len(spec) / wall:.2f} episodes/s (same metrics as 1 worker: {same})"
                    )
    one = rates["1 worker"]
    print(
        f"speed-up 2 vs 1 workers: {rates['2 workers (warm)'] / one:.2f}x warm, "
        f"{rates['2 workers (cold)'] / one:.2f}x cold (ideal 2.00x)"
    )
    if args.dask:
        print(
            f"speed-up dask (2 workers) vs 1 worker: {rates['dask 2 workers (warm)'] / one:.2f}x "
            f"warm; dask / loky (warm): "
            f"{rates['dask 2 workers (warm)'] / rates['2 workers (warm)']:.2f}"
        )
    print(_cpu_line(result, 2))
    a, b = _comparable(frames[1]), _comparable(frames[2])
    same = a.equals(b)
    print(f"same metrics with 1 and 2 workers (timing columns aside): {same}")
    if not same and a.shape == b.shape and list(a.columns) == list(b.columns):
        differ = [c for c in a.columns if not a[c].equals(b[c])]
        rows = sorted(
            {
                a.at[i, "episode"]
                for c in differ
                for i in a.index
                if not _same(a.at[i, c], b.at[i, c])
            }
        )
        print(f"  differing columns: {', '.join(differ)}; episodes: {', '.join(rows[:5])}")
        print("  (the workers import the source tree afresh: edits made during the run show here)")
    print(f"load average after: {_load()}")


def standard(jobs: int, seeds: str | None = None, save: str | None = None) -> None:
    spec = preset_spec("standard")
    if seeds:  # a representative subset: every scenario x controller x mix, fewer seeds
        spec = BenchmarkSpec.from_dict(
            {**spec.to_dict(), "seeds": [int(x) for x in seeds.split(",")], "episodes": None}
        )
    print(
        f"\nstandard preset: {len(spec)} episodes, {spec.duration_s:g} s, "
        f"{spec.vehicles_count} vehicles, record_steps={spec.record_steps}, {jobs} workers"
    )
    print(f"load average before: {_load()}")
    from trustcbf_highway.analysis.reports import write_report

    with tempfile.TemporaryDirectory(prefix="trustcbf-standard-") as out:
        start = time.perf_counter()
        result = run_benchmark(
            spec,
            out_dir=out,
            n_jobs=jobs,
            backend="loky",
            progress=True,
            episode_fn=cpu_timed_episode,
        )
        wall = time.perf_counter() - start
        t_report = time.perf_counter()
        write_report(result, out)
        report_s = time.perf_counter() - t_report
        failed = result.errors["episode"].nunique()
        print(
            f"standard preset: {wall:.0f} s ({wall / 60:.1f} min) for {len(spec)} episodes = "
            f"{len(spec) / wall:.2f} episodes/s, {failed} failed; report {report_s:.1f} s"
        )
        print(_cpu_line(result, jobs))
        if save:
            result.episodes.to_csv(save, index=False)
            print(f"episode table written to {save}")
        per = result.episodes.drop_duplicates("episode").groupby("scenario", sort=False)
        print(per["cpu_time_s"].mean().round(2).rename("CPU s per episode").to_string())
        if failed:
            print(result.errors["error"].str.partition("\n")[0].value_counts().to_string())
        print(result.to_markdown(by=("scenario", "controller")))
    print(f"load average after: {_load()}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", default="merge", help="comma list (default: merge)")
    parser.add_argument("--controllers", default="trust,fixed:5,idm")
    parser.add_argument("--seeds", type=int, default=8)
    parser.add_argument("--duration", type=float, default=15.0, help="episode length [s]")
    parser.add_argument("--vehicles", type=int, default=8)
    parser.add_argument("--standard", action="store_true", help="also time the standard preset")
    parser.add_argument("--jobs", type=int, default=2, help="workers for --standard")
    parser.add_argument(
        "--standard-seeds", default=None, help="comma list: the standard grid on these seeds only"
    )
    parser.add_argument("--save", default=None, help="CSV of the standard run's episode table")
    parser.add_argument("--no-sweep", action="store_true", help="skip the 1 vs 2 workers grid")
    parser.add_argument("--dask", action="store_true", help="also a Dask LocalCluster of 2")
    args = parser.parse_args()
    warnings.filterwarnings("ignore", module="gymnasium")
    if not args.no_sweep:
        sweep(args)
    if args.standard:
        standard(args.jobs, args.standard_seeds, args.save)


if __name__ == "__main__":
    main()
