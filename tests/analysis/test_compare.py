"""Paired comparison of controllers on the same seeds."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.analysis.compare import paired_comparison, resolve_baseline
from trustcbf_highway.errors import BenchmarkError


def _frame(rows):
    out = []
    for ctrl, seed, success, fault, ttg in rows:
        out.append({
            "scenario": "s", "mix": "m", "controller": ctrl, "seed": seed, "ego": 0,
            "success": success, "collided": fault, "ego_at_fault": fault,
            "time_to_goal_s": ttg, "error": None,
        })  # fmt: skip
    return pd.DataFrame(out)


def _grid():
    nan = np.nan
    return _frame([
        ("fixed:1", 0, True, False, 10.0), ("fixed:1", 1, False, False, nan),
        ("fixed:1", 2, False, True, nan), ("fixed:1", 3, True, False, 12.0),
        ("fixed:5", 0, True, False, 9.0), ("fixed:5", 1, True, False, 9.5),
        ("fixed:5", 2, False, True, nan), ("fixed:5", 3, False, True, nan),
        ("trust-road", 0, True, False, 8.0), ("trust-road", 1, True, False, 9.0),
        ("trust-road", 2, True, False, 11.0), ("trust-road", 3, False, False, nan),
    ])  # fmt: skip


def test_named_baselines_pick_the_best_and_the_safest_fixed_alpha():
    frame = _grid()
    # success: fixed:1 0.5, fixed:5 0.5 -> tie broken by fewer at-fault crashes (1 vs 2)
    assert resolve_baseline(frame, "best-fixed") == "fixed:1"
    assert resolve_baseline(frame, "safest-fixed") == "fixed:1"
    frame.loc[(frame.controller == "fixed:5") & (frame.seed == 3), "success"] = True
    assert resolve_baseline(frame, "best-fixed") == "fixed:5"
    assert resolve_baseline(frame, "safest-fixed") == "fixed:1"
    assert resolve_baseline(frame[frame.controller == "trust-road"], "best-fixed") is None


def test_paired_differences_wins_and_losses_by_hand():
    table = paired_comparison(_grid(), "fixed:1", controllers=["trust-road"], n_boot=500)
    row = table.set_index("metric")
    s = row.loc["success"]
    assert s["baseline"] == "fixed:1" and s["n_pairs"] == 4
    assert s["diff"] == pytest.approx(0.75 - 0.5)
    assert (s["wins"], s["losses"]) == (2, 1)  # seeds 1, 2 won; seed 3 lost
    f = row.loc["at_fault_collision"]
    assert f["diff"] == pytest.approx(-0.25) and (f["wins"], f["losses"]) == (1, 0)
    t = row.loc["time_to_goal_s"]  # only seed 0 has both times: 8 vs 10
    assert t["n_pairs"] == 1 and t["diff"] == pytest.approx(-2.0) and t["wins"] == 1
    assert np.isnan(t["ci_low"])  # one pair: no interval
    assert s["ci_low"] <= s["diff"] <= s["ci_high"]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=2, max_size=30))
def test_identical_controllers_differ_by_nothing_and_the_interval_brackets_the_mean(flags):
    rows = []
    for seed, (s, f) in enumerate(flags):
        rows += [("a", seed, s, f, np.nan), ("fixed:2", seed, s, f, np.nan)]
    table = paired_comparison(_frame(rows), "fixed:2", metrics=["success"], n_boot=200)
    r = table.iloc[0]
    assert r["diff"] == 0.0 and r["ci_low"] == 0.0 == r["ci_high"]
    assert r["wins"] == r["losses"] == 0 and r["n_pairs"] == len(flags)


def test_failed_episodes_are_left_out_of_the_pairs():
    frame = _grid()
    frame.loc[(frame.controller == "trust-road") & (frame.seed == 3), "error"] = "Boom: x"
    table = paired_comparison(frame, "fixed:1", metrics=["success"], controllers=["trust-road"])
    assert table.iloc[0]["n_pairs"] == 3


def test_bad_input_is_named():
    frame = _grid()
    with pytest.raises(BenchmarkError, match="baseline 'fixed:9' is neither a controller"):
        paired_comparison(frame, "fixed:9")
    with pytest.raises(BenchmarkError, match="metric 'h' cannot be compared; choose from"):
        paired_comparison(frame, metrics=["h"])
    with pytest.raises(BenchmarkError, match=r"controllers \['idm'\] are not in this run"):
        paired_comparison(frame, controllers=["idm"])
    with pytest.raises(BenchmarkError, match=r"needs episode columns \['seed'\]"):
        paired_comparison(frame.drop(columns="seed"))
    with pytest.raises(BenchmarkError, match="n_boot must be >= 1"):
        paired_comparison(frame, n_boot=0)


def test_an_interval_does_not_depend_on_the_other_rows_asked_for():
    frame = _grid()
    one = paired_comparison(frame, "fixed:1", metrics=["success"], controllers=["trust-road"])
    both = paired_comparison(frame, "fixed:1", metrics=["time_to_goal_s", "success"])
    a = one.iloc[0]
    b = both[(both.metric == "success") & (both.controller == "trust-road")].iloc[0]
    assert (a["ci_low"], a["ci_high"]) == (b["ci_low"], b["ci_high"])


def test_egos_of_one_seed_are_resampled_together():
    """Two egos with the same outcomes per seed carry no more information than one: the cluster
    bootstrap gives the same interval, over the same number of seeds."""
    rng = np.random.default_rng(3)
    rows_one = []
    for seed in range(12):
        for ctrl in ("a", "fixed:1"):
            s, f = bool(rng.random() < 0.5), bool(rng.random() < 0.2)
            rows_one.append((ctrl, seed, s, f, np.nan))
    one = _frame(rows_one)
    two = pd.concat([one, one.assign(ego=1)], ignore_index=True)
    r1 = paired_comparison(one, "fixed:1", metrics=["success"]).iloc[0]
    r2 = paired_comparison(two, "fixed:1", metrics=["success"]).iloc[0]
    assert r2["n_pairs"] == 2 * r1["n_pairs"] and r2["n_seeds"] == r1["n_seeds"] == 12
    assert r2["diff"] == pytest.approx(r1["diff"])
    assert (r2["ci_low"], r2["ci_high"]) == pytest.approx((r1["ci_low"], r1["ci_high"]))


def test_duplicate_episodes_are_refused():
    frame = _grid()
    doubled = pd.concat([frame, frame], ignore_index=True)
    with pytest.raises(BenchmarkError, match=r"has several episodes for \(seed, ego\)"):
        paired_comparison(doubled, "fixed:1")


def test_ties_are_broken_by_the_smaller_alpha_as_a_number():
    rows = [(c, s, True, False, 10.0) for c in ("fixed:10", "fixed:2") for s in range(3)]
    frame = _frame(rows)
    assert resolve_baseline(frame, "best-fixed") == "fixed:2"
    assert resolve_baseline(frame, "safest-fixed") == "fixed:2"
