"""Markdown cells and tables of the reports: ``mean ± CI``, rates with their interval, tables."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.stats import mean_ci95

__all__ = ["format_mean_ci", "format_summary_cell", "markdown_table", "mean_ci_of"]


def mean_ci_of(values: Iterable[Any]) -> tuple[float, float, int]:
    """:func:`~trustcbf_highway.analysis.stats.mean_ci95` of values that may be NA or non-numeric."""
    series = pd.to_numeric(pd.Series(list(values), dtype=object), errors="coerce")
    return mean_ci95(series.to_numpy(dtype=float, na_value=np.nan))


def _num(x: float, digits: int) -> str:
    if x == 0:
        return "0"
    text = f"{x:.{digits}g}"
    return text.replace("e+0", "e").replace("e-0", "e-")


def format_mean_ci(mean: float, ci: float, digits: int = 3) -> str:
    """``"mean ± ci"`` with ``digits`` significant digits; ``"mean"`` alone without a CI and
    ``"–"`` without a mean."""
    if mean is None or not np.isfinite(mean):
        return "–"
    if ci is None or not np.isfinite(ci):
        return _num(mean, digits)
    return f"{_num(mean, digits)} ± {_num(ci, 2)}"


def format_summary_cell(row: Any, metric: str, digits: int = 3) -> str:
    """A cell of a summary table: ``"0.33 [0.06, 0.79]"`` (mean and Wilson interval) for a rate,
    ``"mean ± ci"`` (:func:`format_mean_ci`) for any other metric."""
    mean = row.get(f"{metric}_mean")
    lo, hi = row.get(f"{metric}_lo"), row.get(f"{metric}_hi")
    if lo is None or hi is None or not (np.isfinite(lo) and np.isfinite(hi)):
        return format_mean_ci(mean, row.get(f"{metric}_ci95"), digits)
    if mean is None or not np.isfinite(mean):
        return "–"
    return f"{_num(mean, 2)} [{_num(lo, 2)}, {_num(hi, 2)}]"


def markdown_table(header: Sequence[str], rows: Iterable[Sequence[Any]]) -> list[str]:
    """Lines of a GitHub markdown table (``|`` in a cell escaped, newlines folded)."""

    def cell(x: Any) -> str:
        return str(x).replace("|", "\\|").replace("\n", " ")

    lines = ["| " + " | ".join(cell(h) for h in header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    return lines
