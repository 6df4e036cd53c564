"""Paired comparison of controllers on the same seeds: is controller A at least as good as B?

Every controller of a grid drives the *same* traffic (same scenario, mix and seed), so the fair
test of "trust-tuned α is at least as good as the best fixed α" is a **paired** one: per seed, the
difference of the two episodes' metric, then its mean with a bootstrap 95 % interval over seeds.
Pairing removes the traffic's variance, which dominates the unpaired intervals of the results
tables (±0.15 on a success rate from 40 seeds).

:func:`paired_comparison` returns one row per (scenario, mix, controller, metric) with

* ``n_pairs``: seeds where both episodes ran and the metric is defined for both
  (``time_to_goal_s`` is only defined when both reached the goal);
* ``mean``, ``mean_baseline``: the metric's means over those pairs;
* ``diff`` = mean(controller − baseline) and ``ci_low``/``ci_high``: percentile bootstrap 95 %
  interval of ``diff`` (``n_boot`` resamples of the pairs, fixed ``seed``);
* ``wins``/``losses``: pairs where the controller is better/worse (for booleans: the one event
  happened to one of the two only; better means higher success, lower collision or time);
* ``better``: ``"higher"`` or ``"lower"``, the direction in which the metric improves.

The baseline is a controller name, or ``"best-fixed"`` (per scenario and mix, the ``fixed:<α>``
controller with the highest success rate, fewer ego-at-fault collisions breaking ties) or
``"safest-fixed"`` (the fewest ego-at-fault collisions, higher success breaking ties) — the two
references of the "Trust that tells intent" targets.
"""

from __future__ import annotations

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


def resolve_baseline(episodes: pd.DataFrame, baseline: str) -> str | None:
    """The controller ``baseline`` names among ``episodes`` (one scenario and mix), or None when
    a named baseline finds no ``fixed:<α>`` controller."""
    if baseline not in BASELINES:
        return baseline
    if "at_fault_collision" not in episodes.columns:
        episodes = with_derived_metrics(episodes)
    fixed = sorted(c for c in episodes["controller"].unique() if str(c).startswith("fixed:"))
    if not fixed:
        return None
    scores = []
    for c in fixed:
        g = episodes[episodes["controller"] == c]
        success, fault = _rate(g, "success"), _rate(g, "at_fault_collision")
        success = -np.inf if np.isnan(success) else success
        fault = np.inf if np.isnan(fault) else fault
        key = (-success, fault) if baseline == "best-fixed" else (fault, -success)
        scores.append((key, c))
    return min(scores)[1]


def _bootstrap_ci(d: np.ndarray, n_boot: int, rng: np.random.Generator) -> tuple[float, float]:
    if d.size < 2:
        return float("nan"), float("nan")
    idx = rng.integers(0, d.size, size=(n_boot, d.size))
    means = d[idx].mean(axis=1)
    lo, hi = np.percentile(means, [2.5, 97.5])
    return float(lo), float(hi)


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
        :attr:`BenchmarkResult.episodes` (``at_fault_collision`` is derived when missing).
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
    rng = np.random.default_rng(seed)
    rows = []
    for (scenario, mix), group in frame.groupby(list(_KEYS), sort=False):
        base = resolve_baseline(group, baseline)
        if base is None or base not in set(group["controller"]):
            continue
        ref = group[group["controller"] == base].set_index(["seed", "ego"])
        for ctrl in controllers or sorted(set(group["controller"]) - {base}):
            if ctrl == base:
                continue
            cur = group[group["controller"] == ctrl].set_index(["seed", "ego"])
            joined = cur.join(ref, how="inner", lsuffix="", rsuffix="__base")
            for m in metrics:
                a = pd.to_numeric(joined[m], errors="coerce").astype(float).to_numpy()
                b = pd.to_numeric(joined[m + "__base"], errors="coerce").astype(float).to_numpy()
                ok = np.isfinite(a) & np.isfinite(b)
                a, b = a[ok], b[ok]
                d = a - b
                sign = 1.0 if BETTER[m] == "higher" else -1.0
                lo, hi = _bootstrap_ci(d, int(n_boot), rng)
                rows.append(
                    {
                        "scenario": scenario, "mix": mix, "controller": ctrl, "baseline": base,
                        "metric": m, "better": BETTER[m], "n_pairs": int(d.size),
                        "mean": float(a.mean()) if d.size else np.nan,
                        "mean_baseline": float(b.mean()) if d.size else np.nan,
                        "diff": float(d.mean()) if d.size else np.nan,
                        "ci_low": lo, "ci_high": hi,
                        "wins": int((sign * d > 0).sum()), "losses": int((sign * d < 0).sum()),
                    }
                )  # fmt: skip
    columns = [
        "scenario", "mix", "controller", "baseline", "metric", "better", "n_pairs", "mean",
        "mean_baseline", "diff", "ci_low", "ci_high", "wins", "losses",
    ]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)
