"""Figures: titles, labels with units, legends; nothing drawn (and no crash) without data."""

import math

import numpy as np
import pandas as pd
import pytest
from matplotlib.figure import Figure
from toy_episodes import FAIL_SEED, rows_only_episode, toy_episode

from trustcbf_highway.analysis.metrics import EGO_STEP_DTYPES, PAIR_STEP_DTYPES, cast_frame
from trustcbf_highway.analysis.plots import (
    PlotFile,
    pick_example_episode,
    plot_example_trajectory,
    plot_min_h,
    plot_outcome_rates,
    plot_trust_over_time,
    save_plots,
)
from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark


def run(episode_fn=toy_episode, **overrides):
    base = dict(
        scenarios=("toy/merge-v0", "toy/cross-v0"),
        controllers=("trust", "fixed:5", "idm"),
        mixes=("mixed", "mostly_aggressive"),
        seeds=(0, 1, FAIL_SEED),
        record_steps=True,
    )
    return run_benchmark(
        BenchmarkSpec(**{**base, **overrides}),
        episode_fn=episode_fn,
        backend="sequential",
        progress=False,
    )


@pytest.fixture(scope="module")
def result():
    return run()


def empty(dtypes):
    return cast_frame(pd.DataFrame({c: [] for c in dtypes}), dtypes)


def check_figure(fig):
    """Every panel has a title, axis labels with a unit in brackets, and a legend somewhere."""
    assert isinstance(fig, Figure)
    assert fig.get_suptitle() or any(ax.get_title() for ax in fig.axes)
    panels = [ax for ax in fig.axes if ax.get_label() != "<colorbar>"]
    assert panels
    for ax in panels:
        assert ax.get_title()
        assert ax.get_xlabel() and ax.get_ylabel()
        assert "[" in ax.get_ylabel()
    assert fig.legends or any(ax.get_legend() is not None for ax in panels)


def test_outcome_rates(result, tmp_path):
    path = tmp_path / "rates.png"
    fig = plot_outcome_rates(result, path=path)
    check_figure(fig)
    assert path.stat().st_size > 1000
    assert len(fig.axes) == 2 * 2  # success/collision × 2 scenarios
    titles = {ax.get_title() for ax in fig.axes}
    assert "merge-v0: success rate" in titles and "cross-v0: collision rate" in titles
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["mixed", "mostly_aggressive"]
    # the frame works as well as the result
    check_figure(plot_outcome_rates(result.episodes))


def test_trust_over_time(result, tmp_path):
    fig = plot_trust_over_time(result.pairs, result.episodes, path=tmp_path / "trust.png")
    check_figure(fig)
    assert (tmp_path / "trust.png").exists()
    top = fig.axes[0]
    assert top.get_xlabel() == "time since first seen [s]"
    labels = [t.get_text() for t in top.get_legend().get_texts()]
    assert [lab.split(" ")[0] for lab in labels] == ["cooperative", "aggressive", "indifferent"]
    coop = top.get_lines()[0].get_ydata()
    assert coop[-1] > 0.5  # toy cooperative trust grows to 1
    check_figure(plot_trust_over_time(result))  # episodes taken from the result


def test_trust_over_time_one_line_style_per_trust_controller():
    both = run(controllers=("trust", "trust-road", "idm"), scenarios=("toy/merge-v0",))
    fig = plot_trust_over_time(both)
    check_figure(fig)
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert [lab.rsplit(" (", 1)[0] for lab in labels] == [
        f"{c}: {label}"
        for c in ("trust", "trust-road")
        for label in ("cooperative", "aggressive", "indifferent")
    ]
    assert {line.get_linestyle() for line in fig.axes[0].get_lines()[:-1]} == {"-", "--"}


def test_min_h(result, tmp_path):
    fig = plot_min_h(result, path=tmp_path / "min_h.png")
    check_figure(fig)
    assert fig.axes[0].get_ylabel() == "min h [barrier units]"


def test_example_trajectory(result, tmp_path):
    fig = plot_example_trajectory(result, path=tmp_path / "traj.png")
    check_figure(fig)
    assert "toy-merge-v0__trust__mixed__seed0" in fig.axes[0].get_title()
    assert any(ax.get_label() == "<colorbar>" for ax in fig.axes)
    other = plot_example_trajectory(
        result.steps, result.pairs, episode="toy-cross-v0__idm__mixed__seed1", ego=0
    )
    assert "toy-cross-v0__idm__mixed__seed1" in other.axes[0].get_title()


def test_pick_example_prefers_trust(result):
    assert (
        pick_example_episode(result.episodes, result.steps) == "toy-merge-v0__trust__mixed__seed0"
    )
    assert pick_example_episode(result.episodes, None) is None


def test_empty_frames_draw_nothing(tmp_path):
    episodes = run().episodes.iloc[0:0]
    path = tmp_path / "nothing.png"
    assert plot_outcome_rates(episodes, path=path) is None
    assert plot_min_h(episodes, path=path) is None
    assert plot_trust_over_time(empty(PAIR_STEP_DTYPES), path=path) is None
    assert plot_trust_over_time(None) is None
    assert plot_example_trajectory(empty(EGO_STEP_DTYPES), path=path) is None
    assert plot_example_trajectory(None) is None
    assert not path.exists()


def test_nan_only_data_draws_nothing(result):
    episodes = result.episodes.assign(min_h=math.nan)
    assert plot_min_h(episodes) is None
    pairs = result.pairs.assign(rho=np.nan)
    assert plot_trust_over_time(pairs, result.episodes) is None
    steps = result.steps.assign(x_m=np.nan)
    assert plot_example_trajectory(steps) is None
    failed = result.episodes.assign(error="RuntimeError: x")
    assert plot_outcome_rates(failed) is None


def test_trust_plot_needs_trust_controller(result):
    episodes = result.episodes[result.episodes["controller"] == "idm"]
    assert plot_trust_over_time(result.pairs, episodes) is None


def test_save_plots_records_skips(tmp_path):
    result = run(rows_only_episode, record_steps=False)
    files = save_plots(result, tmp_path)
    assert all(isinstance(f, PlotFile) for f in files)
    by_name = {f.name: f for f in files}
    assert by_name["outcome_rates"].path == tmp_path / "outcome_rates.png"
    assert by_name["outcome_rates"].path.exists()
    assert by_name["trust_over_time"].path is None
    assert "record_steps" in by_name["trust_over_time"].reason
    assert by_name["example_trajectory_merge-v0"].path is None
    assert "record_steps" in by_name["example_trajectory_merge-v0"].reason
    assert not (tmp_path / "trust_over_time.png").exists()


def test_save_plots_never_raises_for_a_broken_frame(result, tmp_path):
    broken = type("R", (), {})()
    broken.episodes = result.episodes.drop(columns=["mix"])  # a plotting error, not "no data"
    broken.steps = broken.pairs = None
    files = {f.name: f for f in save_plots(broken, tmp_path)}
    assert files["outcome_rates"].reason.startswith("failed: KeyError")


def test_trust_bands_stay_inside_the_range_of_rho(result):
    fig = plot_trust_over_time(result)
    rho_ax = fig.axes[0]
    assert rho_ax.get_ylim() == (-1.05, 1.05)
    for band in rho_ax.collections:  # the CI bands
        for path in band.get_paths():
            y = path.vertices[:, 1]
            assert y.min() >= -1.0 - 1e-9 and y.max() <= 1.0 + 1e-9
    legend = rho_ax.get_legend()
    assert legend.get_bbox_to_anchor().x0 > rho_ax.get_window_extent().x1 - 1  # right of the data


def test_collision_panel_says_when_there_are_none(result):
    calm = result.episodes.assign(collided=False)
    fig = plot_outcome_rates(calm)
    texts = [t.get_text() for ax in fig.axes for t in ax.texts]
    assert texts.count("no collisions in this grid") == 2  # one per scenario
    crashy = result.episodes.assign(collided=True)
    assert not [t for ax in plot_outcome_rates(crashy).axes for t in ax.texts]


def test_save_plots_draws_one_example_per_scenario(result, tmp_path):
    files = {p.name: p for p in save_plots(result, tmp_path)}
    for short in ("merge-v0", "cross-v0"):
        p = files[f"example_trajectory_{short}"]
        assert p.path is not None and p.path.exists(), p.reason
        assert short in p.title
