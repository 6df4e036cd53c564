"""Paired comparison of controllers on the same seeds: is controller A at least as good as B?

Every controller of a grid drives the *same* traffic (same scenario, mix and seed), so the fair
test of "trust-tuned α is at least as good as the best fixed α" is a **paired** one: per seed, the
difference of the two episodes' metric, then its mean with a bootstrap 95 % interval over seeds.
Pairing removes the traffic's variance, which dominates the unpaired intervals of the results
tables (±0.15 on a success rate from 40 seeds).

:func:`paired_comparison` returns one row per (scenario, mix, controller, metric) with

* ``n_pairs``: (seed, ego) pairs where both episodes ran and the metric is defined for both
  (``time_to_goal_s`` is only defined when both reached the goal), over ``n_seeds`` seeds;
* ``mean``, ``mean_baseline``: the metric's means over those pairs;
* ``diff`` = mean(controller − baseline) and ``ci_low``/``ci_high``: percentile bootstrap 95 %
  interval of ``diff``, resampling whole **seeds** (the egos of one seed share its traffic, so
  they are not independent), ``n_boot`` resamples from a generator seeded by ``seed`` and the
  row's names (an interval does not depend on which other rows were computed);
* ``wins``/``losses``: pairs where the controller is better/worse (for booleans: the one event
  happened to one of the two only; better means higher success, lower collision or time);
* ``better``: ``"higher"`` or ``"lower"``, the direction in which the metric improves.

The baseline is a controller name, or ``"best-fixed"`` (per scenario and mix, the ``fixed:<α>``
controller with the highest success rate; fewer ego-at-fault collisions, then the smaller α,
break ties) or ``"safest-fixed"`` (the fewest ego-at-fault collisions; higher success, then the
smaller α, break ties) — the two references of the "Trust that tells intent" targets. A named
baseline is picked on the same seeds it is compared on, which favours it (the best of several
fixed α on these seeds is partly the luckiest): a controller that matches it is doing at least as
well as any fixed α chosen in hindsight.
"""

from __future__ import annotations

import zlib
from collections.abc import Sequence

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.metrics import with_derived_metrics
from trustcbf_highway.errors import BenchmarkError

__all__ = ["BETTER", "BASELINES", "paired_comparison", "resolve_baseline"]

#: Direction in which each comparable metric improves.
BETTER: dict[str, str] = {
    "success": "higher",
    "collided": "lower",
    "at_fault_collision": "lower",
    "time_to_goal_s": "lower",
    "stuck": "lower",
    "min_h": "higher",
    "min_ttc_s": "higher",
    "min_gap_m": "higher",
    "mean_speed_mps": "higher",
    "intervention_mean": "lower",
    "mean_abs_jerk_mps3": "lower",
}
#: Named baselines (besides any controller name).
BASELINES = ("best-fixed", "safest-fixed")
DEFAULT_METRICS = ("success", "at_fault_collision", "time_to_goal_s")
_KEYS = ("scenario", "mix")


def _rate(frame: pd.DataFrame, column: str) -> float:
    if column not in frame.columns:
        return float("nan")
    return float(pd.to_numeric(frame[column], errors="coerce").astype(float).mean())


def _alpha(controller: str) -> float:
    try:
        return float(str(controller).split(":", 1)[1])
    except (IndexError, ValueError):
        return np.inf


def resolve_baseline(episodes: pd.DataFrame, baseline: str) -> str | None:
    """The controller ``baseline`` names among ``episodes`` (one scenario and mix), or None when
    a named baseline finds no ``fixed:<α>`` controller."""
    if baseline not in BASELINES:
        return baseline
    return _resolve_derived(with_derived_metrics(episodes), baseline)


def _resolve_derived(episodes: pd.DataFrame, baseline: str) -> str | None:
    """:func:`resolve_baseline` on a frame that already has the derived metrics."""
    if baseline not in BASELINES:
        return baseline
    fixed = [c for c in episodes["controller"].unique() if str(c).startswith("fixed:")]
    if not fixed:
        return None
    scores = []
    for c in fixed:
        g = episodes[episodes["controller"] == c]
        success, fault = _rate(g, "success"), _rate(g, "at_fault_collision")
        success = -np.inf if np.isnan(success) else success
        fault = np.inf if np.isnan(fault) else fault
        key = (-success, fault) if baseline == "best-fixed" else (fault, -success)
        scores.append((*key, _alpha(c), str(c), c))
    return min(scores)[-1]


def _row_rng(seed: int, *names: object) -> np.random.Generator:
    tag = zlib.crc32("\x1f".join(map(str, names)).encode("utf-8"))
    return np.random.default_rng([int(seed), tag])


def _cluster_bootstrap_ci(
    d: np.ndarray, clusters: np.ndarray, n_boot: int, rng: np.random.Generator
) -> tuple[float, float]:
    """Percentile 95 % interval of mean(d), resampling whole clusters (seeds)."""
    keys, inverse = np.unique(clusters, return_inverse=True)
    if keys.size < 2:
        return float("nan"), float("nan")
    sums = np.bincount(inverse, weights=d, minlength=keys.size)
    counts = np.bincount(inverse, minlength=keys.size).astype(float)
    idx = rng.integers(0, keys.size, size=(n_boot, keys.size))
    means = sums[idx].sum(axis=1) / counts[idx].sum(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


def _unique_index(frame: pd.DataFrame, controller: str, scenario: str, mix: str) -> None:
    dup = frame.index[frame.index.duplicated()].unique()
    if len(dup):
        raise BenchmarkError(
            f"{controller!r} has several episodes for (seed, ego) {list(dup[:5])} in "
            f"{scenario} / {mix}: compare one run at a time"
        )


def paired_comparison(
    episodes: pd.DataFrame,
    baseline: str = "best-fixed",
    *,
    metrics: Sequence[str] = DEFAULT_METRICS,
    controllers: Sequence[str] | None = None,
    n_boot: int = 2000,
    seed: int = 0,
) -> pd.DataFrame:
    """Paired differences of ``metrics`` between each controller and ``baseline`` (module
    docstring), per scenario and mix.

    Parameters
    ----------
    episodes
        :attr:`BenchmarkResult.episodes`; ``at_fault_collision`` is (re)derived from
        ``collided`` and ``ego_at_fault`` by :func:`~trustcbf_highway.analysis.metrics.with_derived_metrics`.
    baseline
        A controller of ``episodes`` or one of :data:`BASELINES`.
    metrics
        Columns of ``episodes`` listed in :data:`BETTER`.
    controllers
        The controllers to compare (default: all but the baseline).
    n_boot, seed
        Bootstrap resamples and the seed of their generator.
    """
    need = {"scenario", "mix", "controller", "seed", "ego"}
    missing = sorted(need - set(episodes.columns))
    if missing:
        raise BenchmarkError(f"paired_comparison needs episode columns {missing}")
    frame = with_derived_metrics(episodes)
    if "error" in frame.columns:
        frame = frame[frame["error"].isna()]
    for m in metrics:
        if m not in BETTER:
            raise BenchmarkError(f"metric {m!r} cannot be compared; choose from {sorted(BETTER)}")
        if m not in frame.columns:
            raise BenchmarkError(f"metric {m!r} is not a column of the episodes table")
    known = set(frame["controller"].unique())
    if baseline not in BASELINES and baseline not in known:
        raise BenchmarkError(
            f"baseline {baseline!r} is neither a controller of this run ({sorted(known)}) "
            f"nor one of {list(BASELINES)}"
        )
    if controllers is not None:
        unknown = sorted(set(controllers) - known)
        if unknown:
            raise BenchmarkError(f"controllers {unknown} are not in this run ({sorted(known)})")
    if int(n_boot) < 1:
        raise BenchmarkError(f"n_boot must be >= 1, got {n_boot}")
    rows = []
    for (scenario, mix), group in frame.groupby(list(_KEYS), sort=False):
        base = _resolve_derived(group, baseline)
        if base is None or base not in set(group["controller"]):
            continue
        ref = group[group["controller"] == base].set_index(["seed", "ego"])
        _unique_index(ref, base, scenario, mix)
        for ctrl in controllers or sorted(set(group["controller"]) - {base}):
            if ctrl == base:
                continue
            cur = group[group["controller"] == ctrl].set_index(["seed", "ego"])
            _unique_index(cur, ctrl, scenario, mix)
            joined = cur.join(ref, how="inner", lsuffix="", rsuffix="__base")
            for m in metrics:
                a = pd.to_numeric(joined[m], errors="coerce").astype(float).to_numpy()
                b = pd.to_numeric(joined[m + "__base"], errors="coerce").astype(float).to_numpy()
                ok = np.isfinite(a) & np.isfinite(b)
                a, b = a[ok], b[ok]
                seeds = joined.index.get_level_values("seed").to_numpy()[ok]
                d = a - b
                sign = 1.0 if BETTER[m] == "higher" else -1.0
                rng = _row_rng(seed, scenario, mix, ctrl, base, m)
                lo, hi = _cluster_bootstrap_ci(d, seeds, int(n_boot), rng)
                rows.append(
                    {
                        "scenario": scenario, "mix": mix, "controller": ctrl, "baseline": base,
                        "metric": m, "better": BETTER[m], "n_pairs": int(d.size),
                        "n_seeds": int(np.unique(seeds).size),
                        "mean": float(a.mean()) if d.size else np.nan,
                        "mean_baseline": float(b.mean()) if d.size else np.nan,
                        "diff": float(d.mean()) if d.size else np.nan,
                        "ci_low": lo, "ci_high": hi,
                        "wins": int((sign * d > 0).sum()), "losses": int((sign * d < 0).sum()),
                    }
                )  # fmt: skip
    columns = [
        "scenario", "mix", "controller", "baseline", "metric", "better", "n_pairs", "n_seeds", "mean",
        "mean_baseline", "diff", "ci_low", "ci_high", "wins", "losses",
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)
