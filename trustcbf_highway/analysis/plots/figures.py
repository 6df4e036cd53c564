"""Shared pieces of the figures: the label colours, :class:`PlotFile`, saving and the no-data rule."""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from trustcbf_highway.analysis.stats import wilson_interval
from trustcbf_highway.vehicles.palette import LABEL_COLORS as _FRAME_COLORS
from trustcbf_highway.vehicles.palette import matplotlib_color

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
