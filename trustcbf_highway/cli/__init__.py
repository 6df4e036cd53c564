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
import os
import signal
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from trustcbf_highway.cli.bench import _cmd_bench, bench_spec
from trustcbf_highway.cli.common import (
    EXIT_INTERRUPTED,
    EXIT_RUNTIME,
    EXIT_USAGE,
    PROG,
    _csv,
    _fail,
    _key_value,
    _nonzero_int,
    _Parser,
    _positive_float,
    _positive_int,
    _seed_list,
    _seeds,
    _UsageError,
    _version,
)
from trustcbf_highway.cli.envs import _cmd_envs
from trustcbf_highway.cli.paper import _cmd_paper
from trustcbf_highway.cli.report import _cmd_report, _cmd_verdict
from trustcbf_highway.errors import (
    ScenarioError,
    SolverError,
    TrustCBFError,
)

__all__ = ["main", "build_parser", "bench_spec"]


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
        "delta success, ego-at-fault collision rate and time to goal with 95 % intervals "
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


# -- entry point ---------------------------------------------------------------------------------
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
    except BrokenPipeError:  # the reader of stdout went away (``| head``): stop quietly
        _silence_stdout()
        return EXIT_RUNTIME
    except OSError as exc:
        _fail(f"{exc.strerror or exc}: {exc.filename}" if exc.filename else str(exc))
        return EXIT_RUNTIME
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that the interpreter's final flush of a closed pipe does not
    print a second error (Python's documented recipe for SIGPIPE)."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # no real stdout (e.g. captured in tests)
        pass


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
