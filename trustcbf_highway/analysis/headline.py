"""The headline table of a run: the columns the README and the findings pages quote.

One markdown table per scenario, one row per (controller, mix): episodes, success with its 95 %
Wilson interval, success over the winnable episodes (not blocked by traffic's own wrecks or
gridlock), ego-at-fault collisions, stuck episodes (standing ≥ 3 s), mean speed and the median
time to goal of the episodes that reached it. ``trustcbf-highway report DIR --tables`` writes it
as ``DIR/tables.md``; ``report.md`` carries the same tables.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.files import write_text
from trustcbf_highway.analysis.markdown import markdown_table
from trustcbf_highway.analysis.metrics import with_derived_metrics
from trustcbf_highway.analysis.results import BenchmarkResult
from trustcbf_highway.analysis.stats import wilson_interval
from trustcbf_highway.errors import BenchmarkError

__all__ = ["HEADLINE_COLUMNS", "headline_rows", "headline_markdown", "write_headline_tables"]

#: Header of each column after controller and mix.
HEADLINE_COLUMNS = (
    "n", "success [95 % CI]", "success (winnable)", "ego-at-fault crash", "stuck",
    "mean speed [m/s]", "median time to goal [s]",
)  # fmt: skip


def _rate(values: pd.Series) -> str:
    """``"k/n = 0.xx [lo, hi]"`` of a boolean column (NA left out); ``"–"`` without values."""
    known = values.dropna().astype(bool)
    n, k = len(known), int(known.sum())
    if not n:
        return "–"
    ci = wilson_interval(k, n)
    return f"{k}/{n} = {k / n:.2f} [{ci.low:.2f}, {ci.high:.2f}]"


def _count(values: pd.Series) -> str:
    known = values.dropna().astype(bool)
    return f"{int(known.sum())}/{len(known)}" if len(known) else "–"


def _numbers(frame: pd.DataFrame, column: str) -> np.ndarray:
    """``frame[column]`` as floats (NaN where missing or not a number; all NaN without it)."""
    if column not in frame.columns:
        return np.full(len(frame), math.nan)
    return pd.to_numeric(frame[column], errors="coerce").to_numpy(dtype=float, na_value=math.nan)


def headline_rows(episodes: pd.DataFrame, scenario: str) -> list[list[str]]:
    """The rows of ``scenario``'s headline table (task order; failed episodes left out)."""
    frame = with_derived_metrics(episodes)
    frame = frame[frame["scenario"] == scenario]
    if "error" in frame.columns:
        frame = frame[frame["error"].isna()]
    rows = []
    for (controller, mix), g in frame.groupby(["controller", "mix"], sort=False):
        times = _numbers(g, "time_to_goal_s")
        times = times[np.isfinite(times)]
        speeds = _numbers(g, "mean_speed_mps")
        speed = float(np.nanmean(speeds)) if np.isfinite(speeds).any() else math.nan
        rows.append([
            str(controller), str(mix), str(len(g)),
            _rate(g["success"]) if "success" in g else "–",
            _count(g["success_winnable"]) if "success_winnable" in g else "–",
            _count(g["at_fault_collision"]) if "at_fault_collision" in g else "–",
            _count(g["stuck"]) if "stuck" in g else "–",
            f"{speed:.1f}" if np.isfinite(speed) else "–",
            f"{np.median(times):.1f} ({len(times)} reached)" if len(times) else "– (none reached)",
        ])  # fmt: skip
    return rows


def headline_markdown(result: BenchmarkResult) -> list[str]:
    """The headline tables of every scenario of ``result`` as markdown lines."""
    episodes = result.episodes
    lines: list[str] = []
    for scenario in dict.fromkeys(episodes["scenario"]):
        rows = headline_rows(episodes, scenario)
        if rows:
            lines += [f"### {scenario}", ""]
            lines += markdown_table(["controller", "mix", *HEADLINE_COLUMNS], rows)
            lines.append("")
    if lines:
        lines.append(
            "Rates are counts over the episodes that ran, with the 95 % Wilson interval for "
            "success; 'winnable' leaves out episodes blocked by traffic's own wrecks or "
            "gridlock; the median time to goal is over the episodes that reached it."
        )
    return lines


def write_headline_tables(out_dir: str | os.PathLike[str]) -> Path:
    """Write ``tables.md`` (the headline tables) into the run folder ``out_dir``; its path.

    The episodes come from the run's per-episode files, or from its ``episodes.csv`` when the
    folder keeps only that (the published folders under ``docs/results/``).

    Raises :class:`BenchmarkError` when ``out_dir`` is missing or holds no benchmark run.
    """
    out = Path(out_dir)
    if not out.is_dir():
        raise BenchmarkError(f"no such directory: {str(out)!r}")
    result = BenchmarkResult.load(out)
    source = "episodes/*.json"
    if not len(result.episodes) and (out / "episodes.csv").exists():
        # a published results folder keeps episodes.csv but not the per-episode files
        result = BenchmarkResult(spec=result.spec, episodes=pd.read_csv(out / "episodes.csv"))
        source = "episodes.csv"
    if not len(result.episodes):
        raise BenchmarkError(f"{str(out)!r} holds no finished episode (episodes/ or episodes.csv)")
    lines = [f"# Headline tables: {out.name}", "", f"From `{source}`.", ""]
    lines += headline_markdown(result)
    return write_text(out / "tables.md", "\n".join(lines).rstrip() + "\n")
