"""Trust and α over time since a neighbour was first seen, per ground-truth label."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from trustcbf_highway.analysis.plots.figures import (
    LABEL_COLORS,
    MIN_INTERACTIONS_PER_BIN,
    TRUST_TIME_BIN_S,
    _finish,
    _frame,
    _guarded,
    _is_trust,
    _new_figure,
    _NoData,
    _short,
)


def _trust_frame(pairs: pd.DataFrame | None, episodes: pd.DataFrame | None) -> pd.DataFrame:
    if pairs is None or not len(pairs):
        raise _NoData("no per-step pair records (run with record_steps=True)")
    frame = pairs
    if episodes is not None and len(episodes):
        trust_eps = episodes.loc[
            episodes["controller"].map(_is_trust).astype(bool),
            ["episode", "scenario", "controller"],
        ].drop_duplicates("episode")
        frame = frame.merge(trust_eps, on="episode", how="inner")
    else:
        if "scenario" not in frame.columns:
            frame = frame.assign(scenario="all scenarios")
        if "controller" not in frame.columns:
            frame = frame.assign(controller="")
    frame = frame[np.isfinite(frame["rho"].to_numpy(dtype=float, na_value=np.nan))]
    frame = frame[frame["label"].isin(tuple(LABEL_COLORS))]
    if not len(frame):
        raise _NoData("no finite trust ρ in the pair records (no trust-tuned controller episodes)")
    first = frame.groupby(["episode", "ego", "neighbour"])["t_s"].transform("min")
    return frame.assign(
        since_s=np.floor((frame["t_s"] - first) / TRUST_TIME_BIN_S + 1e-9) * TRUST_TIME_BIN_S
    )


#: The range each trust-plot quantity can take: its CI band is clipped to it (ρ ∈ [-1, 1], α ≥ 0).
_BAND_RANGE = {"rho": (-1.0, 1.0), "alpha": (0.0, np.inf)}


def _draw_trust_over_time(pairs: pd.DataFrame | None, episodes: pd.DataFrame | None) -> Figure:
    frame = _trust_frame(pairs, episodes)
    scenarios = list(dict.fromkeys(frame["scenario"]))
    controllers = list(dict.fromkeys(frame["controller"]))
    styles = dict(zip(controllers, ("-", "--", ":", "-.") * len(controllers)))
    fig = _new_figure(max(7.0, 5.5 * len(scenarios)), 6.5)
    axes = fig.subplots(2, len(scenarios), squeeze=False, sharex="col")
    for col, scenario in enumerate(scenarios):
        sub = frame[frame["scenario"] == scenario]
        for row, (column, name) in enumerate(
            (("rho", "trust ρ [-]"), ("alpha", "CBF rate α [1/s]"))
        ):
            ax = axes[row, col]
            for controller, (label, color) in (
                (c, item) for c in controllers for item in LABEL_COLORS.items()
            ):
                lab = sub[(sub["label"] == label) & (sub["controller"] == controller)]
                lab = lab[np.isfinite(lab[column].to_numpy(dtype=float, na_value=np.nan))]
                if not len(lab):
                    continue
                per_pair = lab.groupby(["episode", "ego", "neighbour", "since_s"])[column].mean()
                stats = per_pair.groupby(level="since_s").agg(["mean", "std", "count"])
                n_inter = int(lab.groupby(["episode", "ego", "neighbour"]).ngroups)
                stats = stats[stats["count"] >= min(MIN_INTERACTIONS_PER_BIN, n_inter)]
                t = stats.index.to_numpy(dtype=float) + TRUST_TIME_BIN_S / 2
                mean = stats["mean"].to_numpy(dtype=float)
                half = 1.96 * stats["std"].fillna(0.0).to_numpy(dtype=float)
                half = half / np.sqrt(stats["count"].to_numpy(dtype=float))
                name_c = f"{controller}: " if len(controllers) > 1 else ""
                ax.plot(
                    t,
                    mean,
                    color=color,
                    ls=styles[controller],
                    label=f"{name_c}{label} (n={n_inter})",
                )
                lo_band, hi_band = _BAND_RANGE[column]
                ax.fill_between(t, np.clip(mean - half, lo_band, hi_band),
                                np.clip(mean + half, lo_band, hi_band), color=color, alpha=0.15,
                                lw=0)  # fmt: skip
            if column == "rho":
                ax.axhline(0.0, color="k", lw=0.7, ls="--")
            ax.set_title(f"{_short(scenario)}: mean {name.split(' [')[0]}")
            ax.set_xlabel("time since first seen [s]")
            ax.set_ylabel(name)
            if column == "rho":
                ax.set_ylim(-1.05, 1.05)
            if ax.get_legend_handles_labels()[0]:
                ax.legend(title="ground truth", fontsize=7, title_fontsize=7,
                          loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)  # fmt: skip
    fig.suptitle(
        "Trust ρ and CBF rate α per ground-truth label\n"
        "(trust-tuned egos; mean ± 95 % CI over interactions; line style = controller)",
        fontsize=11,
    )
    return fig


def plot_trust_over_time(
    pairs: Any,
    episodes: pd.DataFrame | None = None,
    *,
    path: str | os.PathLike[str] | None = None,
) -> Figure | None:
    """Mean ρ and α against the time since the ego first saw the neighbour, per true label.

    Parameters
    ----------
    pairs : DataFrame or BenchmarkResult
        :attr:`BenchmarkResult.pairs` (columns of ``metrics.PAIR_STEP_DTYPES``). Given a result,
        its episodes frame is used too.
    episodes : DataFrame, optional
        When given, only episodes of trust-tuned controllers (``"trust"``, ``"trust-road"``) are
        drawn, one column per scenario, one line style per controller.
    path
        Save the figure there (PNG).

    Returns
    -------
    Figure or None
        Top row ρ, bottom row α; time binned by 0.5 s; a line per label with a 95 % CI band over
        interactions (each interaction = one episode–ego–neighbour pair, counted once per bin);
        bins backed by fewer than 3 interactions are left out. ``None`` without finite ρ.
    """
    if episodes is None and not isinstance(pairs, pd.DataFrame) and pairs is not None:
        episodes = _frame(pairs, "episodes")
    fig = _guarded(_draw_trust_over_time, _frame(pairs, "pairs"), episodes)
    return None if fig is None else _finish(fig, path)
