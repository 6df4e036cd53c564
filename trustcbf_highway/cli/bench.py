"""``trustcbf-highway bench``: a benchmark grid from a preset, a config file and flags."""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

from trustcbf_highway.cli.common import (
    _HEADLINE,
    DEFAULT_SEEDS,
    PROG,
    _fail,
    _smoke,
)
from trustcbf_highway.errors import (
    BenchmarkError,
    ConfigError,
)


# -- bench ---------------------------------------------------------------------------------------
def bench_spec(args: argparse.Namespace) -> Any:
    """The BenchmarkSpec of a parsed ``bench`` command line: preset, then config file, then flags.

    Raises :class:`ConfigError` for unknown scenarios, controllers or mixes (with the closest name).
    """
    from trustcbf_highway.analysis.presets import preset_dict, resolve_scenario
    from trustcbf_highway.analysis.runner import BenchmarkSpec, parse_controller, resolve_mix
    from trustcbf_highway.config import load_mapping

    data: dict[str, Any] = preset_dict(args.preset) if args.preset else {}
    data.setdefault("record_steps", True)
    if args.config is not None:
        loaded = load_mapping(args.config)
        if "seeds" in loaded or "episodes" in loaded:
            data.pop("seeds", None)
            data.pop("episodes", None)
        data.update(loaded)
    if args.scenarios is not None:
        data["scenarios"] = args.scenarios
    if args.controllers is not None:
        for name in args.controllers:
            parse_controller(name)
        data["controllers"] = args.controllers
    if args.mixes is not None:
        for name in args.mixes:
            resolve_mix(name)
        data["mixes"] = args.mixes
    if isinstance(args.seeds, list):
        data.pop("episodes", None)
        data["seeds"] = args.seeds
    elif args.seeds is not None:
        data.pop("seeds", None)
        data["episodes"] = args.seeds
    if args.seed_list is not None:
        data.pop("episodes", None)
        data["seeds"] = args.seed_list
    if args.duration is not None:
        data["duration_s"] = args.duration
    if args.vehicles is not None:
        data["vehicles_count"] = args.vehicles
    if args.record_steps is not None:
        data["record_steps"] = args.record_steps
    if args.env:
        env_config = dict(data.get("env_config") or {})
        env_config.update(dict(args.env))
        data["env_config"] = env_config
    if not data.get("scenarios"):
        raise ConfigError("no scenarios: give --scenarios, --preset or a --config file")
    scenarios = data["scenarios"]
    if isinstance(scenarios, str):
        scenarios = [scenarios]
    if not isinstance(scenarios, (list, tuple)):
        raise ConfigError("scenarios must be a list of env IDs or short names")
    data["scenarios"] = [resolve_scenario(str(s)) for s in scenarios]
    if "seeds" not in data and "episodes" not in data:
        data["episodes"] = DEFAULT_SEEDS
    spec = BenchmarkSpec.from_dict(data)
    _check_env_keys(spec)
    return spec


def _check_env_keys(spec: Any) -> None:
    """Reject an env config key our envs do not know before any episode runs (else every
    episode would fail with the same error)."""
    if not spec.env_config:
        return
    from trustcbf_highway.analysis.runner import scenario_env_config
    from trustcbf_highway.config import check_keys
    from trustcbf_highway.scenarios.registry import ENV_IDS, describe_env

    for scenario in spec.scenarios:
        if scenario in ENV_IDS:
            valid = [key for key, _, _ in describe_env(scenario)]
            keys = scenario_env_config(spec.env_config, scenario, spec.scenarios)
            check_keys(
                keys,
                valid,
                f"the env config of {scenario} (--env; scope a key to one "
                "scenario with --env <scenario>.<key>=<value>)",
            )


def _headline(result: Any) -> str:
    from trustcbf_highway.analysis.reports import format_summary_cell

    metrics = [m for m, _ in _HEADLINE if m in result.episodes.columns]
    table = result.summary(("scenario", "controller"), metrics)
    header = ["scenario", "controller", "n", *(dict(_HEADLINE)[m] for m in metrics)]
    rows = [
        [str(r["scenario"]).split("/")[-1], str(r["controller"]), str(r["n"])]
        + [format_summary_cell(r, m, 2) for m in metrics]
        for _, r in table.iterrows()
    ]
    widths = [max([len(h), *(len(row[i]) for row in rows)]) for i, h in enumerate(header)]
    lines = ["  ".join(h.ljust(w) for h, w in zip(header, widths))]
    lines += ["  ".join(c.ljust(w) for c, w in zip(row, widths)) for row in rows]
    return "\n".join(lines)


def _dask_client(args: argparse.Namespace) -> Any:
    if args.scheduler is None:
        return None
    if args.backend != "dask":
        raise ConfigError("--scheduler needs --backend dask")
    try:
        from distributed import Client
    except ImportError:
        raise BenchmarkError(
            "--scheduler needs dask.distributed: pip install 'dask[distributed]'"
        ) from None
    return Client(args.scheduler)


#: Environment variable that shrinks every ``bench`` and ``paper`` run to a smoke test: the first
#: N seeds of the grid and episodes of at most :data:`SMOKE_DURATION_S`. The tests that run every
#: command of the README and docs set it; a run in this mode says so on stderr.
def _cmd_bench(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.reports import write_report
    from trustcbf_highway.analysis.runner import run_benchmark

    spec = _smoke(bench_spec(args))
    out = args.out if args.out is not None else Path("runs") / (args.preset or "bench")
    client = _dask_client(args)
    n_tasks = len(spec)
    sizes = (
        (len(spec.scenarios), "scenario"),
        (len(spec.controllers), "controller"),
        (len(spec.mixes), "mix"),
        (len(spec.seeds), "seed"),
    )
    grid = " x ".join(
        f"{n} {word}{'' if n == 1 else ('es' if word == 'mix' else 's')}" for n, word in sizes
    )
    print(f"{n_tasks} episodes ({grid}) -> {out}", flush=True)
    start = time.perf_counter()
    try:
        result = run_benchmark(
            spec,
            out_dir=out,
            n_jobs=args.jobs,
            backend=args.backend,
            progress=not args.no_progress,
            dask_client=client,
            overwrite=args.overwrite,
            retry_errors=args.retry_errors,
        )
    except BenchmarkError as exc:
        raise BenchmarkError(str(exc).replace("overwrite=True", "--overwrite")) from exc
    finally:
        if client is not None:
            client.close()
    wall = time.perf_counter() - start
    title = f"{PROG} benchmark: {args.preset or out.name}"
    report = write_report(result, out, title=title, plots=not args.no_plots)
    n_failed = result.errors["episode"].nunique()
    print(_headline(result))
    resumed = f", {result.resumed} of them resumed from {out}" if result.resumed else ""
    print(
        f"\n{n_tasks} episodes in {wall:.1f} s ({n_failed} failed{resumed}); rates: value [95 % Wilson interval], others: mean ± 95 % CI"
    )
    print(f"report: {report}")
    if n_tasks and n_failed == n_tasks:
        first = str(result.errors["error"].iloc[0]).partition("\n")[0]
        _fail(f"every episode failed (first: {first}); see {report}")
        return 1
    return 0
