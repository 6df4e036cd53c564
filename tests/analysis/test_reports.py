"""Reports: files, sections and numbers written from toy benchmark results."""

import math
import shutil

import pandas as pd
import pytest
from toy_episodes import FAIL_SEED, rows_only_episode, toy_episode

from trustcbf_highway.analysis.metrics import METRIC_DOCS
from trustcbf_highway.analysis.reports import (
    format_mean_ci,
    load_and_report,
    trust_classification,
    with_derived_metrics,
    write_report,
)
from trustcbf_highway.analysis.runner import BenchmarkResult, BenchmarkSpec, run_benchmark
from trustcbf_highway.errors import BenchmarkError

SCENARIOS = ("toy/merge-v0", "toy/cross-v0")


def spec(**overrides):
    base = dict(
        scenarios=SCENARIOS,
        controllers=("trust", "fixed:5", "idm"),
        mixes=("mixed", "mostly_aggressive"),
        seeds=(0, 1, 2, FAIL_SEED),
        record_steps=True,
    )
    return BenchmarkSpec(**{**base, **overrides})


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    """A streamed toy run (loky, 2 workers: the episode function must pickle) and its report."""
    out = tmp_path_factory.mktemp("run")
    result = run_benchmark(
        spec(), out_dir=out, episode_fn=toy_episode, n_jobs=2, backend="loky", progress=False
    )
    report = write_report(result, out, title="Toy report")
    return out, result, report


@pytest.fixture(scope="module")
def text(run_dir):
    return run_dir[2].read_text(encoding="utf-8")


def test_files_are_written(run_dir):
    out, _, report = run_dir
    assert report == out / "report.md"
    for name in ("episodes.csv", "summary.csv", "report.md"):
        assert (out / name).stat().st_size > 0
    pytest.importorskip("pyarrow")
    assert (out / "episodes.parquet").exists()
    names = ("outcome_rates", "trust_over_time", "min_h", "example_trajectory_merge-v0",
             "example_trajectory_cross-v0")  # fmt: skip
    for name in names:  # one example trajectory per scenario
        assert (out / "plots" / f"{name}.png").stat().st_size > 1000
    assert not list(out.rglob("*.tmp"))  # atomic writes leave no temporary files


def test_tables_round_trip(run_dir):
    out, result, _ = run_dir
    episodes = pd.read_csv(out / "episodes.csv")
    assert len(episodes) == len(result.episodes)
    assert list(episodes.columns) == list(result.episodes.columns)
    summary = pd.read_csv(out / "summary.csv")
    assert {"success_mean", "success_ci95", "at_fault_collision_mean", "n", "n_errors"} <= set(
        summary.columns
    )
    assert len(summary) == len(SCENARIOS) * 3 * 2
    pytest.importorskip("pyarrow")
    typed = pd.read_parquet(out / "episodes.parquet")
    assert typed["success"].dtype == result.episodes["success"].dtype


def test_sections(text):
    assert text.startswith("# Toy report\n")
    for heading in ("## Run", "## Results", "## Trust classification", "## Figures"):
        assert f"\n{heading}\n" in text
    assert "## Failed episodes" in text and "## Metric definitions" in text
    for scenario in SCENARIOS:
        assert f"### Results — {scenario}" in text
        assert f"### Trust classification — {scenario}" in text
    assert "- episodes: 48 of 48 done, 12 failed" in text


def test_results_table_has_the_metrics_with_cis(text):
    block = text.split("### Results — toy/merge-v0")[1].split("###")[0]
    header = next(line for line in block.splitlines() if line.startswith("| controller"))
    for name in (
        "success",
        "collision",
        "ego-at-fault collision",
        "time to goal [s]",
        "min h",
        "min TTC [s]",
        "intervention",
        "decision p50 [µs]",
        "decision p99 [µs]",
    ):
        assert f"| {name} |" in header
    rows = [line for line in block.splitlines() if line.startswith("| trust |")]
    assert len(rows) == 2  # one per mix
    assert " ± " in rows[0]


def test_trust_section_only_for_controllers_with_finite_rho(text):
    block = text.split("### Trust classification — toy/merge-v0")[1].split("### ")[0]
    assert "| trust |" in block and "| fixed:5 |" in block
    assert "| idm |" not in block  # NaN ρ
    assert "confusion matrix" in text
    assert "| true \\ predicted | cooperative | aggressive | indifferent | total |" in text
    assert "coop-vs-aggr accuracy (acted)" in text
    assert "indifferent false-alarm rate" in text
    assert "time to classify [s]" in text


def test_confusion_counts_match_classification(run_dir, text):
    _, result, _ = run_dir
    classified = trust_classification(result)
    assert classified["predicted"].notna().all()
    sub = classified[
        (classified["scenario"] == "toy/merge-v0") & (classified["controller"] == "trust")
    ]
    n_coop = int((sub["label"] == "cooperative").sum())
    block = text.split("**trust** — confusion matrix")[1]
    coop_row = next(line for line in block.splitlines() if line.startswith("| **cooperative**"))
    assert coop_row.rstrip().endswith(f"| {n_coop} |")


def test_errors_are_grouped_and_listed(text):
    block = text.split("## Failed episodes")[1].split("## Metric definitions")[0]
    assert "12 episode(s) failed" in block
    assert f"RuntimeError: toy failure at seed {FAIL_SEED}" in block
    assert f"`toy-merge-v0__trust__mixed__seed{FAIL_SEED}`" in block


def test_metric_definitions_and_plots(run_dir, text):
    out = run_dir[0]
    block = text.split("## Metric definitions")[1]
    for metric in ("success", "min_h", "min_ttc_s", "solve_time_us_p99"):
        assert f"| `{metric}` | {METRIC_DOCS[metric]} |" in block
    assert "| `at_fault_collision` |" in block
    for link in ("plots/outcome_rates.png", "plots/min_h.png", "plots/trust_over_time.png"):
        assert f"]({link})" in text
        assert (out / link).exists()


def test_report_without_step_records(tmp_path):
    result = run_benchmark(
        spec(record_steps=False, seeds=(0, 1)),
        out_dir=tmp_path,
        episode_fn=rows_only_episode,
        backend="sequential",
        progress=False,
    )
    text = write_report(result, tmp_path).read_text(encoding="utf-8")
    assert "needs the per-step records" in text  # trust section falls back to episode metrics
    assert "trust_accuracy" in text
    assert "Not drawn: no per-step pair records" in text
    assert not (tmp_path / "plots" / "trust_over_time.png").exists()
    assert (tmp_path / "plots" / "outcome_rates.png").exists()
    assert "None: every episode ran." in text


def test_in_memory_result(tmp_path):
    result = run_benchmark(
        spec(seeds=(0,)), episode_fn=toy_episode, backend="sequential", progress=False
    )
    assert result.out_dir is None
    report = write_report(result, tmp_path / "new" / "folder", plots=False)
    text = report.read_text(encoding="utf-8")
    assert "## Figures" not in text
    assert "| trust |" in text


def test_all_failed_and_empty(tmp_path):
    result = run_benchmark(
        spec(seeds=(FAIL_SEED,)), episode_fn=toy_episode, backend="sequential", progress=False
    )
    text = write_report(result, tmp_path).read_text(encoding="utf-8")
    assert "12 episode(s) failed" in text
    assert "Not drawn" in text
    empty = BenchmarkResult(spec=None, episodes=result.episodes.iloc[0:0])
    text = write_report(empty, tmp_path / "empty").read_text(encoding="utf-8")
    assert "No episodes." in text


def test_load_and_report_rebuilds(run_dir, tmp_path):
    out = tmp_path / "copy"
    shutil.copytree(run_dir[0], out)
    (out / "report.md").unlink()
    path = load_and_report(out)
    assert path == out / "report.md"
    assert f"# trustcbf-highway benchmark: {out.name}" in path.read_text(encoding="utf-8")


def test_interrupted_run_lists_missing_tasks(tmp_path):
    run_benchmark(
        spec(seeds=(0,)), out_dir=tmp_path, episode_fn=toy_episode, backend="sequential",
        progress=False,
    )  # fmt: skip
    (tmp_path / "episodes" / "toy-cross-v0__idm__mixed__seed0.json").unlink()
    text = load_and_report(tmp_path, plots=False).read_text(encoding="utf-8")
    assert "1 task(s) have no result yet" in text
    assert "11 of 12 done" in text


def test_load_and_report_errors(tmp_path):
    with pytest.raises(BenchmarkError, match="no such directory"):
        load_and_report(tmp_path / "missing")
    with pytest.raises(BenchmarkError, match="no spec.yaml"):
        load_and_report(tmp_path)
    with pytest.raises(BenchmarkError, match="needs a BenchmarkResult"):
        write_report("not a result", tmp_path)


def test_format_mean_ci():
    assert format_mean_ci(0.66666, 0.123456) == "0.667 ± 0.12"
    assert format_mean_ci(2.0, math.nan) == "2"
    assert format_mean_ci(math.nan, 0.1) == "–"
    assert format_mean_ci(1234.5, 10.0) == "1.23e3 ± 10"


def test_at_fault_collision():
    frame = pd.DataFrame(
        {
            "collided": pd.array([True, True, False, pd.NA], dtype="boolean"),
            "ego_at_fault": pd.array([True, False, pd.NA, pd.NA], dtype="boolean"),
            "error": [None, None, None, "RuntimeError: x"],
        }
    )
    derived = with_derived_metrics(frame)["at_fault_collision"]
    assert derived.iloc[:3].tolist() == [True, False, False]
    assert derived.isna().iloc[3]
    unknown = frame.assign(error=None)  # no error, but the collision itself is unknown
    assert with_derived_metrics(unknown)["at_fault_collision"].isna().iloc[3]


def test_paired_comparison_section_is_the_verdict_table(run_dir, text):
    from trustcbf_highway.analysis.verdict import verdict_table

    _, result, _ = run_dir
    block = text.split("### Paired comparison — toy/merge-v0")[1].split("\n### ")[0]
    table = verdict_table(with_derived_metrics(result.episodes))
    row = table[
        (table["scenario"] == "toy/merge-v0") & (table["controller"] == "trust")
        & (table["mix"] == "(pooled)") & (table["metric"] == "success")
    ].iloc[0]  # fmt: skip
    assert row["baseline"] == "fixed:5"  # the only fixed α of the grid
    assert "against best-fixed = `fixed:5`" in block
    line = next(x for x in block.splitlines() if x.startswith("| **trust** | (pooled) |"))
    assert (
        f"{100 * row['diff']:+.1f} [{100 * row['ci_low']:+.1f}, {100 * row['ci_high']:+.1f}]"
        in line
    )
    assert f"**{row['verdict']}" in line
    assert "| idm | mixed |" in block and "| **idm** | (pooled) |" in block
    assert "| fixed:5 | mixed |" not in block  # a fixed α is a baseline, not a row


def test_paired_csv_holds_both_baselines(run_dir):
    out, _, _ = run_dir
    paired = pd.read_csv(out / "paired.csv")
    assert {"controller", "baseline", "metric", "diff", "ci_low", "ci_high"} <= set(paired.columns)
    assert set(paired["baseline"]) == {"fixed:5"}
    assert set(paired["metric"]) == {"success", "at_fault_collision", "time_to_goal_s"}
    assert set(paired["mix"]) == {"mixed", "mostly_aggressive", "(pooled)"}
    assert (
        len(paired) == 2 * len(SCENARIOS) * 2 * 3 * 3
    )  # baselines × scenarios × ctrls × (mixes + pooled) × metrics


def test_paired_section_lists_only_the_controllers_compared_with_fixed_alphas():
    from trustcbf_highway.analysis.reports import _paired_section, _paired_tables, _verdicts

    rows = []
    for ctrl, succ in (("fixed:1", [1, 0, 0]), ("fixed:3", [1, 1, 0]), ("trust-road", [1, 1, 1])):
        for seed, s in enumerate(succ):
            rows.append({
                "scenario": "s", "mix": "m", "controller": ctrl, "seed": seed, "ego": 0,
                "success": bool(s), "collided": not s, "ego_at_fault": ctrl == "fixed:1",
                "time_to_goal_s": 10.0 if s else math.nan, "error": None,
            })  # fmt: skip
    frame = pd.DataFrame(rows)
    paired = _paired_tables(frame)
    assert set(paired["baseline_rule"]) == {"best-fixed", "safest-fixed"}
    lines = _paired_section(_verdicts(frame, paired), "s", frame)
    assert lines[0] == "### Paired comparison — s: against best-fixed = `fixed:3`"
    table = [x for x in lines if x.startswith("| **trust-road**")]
    # safest = best: fixed:3 has no at-fault crash, fixed:1 has two
    assert len(table) == 1 and table[0].startswith("| **trust-road** | (pooled) = m | +33.3 [")
    assert "| fixed:3 | 66.7 % | 0.00 % | – | yes | safest, best |" in lines


def test_rates_get_wilson_intervals_inside_0_1(run_dir):
    from trustcbf_highway.analysis.reports import format_summary_cell

    _, result, _ = run_dir
    table = result.summary(("scenario", "controller", "mix"), ["success", "min_h"])
    assert {"success_lo", "success_hi"} <= set(table.columns)
    assert "min_h_lo" not in table.columns  # not a rate
    ok = table.dropna(subset=["success_lo"])
    assert ((ok["success_lo"] >= 0) & (ok["success_hi"] <= 1)).all()
    assert ((ok["success_lo"] <= ok["success_mean"]) & (ok["success_mean"] <= ok["success_hi"])).all()
    row = {"success_mean": 0.0, "success_ci95": 0.0, "success_lo": 0.0, "success_hi": 0.4}
    assert format_summary_cell(row, "success") == "0 [0, 0.4]"
    assert format_summary_cell({"x_mean": 2.0, "x_ci95": 0.5}, "x") == "2 ± 0.5"
