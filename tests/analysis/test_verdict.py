"""The verdict protocol: labels, one fixed α per road, files and the `verdict` command."""

import math

import pandas as pd
import pytest

from trustcbf_highway.analysis.stats import Interval
from trustcbf_highway.analysis.verdict import (
    TARGETS,
    check_against,
    label,
    verdict_table,
    write_verdict,
)
from trustcbf_highway.cli import main
from trustcbf_highway.errors import BenchmarkError

SUCCESS, AT_FAULT, TIME = TARGETS


@pytest.mark.parametrize(
    ("low", "high", "expected"),
    [
        (0.01, 0.05, "better"),
        (-0.019, 0.03, "not worse"),
        (-0.02, 0.03, "inconclusive"),  # the low end must lie strictly above -2 pp
        (-0.08, -0.01, "worse"),
        (-0.015, -0.005, "not worse"),  # lower, but inside the margin
        (math.nan, math.nan, "inconclusive"),
    ],
)
def test_success_labels(low, high, expected):
    assert label(SUCCESS, Interval((low + high) / 2, low, high, 100)) == expected


@pytest.mark.parametrize(
    ("low", "high", "expected"),
    [
        (-0.02, -0.001, "better"),
        (-0.01, 0.005, "not worse"),  # the high end may equal +0.5 pp
        (-0.01, 0.0051, "inconclusive"),
        (0.001, 0.03, "worse"),
    ],
)
def test_at_fault_labels(low, high, expected):
    assert label(AT_FAULT, Interval((low + high) / 2, low, high, 100)) == expected


def test_time_has_no_not_worse_label():
    assert label(TIME, Interval(-0.1, -0.2, -0.05, 50)) == "better"
    assert label(TIME, Interval(0.0, -0.2, 0.2, 50)) == "inconclusive"
    assert label(TIME, Interval(0.3, 0.2, 0.4, 50)) == "worse"


def _frame(n_seeds=300, mixes=("mixed", "mostly_aggressive")):
    """fixed:1 safe and slow, fixed:5 as safe and more successful, fixed:8 crashes; ``tactical``
    (a controller name this version need not know) beats them all in success."""
    rows = []
    for mix in mixes:
        for seed in range(n_seeds):
            for ctrl in ("fixed:1", "fixed:5", "fixed:8", "tactical"):
                if ctrl == "fixed:1":
                    ok, fault, ttg = seed % 10 < 5, False, 20.0
                elif ctrl == "fixed:5":
                    ok, fault, ttg = seed % 10 < 7, False, 15.0
                elif ctrl == "fixed:8":
                    fault = seed % 10 == 0
                    ok, ttg = seed % 10 < 9 and not fault, 12.0
                else:
                    ok, fault, ttg = seed % 10 < 9, False, 13.0 + (seed % 3)
                rows.append({
                    "scenario": "trustcbf/merge-v0", "mix": mix, "controller": ctrl,
                    "seed": seed, "ego": 0, "success": ok, "collided": fault,
                    "ego_at_fault": fault if fault else None,
                    "time_to_goal_s": ttg if ok else math.nan, "error": None,
                })  # fmt: skip
    return pd.DataFrame(rows)


def test_verdict_table_against_the_best_fixed_alpha():
    table = verdict_table(_frame())
    assert set(table["controller"]) == {"tactical"}  # fixed rows are baselines, never rows
    assert set(table["baseline"]) == {"fixed:5"}  # fixed:8 is more successful but not as safe
    pooled = table[table["mix"] == "(pooled)"].set_index("metric")
    assert pooled.loc["success", "diff"] == pytest.approx(0.2)
    assert pooled.loc["success", "verdict"] == "better"
    # no at-fault crash in 600 pairs: the 0.5 pp bound needs about 765 seeds per mix
    fault = pooled.loc["at_fault_collision"]
    assert fault["verdict"] == "inconclusive" and fault["seeds_needed"] > 300
    assert pooled.loc["time_to_goal_s", "verdict"] == "better"  # 15 s against 13-15 s
    assert table["mix"].tolist()[:3] == ["(pooled)", "mixed", "mostly_aggressive"]


def test_verdict_against_the_safest_and_a_named_alpha():
    table = verdict_table(_frame(n_seeds=50), "safest-fixed")
    assert set(table["baseline"]) == {"fixed:5"}  # equal at-fault rate, higher success than 1
    one = verdict_table(_frame(n_seeds=50), "fixed:1.0")
    assert set(one["baseline"]) == {"fixed:1"} and set(one["against"]) == {"fixed:1.0"}
    eight = verdict_table(_frame(n_seeds=50), "fixed:8").set_index(["mix", "metric"])
    assert eight.loc[("(pooled)", "at_fault_collision"), "verdict"] == "better"


def test_pooling_gives_each_mix_equal_weight():
    frame = _frame(n_seeds=40)
    # drop half the seeds of one mix: the pooled difference is still the mean of the two mixes
    frame = frame[(frame["mix"] == "mixed") | (frame["seed"] < 20)]
    table = verdict_table(frame)
    rows = table[table["metric"] == "success"].set_index("mix")["diff"]
    assert rows["(pooled)"] == pytest.approx((rows["mixed"] + rows["mostly_aggressive"]) / 2)


def test_bad_against_and_no_fixed_rows_are_named():
    with pytest.raises(BenchmarkError, match="unknown --against 'best'"):
        check_against("best")
    frame = _frame(n_seeds=5)
    with pytest.raises(BenchmarkError, match="no scenario of this run has a fixed:<alpha>"):
        verdict_table(frame[frame["controller"] == "tactical"])
    with pytest.raises(BenchmarkError, match=r"no fixed:3 controller in this run"):
        verdict_table(frame, "fixed:3")


def test_write_verdict_writes_both_files(tmp_path):
    _frame(n_seeds=30).to_csv(tmp_path / "episodes.csv", index=False)
    table, md, csv = write_verdict(tmp_path)
    back = pd.read_csv(csv)
    assert len(back) == len(table) and set(back["verdict"]) <= {
        "better", "not worse", "worse", "inconclusive",
    }  # fmt: skip
    text = md.read_text(encoding="utf-8")
    assert "## Verdict — trustcbf/merge-v0: against best-fixed = `fixed:5`" in text
    assert "| **tactical** | (pooled) |" in text and "| tactical | mixed |" in text
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "episodes.csv", "verdict.csv", "verdict.md",
    ]  # fmt: skip  # no temporary file left


def test_cli_verdict_prints_the_table(tmp_path, capsys):
    _frame(n_seeds=30).to_csv(tmp_path / "episodes.csv", index=False)
    assert main(["verdict", str(tmp_path), "--against", "fixed:1"]) == 0
    out = capsys.readouterr().out
    assert "against fixed:1 = `fixed:1`" in out and "| **tactical** | (pooled) |" in out
    assert (tmp_path / "verdict.md").exists()


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["verdict", "{tmp}/nowhere"], "no such directory"),
        (["verdict", "{tmp}", "--against", "worst"], "unknown --against 'worst'"),
        (["verdict", "{tmp}"], "no episodes.parquet, episodes.csv or spec.yaml"),
    ],
)
def test_cli_verdict_errors_exit_2(tmp_path, capsys, args, message):
    assert main([a.format(tmp=tmp_path) for a in args]) == 2
    err = capsys.readouterr().err
    assert err.startswith("trustcbf-highway: error:") and message in err


def test_cli_verdict_without_fixed_rows_exits_2(tmp_path, capsys):
    frame = _frame(n_seeds=5)
    frame[frame["controller"] == "tactical"].to_csv(tmp_path / "episodes.csv", index=False)
    assert main(["verdict", str(tmp_path)]) == 2
    assert "no scenario of this run has a fixed:<alpha> controller" in capsys.readouterr().err


def test_cli_verdict_pools_several_folders(tmp_path, capsys):
    frame = _frame(n_seeds=30)
    for mix in ("mixed", "mostly_aggressive"):
        (tmp_path / mix).mkdir()
        frame[frame["mix"] == mix].to_csv(tmp_path / mix / "episodes.csv", index=False)
    dirs = [str(tmp_path / "mixed"), str(tmp_path / "mostly_aggressive")]
    assert main(["verdict", *dirs]) == 2
    assert "need an output folder (--out DIR)" in capsys.readouterr().err
    assert main(["verdict", *dirs, "--out", str(tmp_path / "both")]) == 0
    back = pd.read_csv(tmp_path / "both" / "verdict.csv")
    assert set(back["mix"]) == {"(pooled)", "mixed", "mostly_aggressive"}
