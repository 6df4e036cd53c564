"""One example episode's ego path coloured by speed, and how that episode is picked."""

from __future__ import annotations

import os
import re
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure

from trustcbf_highway.analysis.plots.figures import (
    LABEL_COLORS,
    _finish,
    _frame,
    _guarded,
    _is_trust,
    _new_figure,
    _NoData,
    _ok_rows,
    _short,
)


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
