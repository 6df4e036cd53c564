"""Figures of a benchmark run (matplotlib, Agg canvas: no GUI and no pyplot state).

Every function takes the frames of a :class:`~trustcbf_highway.analysis.runner.BenchmarkResult`
(or the result itself), draws a titled :class:`~matplotlib.figure.Figure` with labelled axes (units
in brackets) and a legend, saves it when given ``path`` and returns it. When there is nothing to
draw (empty frames, NaN-only columns, no per-step records) it draws nothing and returns ``None``;
:func:`save_plots` records why, for the report.

=================================  ==========================================================
:func:`plot_outcome_rates`         success and collision rate by controller and mix (bars,
                                   95 % CI), one column of panels per scenario
:func:`plot_trust_over_time`       mean ρ and α vs time since a neighbour was first seen, per
                                   ground-truth label (from the pairs frame)
:func:`plot_min_h`                 distribution of the episode's min h by controller
:func:`plot_example_trajectory`    one episode's ego x–y path coloured by speed
=================================  ==========================================================
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from trustcbf_highway.analysis.stats import wilson_interval
from trustcbf_highway.vehicles.palette import LABEL_COLORS as _FRAME_COLORS
from trustcbf_highway.vehicles.palette import matplotlib_color

__all__ = [
    "LABEL_COLORS",
    "PlotFile",
    "plot_outcome_rates",
    "plot_trust_over_time",
    "plot_min_h",
    "plot_example_trajectory",
    "save_plots",
]

#: Colour of each ground-truth traffic label: the rendered frames' (vehicles/palette.py).
LABEL_COLORS = {label: matplotlib_color(rgb) for label, rgb in _FRAME_COLORS.items()}
TRUST_TIME_BIN_S = 0.5  # [s] bin width of "time since first seen" in plot_trust_over_time
MIN_INTERACTIONS_PER_BIN = 3  # bins backed by fewer interactions are not drawn (noisy tails)
DPI = 110


class _NoData(Exception):
    """Nothing to draw; the message says why (caught inside this module)."""


@dataclass(frozen=True)
class PlotFile:
    """One figure of :func:`save_plots`: saved at ``path``, or skipped for ``reason``."""

    name: str
    title: str
    path: Path | None
    reason: str | None = None


# -- helpers -------------------------------------------------------------------------------------
def _frame(data: Any, attr: str) -> pd.DataFrame | None:
    """The ``attr`` frame of a BenchmarkResult, or ``data`` itself when it is a frame."""
    if data is None or isinstance(data, pd.DataFrame):
        return data
    frame = getattr(data, attr, None)
    if frame is None or isinstance(frame, pd.DataFrame):
        return frame
    raise TypeError(f"expected a DataFrame or a BenchmarkResult, got {type(data).__name__}")


def _ok_rows(episodes: pd.DataFrame) -> pd.DataFrame:
    if "error" in episodes.columns:
        return episodes[episodes["error"].isna()]
    return episodes


def _new_figure(width: float, height: float) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: str | os.PathLike[str]) -> Path:
    """Save ``fig`` as PNG atomically (temporary file in the same folder, then ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        fig.savefig(tmp, dpi=DPI, format="png")
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _finish(fig: Figure, path: str | os.PathLike[str] | None) -> Figure:
    if path is not None:
        save_figure(fig, path)
    return fig


def _guarded(draw: Callable[..., Figure], *args: Any, **kwargs: Any) -> Figure | None:
    try:
        return draw(*args, **kwargs)
    except _NoData:
        return None


def _short(scenario: str) -> str:
    return str(scenario).rsplit("/", 1)[-1]


def _rate_ci(values: np.ndarray) -> tuple[float, float, float]:
    """Rate and its 95 % Wilson interval (inside [0, 1], valid at 0 or n events)."""
    values = values[np.isfinite(values)]
    if not values.size:
        return math.nan, math.nan, math.nan
    iv = wilson_interval(float(values.sum()), float(values.size))
    return float(values.mean()), iv.low, iv.high


def _is_trust(name: Any) -> bool:
    """A trust-tuned controller (``"trust"``, ``"trust-road"``): ρ and α adapt."""
    return str(name).partition(":")[0].startswith("trust")


# -- outcome rates -------------------------------------------------------------------------------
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


# -- trust over time -----------------------------------------------------------------------------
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


# -- min h ---------------------------------------------------------------------------------------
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


# -- example trajectory --------------------------------------------------------------------------
def pick_example_episode(episodes: pd.DataFrame | None, steps: pd.DataFrame | None) -> Any:
    """The episode :func:`save_plots` draws: the first episode (task order) of a trust-tuned
    controller with recorded positions; else the first episode with positions; ``None`` if
    none."""
    if steps is None or not len(steps):
        return None
    finite = steps[np.isfinite(steps["x_m"]) & np.isfinite(steps["y_m"])]
    have = set(finite["episode"])
    if not have:
        return None
    order = list(dict.fromkeys(steps["episode"]))
    if episodes is not None and len(episodes):
        ok = _ok_rows(episodes)
        trust = ok[ok["controller"].map(_is_trust).astype(bool)]
        for frame in (trust, ok):
            candidates = [e for e in dict.fromkeys(frame["episode"]) if e in have]
            if candidates:
                return candidates[0]
    return next(e for e in order if e in have)


def _file_part(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9._-]+", "_", text)


def _draw_example_trajectory(
    steps: pd.DataFrame | None,
    pairs: pd.DataFrame | None,
    episode: Any,
    ego: int | None,
    missing: str | None = None,
) -> Figure:
    if steps is None or not len(steps):
        raise _NoData("no per-step ego records (run with record_steps=True)")
    if episode is None and missing is not None:
        raise _NoData(f"no {_short(missing)} episode has recorded ego positions")
    if episode is None:
        episode = pick_example_episode(None, steps)
        if episode is None:
            raise _NoData("no ego positions (x_m, y_m) in the step records")
    ep = steps[steps["episode"] == episode]
    if not len(ep):
        raise _NoData(f"episode {episode!r} has no step records")
    if ego is None:
        ego = int(ep["ego"].iloc[0])
    ep = ep[ep["ego"] == ego].sort_values("t_s")
    ep = ep[np.isfinite(ep["x_m"]) & np.isfinite(ep["y_m"])]
    if len(ep) < 2:
        raise _NoData(f"episode {episode!r}, ego {ego}: fewer than two recorded positions")
    x, y = ep["x_m"].to_numpy(dtype=float), ep["y_m"].to_numpy(dtype=float)
    speed = ep["speed_mps"].to_numpy(dtype=float, na_value=np.nan)
    fig = _new_figure(10.0, 4.5)
    ax = fig.subplots()
    segments = np.stack([np.column_stack([x[:-1], y[:-1]]), np.column_stack([x[1:], y[1:]])], 1)
    finite_speed = speed[np.isfinite(speed)]
    lo, hi = (float(finite_speed.min()), float(finite_speed.max())) if finite_speed.size else (0, 1)
    lines = LineCollection(segments, cmap="viridis", linewidths=3, label=f"ego {ego}")
    lines.set_array(np.nan_to_num(0.5 * (speed[:-1] + speed[1:]), nan=lo))
    lines.set_clim(lo, hi if hi > lo else lo + 1.0)
    ax.add_collection(lines)
    fig.colorbar(lines, ax=ax, label="ego speed [m/s]")
    ax.plot(x[0], y[0], "o", color="k", label="start")
    reached = ep["goal_reached"].to_numpy(dtype=bool)
    if reached.any():
        i = int(np.argmax(reached))
        ax.plot(
            x[i],
            y[i],
            "*",
            color="tab:blue",
            ms=12,
            label=f"goal reached (t={ep['t_s'].iloc[i]:.1f} s)",
        )
    crashed = ep["crashed"].to_numpy(dtype=bool)
    if crashed.any():
        i = int(np.argmax(crashed))
        ax.plot(
            x[i], y[i], "X", color="tab:red", ms=11, label=f"crash (t={ep['t_s'].iloc[i]:.1f} s)"
        )
    note = ""
    if pairs is not None and len(pairs):
        pp = pairs[(pairs["episode"] == episode) & (pairs["ego"] == ego)]
        if {"x_m", "y_m"} <= set(pp.columns):  # neighbour positions, when an env records them
            for (nb, label), g in pp.groupby(["neighbour", "label"]):
                ax.plot(g["x_m"], g["y_m"], lw=1, color=LABEL_COLORS.get(label, "k"), alpha=0.7,
                        label=f"{label} {nb}")  # fmt: skip
        elif len(pp):
            pp = pp[np.isfinite(pp["gap_m"].to_numpy(dtype=float, na_value=np.nan))]
            at = pp.merge(ep[["t_s", "x_m", "y_m"]], on="t_s")
            if len(at):
                # where each labelled neighbour came closest (positions of neighbours not recorded)
                closest = at.loc[at.groupby("neighbour")["gap_m"].idxmin()]
                for label, g in closest.groupby("label"):
                    ax.scatter(g["x_m"], g["y_m"], marker="^", s=40, zorder=3,
                               color=LABEL_COLORS.get(label, "k"),
                               label=f"closest approach: {label}")  # fmt: skip
            note = " (▲: ego position at closest approach to each neighbour)"
    ax.autoscale_view()
    span_x, span_y = np.ptp(x), np.ptp(y)
    if max(span_x, span_y) < 5 * max(min(span_x, span_y), 1e-9):
        ax.set_aspect("equal", adjustable="datalim")
    ax.margins(0.05, 0.15)
    ax.invert_yaxis()  # highway-env's y axis points down the screen; draw it the same way
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m] (pointing down, as highway-env draws it)")
    ax.set_title(f"Example trajectory: {episode}, ego {ego}{note}", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.25, 1.0), borderaxespad=0.0)
    return fig


def plot_example_trajectory(
    steps: Any,
    pairs: pd.DataFrame | None = None,
    *,
    episode: Any = None,
    ego: int | None = None,
    path: str | os.PathLike[str] | None = None,
) -> Figure | None:
    """One episode's ego x–y path, coloured by speed, with start, goal and crash marks.

    Parameters
    ----------
    steps : DataFrame or BenchmarkResult
        :attr:`BenchmarkResult.steps` (given a result, its pairs and episodes are used too).
    pairs : DataFrame, optional
        Neighbour records: drawn as paths when they carry ``x_m``/``y_m``; otherwise the ego's
        position at its closest approach to each neighbour is marked, coloured by the label.
    episode, ego
        Which path (default: :func:`pick_example_episode`, its first ego).
    path
        Save the figure there (PNG).

    Returns ``None`` when the episode has no positions.
    """
    episodes = None
    if not isinstance(steps, pd.DataFrame) and steps is not None:
        episodes = _frame(steps, "episodes")
        pairs = pairs if pairs is not None else _frame(steps, "pairs")
    steps_frame = _frame(steps, "steps")
    if episode is None:
        episode = pick_example_episode(episodes, steps_frame)
    fig = _guarded(_draw_example_trajectory, steps_frame, pairs, episode, ego)
    return None if fig is None else _finish(fig, path)


# -- all of them ---------------------------------------------------------------------------------
def save_plots(result: Any, directory: str | os.PathLike[str]) -> list[PlotFile]:
    """Draw every figure of ``result`` into ``directory`` (PNG; created if needed).

    Never raises for the data: a figure with nothing to draw — or that fails — is skipped and its
    :class:`PlotFile` says why. Figures are released after saving.
    """
    directory = Path(directory)
    episodes = _frame(result, "episodes")
    try:
        steps, pairs = result.steps, result.pairs
    except Exception as exc:  # unreadable step files must not lose the report
        steps = pairs = None
        step_error: str | None = f"per-step records unreadable: {type(exc).__name__}: {exc}"
    else:
        step_error = None
    jobs: list[tuple[str, str, Callable[[], Figure]]] = [
        ("outcome_rates", "Success and collision rates", lambda: _draw_outcome_rates(episodes)),
        (
            "trust_over_time",
            "Trust and α over time",
            lambda: _draw_trust_over_time(pairs, episodes),
        ),
        ("min_h", "Distribution of min h", lambda: _draw_min_h(episodes)),
    ]
    # one example trajectory per scenario: a merge path says nothing about the intersection
    scenarios = (
        list(dict.fromkeys(episodes["scenario"]))
        if episodes is not None and len(episodes) and "scenario" in episodes.columns
        else [None]
    )
    for scenario in scenarios:
        ep_rows = episodes if scenario is None else episodes[episodes["scenario"] == scenario]
        example = pick_example_episode(ep_rows, steps) if scenario is not None else None
        if example is None and scenario is None:
            example = pick_example_episode(episodes, steps)
        suffix = "" if scenario is None else f"_{_file_part(_short(scenario))}"
        title = "Example trajectory" + ("" if scenario is None else f" ({_short(scenario)})")
        jobs.append(
            (
                f"example_trajectory{suffix}",
                title,
                lambda example=example, scenario=scenario: _draw_example_trajectory(
                    steps, pairs, example, None, missing=scenario
                ),
            )
        )
    out = []
    for name, title, draw in jobs:
        path = directory / f"{name}.png"
        if step_error and (name == "trust_over_time" or name.startswith("example_trajectory")):
            out.append(PlotFile(name, title, None, step_error))
            continue
        try:
            fig = draw()
        except _NoData as exc:
            path.unlink(missing_ok=True)  # no stale figure of an earlier report
            out.append(PlotFile(name, title, None, str(exc)))
            continue
        except Exception as exc:  # a plotting bug must not lose the tables
            path.unlink(missing_ok=True)
            out.append(PlotFile(name, title, None, f"failed: {type(exc).__name__}: {exc}"))
            continue
        save_figure(fig, path)
        fig.clear()
        out.append(PlotFile(name, title, path))
    return out
