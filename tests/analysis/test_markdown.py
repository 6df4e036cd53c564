"""Markdown cells and tables of the reports."""

from __future__ import annotations

import math

import pandas as pd
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.analysis.markdown import (
    format_mean_ci,
    format_summary_cell,
    markdown_table,
    mean_ci_of,
)


@given(
    st.lists(st.text(max_size=6), min_size=1, max_size=4),
    st.lists(st.lists(st.text(max_size=6), min_size=4, max_size=4), max_size=5),
)
def test_markdown_table_keeps_one_line_per_row_and_escapes_pipes(header, rows) -> None:
    rows = [r[: len(header)] for r in rows]
    lines = markdown_table(header, rows)
    assert len(lines) == len(rows) + 2
    for line in lines[:1] + lines[2:]:
        assert "\n" not in line
        unescaped = line.replace("\\|", "")
        assert unescaped.count("|") == len(header) + 1


def test_format_mean_ci_digits_and_missing_values() -> None:
    assert format_mean_ci(0.123456, 0.0123) == "0.123 ± 0.012"
    assert format_mean_ci(2.0, math.nan) == "2"
    assert format_mean_ci(math.nan, 0.1) == "–"
    assert format_mean_ci(0.0, 0.0) == "0 ± 0"


def test_summary_cell_is_a_wilson_interval_for_rates_and_mean_ci_otherwise() -> None:
    rate = pd.Series({"success_mean": 0.5, "success_lo": 0.2366, "success_hi": 0.7634})
    assert format_summary_cell(rate, "success") == "0.5 [0.24, 0.76]"
    other = pd.Series({"min_h_mean": 1.25, "min_h_ci95": 0.5})
    assert format_summary_cell(other, "min_h") == "1.25 ± 0.5"


def test_mean_ci_of_skips_na_and_text() -> None:
    mean, ci, n = mean_ci_of([1.0, None, "x", 3.0])
    assert (mean, n) == (2.0, 2) and ci > 0
