"""Paired comparison of controllers on the same seeds."""

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.analysis.compare import (
    POOLED,
    fixed_table,
    paired_comparison,
    prepare_episodes,
    resolve_baseline,
)
from trustcbf_highway.analysis.stats import PairedCounts, newcombe_paired_interval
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


def test_named_baselines_pick_the_safest_and_the_best_non_inferior_fixed_alpha():
    frame = _grid()
    # at-fault: fixed:1 1/4, fixed:5 2/4 -> fixed:1 is the safest; fixed:5 is not shown
    # non-inferior on 4 seeds, so the best fixed alpha is the safest one
    assert resolve_baseline(frame, "safest-fixed") == "fixed:1"
    assert resolve_baseline(frame, "best-fixed") == "fixed:1"
    frame.loc[(frame.controller == "fixed:5") & (frame.seed == 3), "success"] = True
    assert resolve_baseline(frame, "best-fixed") == "fixed:1"  # more success, not as safe
    assert resolve_baseline(frame, "fixed:5.0") == "fixed:5"
    assert resolve_baseline(frame[frame.controller == "trust-road"], "best-fixed") is None


def _safe_grid(n_seeds, fault_seeds):
    """fixed:1 (60 % success, no at-fault crash), fixed:5 (90 % success, at-fault crashes on
    ``fault_seeds``), trust-road; ``n_seeds`` seeds."""
    rows = []
    for seed in range(n_seeds):
        rows.append(("fixed:1", seed, seed % 10 < 6, False, 10.0))
        crash = seed in fault_seeds
        rows.append(("fixed:5", seed, seed % 10 < 9 and not crash, crash, 9.0))
        rows.append(("trust-road", seed, True, False, 8.0))
    return _frame(rows)


def test_equally_safe_fixed_alphas_are_told_apart_by_success():
    table = fixed_table(prepare_episodes(_safe_grid(200, set()))).set_index("controller")
    assert table.index.tolist() == ["fixed:1", "fixed:5"]
    assert table.loc["fixed:5", "safest"] and table.loc["fixed:5", "best"]
    assert not table.loc["fixed:1", "non_inferior"]  # 0 vs 0 in 200: upper end 1.9 pp > 0.5 pp


def test_best_fixed_rule_by_hand():
    frame = _safe_grid(2000, {3})  # fixed:5: one at-fault crash in 2000
    table = fixed_table(prepare_episodes(frame)).set_index("controller")
    assert table.loc["fixed:1", "safest"] and not table.loc["fixed:5", "safest"]
    assert 0 < table.loc["fixed:5", "at_fault_diff_high"] <= 0.005
    assert table.loc["fixed:5", "non_inferior"] and table.loc["fixed:5", "best"]
    assert resolve_baseline(frame, "best-fixed") == "fixed:5"
    few = _safe_grid(200, {3})  # the same rates on 200 seeds: not shown non-inferior
    assert resolve_baseline(few, "best-fixed") == "fixed:1"
    many_crashes = _safe_grid(2000, set(range(0, 2000, 100)))  # 1 % at-fault: inferior
    assert resolve_baseline(many_crashes, "best-fixed") == "fixed:1"


def test_one_fixed_alpha_per_road_is_chosen_across_mixes():
    """fixed:5 is best in mix m1, fixed:1 in m2; pooled with equal weight fixed:5 wins (0.9 + 0.4
    against 0.5 + 0.6), and both mixes are compared against it."""
    rows = []
    for mix, s1, s5 in (("m1", 5, 9), ("m2", 6, 4)):
        for seed in range(10):
            for ctrl, k in (("fixed:1", s1), ("fixed:5", s5), ("trust-road", 10)):
                rows.append({
                    "scenario": "s", "mix": mix, "controller": ctrl, "seed": seed, "ego": 0,
                    "success": seed < k, "collided": False, "ego_at_fault": None,
                    "time_to_goal_s": 10.0, "error": None,
                })  # fmt: skip
    frame = pd.DataFrame(rows)
    assert resolve_baseline(frame, "best-fixed") == "fixed:5"
    table = paired_comparison(frame, metrics=["success"], controllers=["trust-road"], pooled=True)
    assert set(table["baseline"]) == {"fixed:5"}
    assert table["mix"].tolist() == ["m1", "m2", POOLED]
    assert table["diff"].tolist() == pytest.approx([0.1, 0.6, 0.35])


def test_paired_differences_wins_and_losses_by_hand():
    table = paired_comparison(_grid(), "fixed:1", controllers=["trust-road"])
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
    # the success interval is Newcombe's on the paired table (both 1, only trust 2, only base 1)
    expected = newcombe_paired_interval(PairedCounts(1, 2, 1, 0))
    assert (s["ci_low"], s["ci_high"]) == pytest.approx((expected.low, expected.high))


@settings(max_examples=30, deadline=None)
@given(st.lists(st.tuples(st.booleans(), st.booleans()), min_size=2, max_size=30))
def test_identical_controllers_differ_by_nothing_and_the_interval_brackets_zero(flags):
    rows = []
    for seed, (s, f) in enumerate(flags):
        rows += [("a", seed, s, f, np.nan), ("fixed:2", seed, s, f, np.nan)]
    table = paired_comparison(_frame(rows), "fixed:2", metrics=["success"])
    r = table.iloc[0]
    assert r["diff"] == 0.0 and r["ci_low"] <= 0.0 <= r["ci_high"]
    assert r["ci_high"] > 0  # never the bootstrap's [0, 0]
    assert r["wins"] == r["losses"] == 0 and r["n_pairs"] == len(flags)


def test_failed_episodes_are_left_out_of_the_pairs():
    frame = _grid()
    frame.loc[(frame.controller == "trust-road") & (frame.seed == 3), "error"] = "Boom: x"
    table = paired_comparison(frame, "fixed:1", metrics=["success"], controllers=["trust-road"])
    assert table.iloc[0]["n_pairs"] == 3


def test_bad_input_is_named():
    frame = _grid()
    with pytest.raises(BenchmarkError, match="baseline 'idm' is neither a controller"):
        paired_comparison(frame, "idm")
    with pytest.raises(BenchmarkError, match="metric 'h' cannot be compared; choose from"):
        paired_comparison(frame, metrics=["h"])
    with pytest.raises(BenchmarkError, match=r"controllers \['idm'\] are not in this run"):
        paired_comparison(frame, controllers=["idm"])
    with pytest.raises(BenchmarkError, match=r"needs episode columns \['seed'\]"):
        paired_comparison(frame.drop(columns="seed"))
    with pytest.raises(BenchmarkError, match=r"'fixed:9': no fixed:9 controller in this run; its"):
        paired_comparison(frame, "fixed:9")


def test_an_interval_does_not_depend_on_the_other_rows_asked_for():
    frame = _grid()
    one = paired_comparison(frame, "fixed:1", metrics=["success"], controllers=["trust-road"])
    both = paired_comparison(frame, "fixed:1", metrics=["time_to_goal_s", "success"])
    a = one.iloc[0]
    b = both[(both.metric == "success") & (both.controller == "trust-road")].iloc[0]
    assert (a["ci_low"], a["ci_high"]) == (b["ci_low"], b["ci_high"])


def test_time_differences_of_the_egos_of_one_seed_are_averaged_first():
    """Two egos with the same times per seed carry no more information than one: the t interval
    of the per-seed differences is the same, over the same number of seeds."""
    rng = np.random.default_rng(3)
    rows_one = []
    for seed in range(12):
        for ctrl in ("a", "fixed:1"):
            rows_one.append((ctrl, seed, True, False, float(10 + rng.normal())))
    one = _frame(rows_one)
    two = pd.concat([one, one.assign(ego=1)], ignore_index=True)
    r1 = paired_comparison(one, "fixed:1", metrics=["time_to_goal_s"]).iloc[0]
    r2 = paired_comparison(two, "fixed:1", metrics=["time_to_goal_s"]).iloc[0]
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
