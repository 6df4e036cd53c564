"""Command line, in process through ``main(argv)``: every command end to end on tiny grids."""

import re
import subprocess
import sys

import pandas as pd
import pytest
import yaml

from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark
from trustcbf_highway.cli import build_parser, main
from trustcbf_highway.safety_filter import RL_ENV_IDS
from trustcbf_highway.scenarios.registry import ENV_IDS

COMMANDS = ("envs", "bench", "report", "paper")


def toy_rows(task):
    return [{"ego": 0, "success": task.seed % 2 == 0, "collided": False, "min_h": 0.5 + task.seed}]


def one_error_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("trustcbf-highway: error: ")
    assert "Traceback" not in err
    return lines[0]


# -- help ----------------------------------------------------------------------------------------
def test_help(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("usage: trustcbf-highway")
    for command in COMMANDS:
        assert command in out


@pytest.mark.parametrize("command", COMMANDS)
def test_help_of_each_command(command, capsys):
    assert main([command, "--help"]) == 0
    out = capsys.readouterr().out
    assert out.startswith(f"usage: trustcbf-highway {command}")


def test_bench_help_names_the_presets(capsys):
    main(["bench", "--help"])
    out = capsys.readouterr().out
    assert "quick:" in out and "standard:" in out and "--seed-list" in out


def test_python_dash_m():
    proc = subprocess.run(
        [sys.executable, "-m", "trustcbf_highway", "--help"], capture_output=True, text=True
    )
    assert proc.returncode == 0 and "usage: trustcbf-highway" in proc.stdout


# -- bad input: exit 2, one line -----------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["bench", "--scenarios", "merge", "--controllers", "trsut"], "unknown controller 'trsut'; did you mean 'trust'?"),
        (["bench", "--scenarios", "merge", "--controllers", "fixed:-1"], "must be a positive number"),
        (["bench", "--scenarios", "mrge"], "unknown scenario 'mrge'; did you mean 'merge'?"),
        (["bench", "--scenarios", "merge", "--mixes", "mxed"], "unknown traffic mix 'mxed'; did you mean 'mixed'?"),
        (["bench", "--preset", "quik"], "invalid choice: 'quik'"),
        (["bench", "--scenarios", "merge", "--seeds", "0"], "expected a positive integer"),
        (["bench", "--scenarios", "merge", "--seed-list", "1,x"], "cannot read seeds 'x'"),
        (["bench", "--scenarios", "merge", "--seeds", "100,...,139"], "cannot read seeds '...'"),
        (["bench", "--scenarios", "merge", "--seeds", "9-3"], "runs backwards"),
        (["bench", "--scenarios", "merge", "--env", "intersection.destination=o2"], "not in this grid"),
        (["bench", "--scenarios", "merge", "--backend", "spark"], "invalid choice: 'spark'"),
        (["bench", "--config", "missing.yaml"], "config file 'missing.yaml' does not exist"),
        (["bench"], "no scenarios: give --scenarios, --preset or a --config file"),
        (["report", "no/such/dir"], "no such directory"),
        (["report"], "the following arguments are required: DIR"),
        (["frobnicate"], "invalid choice: 'frobnicate'"),
        ([], "the following arguments are required: COMMAND"),
    ],
)  # fmt: skip
def test_bad_input_exits_2_with_one_line(argv, match, capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert match in one_error_line(captured.err)
    assert not list(tmp_path.iterdir())  # nothing was written


def test_unknown_env_key_is_refused_before_running(tmp_path, capsys):
    argv = [
        "bench",
        "--scenarios",
        "merge",
        "--env",
        "vehicle_count=3",
        "--out",
        str(tmp_path / "r"),
    ]
    assert main(argv) == 2
    line = one_error_line(capsys.readouterr().err)
    assert "unknown key 'vehicle_count'" in line and "did you mean" in line
    assert not (tmp_path / "r").exists()


def test_every_episode_failing_exits_1(tmp_path, capsys, monkeypatch):
    import gymnasium

    def broken_make(*args, **kwargs):
        raise RuntimeError("no simulator today")

    monkeypatch.setattr(gymnasium, "make", broken_make)
    argv = ["bench", "--scenarios", "merge", "--controllers", "idm", "--seeds", "2",
            "--backend", "sequential", "--no-progress", "--out", str(tmp_path)]  # fmt: skip
    assert main(argv) == 1
    line = one_error_line(capsys.readouterr().err)
    assert "every episode failed (first: RuntimeError: no simulator today)" in line
    assert "RuntimeError: no simulator today" in (tmp_path / "report.md").read_text()


def test_report_of_a_folder_without_run(tmp_path, capsys):
    assert main(["report", str(tmp_path)]) == 2
    assert "no spec.yaml" in one_error_line(capsys.readouterr().err)


def test_different_spec_in_out_dir_names_the_flag(tmp_path, capsys):
    run_benchmark(
        BenchmarkSpec(scenarios=("trustcbf/merge-v0",), controllers=("idm",), episodes=1),
        out_dir=tmp_path, episode_fn=toy_rows, backend="sequential", progress=False,
    )  # fmt: skip
    argv = ["bench", "--scenarios", "merge", "--controllers", "trust", "--out", str(tmp_path)]
    assert main([*argv, "--no-progress"]) == 2
    assert "--overwrite" in one_error_line(capsys.readouterr().err)


def test_version(capsys):
    from trustcbf_highway import __version__

    with pytest.raises(SystemExit) as exc:
        build_parser().parse_args(["--version"])
    assert exc.value.code == 0
    assert capsys.readouterr().out.strip() == f"trustcbf-highway {__version__}"
    assert main(["--version"]) == 0


def test_runtime_failure_exits_1(monkeypatch, capsys):
    from trustcbf_highway import cli
    from trustcbf_highway.errors import SolverError

    def broken(args):
        raise SolverError("daqp exploded")

    monkeypatch.setattr(cli, "_cmd_envs", broken)
    assert main(["envs"]) == 1
    assert "daqp exploded" in one_error_line(capsys.readouterr().err)


# -- spec building -------------------------------------------------------------------------------
def test_seed_sets_on_the_command_line():
    assert spec_of(["--scenarios", "merge", "--seeds", "100-102"]).seeds == (100, 101, 102)
    assert spec_of(["--scenarios", "merge", "--seeds", "3"]).seeds == (0, 1, 2)
    assert spec_of(["--scenarios", "merge", "--seed-list", "0-1,7"]).seeds == (0, 1, 7)


def test_scoped_env_key_on_the_command_line():
    spec = spec_of(["--scenarios", "merge,intersection", "--env", "intersection.destination=o2"])
    configs = {t.scenario: t.env_config for t in spec.tasks()}
    assert configs["trustcbf/intersection-v0"]["destination"] == "o2"
    assert "destination" not in configs["trustcbf/merge-v0"]


def spec_of(argv):
    from trustcbf_highway.cli import bench_spec

    return bench_spec(build_parser().parse_args(["bench", *argv]))


def test_quick_preset_spec():
    spec = spec_of(["--preset", "quick"])
    assert spec.scenarios == ("trustcbf/merge-v0", "trustcbf/intersection-v0")
    assert spec.controllers == ("none", "fixed:5", "trust-road", "tactical")
    assert list(spec.mixes) == ["mostly_aggressive"]
    assert spec.seeds == (5, 6, 7)
    assert spec.record_steps


def test_standard_preset_spec():
    spec = spec_of(["--preset", "standard"])
    assert len(spec) == 3 * 7 * 3 * 10
    assert spec.controllers[0] == "tactical"  # the recommended CBF ego beside the Euclidean ones
    assert set(spec.scenarios) == {
        "trustcbf/merge-v0",
        "trustcbf/merge-main-v0",
        "trustcbf/intersection-v0",
    }


def test_flags_override_config_which_overrides_preset(tmp_path):
    config = tmp_path / "grid.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "scenarios": ["intersection"],
                "controllers": ["none"],
                "seeds": [4, 5],
                "duration_s": 7,
            }
        )
    )
    spec = spec_of(["--preset", "quick", "--config", str(config), "--controllers", "trust,idm"])
    assert spec.scenarios == ("trustcbf/intersection-v0",)  # short names work in files too
    assert spec.controllers == ("trust", "idm")  # flag over file
    assert spec.seeds == (4, 5)  # file over preset's episodes
    assert spec.duration_s == 7.0
    assert spec.vehicles_count == 8  # preset kept
    spec = spec_of(
        ["--config", str(config), "--seeds", "2", "--vehicles", "3", "--env", "solver=cvxpy",
         "--no-steps"]
    )  # fmt: skip
    assert spec.seeds == (0, 1) and spec.vehicles_count == 3
    assert dict(spec.env_config) == {"solver": "cvxpy"}
    assert not spec.record_steps


def test_scenario_names():
    spec = spec_of(["--scenarios", "merge,merge-main,trustcbf/intersection-v0", "--seed-list", "3"])
    assert spec.scenarios == (
        "trustcbf/merge-v0",
        "trustcbf/merge-main-v0",
        "trustcbf/intersection-v0",
    )
    assert spec.seeds == (3,)


# -- commands end to end -------------------------------------------------------------------------
def test_envs_lists_the_ids(capsys):
    assert main(["envs"]) == 0
    out = capsys.readouterr().out
    for env_id in ENV_IDS:
        assert f"\n{env_id} " in f"\n{out}"
    assert "controller" in out and "vehicles_count" in out and "policy_frequency" in out
    assert main(["envs", "--ids"]) == 0
    assert capsys.readouterr().out.split() == [*ENV_IDS, *RL_ENV_IDS]
    assert main(["envs", "merge"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("trustcbf/merge-v0 (short name: merge)")
    assert re.search(r"\n    controller +'trust-road' ", out)  # the env default in the vocabulary


def test_envs_shows_rl_ids_and_full_defaults(capsys):
    from trustcbf_highway.scenarios.registry import describe_env

    assert main(["envs", "intersection-rl-v0"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("trustcbf/intersection-rl-v0 (trustcbf/intersection-v0 with action_mode")
    assert re.search(r"\n    action_mode +'reference' ", out)
    shown: dict[str, str] = {}  # key -> its default as printed, continuation lines joined
    key = col = None
    for line in out.splitlines():
        m = re.match(r"    (\S+)( +)", line)
        if m:
            key, col = m.group(1), m.end()
            shown[key] = line[col : col + 36]  # padded to 36 when it fits on one line
        elif key is not None and line.startswith(" " * col) and line.strip():
            shown[key] += line[col:].rstrip()  # a continuation: the first chunk was full
    for key, default, _ in describe_env("trustcbf/intersection-v0"):
        if key not in ("controller", "action_mode"):
            assert shown[key].rstrip() == repr(default).rstrip(), key  # in full, never cut
    assert main(["envs", "nope-v0"]) == 2


def test_report_command(tmp_path, capsys):
    run_benchmark(
        BenchmarkSpec(scenarios=("toy/a-v0",), controllers=("trust", "idm"), episodes=3),
        out_dir=tmp_path, episode_fn=toy_rows, backend="sequential", progress=False,
    )  # fmt: skip
    assert main(["report", str(tmp_path), "--title", "Mine"]) == 0
    out = capsys.readouterr().out
    assert out.strip() == f"report: {tmp_path / 'report.md'}"
    text = (tmp_path / "report.md").read_text(encoding="utf-8")
    assert text.startswith("# Mine\n")
    assert (tmp_path / "summary.csv").exists() and (tmp_path / "plots" / "min_h.png").exists()


def test_paper_command(tmp_path, capsys):
    assert main(["paper", "--out", str(tmp_path), "--duration", "1"]) == 0
    out = capsys.readouterr().out
    assert f"report: {tmp_path / 'paper.md'}" in out
    table = pd.read_csv(tmp_path / "paper.csv")
    assert len(table) == 6
    assert set(table["controller"]) == {"trust", "fixed:0.8", "fixed:5"}
    assert set(table["layout"]) == {"head_on", "behind"}
    assert {"goals_reached", "min_h", "final_error_m_robot1"} <= set(table.columns)
    for name in table["figure"]:
        assert (tmp_path / name).stat().st_size > 1000
    text = (tmp_path / "paper.md").read_text(encoding="utf-8")
    assert "| controller | layout | goals reached |" in text
    assert "](paper_trust_0.8_head_on.png)" in text


def test_bench_real_env(tmp_path, capsys):
    out = tmp_path / "run"
    argv = [
        "bench", "--scenarios", "merge", "--controllers", "trust,idm", "--seeds", "1",
        "--duration", "3", "--vehicles", "3", "--backend", "sequential", "--no-progress",
        "--out", str(out),
    ]  # fmt: skip
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert f"report: {out / 'report.md'}" in captured.out
    assert "scenario" in captured.out and "merge-v0" in captured.out
    assert "2 episodes in" in captured.out and "resumed" not in captured.out
    episodes = pd.read_csv(out / "episodes.csv")
    assert len(episodes) == 2 and episodes["error"].isna().all(), episodes["error"].tolist()
    text = (out / "report.md").read_text(encoding="utf-8")
    assert "### Results — trustcbf/merge-v0" in text
    # again: everything is on disk, so the run resumes and only the report is rebuilt
    assert main(argv) == 0
    assert "(0 failed, 2 of them resumed from" in capsys.readouterr().out


def test_sigterm_stops_like_ctrl_c(tmp_path):
    import signal
    import time

    code = (
        "import time, trustcbf_highway.cli as c\n"
        "def slow(args):\n"
        "    print('started', flush=True); time.sleep(60); return 0\n"
        "c._cmd_envs = slow\n"
        "raise SystemExit(c.main(['envs']))\n"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)  # fmt: skip
    assert proc.stdout.readline().strip() == "started"
    time.sleep(0.2)
    proc.send_signal(signal.SIGTERM)
    out, err = proc.communicate(timeout=30)
    assert proc.returncode == 130
    assert "interrupted; run the same command again to resume" in one_error_line(err)


def _headline_rows(task):
    reached = task.seed % 2 == 0
    return [{
        "ego": 0, "success": reached, "collided": task.seed == 1, "ego_at_fault": task.seed == 1,
        "stuck": task.seed == 3, "blocked_by": "wreck" if task.seed == 3 else None,
        "mean_speed_mps": 10.0 + task.seed, "time_to_goal_s": 8.0 + task.seed if reached else None,
    }]  # fmt: skip


def test_report_tables_writes_and_prints_the_headline(tmp_path, capsys):
    run_benchmark(
        BenchmarkSpec(scenarios=("toy/a-v0",), controllers=("trust", "idm"), episodes=4),
        out_dir=tmp_path, episode_fn=_headline_rows, backend="sequential", progress=False,
    )  # fmt: skip
    assert main(["report", str(tmp_path), "--tables"]) == 0
    out = capsys.readouterr().out
    text = (tmp_path / "tables.md").read_text(encoding="utf-8")
    assert text.rstrip() in out and not (tmp_path / "report.md").exists()
    row = next(line for line in text.splitlines() if line.startswith("| trust |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    # seeds 0-3: success on 0 and 2, an at-fault crash on 1, seed 3 stuck behind a wreck
    assert cells[2:] == ["4", "2/4 = 0.50 [0.15, 0.85]", "2/3", "1/4", "1/4", "11.5",
                         "9.0 (2 reached)"]  # fmt: skip
    # the published folders keep only episodes.csv: the tables come from it
    import shutil

    assert main(["report", str(tmp_path), "--no-plots"]) == 0  # writes episodes.csv
    shutil.rmtree(tmp_path / "episodes")
    (tmp_path / "tables.md").unlink()
    assert main(["report", str(tmp_path), "--tables"]) == 0
    assert "From `episodes.csv`." in (tmp_path / "tables.md").read_text(encoding="utf-8")


def test_report_tables_of_an_empty_run_says_so(tmp_path, capsys):
    from trustcbf_highway.analysis.store import _write_spec

    _write_spec(
        tmp_path / "spec.yaml",
        BenchmarkSpec(scenarios=("toy/a-v0",), controllers=("idm",), episodes=1),
    )
    assert main(["report", str(tmp_path), "--tables"]) == 2
    assert "holds no finished episode" in one_error_line(capsys.readouterr().err)


def test_a_closed_stdout_pipe_stops_quietly():
    """``trustcbf-highway envs | head -1``: no error text when the reader goes away."""
    import subprocess
    import sys

    proc = subprocess.Popen([sys.executable, "-m", "trustcbf_highway", "envs"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)  # fmt: skip
    proc.stdout.close()  # before the child has imported anything: its first print fails
    err = proc.stderr.read().decode()
    code = proc.wait(timeout=120)
    assert "Broken pipe" not in err and "Traceback" not in err
    assert code in (0, 1)


def test_verdict_help_has_no_doubled_percent(capsys):
    from trustcbf_highway.cli import main

    assert main(["verdict", "--help"]) == 0
    assert "%%" not in capsys.readouterr().out
