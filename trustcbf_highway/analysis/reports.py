"""Benchmark reports: tables, a markdown report and its figures, written into one folder.

:func:`write_report` turns a :class:`~trustcbf_highway.analysis.runner.BenchmarkResult` into::

    episodes.csv          one row per (episode, ego): ids, metrics, error
    episodes.parquet      the same, typed (only when pyarrow imports)
    summary.csv           BenchmarkResult.summary() by scenario, controller, mix (+ at_fault_collision)
    paired.csv            paired_comparison() against "best-fixed" and "safest-fixed", per mix
                          and pooled (column baseline_rule; grids with a fixed:<α> controller
                          and another one)
    report.md             the report (sections below)
    plots/*.png           the figures of analysis.plots (skipped figures are named in the report)

``report.md`` sections: run (grid and counts); results per scenario (success, collision and
ego-at-fault collision rates, time to goal, min h, min TTC, intervention, decision time p50/p99,
as ``mean ± 95 % CI``, and each non-fixed controller's paired verdict against the best fixed α
of the road, :func:`~trustcbf_highway.analysis.verdict.verdict_table`); trust classification per scenario (3×3 confusion matrix of
:func:`~trustcbf_highway.analysis.metrics.classify_interactions` and the accuracy, false-alarm and
time-to-classify figures, for controllers whose ρ is finite); figures; failed episodes; metric
definitions (:data:`~trustcbf_highway.analysis.metrics.METRIC_DOCS`).

Every file is written atomically (a temporary file in the same folder, then :func:`os.replace`), so
a report being rebuilt is never seen half-written. :func:`load_and_report` rebuilds the report of a
run folder (the CLI's ``report`` command).
"""

from __future__ import annotations

import json
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.compare import fixed_alpha, paired_comparison
from trustcbf_highway.analysis.files import atomic_write, write_text
from trustcbf_highway.analysis.markdown import (
    format_mean_ci,
    format_summary_cell,
    markdown_table,
)
from trustcbf_highway.analysis.metrics import (
    DERIVED_METRIC_DOCS,
    METRIC_DOCS,
    with_derived_metrics,
)
from trustcbf_highway.analysis.plots import PlotFile, save_plots
from trustcbf_highway.analysis.report_trust import trust_classification, trust_section
from trustcbf_highway.analysis.runner import BenchmarkResult
from trustcbf_highway.analysis.verdict import verdict_markdown, verdict_table
from trustcbf_highway.errors import BenchmarkError

__all__ = [
    "REPORT_METRICS",
    "DERIVED_METRIC_DOCS",
    "write_report",
    "load_and_report",
    "with_derived_metrics",
    "trust_classification",
    "format_mean_ci",
    "format_summary_cell",
]

DEFAULT_TITLE = "trustcbf-highway benchmark"
#: Columns of the per-scenario results tables: metric -> header.
REPORT_METRICS: dict[str, str] = {
    "success": "success",
    "success_winnable": "success (winnable)",
    "failed": "failed (wrong way / off road)",
    "collided": "collision",
    "at_fault_collision": "ego-at-fault collision",
    "time_to_goal_s": "time to goal [s]",
    "min_h": "min h",
    "min_h0": "min h0",
    "min_ttc_s": "min TTC [s]",
    "intervention_mean": "intervention",
    "solve_time_us_p50": "decision p50 [µs]",
    "solve_time_us_p99": "decision p99 [µs]",
}
MAX_LISTED_ERRORS = 20  # distinct error messages listed; more are counted


def _derived_result(result: BenchmarkResult) -> BenchmarkResult:
    return BenchmarkResult(spec=result.spec, episodes=with_derived_metrics(result.episodes))


# -- sections ------------------------------------------------------------------------------------
def _run_section(result: BenchmarkResult, wall: Mapping[str, float]) -> list[str]:
    ep = result.episodes
    n_episodes = ep["episode"].nunique()
    n_failed = result.errors["episode"].nunique()
    lines = ["## Run", ""]
    spec = result.spec
    if spec is not None:
        mixes = spec.mixes if isinstance(spec.mixes, Mapping) else {}
        mix_text = "; ".join(
            f"{name} ({', '.join(f'{k} {v:.2g}' for k, v in fractions.items())})"
            for name, fractions in mixes.items()
        )
        seeds = list(spec.seeds)
        seed_text = (
            f"{seeds[0]}–{seeds[-1]}"
            if len(seeds) > 2 and seeds == list(range(seeds[0], seeds[-1] + 1))
            else ", ".join(map(str, seeds))
        )
        lines += [
            f"- scenarios: {', '.join(f'`{s}`' for s in spec.scenarios)}",
            f"- controllers: {', '.join(f'`{c}`' for c in spec.controllers)}",
            f"- traffic mixes: {mix_text}",
            f"- seeds: {seed_text} ({len(seeds)})",
            f"- episode length: {'env default' if spec.duration_s is None else f'{spec.duration_s:g} s'}"
            f"; traffic vehicles: {'env default' if spec.vehicles_count is None else spec.vehicles_count}",
        ]
        if spec.env_config:
            lines.append(f"- env config: `{json.dumps(dict(spec.env_config))}`")
        total = len(spec)
        lines.append(
            f"- episodes: {n_episodes} of {total} done, {n_failed} failed"
            + (f", {len(result.missing)} not run yet" if result.missing else "")
        )
    else:
        lines.append(f"- episodes: {n_episodes}, {n_failed} failed")
    if wall:
        times = np.array(list(wall.values()), dtype=float)
        times = times[np.isfinite(times)]
        if times.size:
            lines.append(
                f"- episode wall time: {times.sum():.1f} s in total, "
                f"{times.mean():.2f} s per episode (median {np.median(times):.2f} s)"
            )
    return lines + [""]


def _results_section(derived: BenchmarkResult, scenario: str) -> list[str]:
    metrics = [m for m in REPORT_METRICS if m in derived.episodes.columns]
    table = derived.summary(("scenario", "controller", "mix"), metrics)
    table = table[table["scenario"] == scenario]
    header = ["controller", "mix", "n", "failed", *(REPORT_METRICS[m] for m in metrics)]
    rows = []
    for _, row in table.iterrows():
        cells = [row["controller"], row["mix"], int(row["n"]), int(row["n_errors"])]
        cells += [format_summary_cell(row, m) for m in metrics]
        rows.append(cells)
    return [f"### Results — {scenario}", "", *markdown_table(header, rows), "",
            *_barrier_lines(metrics), *_winnable_lines(derived.episodes, scenario)]  # fmt: skip


#: What the two barrier columns of a results table mean (one sentence each, under the table).
BARRIER_NOTES: dict[str, str] = {
    "min_h": "min h: the high-order barrier h = ḣ0 + κ h0 the CBF-QP keeps ≥ 0; below 0 a car "
    "closed in faster than κ h0 allows (it can happen far apart), not a contact.",
    "min_h0": "min h0: the position barrier of the ego's safety ellipse (the same ellipse for "
    "every controller); below 0 a car's centre came inside it (a margin breach; contact is the "
    "collision column).",
}


def _barrier_lines(metrics: Sequence[str]) -> list[str]:
    notes = [BARRIER_NOTES[m] for m in metrics if m in BARRIER_NOTES]
    return [*(f"- {n}" for n in notes), ""] if notes else []


def _winnable_lines(episodes: pd.DataFrame, scenario: str) -> list[str]:
    """ "Winnable episodes: k of n (blocked by a wreck a, gridlock b; c traffic crashes)"."""
    if "blocked_by" not in episodes.columns:
        return []
    ep = episodes[episodes["scenario"] == scenario]
    if "error" in ep.columns:
        ep = ep[ep["error"].isna()]
    blocked = ep["blocked_by"].value_counts()
    crashes = ""
    if "traffic_collisions" in ep.columns:
        total = ep["traffic_collisions"].dropna()
        crashes = (
            f"; {int(total.sum())} traffic–traffic crashes in {int((total > 0).sum())} episodes"
        )
    return [
        f"Winnable episodes (ego path never blocked): {int(ep['blocked_by'].isna().sum())} of "
        f"{len(ep)} (blocked by a wreck: {int(blocked.get('wreck', 0))}, by gridlock: "
        f"{int(blocked.get('gridlock', 0))}{crashes}); `success (winnable)` is the success rate "
        "over the winnable ones.",
        "",
    ]


def _paired_tables(episodes: pd.DataFrame) -> pd.DataFrame | None:
    """paired.csv: :func:`paired_comparison` against the best and the safest fixed α (one per
    road, chosen across mixes), per mix and pooled; None without a fixed α and another controller."""
    controllers = set(episodes["controller"]) if "controller" in episodes.columns else set()
    fixed = {c for c in controllers if fixed_alpha(c) is not None}
    if not fixed or not controllers - fixed or "success" not in episodes.columns:
        return None
    metrics = [m for m in ("success", "at_fault_collision", "time_to_goal_s") if m in episodes]
    tables = [
        paired_comparison(episodes, b, metrics=metrics, pooled=True).assign(baseline_rule=b)
        for b in ("best-fixed", "safest-fixed")
    ]
    return pd.concat(tables, ignore_index=True)


def _verdicts(episodes: pd.DataFrame, paired: pd.DataFrame | None) -> pd.DataFrame | None:
    """The verdict table against the best fixed α (:mod:`~trustcbf_highway.analysis.verdict`)."""
    if paired is None:
        return None
    return verdict_table(episodes, "best-fixed")


def _paired_section(
    verdicts: pd.DataFrame | None, scenario: str, episodes: pd.DataFrame | None = None
) -> list[str]:
    """Each non-fixed controller against the best fixed α of the road, paired by seed, with the
    verdict per target: :func:`~trustcbf_highway.analysis.verdict.verdict_markdown`."""
    if verdicts is None or not (verdicts["scenario"] == scenario).any():
        return []
    lines = verdict_markdown(verdicts, episodes, heading="###", scenarios=[scenario])
    return [lines[0].replace("Verdict — ", "Paired comparison — ", 1), *lines[1:]]


def _plots_section(plots: Sequence[PlotFile], out: Path) -> list[str]:
    lines = ["## Figures", ""]
    for p in plots:
        if p.path is not None:
            rel = p.path.relative_to(out).as_posix() if p.path.is_relative_to(out) else str(p.path)
            lines += [f"### {p.title}", "", f"![{p.title}]({rel})", ""]
        else:
            lines += [f"### {p.title}", "", f"Not drawn: {p.reason}.", ""]
    return lines


def _errors_section(result: BenchmarkResult) -> list[str]:
    lines = ["## Failed episodes", ""]
    failed = result.errors.drop_duplicates("episode")
    if not len(failed) and not result.missing:
        return lines + ["None: every episode ran.", ""]
    if len(failed):
        lines += [f"{len(failed)} episode(s) failed, grouped by error message:", ""]
        groups: dict[str, list[tuple[str, str]]] = {}
        for key, error in zip(failed["episode"], failed["error"]):
            text = str(error).strip()
            groups.setdefault(text.partition("\n")[0], []).append((str(key), text))
        for n_group, (message, members) in enumerate(groups.items()):
            if n_group == MAX_LISTED_ERRORS:
                lines.append(f"- … {len(groups) - n_group} more messages (see episodes.csv)")
                break
            keys = ", ".join(f"`{k}`" for k, _ in members[:5])
            more = f" and {len(members) - 5} more" if len(members) > 5 else ""
            lines.append(f"- **{message}** — {len(members)} episode(s): {keys}{more}")
            trace = members[0][1].partition("\n")[2]
            if trace.strip():
                lines += ["", "  ```", *(f"  {line}" for line in trace.splitlines()), "  ```"]
        lines.append("")
    if result.missing:
        shown = ", ".join(f"`{k}`" for k in result.missing[:10])
        more = f" and {len(result.missing) - 10} more" if len(result.missing) > 10 else ""
        lines += [
            f"{len(result.missing)} task(s) have no result yet (interrupted run; rerun to resume): "
            f"{shown}{more}.",
            "",
        ]
    return lines


def _definitions_section(columns: Iterable[str]) -> list[str]:
    docs = {**METRIC_DOCS, **DERIVED_METRIC_DOCS}
    present = [c for c in docs if c in set(columns)]
    rows = [[f"`{m}`", docs[m]] for m in present]
    return [
        "## Metric definitions",
        "",
        "Tables show `mean ± 95 % CI` over episode rows (one per ego; CI = 1.96·sd/√n with "
        "ddof = 1, left out for n < 2; NaN and ±inf values — e.g. `min_ttc_s = inf` when a pair "
        "never closed — are not counted). Booleans are fractions of episodes.",
        "",
        *markdown_table(["metric", "definition [unit]"], rows),
        "",
    ]


def _episode_wall_times(result: BenchmarkResult) -> dict[str, float]:
    """``wall_time_s`` of each stored episode file (empty for in-memory results)."""
    if result.out_dir is None or not (result.out_dir / "episodes").is_dir():
        return {}
    out = {}
    keys = set(result.episodes["episode"])
    for path in (result.out_dir / "episodes").glob("*.json"):
        if path.stem not in keys:
            continue
        try:
            value = json.loads(path.read_text(encoding="utf-8")).get("wall_time_s")
        except (OSError, ValueError):
            continue
        if isinstance(value, (int, float)):
            out[path.stem] = float(value)
    return out


# -- public --------------------------------------------------------------------------------------
def write_report(
    result: BenchmarkResult,
    out_dir: str | os.PathLike[str],
    *,
    title: str = DEFAULT_TITLE,
    plots: bool = True,
) -> Path:
    """Write the tables, figures and ``report.md`` of ``result`` into ``out_dir``.

    Parameters
    ----------
    result
        A finished (or partly finished, :meth:`BenchmarkResult.load`) benchmark.
    out_dir
        Folder to write into (created if needed); may be the run's own ``out_dir``.
    title
        First heading of the report.
    plots
        Draw the figures (``plots/*.png``).

    Returns
    -------
    Path
        The path of ``report.md``. File layout and sections: module docstring.
    """
    if not isinstance(result, BenchmarkResult):
        raise BenchmarkError(f"write_report needs a BenchmarkResult, got {type(result).__name__}")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    derived = _derived_result(result)
    notes: list[str] = []

    atomic_write(out / "episodes.csv", lambda tmp: result.episodes.to_csv(tmp, index=False))
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        notes.append("episodes.parquet not written: pyarrow is not installed.")
    else:
        try:
            atomic_write(
                out / "episodes.parquet", lambda tmp: result.episodes.to_parquet(tmp, index=False)
            )
        except Exception as exc:  # e.g. an extra metric column of mixed types
            notes.append(f"episodes.parquet not written: {type(exc).__name__}: {exc}")
    summary = derived.summary()
    atomic_write(out / "summary.csv", lambda tmp: summary.to_csv(tmp, index=False))
    paired = _paired_tables(derived.episodes)
    if paired is not None:
        atomic_write(out / "paired.csv", lambda tmp: paired.to_csv(tmp, index=False))
    else:
        (out / "paired.csv").unlink(missing_ok=True)  # a rebuilt report must not keep a stale one

    plot_files = save_plots(result, out / "plots") if plots else []
    try:
        classified = trust_classification(result)
    except Exception as exc:  # unreadable step files: fall back to the per-episode metrics
        notes.append(f"per-step records unreadable ({type(exc).__name__}: {exc}).")
        classified = None

    scenarios = list(dict.fromkeys(result.episodes["scenario"]))
    lines = [f"# {title}", ""]
    files = "`episodes.csv`" + (
        ", `episodes.parquet`" if (out / "episodes.parquet").exists() else ""
    )
    files += ", `summary.csv`" + (", `paired.csv`" if paired is not None else "")
    lines += [f"Tables: {files} (next to this file).", ""]
    lines += _run_section(result, _episode_wall_times(result))
    lines += ["## Results", ""]
    if not len(summary):
        lines += ["No episodes.", ""]
    else:
        from trustcbf_highway.analysis.headline import headline_markdown

        lines += ["### Headline (`tables.md`: `trustcbf-highway report DIR --tables`)", ""]
        lines += [*headline_markdown(result), ""]
    verdicts = _verdicts(derived.episodes, paired)
    for scenario in scenarios:
        lines += _results_section(derived, scenario)
        lines += _paired_section(verdicts, scenario, derived.episodes)
    lines += ["## Trust classification", ""]
    lines += _unreadable_lines(result)
    for scenario in scenarios:
        lines += trust_section(result, scenario, classified)
    if plots:
        lines += _plots_section(plot_files, out)
    lines += _errors_section(result)
    lines += _definitions_section(derived.episodes.columns)
    if notes:
        lines += ["## Notes", "", *(f"- {n}" for n in notes), ""]
    return write_text(out / "report.md", "\n".join(lines).rstrip() + "\n")


def _unreadable_lines(result: BenchmarkResult) -> list[str]:
    """The per-step files that could not be read (left out of the classification and plots)."""
    bad = getattr(result, "unreadable", None) or {}
    if not bad:
        return []
    lines = [
        f"**{len(bad)} per-step file(s) could not be read**; their episodes are left out of the "
        "classification below and of the per-step plots (the per-episode tables are complete):",
        "",
    ]
    lines += [
        f"- `{name}`: {error.splitlines()[0] if error else ''}" for name, error in bad.items()
    ]
    return lines + [""]


def load_and_report(
    out_dir: str | os.PathLike[str], *, title: str | None = None, plots: bool = True
) -> Path:
    """Rebuild the report of the run stored in ``out_dir`` (see :func:`write_report`).

    Raises :class:`BenchmarkError` when ``out_dir`` is missing or holds no benchmark run.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise BenchmarkError(f"no such directory: {str(out)!r}")
    result = BenchmarkResult.load(out)
    return write_report(result, out, title=title or f"{DEFAULT_TITLE}: {out.name}", plots=plots)
