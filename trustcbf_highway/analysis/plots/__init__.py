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

One module per figure family: :mod:`.outcomes`, :mod:`.trust_time`, :mod:`.trajectory`; shared
pieces in :mod:`.figures`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from trustcbf_highway.analysis.plots.figures import (
    LABEL_COLORS,
    PlotFile,
    _frame,
    _NoData,
    _short,
    save_figure,
)
from trustcbf_highway.analysis.plots.outcomes import (
    _draw_min_h,
    _draw_outcome_rates,
    plot_min_h,
    plot_outcome_rates,
)
from trustcbf_highway.analysis.plots.trajectory import (
    _draw_example_trajectory,
    _file_part,
    pick_example_episode,
    plot_example_trajectory,
)
from trustcbf_highway.analysis.plots.trust_time import _draw_trust_over_time, plot_trust_over_time

__all__ = [
    "LABEL_COLORS",
    "PlotFile",
    "plot_outcome_rates",
    "plot_trust_over_time",
    "plot_min_h",
    "plot_example_trajectory",
    "pick_example_episode",
    "save_figure",
    "save_plots",
]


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
