"""The trust-classification section of the report: per-controller measures and confusion matrices."""

from __future__ import annotations

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.markdown import format_mean_ci, markdown_table, mean_ci_of
from trustcbf_highway.analysis.metrics import (
    DEFAULT_AGGR_THRESHOLD,
    DEFAULT_COOP_THRESHOLD,
    TRAFFIC_LABELS,
    classify_interactions,
    confusion_matrix,
    harm_table,
)
from trustcbf_highway.analysis.runner import BenchmarkResult

__all__ = ["trust_classification", "trust_section"]

_TARGET_SIGN = {"cooperative": 1.0, "aggressive": -1.0}


def trust_classification(result: BenchmarkResult) -> pd.DataFrame | None:
    """:func:`classify_interactions` of ``result.pairs`` with the "flagged before harm" columns of
    :func:`~trustcbf_highway.analysis.metrics.harm_table`, joined with the episode ids
    (``scenario``, ``controller``, ``mix``, ``seed``); only interactions with a prediction
    (finite ρ). ``None`` without per-step records."""
    pairs = result.pairs
    if pairs is None:
        return None
    classified = classify_interactions(pairs)
    steps = result.steps
    if steps is not None:
        harm = harm_table(pairs, steps)
        classified = classified.merge(harm, on=["episode", "ego", "neighbour"], how="left")
    ids = result.episodes[["episode", "scenario", "controller", "mix", "seed"]].drop_duplicates(
        "episode"
    )
    classified = classified.merge(ids, on="episode", how="inner")
    return classified[classified["predicted"].notna()].reset_index(drop=True)


def _proportion(flags: pd.Series) -> str:
    mean, ci, n = mean_ci_of(flags.astype(float))
    return f"{format_mean_ci(mean, ci)} (n={n})" if n else "– (n=0)"


def _sign_correct(inter: pd.DataFrame) -> pd.Series:
    target = inter["label"].map(_TARGET_SIGN).astype(float)
    return pd.Series(np.sign(inter["mean_rho"].astype(float)) == target, index=inter.index)


def _trust_measures(inter: pd.DataFrame) -> list[str]:
    """Cells of one controller's row of the trust summary table."""
    ca = inter[inter["label"].isin(tuple(_TARGET_SIGN)) & np.isfinite(inter["mean_rho"])]
    acted = ca[ca["acted"].astype(bool)]
    indiff = inter[(inter["label"] == "indifferent") & np.isfinite(inter["mean_rho"])]
    ttc_mean, ttc_ci, ttc_n = mean_ci_of(ca["time_to_classify_s"])
    window = inter["correct_within_2s"].dropna()
    decisive = inter["correct_within_2s_of_attack"].dropna()
    harm = (
        inter["flagged_before_harm"].dropna()
        if "flagged_before_harm" in inter.columns
        else pd.Series([], dtype=bool)
    )
    return [
        str(len(inter)),
        _proportion(decisive.astype(bool)),
        _proportion(window.astype(bool)),
        _proportion(harm.astype(bool)),
        _proportion(indiff["mean_rho"].astype(float) < 0),
        _proportion(_sign_correct(acted)),
        _proportion(_sign_correct(ca)),
        f"{format_mean_ci(ttc_mean, ttc_ci)} (n={ttc_n})",
    ]


_TRUST_HEADER = [
    "controller",
    "interactions",
    "3-class correct 2 s after the decisive phase",
    "3-class correct 2 s after onset",
    "aggressive flagged before harm",
    "indifferent false-alarm rate",
    "coop-vs-aggr accuracy (acted)",
    "coop-vs-aggr accuracy (all)",
    "time to classify [s]",
]
_TRUST_EPISODE_METRICS = (
    "trust_accuracy_acted",
    "trust_accuracy",
    "trust_false_alarm_indifferent",
    "time_to_classify_s",
)


def _confusion_lines(inter: pd.DataFrame) -> list[str]:
    counts = confusion_matrix(inter)
    rows = []
    for label in TRAFFIC_LABELS:
        total = int(counts.loc[label].sum())
        cells = [
            f"{int(counts.loc[label, p])}"
            + (f" ({counts.loc[label, p] / total:.0%})" if total else "")
            for p in TRAFFIC_LABELS
        ]
        rows.append([f"**{label}**", *cells, str(total)])
    return markdown_table(["true \\ predicted", *TRAFFIC_LABELS, "total"], rows)


def trust_section(
    result: BenchmarkResult, scenario: str, classified: pd.DataFrame | None
) -> list[str]:
    lines = [f"### Trust classification — {scenario}", ""]
    episodes = result.episodes[
        (result.episodes["scenario"] == scenario) & result.episodes["error"].isna()
    ]
    if classified is None:
        # Without per-step records only the per-episode trust metrics exist.
        present = [m for m in _TRUST_EPISODE_METRICS if m in episodes.columns]
        finite = [
            c
            for c in dict.fromkeys(episodes["controller"])
            if present
            and np.isfinite(
                episodes.loc[episodes["controller"] == c, present].to_numpy(
                    dtype=float, na_value=np.nan
                )
            ).any()
        ]
        if not finite:
            return lines + ["No controller with finite trust ρ in this scenario.", ""]
        rows = []
        for c in finite:
            sub = episodes[episodes["controller"] == c]
            rows.append([c, *(format_mean_ci(*mean_ci_of(sub[m])[:2]) for m in present)])
        lines += markdown_table(["controller", *present], rows)
        lines += [
            "",
            "Per-episode means ± 95 % CI. The confusion matrix needs the per-step records "
            "(`record_steps=True`).",
            "",
        ]
        return lines
    sub = classified[classified["scenario"] == scenario]
    controllers = list(
        dict.fromkeys(c for c in episodes["controller"] if c in set(sub["controller"]))
    )
    if not controllers:
        return lines + ["No controller with finite trust ρ in this scenario.", ""]
    lines += markdown_table(
        _TRUST_HEADER, ([c, *_trust_measures(sub[sub["controller"] == c])] for c in controllers)
    )
    lines += [
        "",
        "Pooled over mixes, seeds and egos; one interaction = one (episode, ego, neighbour). "
        "Decisive phase (the primary figure): ρ 2 s after the first `attacking` step, put "
        "through the ±0.1 thresholds, gives the label; onset: the same from the first acting "
        "step. Flagged before harm: aggressive interactions whose ρ was below −0.1 before the "
        "attack first made the ego brake harder than 2 m/s² or reached its closest approach, "
        "whichever came first. Accuracy: sign of the interaction's mean ρ matches the label (cooperative > 0, "
        "aggressive < 0), over cooperative/aggressive interactions — *acted* = those whose "
        "behaviour acted on its intent. False alarm: indifferent interactions with mean ρ < 0. "
        "Time to classify: until the running mean of ρ has the label's sign for good (correct "
        "interactions only). Proportions ± 95 % CI (1.96·sd/√n).",
        "",
    ]
    for c in controllers:
        inter = sub[sub["controller"] == c]
        lines += [
            f"**{c}** — confusion matrix (mean ρ > {DEFAULT_COOP_THRESHOLD:g} → cooperative, "
            f"< {DEFAULT_AGGR_THRESHOLD:g} → aggressive, else indifferent):",
            "",
            *_confusion_lines(inter),
            "",
        ]
    return lines
