"""The verdict protocol: is a controller better than / not worse than one fixed α per road?

For every scenario of a benchmark folder, each controller that is not a fixed α (any name: trust
variants, tactical layers, ``idm``, …) is compared with **one** fixed-α baseline chosen across
mixes (``--against``, see :func:`~trustcbf_highway.analysis.compare.resolve_baseline`; default
``best-fixed``), paired over seeds, on three metrics (the intervals:
:mod:`~trustcbf_highway.analysis.compare` and :mod:`~trustcbf_highway.analysis.stats`):

=========================  ===============================  =================================
target                     *better* when the 95 % interval  *not worse* when
=========================  ===============================  =================================
Δ success                  lies above 0 (low > 0)           low > −0.02 (:data:`SUCCESS_MARGIN`)
Δ ego-at-fault collision   lies below 0 (high < 0)          high ≤ +0.005 (``AT_FAULT_MARGIN``)
Δ time to goal [s]         lies below 0 (high < 0)          — (no margin: reported, not a target)
=========================  ===============================  =================================

*worse* when the interval lies entirely on the wrong side of 0 and the *not worse* rule fails;
otherwise *inconclusive*, with :func:`~trustcbf_highway.analysis.stats.seeds_needed`: the paired
seeds per mix at which, with the observed rates, the interval would reach the first conclusive
label its point estimate supports (*not worse* when the estimate lies inside the margin, *worse*
when on or beyond it).

The **pooled** row (equal weight per mix) carries the verdict; the per-mix rows are secondary.
:func:`verdict_table` returns the rows, :func:`verdict_markdown` the report text, and
:func:`write_verdict` writes ``verdict.md`` and ``verdict.csv`` atomically into the folder.
The report's paired section (:mod:`~trustcbf_highway.analysis.reports`) renders the same table.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from trustcbf_highway.analysis.compare import (
    AT_FAULT_MARGIN,
    BASELINES,
    POOLED,
    PairedDifference,
    fixed_alpha,
    fixed_table,
    paired_difference,
    pooled_difference,
    prepare_episodes,
    resolve_baseline,
)
from trustcbf_highway.analysis.files import atomic_write, write_text
from trustcbf_highway.analysis.markdown import markdown_table
from trustcbf_highway.analysis.stats import Interval, seeds_needed
from trustcbf_highway.errors import BenchmarkError

__all__ = [
    "LABELS",
    "SUCCESS_MARGIN",
    "TARGETS",
    "Target",
    "check_against",
    "label",
    "load_episodes",
    "verdict_markdown",
    "verdict_table",
    "write_verdict",
]

#: Non-inferiority margin of the success rate [fraction of episodes].
SUCCESS_MARGIN = 0.02
LABELS = ("better", "not worse", "worse", "inconclusive")


@dataclass(frozen=True)
class Target:
    """One verdict target.

    Attributes
    ----------
    metric : str
        Episode column.
    higher_is_better : bool
        Direction of improvement.
    margin : float or None
        Non-inferiority margin (≥ 0, in the metric's unit); None: no *not worse* label.
    title : str
        Header in the tables.
    """

    metric: str
    higher_is_better: bool
    margin: float | None
    title: str

    def rule(self) -> str:
        """The *not worse* rule in words."""
        if self.margin is None:
            return "sign only (no target)"
        if self.higher_is_better:
            return f"not worse: low > -{self.margin:g}; better: low > 0"
        return f"not worse: high <= +{self.margin:g}; better: high < 0"


TARGETS: tuple[Target, ...] = (
    Target("success", True, SUCCESS_MARGIN, "Δ success"),
    Target("at_fault_collision", False, AT_FAULT_MARGIN, "Δ ego-at-fault collision"),
    Target("time_to_goal_s", False, None, "Δ time to goal [s]"),
)
_BY_METRIC = {t.metric: t for t in TARGETS}


def _not_worse(target: Target, iv: Interval) -> bool:
    if target.margin is None:
        return False
    if target.higher_is_better:
        return iv.low > -target.margin
    return iv.high <= target.margin


def _better(target: Target, iv: Interval) -> bool:
    return iv.low > 0 if target.higher_is_better else iv.high < 0


def _worse(target: Target, iv: Interval) -> bool:
    return (iv.high < 0 if target.higher_is_better else iv.low > 0) and not _not_worse(target, iv)


def label(target: Target, iv: Interval) -> str:
    """The verdict of one interval (module docstring): one of :data:`LABELS`."""
    if not (math.isfinite(iv.low) and math.isfinite(iv.high)):
        return "inconclusive"
    if _better(target, iv):
        return "better"
    if _not_worse(target, iv):
        return "not worse"
    if _worse(target, iv):
        return "worse"
    return "inconclusive"


def _seeds_needed(target: Target, d: PairedDifference) -> int | None:
    """Seeds per mix for the first conclusive label the estimate supports (binary targets)."""
    if target.margin is None or not d.counts:
        return None
    est, m = d.interval.estimate, target.margin
    if target.higher_is_better:
        if est > -m:
            return seeds_needed(d.counts, lambda iv: _not_worse(target, iv))
        if est < 0:
            return seeds_needed(d.counts, lambda iv: _worse(target, iv))
        return None
    if est < m:
        return seeds_needed(d.counts, lambda iv: _not_worse(target, iv))
    if est > 0:
        return seeds_needed(d.counts, lambda iv: _worse(target, iv))
    return None


# -- input ---------------------------------------------------------------------------------------
def load_episodes(run_dir: str | os.PathLike[str]) -> pd.DataFrame:
    """The episode table of a benchmark folder: ``episodes.parquet`` (when pyarrow imports),
    else ``episodes.csv``, else the run's per-episode records (``spec.yaml`` + ``episodes/``)."""
    out = Path(run_dir)
    if not out.is_dir():
        raise BenchmarkError(f"no such directory: {str(out)!r}")
    parquet, csv = out / "episodes.parquet", out / "episodes.csv"
    if parquet.exists():
        try:
            return pd.read_parquet(parquet)
        except ImportError:
            pass
    if csv.exists():
        return pd.read_csv(csv)
    if (out / "spec.yaml").exists():
        from trustcbf_highway.analysis.runner import BenchmarkResult

        return BenchmarkResult.load(out).episodes
    raise BenchmarkError(
        f"{str(out)!r} holds no episodes.parquet, episodes.csv or spec.yaml: not a benchmark folder"
    )


def check_against(against: str) -> str:
    """Validate an ``--against`` value: ``best-fixed``, ``safest-fixed`` or ``fixed:<α>``."""
    if against in BASELINES or fixed_alpha(against) is not None:
        return against
    raise BenchmarkError(
        f"unknown --against {against!r}: use best-fixed, safest-fixed or fixed:<alpha> "
        "(e.g. fixed:5)"
    )


# -- the table -----------------------------------------------------------------------------------
_COLUMNS = [
    "scenario", "controller", "baseline", "against", "mix", "metric", "n_pairs", "n_seeds",
    "mean", "mean_baseline", "diff", "ci_low", "ci_high", "wins", "losses", "rule", "verdict",
    "seeds_needed",
]  # fmt: skip


def verdict_table(episodes: pd.DataFrame, against: str = "best-fixed") -> pd.DataFrame:
    """Verdict rows of every scenario and non-fixed controller (module docstring).

    Parameters
    ----------
    episodes
        An episode table (:attr:`BenchmarkResult.episodes` or ``episodes.csv`` read back).
    against
        ``"best-fixed"`` (default), ``"safest-fixed"`` or ``"fixed:<α>"``.

    Returns
    -------
    DataFrame
        One row per (scenario, controller, mix, metric), the pooled row (``mix`` =
        ``"(pooled)"``) first; columns ``baseline`` (the fixed controller), ``against`` (the
        rule), the paired-difference columns of
        :func:`~trustcbf_highway.analysis.compare.paired_comparison`, ``rule``, ``verdict`` and
        ``seeds_needed`` (Int64; NA unless inconclusive and reachable).

    Raises
    ------
    BenchmarkError
        Unknown ``against``; no scenario with a fixed α; ``fixed:<α>`` missing in a scenario.
    """
    check_against(against)
    frame = prepare_episodes(episodes)
    metrics = [t for t in TARGETS if t.metric in frame.columns]
    rows = []
    any_baseline = False
    for scenario, group in frame.groupby("scenario", sort=False):
        base = resolve_baseline(group, against)
        if base is None:
            continue
        any_baseline = True
        mixes = [g for _, g in group.groupby("mix", sort=False)]
        others = [c for c in dict.fromkeys(group["controller"]) if fixed_alpha(c) is None]
        for ctrl in others:
            for target in metrics:
                per_mix = [paired_difference(g, ctrl, base, target.metric) for g in mixes]
                for d in [pooled_difference(per_mix), *per_mix]:
                    verdict = label(target, d.interval) if d.n_pairs else "inconclusive"
                    need = _seeds_needed(target, d) if verdict == "inconclusive" else None
                    rows.append({
                        "scenario": scenario, "controller": ctrl, "baseline": base,
                        "against": against, "mix": d.mix, "metric": target.metric,
                        "n_pairs": d.n_pairs, "n_seeds": d.n_seeds, "mean": d.mean,
                        "mean_baseline": d.mean_baseline, "diff": d.interval.estimate,
                        "ci_low": d.interval.low, "ci_high": d.interval.high, "wins": d.wins,
                        "losses": d.losses, "rule": target.rule(), "verdict": verdict,
                        "seeds_needed": need,
                    })  # fmt: skip
    if not any_baseline:
        raise BenchmarkError(
            f"--against {against}: no scenario of this run has a fixed:<alpha> controller "
            f"(controllers: {sorted(map(str, frame['controller'].unique()))})"
        )
    table = pd.DataFrame(rows, columns=_COLUMNS)
    return table.astype({"seeds_needed": "Int64"})


# -- text ----------------------------------------------------------------------------------------
def _pp(x: float, digits: int) -> str:
    return "–" if not math.isfinite(x) else f"{100 * x:+.{digits}f}"


def _cell(row: pd.Series, digits: int, scale: bool) -> str:
    if not row["n_pairs"]:
        return "– (no pairs)"
    fmt = (lambda x: _pp(x, digits)) if scale else (lambda x: f"{x:+.{digits}f}")
    ci = f" [{fmt(row['ci_low'])}, {fmt(row['ci_high'])}]" if math.isfinite(row["ci_low"]) else ""
    verdict = row["verdict"]
    if verdict == "inconclusive" and not pd.isna(row["seeds_needed"]):
        verdict += f", ≈{int(row['seeds_needed'])} seeds"
    return f"{fmt(row['diff'])}{ci} **{verdict}**"


def _fixed_lines(group: pd.DataFrame, against: str) -> list[str]:
    table = fixed_table(group)
    if not len(table):
        return []
    rows = []
    for _, r in table.iterrows():
        high = r["at_fault_diff_high"]
        role = ", ".join(n for n, flag in (("safest", r["safest"]), ("best", r["best"])) if flag)
        rows.append([
            r["controller"], f"{100 * r['success']:.1f} %", f"{100 * r['at_fault_collision']:.2f} %",
            "–" if not math.isfinite(high) else f"{100 * high:+.2f}",
            "yes" if r["non_inferior"] else "no", role,
        ])  # fmt: skip
    return [
        "Fixed α of this road (rates pooled over mixes, equal weight; non-inferior = upper end of "
        f"the 95 % interval of Δ ego-at-fault rate against the safest ≤ +{100 * AT_FAULT_MARGIN:g} pp):",
        "",
        *markdown_table(
            ["fixed α", "success", "ego-at-fault", "Δ at-fault high [pp]", "non-inferior", "role"],
            rows,
        ),
        "",
    ]


def verdict_markdown(
    table: pd.DataFrame,
    episodes: pd.DataFrame | None = None,
    *,
    heading: str = "##",
    scenarios: Sequence[str] | None = None,
) -> list[str]:
    """Markdown lines of a :func:`verdict_table`: per scenario, the baseline (and, with
    ``episodes``, the fixed-α table it was chosen from) and one row per controller and mix."""
    lines: list[str] = []
    if not len(table):
        return ["No controller other than a fixed α to compare in this run.", ""]
    frame = prepare_episodes(episodes) if episodes is not None else None
    names = list(dict.fromkeys(table["scenario"])) if scenarios is None else list(scenarios)
    for scenario in names:
        sub = table[table["scenario"] == scenario]
        if not len(sub):
            continue
        base, against = sub["baseline"].iloc[0], sub["against"].iloc[0]
        lines += [f"{heading} Verdict — {scenario}: against {against} = `{base}`", ""]
        if frame is not None:
            lines += _fixed_lines(frame[frame["scenario"] == scenario], against)
        rows = []
        single_mix = sub["mix"].nunique() <= 2  # the pooled row and one mix: the same numbers
        for (ctrl, mix), g in sub.groupby(["controller", "mix"], sort=False):
            if single_mix and mix != POOLED:
                continue
            cells = {m: g[g["metric"] == m] for m in _BY_METRIC}
            only = sub.loc[sub["mix"] != POOLED, "mix"].iloc[0] if single_mix else mix
            out = [
                f"**{ctrl}**" if mix == POOLED else ctrl,
                f"{mix} = {only}" if single_mix else mix,
            ]
            for metric, digits, scale in (
                ("success", 1, True), ("at_fault_collision", 2, True), ("time_to_goal_s", 2, False),
            ):  # fmt: skip
                c = cells[metric]
                out.append(_cell(c.iloc[0], digits, scale) if len(c) else "–")
            seeds = g["n_seeds"].max()
            out.append(str(int(seeds)) if pd.notna(seeds) else "–")
            rows.append(out)
        lines += markdown_table(
            [
                "controller", "mix", "Δ success [pp]", "Δ ego-at-fault [pp]",
                "Δ time to goal [s]", "seeds",
            ],
            rows,
        )  # fmt: skip
        lines += [
            "",
            f"Controller − `{base}`, paired over seeds: estimate [95 % interval] **verdict**. "
            "Success: better when the interval lies above 0, not worse when its low end is above "
            f"−{100 * SUCCESS_MARGIN:g} pp (Newcombe's hybrid score interval for paired "
            "proportions). Ego-at-fault collisions: not worse when the high end is ≤ "
            f"+{100 * AT_FAULT_MARGIN:g} pp, better when it is below 0. Time to goal over the "
            "pairs where both reached the goal (t interval of per-seed differences; no target). "
            f"`{POOLED}` rows (bold) pool the mixes with equal weight and carry the verdict; "
            "per-mix rows are secondary. Inconclusive: ≈ the paired seeds per mix that would "
            "decide it at the observed rates. Protocol: docs/verdict.md.",
            "",
        ]
    return lines


def write_verdict(
    run_dir: str | os.PathLike[str] | Sequence[str | os.PathLike[str]],
    against: str = "best-fixed",
    out_dir: str | os.PathLike[str] | None = None,
) -> tuple[pd.DataFrame, Path, Path]:
    """Compute the verdict of one benchmark folder — or of several, whose episode tables are
    concatenated (e.g. the same grid run once per traffic mix, so that the fixed α is chosen
    across them) — and write ``verdict.md`` and ``verdict.csv`` atomically into ``out_dir``
    (default: the single ``run_dir``). Returns the table and the two paths."""
    check_against(against)
    dirs = (
        [Path(run_dir)] if isinstance(run_dir, (str, os.PathLike)) else [Path(d) for d in run_dir]
    )
    if not dirs:
        raise BenchmarkError("give at least one benchmark folder")
    if out_dir is None and len(dirs) > 1:
        raise BenchmarkError("several benchmark folders need an output folder (--out DIR)")
    out = Path(out_dir) if out_dir is not None else dirs[0]
    episodes = pd.concat([load_episodes(d) for d in dirs], ignore_index=True)
    table = verdict_table(episodes, against)
    out.mkdir(parents=True, exist_ok=True)
    command = " ".join(d.as_posix() for d in dirs)
    if out_dir is not None:
        command += f" --out {out.as_posix()}"
    lines = [
        f"# Verdict: {', '.join(d.name for d in dirs)}",
        "",
        f"`trustcbf-highway verdict {command} --against {against}`; rows also in `verdict.csv`.",
        "",
        *verdict_markdown(table, episodes),
    ]
    csv_path = atomic_write(out / "verdict.csv", lambda tmp: table.to_csv(tmp, index=False))
    md_path = write_text(out / "verdict.md", "\n".join(lines).rstrip() + "\n")
    return table, md_path, csv_path
