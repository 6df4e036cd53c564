"""Outcome figures: success and collision rates by controller and mix, and the min-h distribution."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.figure import Figure

from trustcbf_highway.analysis.plots.figures import (
    _finish,
    _frame,
    _guarded,
    _new_figure,
    _NoData,
    _ok_rows,
    _rate_ci,
    _short,
)

_RATE_METRICS = (("success", "success rate"), ("collided", "collision rate"))


def _draw_outcome_rates(episodes: pd.DataFrame | None) -> Figure:
    if episodes is None or not len(episodes):
        raise _NoData("no episodes")
    rows = _ok_rows(episodes)
    metrics = [(m, t) for m, t in _RATE_METRICS if m in rows.columns and rows[m].notna().any()]
    if not len(rows) or not metrics:
        raise _NoData("no episode ran to completion with success/collision outcomes")
    scenarios = list(dict.fromkeys(rows["scenario"]))
    controllers = list(dict.fromkeys(rows["controller"]))
    mixes = list(dict.fromkeys(rows["mix"]))
    width = max(4.5, 0.55 * len(controllers) * max(1, len(mixes)) + 1.5)
    fig = _new_figure(max(7.0, width * len(scenarios)), 3.2 * len(metrics))
    axes = np.atleast_2d(fig.subplots(len(metrics), len(scenarios), squeeze=False))
    bar_w = 0.8 / len(mixes)
    x = np.arange(len(controllers))
    for col, scenario in enumerate(scenarios):
        sub = rows[rows["scenario"] == scenario]
        for row, (metric, title) in enumerate(metrics):
            ax = axes[row, col]
            for k, mix in enumerate(mixes):
                means, lows, highs = [], [], []
                for controller in controllers:
                    cell = sub[(sub["controller"] == controller) & (sub["mix"] == mix)]
                    vals = cell[metric].to_numpy(dtype=float, na_value=np.nan)
                    m, lo, hi = _rate_ci(vals)
                    means.append(m)
                    lows.append(m - lo)
                    highs.append(hi - m)
                ax.bar(
                    x + (k - (len(mixes) - 1) / 2) * bar_w,
                    np.nan_to_num(means, nan=0.0),
                    bar_w,
                    yerr=np.nan_to_num([lows, highs], nan=0.0),
                    capsize=2,
                    label=str(mix),
                )
            ax.set_xticks(x, [str(c) for c in controllers], rotation=30, ha="right")
            ax.set_ylim(0.0, 1.05)
            if metric == "collided" and not sub[metric].fillna(False).astype(bool).any():
                ax.text(0.5, 0.5, "no collisions in this grid", transform=ax.transAxes,
                        ha="center", va="center", fontsize=10, color="0.3")  # fmt: skip
            ax.set_title(f"{_short(scenario)}: {title}")
            ax.set_xlabel("controller")
            ax.set_ylabel(f"{title} [fraction of episodes]")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, title="traffic mix", loc="outside right upper", fontsize=8)
    fig.suptitle("Outcome rates by controller and traffic mix\n(rate, 95 % Wilson interval)",
                 fontsize=11)  # fmt: skip
    return fig


def plot_outcome_rates(
    episodes: Any, *, path: str | os.PathLike[str] | None = None
) -> Figure | None:
    """Success and collision rate by controller (groups) and traffic mix (bars).

    Parameters
    ----------
    episodes : DataFrame or BenchmarkResult
        :attr:`BenchmarkResult.episodes` (failed episodes are left out).
    path
        Save the figure there (PNG).

    Returns
    -------
    Figure or None
        Rows of panels: success rate, collision rate; one column per scenario. Error bars are
        95 % Wilson intervals. ``None`` when no episode has outcomes.
    """
    fig = _guarded(_draw_outcome_rates, _frame(episodes, "episodes"))
    return None if fig is None else _finish(fig, path)


def _draw_min_h(episodes: pd.DataFrame | None) -> Figure:
    if episodes is None or not len(episodes) or "min_h" not in episodes.columns:
        raise _NoData("no episodes with a min_h metric")
    rows = _ok_rows(episodes)
    rows = rows[np.isfinite(rows["min_h"].to_numpy(dtype=float, na_value=np.nan))]
    if not len(rows):
        raise _NoData("min_h is NaN in every episode (no neighbours were ever in range)")
    scenarios = list(dict.fromkeys(rows["scenario"]))
    controllers = list(dict.fromkeys(episodes["controller"]))
    fig = _new_figure(max(7.0, max(4.5, 0.9 * len(controllers) + 1.5) * len(scenarios)), 4.0)
    axes = fig.subplots(1, len(scenarios), squeeze=False)[0]
    rng = np.random.default_rng(0)  # jitter only; fixed so the figure is reproducible
    for ax, scenario in zip(axes, scenarios):
        sub = rows[rows["scenario"] == scenario]
        data = [sub.loc[sub["controller"] == c, "min_h"].to_numpy(dtype=float) for c in controllers]
        positions = [i for i, d in enumerate(data) if d.size]
        ax.boxplot(
            [data[i] for i in positions],
            positions=positions,
            widths=0.6,
            showfliers=False,
            medianprops={"color": "k"},
        )
        for i in positions:
            ax.scatter(
                i + rng.uniform(-0.15, 0.15, data[i].size),
                data[i],
                s=10,
                alpha=0.6,
                color=f"C{i % 10}",
                label=str(controllers[i]),
            )
        ax.axhline(0.0, color="tab:red", lw=0.8, ls="--", label="h = 0 (constraint boundary)")
        ax.set_xticks(
            range(len(controllers)), [str(c) for c in controllers], rotation=30, ha="right"
        )
        ax.set_xlim(-0.6, len(controllers) - 0.4)
        ax.set_title(f"{_short(scenario)}: smallest barrier value per episode")
        ax.set_xlabel("controller")
        ax.set_ylabel("min h [barrier units]")
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles[-1:], labels[-1:], loc="outside lower center", fontsize=7)
    fig.suptitle(
        "Distribution of min h by controller\n(box: quartiles and median; dots: episodes)",
        fontsize=11,
    )
    return fig


def plot_min_h(episodes: Any, *, path: str | os.PathLike[str] | None = None) -> Figure | None:
    """Box plot (and jittered points) of each episode's ``min_h`` by controller, per scenario.

    ``h < 0`` means a barrier was violated. Failed episodes and NaN values are left out;
    ``None`` when no episode has a finite ``min_h``.
    """
    fig = _guarded(_draw_min_h, _frame(episodes, "episodes"))
    return None if fig is None else _finish(fig, path)
