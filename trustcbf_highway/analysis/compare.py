"""Paired comparison of controllers on the same seeds, and the fixed-α baselines.

Every controller of a grid drives the *same* traffic (same scenario, mix and seed), so the fair
test of "controller A is at least as good as the best fixed α" is a **paired** one: per
(seed, ego), the two episodes' outcomes side by side. Pairing removes the traffic's variance, which
dominates the unpaired intervals of the results tables (±0.15 on a success rate from 40 seeds).

Intervals (:mod:`~trustcbf_highway.analysis.stats`, one implementation for the report, the
``verdict`` command and the baseline choice):

* **binary metrics** (:data:`BINARY_METRICS`: success, collision, ego-at-fault collision, stuck):
  Newcombe's hybrid score interval of the paired difference of proportions, valid at zero or one
  event. Each (seed, ego) pair counts as one independent pair; with several egos per seed (they
  share the seed's traffic) the interval is somewhat too narrow — ``n_seeds`` and ``n_pairs`` are
  both reported;
* **continuous metrics** (time to goal, min h, …): the Student-t interval of the mean of per-seed
  differences (the egos of a seed averaged first), over the pairs where the metric is finite for
  both — ``time_to_goal_s`` only where both reached the goal, which conditions on success;
* **pooled over mixes**: the mean of the per-mix differences, equal weight per mix (a user does
  not know the mix in advance), with the MOVER combination of the per-mix intervals (binary) or
  the Welch–Satterthwaite t interval (continuous). With one mix, pooled = that mix.

Baselines (one fixed α per road, chosen across mixes; per scenario):

* ``safest-fixed`` — the ``fixed:<α>`` controller (kind ``fixed`` by
  :func:`~trustcbf_highway.analysis.runner.parse_controller`) with the lowest pooled ego-at-fault
  collision rate; ties: higher pooled success, then the smaller α;
* ``best-fixed`` — among the fixed α whose ego-at-fault rate is *non-inferior* to the safest one's,
  the one with the highest pooled success (ties: lower pooled ego-at-fault rate, then the smaller
  α). Non-inferior = the same rule as the verdict's ego-at-fault target: the upper end of the
  pooled 95 % interval of Δ rate (α − safest) is ≤ :data:`AT_FAULT_MARGIN`; the safest α is a
  candidate by definition;
* ``fixed:<α>`` — that fixed α (matched as a number: ``fixed:5`` finds ``fixed:5.0``);
* any other controller name of the run.

A baseline chosen on the seeds it is then compared on is favoured (the best of several fixed α on
these seeds is partly the luckiest): a controller that matches it does at least as well as any
fixed α chosen in hindsight.

:func:`paired_comparison` returns one row per (scenario, mix, controller, metric) — ``mix`` is
:data:`POOLED` for the pool over mixes when ``pooled=True`` — with ``n_pairs`` (pairs where both
ran and the metric is defined for both), ``n_seeds``, ``mean`` and ``mean_baseline`` (means over
those pairs), ``diff`` (controller − baseline), ``ci_low``/``ci_high`` (95 %), ``wins``/``losses``
(pairs where the controller is better/worse) and ``better`` (``"higher"``/``"lower"``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.metrics import with_derived_metrics
from trustcbf_highway.analysis.stats import (
    Interval,
    PairedCounts,
    combine_intervals,
    combine_mean_intervals,
    newcombe_paired_interval,
    paired_mean_interval,
)
from trustcbf_highway.errors import BenchmarkError, ConfigError

__all__ = [
    "AT_FAULT_MARGIN",
    "BASELINES",
    "BETTER",
    "BINARY_METRICS",
    "POOLED",
    "PairedDifference",
    "best_fixed",
    "fixed_alpha",
    "fixed_controllers",
    "fixed_table",
    "paired_comparison",
    "paired_difference",
    "pooled_difference",
    "pooled_rate",
    "prepare_episodes",
    "resolve_baseline",
    "safest_fixed",
]

#: Direction in which each comparable metric improves.
BETTER: dict[str, str] = {
    "success": "higher",
    "collided": "lower",
    "at_fault_collision": "lower",
    "time_to_goal_s": "lower",
    "stuck": "lower",
    "min_h": "higher",
    "min_h0": "higher",
    "min_ttc_s": "higher",
    "min_gap_m": "higher",
    "mean_speed_mps": "higher",
    "intervention_mean": "lower",
    "mean_abs_jerk_mps3": "lower",
}
#: Metrics compared as paired proportions (Newcombe); the others as paired means (t).
BINARY_METRICS = frozenset({"success", "collided", "at_fault_collision", "stuck"})
#: Named baselines (besides ``fixed:<α>`` and any controller name).
BASELINES = ("best-fixed", "safest-fixed")
#: Non-inferiority margin of an ego-at-fault collision rate [fraction of episodes]: the upper end
#: of the 95 % interval of Δ rate must not exceed it (the verdict's target and the best-fixed rule).
AT_FAULT_MARGIN = 0.005
#: ``mix`` value of the rows pooled over mixes.
POOLED = "(pooled)"
DEFAULT_METRICS = ("success", "at_fault_collision", "time_to_goal_s")
_NEED = ("scenario", "mix", "controller", "seed", "ego")


# -- episodes ------------------------------------------------------------------------------------
def prepare_episodes(episodes: pd.DataFrame) -> pd.DataFrame:
    """The episodes that ran (no ``error``) with the derived metrics; checks the id columns."""
    missing = [c for c in _NEED if c not in episodes.columns]
    if missing:
        raise BenchmarkError(f"a paired comparison needs episode columns {missing}")
    frame = with_derived_metrics(episodes)
    if "error" in frame.columns:
        frame = frame[frame["error"].isna()]
    return frame


def fixed_alpha(controller: object) -> float | None:
    """α [1/s] of a ``fixed:<α>`` controller name, None for any other controller."""
    from trustcbf_highway.analysis.runner import parse_controller

    try:
        choice = parse_controller(str(controller))
    except ConfigError:  # a name this version does not know is simply not a fixed α
        return None
    return float(choice.alpha) if choice.kind == "fixed" and choice.alpha is not None else None


def fixed_controllers(frame: pd.DataFrame) -> dict[str, float]:
    """Controller name → α of the fixed-α controllers in ``frame``, by increasing α."""
    out = {}
    for c in frame["controller"].unique():
        alpha = fixed_alpha(c)
        if alpha is not None:
            out[str(c)] = alpha
    return dict(sorted(out.items(), key=lambda kv: (kv[1], kv[0])))


def _values(frame: pd.DataFrame, metric: str) -> np.ndarray:
    return pd.to_numeric(frame[metric], errors="coerce").astype(float).to_numpy()


def pooled_rate(frame: pd.DataFrame, controller: str, metric: str) -> float:
    """Mean of ``metric`` for ``controller`` per mix, then averaged over mixes (equal weight);
    NaN when no mix has a finite value."""
    sub = frame[frame["controller"] == controller]
    means = []
    for _, g in sub.groupby("mix", sort=False):
        v = _values(g, metric)
        v = v[np.isfinite(v)]
        if v.size:
            means.append(float(v.mean()))
    return float(np.mean(means)) if means else math.nan


# -- one paired difference -----------------------------------------------------------------------
@dataclass(frozen=True)
class PairedDifference:
    """Controller − baseline on one metric in one mix (or pooled over mixes).

    Attributes
    ----------
    metric, mix : str
        What and where (``mix`` = :data:`POOLED` for the pool).
    interval : Interval
        ``estimate`` = mean difference with its 95 % interval (module docstring).
    mean, mean_baseline : float
        The two controllers' means over the pairs (pooled: equal-weight mean over mixes).
    n_pairs, n_seeds, wins, losses : int
        Pairs used, distinct seeds among them, pairs won / lost by the controller.
    counts : tuple of PairedCounts
        The 2 × 2 tables (binary metrics; one per mix), empty for continuous metrics.
    """

    metric: str
    mix: str
    interval: Interval
    mean: float
    mean_baseline: float
    n_pairs: int
    n_seeds: int
    wins: int
    losses: int
    counts: tuple[PairedCounts, ...] = ()


def _joined(
    frame: pd.DataFrame, controller: str, baseline: str, metric: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(controller values, baseline values, seeds) over the (seed, ego) pairs of one mix where
    both are finite."""
    cur = frame[frame["controller"] == controller].set_index(["seed", "ego"])
    ref = frame[frame["controller"] == baseline].set_index(["seed", "ego"])
    for name, part in ((controller, cur), (baseline, ref)):
        dup = part.index[part.index.duplicated()].unique()
        if len(dup):
            raise BenchmarkError(
                f"{name!r} has several episodes for (seed, ego) {list(dup[:5])} in "
                f"{frame['scenario'].iloc[0]} / {frame['mix'].iloc[0]}: compare one run at a time"
            )
    joined = cur[[metric]].join(ref[[metric]], how="inner", rsuffix="__base")
    a, b = _values(joined, metric), _values(joined, metric + "__base")
    ok = np.isfinite(a) & np.isfinite(b)
    seeds = joined.index.get_level_values("seed").to_numpy()[ok]
    return a[ok], b[ok], seeds


def paired_difference(
    frame: pd.DataFrame, controller: str, baseline: str, metric: str
) -> PairedDifference:
    """Paired difference of ``metric`` (controller − baseline) in one scenario and mix.

    ``frame`` holds the episodes of that scenario and mix (:func:`prepare_episodes` applied)."""
    if metric not in BETTER:
        raise BenchmarkError(f"metric {metric!r} cannot be compared; choose from {sorted(BETTER)}")
    mix = str(frame["mix"].iloc[0]) if len(frame) else ""
    a, b, seeds = _joined(frame, controller, baseline, metric)
    d = a - b
    sign = 1.0 if BETTER[metric] == "higher" else -1.0
    counts: tuple[PairedCounts, ...] = ()
    interval: Interval
    if metric in BINARY_METRICS:
        table = PairedCounts.from_flags(a > 0.5, b > 0.5)
        counts = (table,)
        interval = newcombe_paired_interval(table)
    else:
        per_seed = pd.Series(d).groupby(seeds).mean().to_numpy() if d.size else d
        interval = paired_mean_interval(per_seed)
    return PairedDifference(
        metric=metric, mix=mix, interval=interval,
        mean=float(a.mean()) if a.size else math.nan,
        mean_baseline=float(b.mean()) if b.size else math.nan,
        n_pairs=int(d.size), n_seeds=int(np.unique(seeds).size),
        wins=int((sign * d > 0).sum()), losses=int((sign * d < 0).sum()), counts=counts,
    )  # fmt: skip


def pooled_difference(parts: Sequence[PairedDifference]) -> PairedDifference:
    """The equal-weight pool over mixes of per-mix :func:`paired_difference` results of one
    metric (module docstring). Mixes without pairs are left out."""
    if not parts:
        raise BenchmarkError("pooled_difference needs at least one per-mix difference")
    metric = parts[0].metric
    used = [p for p in parts if p.n_pairs]
    if not used:
        nan = math.nan
        return PairedDifference(metric, POOLED, Interval(nan, nan, nan, 0), nan, nan, 0, 0, 0, 0)
    interval: Interval
    if metric in BINARY_METRICS:
        interval = combine_intervals([p.interval for p in used])
    else:
        interval = combine_mean_intervals([p.interval for p in used])  # type: ignore[misc]
    return PairedDifference(
        metric=metric, mix=POOLED, interval=interval,
        mean=float(np.mean([p.mean for p in used])),
        mean_baseline=float(np.mean([p.mean_baseline for p in used])),
        n_pairs=sum(p.n_pairs for p in used), n_seeds=max(p.n_seeds for p in used),
        wins=sum(p.wins for p in used), losses=sum(p.losses for p in used),
        counts=tuple(c for p in used for c in p.counts),
    )  # fmt: skip


def _by_mix(frame: pd.DataFrame) -> list[pd.DataFrame]:
    return [g for _, g in frame.groupby("mix", sort=False)]


def _pooled(frame: pd.DataFrame, controller: str, baseline: str, metric: str) -> PairedDifference:
    return pooled_difference(
        [paired_difference(g, controller, baseline, metric) for g in _by_mix(frame)]
    )


# -- baselines -----------------------------------------------------------------------------------
def _score(value: float, worst: float) -> float:
    return worst if math.isnan(value) else value


def fixed_table(frame: pd.DataFrame, margin: float = AT_FAULT_MARGIN) -> pd.DataFrame:
    """The fixed α of one scenario's episodes and how the baselines are chosen among them.

    One row per fixed controller (by increasing α): ``controller``, ``alpha``, ``success`` and
    ``at_fault_collision`` (pooled rates, equal weight per mix), ``at_fault_diff_high`` (upper end
    of the pooled 95 % interval of its ego-at-fault rate minus the safest α's; NaN for the safest
    itself), ``non_inferior`` (≤ ``margin``, or the safest itself), ``safest`` and ``best``
    (bool, module docstring). Empty without fixed α.
    """
    columns = [
        "controller", "alpha", "success", "at_fault_collision", "at_fault_diff_high",
        "non_inferior", "safest", "best",
    ]  # fmt: skip
    fixed = fixed_controllers(frame)
    if not fixed:
        return pd.DataFrame(columns=columns)
    success = {c: _score(pooled_rate(frame, c, "success"), -math.inf) for c in fixed}
    fault = {c: _score(pooled_rate(frame, c, "at_fault_collision"), math.inf) for c in fixed}
    safest = min(fixed, key=lambda c: (fault[c], -success[c], fixed[c]))
    high = {c: math.nan for c in fixed}
    for c in fixed:
        if c != safest:
            high[c] = _pooled(frame, c, safest, "at_fault_collision").interval.high
    ok = {c: c == safest or (math.isfinite(high[c]) and high[c] <= margin) for c in fixed}
    best = min((c for c in fixed if ok[c]), key=lambda c: (-success[c], fault[c], fixed[c]))
    rows = [
        [c, fixed[c], success[c], fault[c], high[c], ok[c], c == safest, c == best] for c in fixed
    ]
    return pd.DataFrame(rows, columns=columns)


def safest_fixed(frame: pd.DataFrame) -> str | None:
    """The safest fixed α of one scenario's episodes (module docstring); None without one."""
    table = fixed_table(frame)
    return str(table.loc[table["safest"], "controller"].iloc[0]) if len(table) else None


def best_fixed(frame: pd.DataFrame, margin: float = AT_FAULT_MARGIN) -> str | None:
    """The best fixed α of one scenario's episodes (module docstring); None without one."""
    table = fixed_table(frame, margin)
    return str(table.loc[table["best"], "controller"].iloc[0]) if len(table) else None


def resolve_baseline(episodes: pd.DataFrame, baseline: str) -> str | None:
    """The controller ``baseline`` names among one scenario's ``episodes`` (all mixes).

    ``"best-fixed"``/``"safest-fixed"`` return None when the scenario has no fixed α;
    ``"fixed:<α>"`` and other names raise :class:`BenchmarkError` when the scenario lacks them.
    """
    frame = prepare_episodes(episodes)
    if baseline == "best-fixed":
        return best_fixed(frame)
    if baseline == "safest-fixed":
        return safest_fixed(frame)
    known = sorted(map(str, frame["controller"].unique()))
    alpha = fixed_alpha(baseline)
    if alpha is not None:
        fixed = fixed_controllers(frame)
        for c, a in fixed.items():
            if math.isclose(a, alpha, rel_tol=1e-9, abs_tol=1e-12):
                return c
        raise BenchmarkError(
            f"baseline {baseline!r}: no fixed:{alpha:g} controller in this run; its fixed "
            f"controllers are {list(fixed) or 'none'}"
        )
    if baseline not in known:
        raise BenchmarkError(
            f"baseline {baseline!r} is neither a controller of this run ({known}) nor one of "
            f"{[*BASELINES, 'fixed:<alpha>']}"
        )
    return baseline


# -- the table -----------------------------------------------------------------------------------
_COLUMNS = [
    "scenario", "mix", "controller", "baseline", "metric", "better", "n_pairs", "n_seeds", "mean",
    "mean_baseline", "diff", "ci_low", "ci_high", "wins", "losses",
]  # fmt: skip


def _row(scenario: str, controller: str, base: str, d: PairedDifference) -> dict[str, object]:
    return {
        "scenario": scenario, "mix": d.mix, "controller": controller, "baseline": base,
        "metric": d.metric, "better": BETTER[d.metric], "n_pairs": d.n_pairs,
        "n_seeds": d.n_seeds, "mean": d.mean, "mean_baseline": d.mean_baseline,
        "diff": d.interval.estimate, "ci_low": d.interval.low, "ci_high": d.interval.high,
        "wins": d.wins, "losses": d.losses,
    }  # fmt: skip


def paired_comparison(
    episodes: pd.DataFrame,
    baseline: str | Mapping[str, str] = "best-fixed",
    *,
    metrics: Sequence[str] = DEFAULT_METRICS,
    controllers: Sequence[str] | None = None,
    pooled: bool = False,
) -> pd.DataFrame:
    """Paired differences of ``metrics`` between each controller and the baseline (module
    docstring), per scenario and mix, and pooled over mixes when ``pooled``.

    Parameters
    ----------
    episodes
        :attr:`BenchmarkResult.episodes`; ``at_fault_collision`` is (re)derived from
        ``collided`` and ``ego_at_fault`` by :func:`~trustcbf_highway.analysis.metrics.with_derived_metrics`;
        failed episodes are left out.
    baseline
        ``"best-fixed"``, ``"safest-fixed"``, ``"fixed:<α>"`` or a controller name (resolved per
        scenario by :func:`resolve_baseline`), or a mapping scenario → controller name.
    metrics
        Columns of ``episodes`` listed in :data:`BETTER`.
    controllers
        The controllers to compare (default: all but the baseline).
    pooled
        Add the rows pooled over mixes (``mix`` = :data:`POOLED`) after each scenario's mixes.
    """
    frame = prepare_episodes(episodes)
    for m in metrics:
        if m not in BETTER:
            raise BenchmarkError(f"metric {m!r} cannot be compared; choose from {sorted(BETTER)}")
        if m not in frame.columns:
            raise BenchmarkError(f"metric {m!r} is not a column of the episodes table")
    known = set(frame["controller"].unique())
    if controllers is not None:
        unknown = sorted(set(controllers) - known)
        if unknown:
            raise BenchmarkError(f"controllers {unknown} are not in this run ({sorted(known)})")
    if isinstance(baseline, str) and baseline not in BASELINES and fixed_alpha(baseline) is None:
        if baseline not in known:
            raise BenchmarkError(
                f"baseline {baseline!r} is neither a controller of this run ({sorted(known)}) "
                f"nor one of {[*BASELINES, 'fixed:<alpha>']}"
            )
    rows = []
    for scenario, group in frame.groupby("scenario", sort=False):
        if isinstance(baseline, Mapping):
            base = baseline.get(scenario)
        else:
            try:
                base = resolve_baseline(group, baseline)
            except BenchmarkError:
                if isinstance(baseline, str) and fixed_alpha(baseline) is not None:
                    raise
                base = None  # a named controller absent from this scenario
        if base is None or base not in set(group["controller"]):
            continue
        for ctrl in controllers or sorted(set(group["controller"]) - {base}):
            if ctrl == base or ctrl not in set(group["controller"]):
                continue
            for m in metrics:
                per_mix = [paired_difference(g, ctrl, base, m) for g in _by_mix(group)]
                rows += [_row(scenario, ctrl, base, d) for d in per_mix]
                if pooled:
                    rows.append(_row(scenario, ctrl, base, pooled_difference(per_mix)))
    return pd.DataFrame(rows, columns=_COLUMNS)
