"""Command line: ``trustcbf-highway`` (or ``python -m trustcbf_highway``).

Commands
--------
``envs``
    List our gymnasium env IDs with their config keys, defaults and docs.
``bench``
    Run a benchmark grid (scenarios × controllers × traffic mixes × seeds), write its report and
    print a headline table. Grids come from ``--preset``, a ``--config`` file (a BenchmarkSpec)
    and flags, each overriding the one before. Re-running the same command resumes.
``report DIR``
    Rebuild the report of a run folder.
``verdict DIR [DIR ...]``
    Paired verdicts of every non-fixed controller against one fixed α per road
    (``--against best-fixed|safest-fixed|fixed:<α>``); writes verdict.md and verdict.csv.
``paper``
    Reproduce the paper's simulation (trust, fixed α = 0.8, fixed α = 5; both layouts).

Exit codes
----------
* ``0`` — done (a benchmark in which some episodes failed still exits 0: they are recorded with
  their error in the tables and re-run by ``--retry-errors``).
* ``2`` — bad input: an unknown controller, scenario, mix, preset or config key, a missing
  folder, a bad config file, a folder made by another spec. One line on stderr,
  ``trustcbf-highway: error: ...``, no traceback.
* ``1`` — a runtime failure that is not the input's fault: every episode of a benchmark failed,
  a solver or simulation error, a disk that cannot be written. One line on stderr as well.
* ``130`` — interrupted (Ctrl-C or SIGTERM, which is handled like Ctrl-C); the same command
  resumes.

Environment: ``TRUSTCBF_HIGHWAY_SMOKE=N`` shrinks ``bench`` and ``paper`` to a smoke run (the
first N seeds, episodes of at most 1 s); the tests use it to run every documented command.

Examples
--------
::

    trustcbf-highway envs
    trustcbf-highway bench --preset quick
    trustcbf-highway bench --scenarios merge,intersection --controllers trust,fixed:0.5,idm \\
        --mixes mixed,mostly_aggressive --seeds 5 --duration 15 --jobs 2 --out runs/mine
    trustcbf-highway report runs/mine
    trustcbf-highway paper --out runs/paper
"""

from __future__ import annotations

import argparse
import math
import os
import re
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, NoReturn

from trustcbf_highway.errors import (
    BenchmarkError,
    ConfigError,
    ScenarioError,
    SolverError,
    TrustCBFError,
)

__all__ = ["main", "build_parser", "bench_spec"]

PROG = "trustcbf-highway"
EXIT_USAGE = 2
EXIT_RUNTIME = 1
EXIT_INTERRUPTED = 130
PAPER_RUNS = (("trust", 0.8), ("fixed", 0.8), ("fixed", 5.0))
PAPER_LAYOUTS = ("head_on", "behind")
DEFAULT_SEEDS = 3  # when neither a preset, a config file nor a flag gives seeds
_HEADLINE = (
    ("success", "success"),
    ("collided", "collision"),
    ("ego_at_fault", "at fault"),
    ("stuck", "stuck"),
    ("time_to_goal_s", "goal [s]"),
    ("trust_accuracy_acted", "trust acc."),
)


class _UsageError(Exception):
    """Raised instead of argparse's print-usage-and-exit, so that errors stay on one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _version() -> str:
    from trustcbf_highway import __version__

    return __version__


# -- parsing -------------------------------------------------------------------------------------
def _csv(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


def _seed_list(text: str) -> list[int]:
    from trustcbf_highway.analysis.seeds import parse_seeds

    try:
        return list(parse_seeds(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seeds(text: str) -> int | list[int]:
    """``--seeds``: a bare N means seeds 0..N-1; anything with ``-`` or ``,`` is a seed set."""
    if re.fullmatch(r"\s*\d+\s*", text):
        return _positive_int(text)
    return _seed_list(text)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _nonzero_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError("--jobs must not be 0 (-1 = all cores)")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _key_value(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    import yaml

    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of the ``trustcbf-highway`` command."""
    from trustcbf_highway.analysis.presets import PRESETS
    from trustcbf_highway.analysis.runner import BACKENDS, MIX_PRESETS

    parser = _Parser(
        prog=PROG,
        description="Trust-based rate-tunable CBFs (Parwana et al., CDC 2022) on highway-env: "
        "list environments, run benchmarks, build reports, reproduce the paper.",
        epilog="Run 'trustcbf-highway COMMAND --help' for the options of a command.",
    )
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)

    envs = sub.add_parser(
        "envs",
        help="list env IDs and their config keys",
        description="List our gymnasium env IDs (the scenario IDs and their -rl- variants) and, "
        "for each, its config keys with their full default and meaning (ours first, then "
        "highway-env's).",
    )
    envs.add_argument(
        "env_ids", nargs="*", metavar="ENV", help="env IDs or short names (default: all)"
    )
    envs.add_argument("--ids", action="store_true", help="print the IDs only")
    envs.set_defaults(func=_cmd_envs)

    bench = sub.add_parser(
        "bench",
        help="run a benchmark grid and write its report",
        description="Run scenarios × controllers × traffic mixes × seeds, write tables, figures "
        "and report.md into --out, and print a headline table. Settings come from --preset, then "
        "--config, then the flags (each overrides the one before). Running the same command "
        "again resumes an interrupted run.",
    )
    grid = bench.add_argument_group("grid")
    grid.add_argument("--preset", choices=sorted(PRESETS), help="a named grid (see below)")
    grid.add_argument("--config", type=Path, metavar="FILE", help="a BenchmarkSpec YAML/JSON file")
    grid.add_argument(
        "--scenarios",
        type=_csv,
        metavar="LIST",
        help="comma list of env IDs or short names: merge, merge-main, intersection",
    )
    grid.add_argument(
        "--controllers",
        type=_csv,
        metavar="LIST",
        help="comma list of trust, trust-road, fixed:<alpha [1/s]>, none, idm, tactical, "
        "tactical-optimistic, tactical-pessimistic, tactical-oracle, tactical-fixed:<alpha> "
        "(docs/tactical.md); trust:<a0> and trust-road:<a0> set the initial alpha (e.g. "
        "trust,trust-road,fixed:5,idm)",
    )
    grid.add_argument(
        "--mixes",
        type=_csv,
        metavar="LIST",
        help=f"comma list of traffic mixes: {', '.join(MIX_PRESETS)}",
    )
    seeds = grid.add_mutually_exclusive_group()
    seeds.add_argument(
        "--seeds",
        type=_seeds,
        metavar="N|SET",
        help="N = seeds 0..N-1; or a seed set with inclusive ranges, e.g. 100-139 or 0-4,10",
    )
    seeds.add_argument(
        "--seed-list", type=_seed_list, metavar="SET", help="a seed set, e.g. 0,1,2 or 100-139"
    )
    grid.add_argument("--duration", type=_positive_float, metavar="S", help="episode length [s]")
    grid.add_argument("--vehicles", type=_positive_int, metavar="N", help="traffic vehicles")
    grid.add_argument(
        "--env",
        type=_key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="extra env config key (VALUE parsed as YAML); repeatable",
    )
    steps = grid.add_mutually_exclusive_group()
    steps.add_argument(
        "--steps",
        dest="record_steps",
        action="store_true",
        default=None,
        help="keep per-step records (default; needed for the trust plots and confusion matrix)",
    )
    steps.add_argument(
        "--no-steps", dest="record_steps", action="store_false", help="keep episode metrics only"
    )
    run = bench.add_argument_group("execution")
    run.add_argument(
        "--jobs", type=_nonzero_int, default=-1, metavar="N", help="workers (-1 = all cores)"
    )
    run.add_argument("--backend", choices=BACKENDS, default="loky", help="default: loky")
    run.add_argument(
        "--scheduler", metavar="ADDRESS", help="dask scheduler address (with --backend dask)"
    )
    run.add_argument(
        "--out", type=Path, metavar="DIR", help="output folder (default: runs/<preset or bench>)"
    )
    run.add_argument("--overwrite", action="store_true", help="discard results already in --out")
    run.add_argument(
        "--retry-errors", action="store_true", help="on resume, rerun the failed episodes"
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar")
    run.add_argument("--no-plots", action="store_true", help="write tables and report only")
    bench.epilog = "presets: " + "; ".join(
        f"{name}: {_preset_line(name)}" for name in sorted(PRESETS)
    )
    bench.set_defaults(func=_cmd_bench)

    report = sub.add_parser(
        "report",
        help="rebuild the report of a run folder",
        description="Rebuild episodes.csv, summary.csv, report.md and plots/ of a benchmark "
        "run folder (also of an interrupted run).",
    )
    report.add_argument("dir", type=Path, metavar="DIR", help="the --out folder of a bench run")
    report.add_argument("--title", help="first heading of the report")
    report.add_argument("--no-plots", action="store_true", help="tables and report only")
    report.add_argument(
        "--tables", action="store_true",
        help="only write DIR/tables.md, the headline tables (success, winnable success, "
        "ego-at-fault crashes, stuck, mean speed, median time to goal), and print them",
    )  # fmt: skip
    report.set_defaults(func=_cmd_report)

    verdict = sub.add_parser(
        "verdict",
        help="paired verdicts against one fixed alpha per road",
        description="For each scenario of a benchmark folder, compare every controller that is "
        "not a fixed alpha with one fixed-alpha baseline chosen across mixes, paired over seeds: "
        "delta success, ego-at-fault collision rate and time to goal with 95 %% intervals "
        "(Newcombe's hybrid score interval for the rates), pooled over mixes and per mix, and a "
        "verdict per target (better / not worse / worse / inconclusive, with the seeds needed). "
        "Prints the table and writes verdict.md and verdict.csv into DIR (docs/verdict.md).",
    )
    verdict.add_argument(
        "dirs",
        type=Path,
        nargs="+",
        metavar="DIR",
        help="a benchmark folder; several are pooled (e.g. one run per traffic mix; needs --out)",
    )
    verdict.add_argument(
        "--out", type=Path, metavar="DIR", help="where to write verdict.md/.csv (default: DIR)"
    )
    verdict.add_argument(
        "--against",
        default="best-fixed",
        metavar="BASELINE",
        help="best-fixed (default: highest pooled success among the fixed alphas whose "
        "ego-at-fault rate is non-inferior to the safest), safest-fixed, or fixed:<alpha>",
    )
    verdict.set_defaults(func=_cmd_verdict)

    paper = sub.add_parser(
        "paper",
        help="reproduce the paper's simulation",
        description="Run the paper's scenario (3 robots, 1 adversary, 2 uncooperative agents) "
        "with trust-tuned α (α0 = 0.8), fixed α = 0.8 and fixed α = 5, in both layouts; write a "
        "figure per run and paper.md / paper.csv (goals reached, min h, final errors).",
    )
    paper.add_argument(
        "--out", type=Path, default=Path("runs/paper"), metavar="DIR", help="default: runs/paper"
    )
    paper.add_argument(
        "--duration", type=_positive_float, metavar="S", help="simulated time [s] (default 15)"
    )
    paper.set_defaults(func=_cmd_paper)
    return parser


def _preset_seeds(d: dict[str, Any]) -> str:
    from trustcbf_highway.analysis.seeds import format_seeds

    if d.get("seeds"):
        return f"seeds {format_seeds(d['seeds'])}"
    return f"{d['episodes']} seeds"


def _preset_line(name: str) -> str:
    from trustcbf_highway.analysis.presets import preset_dict

    d = preset_dict(name)
    scenarios = ",".join(s.split("/")[-1] for s in d["scenarios"])
    return (
        f"{scenarios} x {','.join(d['controllers'])} x {','.join(d['mixes'])} x "
        f"{_preset_seeds(d)}, {d['duration_s']:g} s, {d['vehicles_count']} vehicles"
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
SMOKE_ENV = "TRUSTCBF_HIGHWAY_SMOKE"
SMOKE_DURATION_S = 1.0


def _smoke_seeds() -> int | None:
    raw = os.environ.get(SMOKE_ENV, "").strip()
    if not raw:
        return None
    try:
        n = int(raw)
    except ValueError:
        raise ConfigError(f"{SMOKE_ENV} must be a positive number of seeds, got {raw!r}") from None
    if n < 1:
        raise ConfigError(f"{SMOKE_ENV} must be a positive number of seeds, got {raw!r}")
    return n


def _smoke(spec: Any) -> Any:
    n = _smoke_seeds()
    if n is None:
        return spec
    duration = min(spec.duration_s or SMOKE_DURATION_S, SMOKE_DURATION_S)
    print(f"{PROG}: {SMOKE_ENV}={n}: smoke run, first {n} seed(s), {duration:g} s episodes",
          file=sys.stderr)  # fmt: skip
    return spec.replace(seeds=spec.seeds[:n], episodes=None, duration_s=duration)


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


# -- other commands ------------------------------------------------------------------------------
def _default_lines(value: Any, width: int = 36) -> list[str]:
    """The full ``repr`` of a default, in lines of at most ``width`` characters (never cut)."""
    text = repr(value)
    return [text[i : i + width] for i in range(0, len(text), width)] or [""]


class _Name(str):
    """A default shown without quotes (its repr is itself)."""

    def __repr__(self) -> str:
        return str(self)


def _vocabulary_name(mode: str, trust_model: str | None) -> str:
    """How the env's default ``controller`` mode and ``trust_model`` read in the vocabulary."""
    name = {("trust", "road"): "trust-road", ("tactical", "road"): "tactical"}.get(
        (mode, trust_model or ""), mode
    )
    return repr(name)


def _cmd_envs(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.presets import SCENARIO_ALIASES, resolve_scenario
    from trustcbf_highway.safety_filter import DEFAULT_FILTER_CONTROLLER, RL_ENV_IDS
    from trustcbf_highway.scenarios.config import SCENARIO_KEYS
    from trustcbf_highway.scenarios.registry import ENV_IDS, describe_env

    every = [*ENV_IDS, *RL_ENV_IDS]
    ids = [e if f"trustcbf/{e}" not in every else f"trustcbf/{e}" for e in args.env_ids]
    ids = [resolve_scenario(e) for e in ids] or every
    for env_id in ids:
        if env_id not in every:
            raise ConfigError(f"{env_id!r} is not one of our env IDs ({', '.join(every)})")
    alias = {v: k for k, v in SCENARIO_ALIASES.items()}
    if args.ids:
        for env_id in ids:
            print(env_id)
        return 0
    for n, env_id in enumerate(ids):
        base = RL_ENV_IDS.get(env_id, env_id)
        rows = describe_env(base)
        if n:
            print()
        if env_id in RL_ENV_IDS:
            rows = [(k, "reference" if k == "action_mode" else d, doc) for k, d, doc in rows]
            print(f"{env_id} ({base} with action_mode='reference', wrapped in "
                  f"TrustCBFSafetyFilter(controller={DEFAULT_FILTER_CONTROLLER!r}); "
                  "docs/environments.md: observation, action, reward)")  # fmt: skip
        else:
            short = f" (short name: {alias[env_id]})" if env_id in alias else ""
            print(f"{env_id}{short}")
        for title, ours in (("trustcbf keys", True), ("highway-env keys", False)):
            group = [r for r in rows if (r[0] in SCENARIO_KEYS) == ours]
            if not group:
                continue
            print(f"  {title}:")
            width = max(len(k) for k, _, _ in group)
            defaults = dict((k, d) for k, d, _ in group)
            for key, default, doc in group:
                if key == "controller" and ours:  # the mode + trust_model pair as one name
                    default = _Name(_vocabulary_name(default, defaults.get("trust_model")))
                first, *more = _default_lines(default)
                print(f"    {key.ljust(width)}  {first.ljust(36)}  {doc}")
                for line in more:  # a long default continues under itself, never cut
                    print(f"    {' ' * width}  {line}")
    return 0


def _cmd_report(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.reports import load_and_report

    if not args.dir.is_dir():
        raise BenchmarkError(f"no such directory: {str(args.dir)!r}")
    if args.tables:
        from trustcbf_highway.analysis.headline import write_headline_tables

        path = write_headline_tables(args.dir)
        print(path.read_text().rstrip())
        print(f"\ntables: {path}")
        return 0
    path = load_and_report(args.dir, title=args.title, plots=not args.no_plots)
    print(f"report: {path}")
    return 0


def _cmd_verdict(args: argparse.Namespace) -> int:
    from trustcbf_highway.analysis.verdict import check_against, verdict_markdown, write_verdict

    check_against(args.against)
    for d in args.dirs:
        if not d.is_dir():
            raise BenchmarkError(f"no such directory: {str(d)!r}")
    table, md_path, csv_path = write_verdict(args.dirs, args.against, args.out)
    print("\n".join(verdict_markdown(table)).rstrip())
    print(f"\nverdict: {md_path}\nrows: {csv_path}")
    return 0


def _cmd_paper(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from trustcbf_highway.analysis.files import write_text
    from trustcbf_highway.analysis.plots import save_figure
    from trustcbf_highway.analysis.reports import _md_table
    from trustcbf_highway.scenarios.paper import run_paper_scenario

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    figures = []
    for mode, alpha in PAPER_RUNS:
        for layout in PAPER_LAYOUTS:
            overrides: dict[str, Any] = {"mode": mode, "alpha": alpha, "layout": layout}
            if args.duration is not None:
                overrides["duration"] = args.duration
            if _smoke_seeds() is not None:
                overrides["duration"] = min(overrides.get("duration", SMOKE_DURATION_S),
                                            SMOKE_DURATION_S)  # fmt: skip
            start = time.perf_counter()
            res = run_paper_scenario(**overrides)
            wall = time.perf_counter() - start
            name = f"paper_{mode}_{alpha:g}_{layout}.png"
            fig = res.plot()
            save_figure(fig, out / name)
            plt.close(fig)
            s = res.summary()
            errors = [float(e) for e in res.final_error]
            rows.append(
                {
                    "controller": "trust" if mode == "trust" else f"fixed:{alpha:g}",
                    "alpha0_per_s": alpha,
                    "layout": layout,
                    "goals_reached": s["goals_reached"],
                    "robots": len(errors),
                    "min_h": s["min_h"],
                    **{f"final_error_m_robot{i + 1}": e for i, e in enumerate(errors)},
                    "max_alpha_per_s": s["max_alpha"],
                    "wall_time_s": wall,
                    "figure": name,
                }
            )
            figures.append((f"{rows[-1]['controller']}, {layout}", name))
    table = pd.DataFrame(rows)
    table.to_csv(out / ".paper.csv.tmp", index=False)
    os.replace(out / ".paper.csv.tmp", out / "paper.csv")
    err_cols = [c for c in table.columns if c.startswith("final_error_m_robot")]
    md_rows = [
        [
            r["controller"],
            r["layout"],
            f"{r['goals_reached']}/{r['robots']}",
            f"{r['min_h']:.3g}",
            ", ".join(f"{r[c]:.2f}" for c in err_cols),
            f"{r['max_alpha_per_s']:.3g}",
        ]
        for _, r in table.iterrows()
    ]
    header = [
        "controller",
        "layout",
        "goals reached",
        "min h [m²]",
        "final errors [m]",
        "max α [1/s]",
    ]
    lines = [
        "# Paper reproduction (Parwana, Mustafa, Panagou, CDC 2022)",
        "",
        "Three unicycle robots drive to their targets among an adversary chasing robot 1 and two "
        "uncooperative agents (`trustcbf_highway.scenarios.paper`). min h < 0 = a barrier was "
        "violated; final errors = distance of each robot to its target at the end.",
        "",
        *_md_table(header, md_rows),
        "",
        "## Figures",
        "",
    ]
    for caption, name in figures:
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    path = write_text(out / "paper.md", "\n".join(lines))
    widths = [max([len(h), *(len(r[i]) for r in md_rows)]) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for r in md_rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"report: {path}")
    return 0


# -- entry point ---------------------------------------------------------------------------------
def _fail(message: str) -> None:
    text = " ".join(str(message).split())  # one line, whatever the message holds
    print(f"{PROG}: error: {text}", file=sys.stderr)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the command line ``argv`` (default ``sys.argv[1:]``); returns the exit code.

    0 on success, 2 for bad input, 1 for a runtime failure (one line on stderr), 130 when
    interrupted (see the module docstring).
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        _fail(str(exc))
        return EXIT_USAGE
    except SystemExit as exc:  # --help
        return int(exc.code or 0) if not isinstance(exc.code, str) else EXIT_USAGE
    previous = _sigterm_as_interrupt()
    try:
        return int(args.func(args))
    except (SolverError, ScenarioError) as exc:
        _fail(str(exc))
        return EXIT_RUNTIME
    except TrustCBFError as exc:
        _fail(str(exc))
        return EXIT_USAGE
    except KeyboardInterrupt:
        _fail("interrupted; run the same command again to resume")
        return EXIT_INTERRUPTED
    except OSError as exc:
        _fail(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc))
        return EXIT_RUNTIME
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _raise_interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt


def _sigterm_as_interrupt() -> Any:
    """Make SIGTERM (``kill``, a batch scheduler's time limit) stop a command the way Ctrl-C does:
    finished episodes stay on disk and the same command resumes. Returns the previous handler
    (``None`` where signals cannot be set, e.g. outside the main thread)."""
    try:
        return signal.signal(signal.SIGTERM, _raise_interrupt)
    except ValueError:  # not the main thread
        return None


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
