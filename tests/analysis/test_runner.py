"""Benchmark runner: grid expansion, parallel backends, failures, streaming and resume.

The episode functions are toy, picklable top-level functions whose metrics depend on the task
alone, so every backend and worker count must give the same frames.
"""

import json
import math
import pickle
import zlib

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest

from trustcbf_highway.analysis.metrics import episode_metrics, step_records
from trustcbf_highway.analysis.runner import (
    MIX_PRESETS,
    BenchmarkResult,
    BenchmarkSpec,
    EpisodeOutcome,
    EpisodeTask,
    parse_controller,
    resolve_mixes,
    run_benchmark,
    run_episode,
)
from trustcbf_highway.errors import BenchmarkError, ConfigError

FAIL_SEED = 3


def _unit(task, salt):
    """A deterministic number in [0, 1) from the task (crc32: str hashes differ per process)."""
    return zlib.crc32(f"{task.key}/{salt}".encode()) / 2**32


def toy_episode(task):
    """Two egos with metrics fabricated from the task."""
    return [
        {
            "ego": e,
            "collided": _unit(task, e) < 0.3,
            "success": _unit(task, e) >= 0.3,
            "min_ttc_s": 1.0 + 4.0 * _unit(task, (e, "ttc")),
            "time_to_goal_s": math.nan if _unit(task, e) < 0.3 else 10 + task.seed,
            "fallback_steps": task.seed + e,
        }
        for e in (0, 1)
    ]


def failing_episode(task):
    if task.seed == FAIL_SEED and task.controller == "none":
        raise RuntimeError(f"boom at seed {task.seed}")
    return toy_episode(task)


class Stop(BaseException):
    """Stands for a kill: not an Exception, so the runner does not record it."""


def stopping_episode(task):
    if task.seed >= 2:
        raise Stop
    return toy_episode(task)


def recording_episode(task):
    """Builds contract-shaped step infos and runs the real metric pipeline."""
    speed = 5.0 + task.seed
    infos = [
        {
            "time_s": 0.5 * k,
            "egos": [
                {
                    "ego": 0,
                    "controller": task.controller.split(":")[0],
                    "speed_mps": speed,
                    "u": [0.1 * k, 0.0],
                    "u_ref": [0.0, 0.0],
                    "qp_status": "optimal",
                    "goal_reached": k >= 4,
                    "neighbours": [
                        {"id": 1, "label": "aggressive", "rho": -0.2, "h": 1.0 / k, "ttc_s": 9.0}
                    ],
                }
            ],
        }
        for k in range(1, 6)
    ]
    ego_steps, pair_steps = step_records(infos, task.key)
    return EpisodeOutcome(
        task,
        rows=episode_metrics(ego_steps, pair_steps, 0.5).drop(columns="episode").to_dict("records"),
        ego_steps=ego_steps,
        pair_steps=pair_steps,
    )


def small_spec(**overrides):
    base = dict(
        scenarios=("toy-merge-v0", "toy-cross-v0"),
        controllers=("trust", "fixed:0.5", "none"),
        mixes=("mixed", "mostly_aggressive"),
        episodes=4,
    )
    return BenchmarkSpec(**{**base, **overrides})


def run(spec, **kwargs):
    kwargs.setdefault("episode_fn", toy_episode)
    kwargs.setdefault("progress", False)
    return run_benchmark(spec, **kwargs)


@pytest.fixture(scope="module")
def reference():
    return run(small_spec(), backend="sequential")


# -- the spec ----------------------------------------------------------------------------------
def test_tasks_are_the_cartesian_product_in_a_fixed_order():
    spec = small_spec()
    tasks = spec.tasks()
    assert len(tasks) == len(spec) == 2 * 3 * 2 * 4
    assert tasks[0].key == "toy-merge-v0__trust__mixed__seed0"
    assert tasks[5].key == "toy-merge-v0__trust__mostly_aggressive__seed1"
    assert tasks[9].key == "toy-merge-v0__fixed-0.5__mixed__seed1"
    assert len({t.key for t in tasks}) == len(tasks)
    assert tasks == small_spec().tasks()


def test_task_env_config_and_pickling():
    spec = small_spec(duration_s=20, vehicles_count=6, env_config={"lanes_count": 2})
    task = spec.tasks()[9]
    assert task.make_config() == {
        "lanes_count": 2,
        "controller": "fixed",
        "alpha": 0.5,
        "traffic_mix": MIX_PRESETS["mixed"],
        "vehicles_count": 6,
        "duration": 20.0,
    }
    assert "alpha" not in spec.tasks()[0].make_config()
    assert pickle.loads(pickle.dumps(task)) == task
    assert pickle.loads(pickle.dumps(run_episode)) is run_episode


@pytest.mark.parametrize(
    ("name", "match"),
    [
        ("trsut", "unknown controller 'trsut'; did you mean 'trust'"),
        ("fixd:5", "did you mean 'fixed:5'"),
        ("fixed:abc", "must be a positive number, e.g. 'fixed:5', got 'abc'"),
        ("fixed:0", "must be a positive number"),
        ("fixed:nan", "must be a positive number"),
        ("fixed", "needs its rate"),
        ("none:1", "takes no ':' parameter"),
        ("idm:2", "takes no ':' parameter"),
        ("trust:x", "the rate after 'trust:' must be a positive number, e.g. 'trust:5', got 'x'"),
        ("trust-road:-1", "the rate after 'trust-road:' must be a positive number"),
        (
            "pidcontrol",
            "valid controllers are 'trust', 'trust-road', 'fixed:<alpha>', 'none', 'idm'",
        ),
    ],
)
def test_bad_controller_names_raise_config_error(name, match):
    with pytest.raises(ConfigError, match=match):
        small_spec(controllers=("trust", name))


def test_parse_controller():
    assert parse_controller("fixed:5").env_config() == {"controller": "fixed", "alpha": 5.0}
    assert parse_controller("idm").env_config() == {"controller": "idm"}
    assert parse_controller("trust:2").env_config() == {"controller": "trust", "alpha": 2.0}
    assert parse_controller("trust-road:2").env_config() == {
        "controller": "trust", "trust_model": "road", "alpha": 2.0,
    }  # fmt: skip
    assert parse_controller("trust-road").env_config() == {
        "controller": "trust", "trust_model": "road",
    }  # fmt: skip
    with pytest.raises(ConfigError, match="the same twice"):
        small_spec(controllers=("fixed:5", "fixed:5.0"))


def test_mixes_resolve_presets_and_validate_fractions():
    assert resolve_mixes(["mostly_cooperative"]) == {
        "mostly_cooperative": MIX_PRESETS["mostly_cooperative"]
    }
    custom = {"attack": {"aggressive": 0.5, "indifferent": 0.5}, "calm": "mostly_cooperative"}
    assert resolve_mixes(custom)["calm"] == MIX_PRESETS["mostly_cooperative"]
    with pytest.raises(ConfigError, match="did you mean 'mixed'"):
        small_spec(mixes=("mixd",))
    with pytest.raises(ConfigError, match="did you mean 'aggressive'"):
        small_spec(mixes={"m": {"agressive": 1.0}})
    with pytest.raises(ConfigError, match="must sum to 1, got 0.9"):
        small_spec(mixes={"m": {"aggressive": 0.5, "cooperative": 0.4}})


def test_seeds_episodes_and_env_config_are_validated():
    assert small_spec(episodes=None, seeds=(7, 9)).seeds == (7, 9)
    with pytest.raises(ConfigError, match="needs seeds"):
        small_spec(episodes=None)
    with pytest.raises(ConfigError, match="not both"):
        small_spec(seeds=(1, 2))
    with pytest.raises(ConfigError, match="the same twice"):
        small_spec(episodes=None, seeds=(1, 1))
    with pytest.raises(ConfigError, match="may not set 'duration'"):
        small_spec(env_config={"duration": 3})
    with pytest.raises(ConfigError, match="did you mean 'episodes'"):
        BenchmarkSpec.from_dict({"scenarios": ["x"], "epsiodes": 3})


# -- running -----------------------------------------------------------------------------------
def test_episodes_frame_is_tidy(reference):
    frame = reference.episodes
    assert list(frame.columns[:6]) == ["episode", "scenario", "controller", "mix", "seed", "ego"]
    assert frame.columns[-1] == "error"
    assert len(frame) == 2 * len(small_spec())
    assert not frame.duplicated(["episode", "ego"]).any()
    assert frame["collided"].dtype == "boolean" and frame["fallback_steps"].dtype == "Int64"
    assert frame["error"].isna().all() and reference.errors.empty
    assert reference.steps is None


def test_one_and_two_loky_workers_give_equal_frames(reference):
    spec = small_spec()
    one = run(spec, n_jobs=1)
    two = run(spec, n_jobs=2)
    pd.testing.assert_frame_equal(one.episodes, reference.episodes)
    pd.testing.assert_frame_equal(two.episodes, reference.episodes)


def _backend_available(backend):
    """(available, reason): the distributed backends are optional extras ([dist])."""
    module = {"dask": "dask.distributed", "ray": "ray"}.get(backend)
    if module is None:
        return True, ""
    try:
        __import__(module)
    except ImportError:
        return False, f"{module} cannot be imported: pip install 'trustcbf-highway[dist]'"
    return True, ""


@pytest.mark.parametrize("backend", ["sequential", "loky", "dask", "ray"])
def test_backend_matrix_gives_the_same_table_and_streams(backend, reference, tmp_path):
    ok, reason = _backend_available(backend)
    if not ok:
        pytest.skip(reason)
    spec = small_spec(scenarios=("toy-merge-v0",), controllers=("trust", "none"))
    result = run(spec, backend=backend, n_jobs=2, out_dir=tmp_path)
    expected = reference.episodes[
        (reference.episodes["scenario"] == "toy-merge-v0")
        & reference.episodes["controller"].isin(["trust", "none"])
    ].reset_index(drop=True)
    pd.testing.assert_frame_equal(result.episodes, expected)
    # every episode was streamed to its own file, and a rerun resumes them all
    assert len(list((tmp_path / "episodes").glob("*.json"))) == len(spec)
    again = run(spec, backend=backend, n_jobs=2, out_dir=tmp_path)
    assert again.resumed == len(spec)
    pd.testing.assert_frame_equal(again.episodes, expected)


def test_dask_cluster_gives_the_loky_frame(reference):
    distributed = pytest.importorskip("dask.distributed")
    with (
        distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        distributed.Client(cluster) as client,
    ):
        result = run(small_spec(), backend="dask", dask_client=client)
    pd.testing.assert_frame_equal(result.episodes, reference.episodes)


def test_dask_without_a_client_starts_and_stops_a_local_cluster(reference):
    pytest.importorskip("dask.distributed")
    spec = small_spec(scenarios=("toy-merge-v0",))
    result = run(spec, backend="dask", n_jobs=2)
    expected = reference.episodes[reference.episodes["scenario"] == "toy-merge-v0"]
    pd.testing.assert_frame_equal(result.episodes, expected.reset_index(drop=True))


def test_a_failing_episode_is_recorded_and_the_others_complete(tmp_path):
    spec = small_spec()
    result = run(spec, episode_fn=failing_episode, n_jobs=2, out_dir=tmp_path)
    failed = result.errors
    # seed 3 of "none" fails in 2 scenarios × 2 mixes; a failed episode is one row
    assert failed["episode"].nunique() == len(failed) == 4
    assert set(failed["controller"]) == {"none"} and set(failed["seed"]) == {FAIL_SEED}
    assert failed["error"].str.startswith("RuntimeError: boom at seed 3").all()
    assert "failing_episode" in failed["error"].iloc[0]  # the traceback names the function
    assert failed["ego"].isna().all() and failed["collided"].isna().all()
    ok = result.episodes[result.episodes["error"].isna()]
    assert len(ok) == 2 * (len(spec) - 4)
    record = json.loads((tmp_path / "episodes" / f"{failed['episode'].iloc[0]}.json").read_text())
    assert record["rows"] == [] and record["error"].startswith("RuntimeError")


def test_failures_count_per_summary_group(tmp_path):
    result = run(small_spec(), episode_fn=failing_episode, backend="sequential")
    summary = result.summary(by=("controller",))
    assert summary.set_index("controller").loc["none", "n_errors"] == 4
    assert summary.set_index("controller").loc["none", "n"] == 2 * (16 - 4)


def test_resume_after_a_kill_completes_without_duplicates(tmp_path, reference):
    spec = small_spec()
    with pytest.raises(Stop):
        run(spec, episode_fn=stopping_episode, backend="sequential", out_dir=tmp_path)
    written = sorted(p.name for p in (tmp_path / "episodes").iterdir())
    assert written == [f"{t.key}.json" for t in spec.tasks()[:2]]
    assert BenchmarkResult.load(tmp_path).missing == tuple(t.key for t in spec.tasks()[2:])

    resumed = run(spec, out_dir=tmp_path, n_jobs=2, episode_fn=toy_episode)
    assert len(list((tmp_path / "episodes").glob("*.json"))) == len(spec)
    pd.testing.assert_frame_equal(resumed.episodes, reference.episodes)
    assert resumed.resumed == 2  # the two episodes written before the kill
    pd.testing.assert_frame_equal(BenchmarkResult.load(tmp_path).episodes, reference.episodes)
    # a third run finds everything done and runs nothing (stopping_episode would raise)
    again = run(spec, out_dir=tmp_path, episode_fn=stopping_episode, backend="sequential")
    pd.testing.assert_frame_equal(again.episodes, reference.episodes)
    assert again.resumed == len(spec)


def test_resume_refuses_a_different_spec_unless_overwrite(tmp_path):
    spec = small_spec(episodes=2)
    run(spec, out_dir=tmp_path, backend="sequential")
    assert BenchmarkSpec.from_file(tmp_path / "spec.yaml") == spec
    other = small_spec(episodes=3, duration_s=5.0)
    with pytest.raises(BenchmarkError, match=r"different BenchmarkSpec \(differs in: .*duration_s"):
        run(other, out_dir=tmp_path, backend="sequential")
    with pytest.raises(BenchmarkError, match=r"differs in: seeds"):  # fewer seeds: not a growth
        run(small_spec(episodes=1), out_dir=tmp_path, backend="sequential")
    result = run(other, out_dir=tmp_path, backend="sequential", overwrite=True)
    assert len(result.episodes) == 2 * len(other)
    assert len(list((tmp_path / "episodes").glob("*.json"))) == len(other)


def test_refuses_a_foreign_non_empty_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    with pytest.raises(BenchmarkError, match="holds no spec.yaml"):
        run(small_spec(episodes=1), out_dir=tmp_path, backend="sequential")


def test_retry_errors_reruns_only_failed_episodes(tmp_path, reference):
    spec = small_spec()
    run(spec, out_dir=tmp_path, episode_fn=failing_episode, backend="sequential")
    fixed = run(spec, out_dir=tmp_path, backend="sequential", retry_errors=True)
    pd.testing.assert_frame_equal(fixed.episodes, reference.episodes)


@pytest.mark.parametrize("fmt", ["parquet", "csv.gz"])
def test_recorded_steps_stream_to_disk_and_load_back(tmp_path, fmt):
    spec = small_spec(controllers=("trust", "idm"), episodes=2, record_steps=True, steps_format=fmt)
    memory = run(spec, episode_fn=recording_episode, backend="sequential")
    disk = run(spec, episode_fn=recording_episode, n_jobs=2, out_dir=tmp_path)
    suffix = ".parquet" if fmt == "parquet" else ".csv.gz"
    assert (tmp_path / "steps" / f"{spec.tasks()[0].key}{suffix}").exists()
    assert (tmp_path / "pairs" / f"{spec.tasks()[0].key}{suffix}").exists()
    assert not list(tmp_path.rglob("*.tmp"))
    pd.testing.assert_frame_equal(memory.episodes, disk.episodes)
    assert len(memory.steps) == 5 * len(spec) and len(memory.pairs) == 5 * len(spec)
    pd.testing.assert_frame_equal(memory.steps, disk.steps, check_dtype=fmt == "parquet")
    loaded = BenchmarkResult.load(tmp_path)
    pd.testing.assert_frame_equal(loaded.pairs, disk.pairs, check_dtype=False)
    assert loaded.episodes["time_to_goal_s"].eq(2.0).all()
    assert loaded.episodes["trust_accuracy"].eq(1.0).all()


class ContractEnv(gym.Env):
    """A stand-in env that reports docs/contracts.md's info["trustcbf"] (seeded, 5 Hz)."""

    observation_space = gym.spaces.Box(-1.0, 1.0, (1,), dtype=np.float32)
    action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)

    def __init__(self, config=None):
        self.config = {"policy_frequency": 5, "duration": 2.0, **(config or {})}
        self.time = 0.0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.time = 0.0
        self.speed = float(self.np_random.uniform(5.0, 15.0))
        return np.zeros(1, dtype=np.float32), {}

    def step(self, action):
        assert np.all(action == 0)
        self.time += 1.0 / self.config["policy_frequency"]
        ego = {
            "ego": 0,
            "controller": self.config["controller"],
            "speed_mps": self.speed,
            "u": [0.0, 0.0],
            "u_ref": [0.0, 0.0],
            "qp_status": "optimal",
            "goal_reached": self.time >= 1.0 - 1e-9,
            "neighbours": [
                {"id": 1, "label": label, "rho": 0.5 if label == "cooperative" else -0.5}
                for label, share in self.config["traffic_mix"].items()
                if share > 0.5
            ],
        }
        info = {"trustcbf": {"time_s": self.time, "egos": [ego], "collisions": []}}
        truncated = self.time >= self.config["duration"] - 1e-9
        return np.zeros(1, dtype=np.float32), 0.0, False, truncated, info


if "TrustcbfTestContract-v0" not in gym.registry:
    gym.register(id="TrustcbfTestContract-v0", entry_point=ContractEnv)


def test_run_episode_drives_an_env_that_keeps_the_contract():
    spec = small_spec(
        scenarios=("TrustcbfTestContract-v0",),
        controllers=("fixed:2", "trust"),
        mixes=("mostly_cooperative", "mostly_aggressive"),
        episodes=2,
        duration_s=3.0,
        record_steps=True,
    )
    result = run_benchmark(spec, backend="sequential", progress=False)
    frame = result.episodes
    assert frame["error"].isna().all(), frame["error"].dropna().tolist()
    assert frame["success"].all() and frame["time_to_goal_s"].eq(1.0).all()
    assert frame["trust_accuracy"].eq(1.0).all()  # the mix decides the one neighbour's label
    steps = result.steps
    assert len(steps) == 15 * len(spec)  # 3 s at 5 Hz
    assert set(steps["controller"]) == {"fixed", "trust"}
    again = run_benchmark(spec, backend="sequential", progress=False)
    pd.testing.assert_frame_equal(again.episodes, frame)  # the seed alone decides


def test_run_episode_catches_any_error():
    task = EpisodeTask("CartPole-v1", "trust", "mixed", MIX_PRESETS["mixed"], seed=0)
    outcome = run_episode(task)  # CartPole takes no config= keyword
    assert outcome.rows == [] and outcome.error.startswith("TypeError")
    assert outcome.wall_time_s >= 0


def test_unknown_scenario_is_refused_before_running():
    with pytest.raises(BenchmarkError, match="did you mean 'CartPole-v1'"):
        run_benchmark(small_spec(scenarios=("CartPole-v2",)), progress=False)


def test_bad_backend_and_missing_ray():
    with pytest.raises(BenchmarkError, match="did you mean 'loky'"):
        run(small_spec(episodes=1), backend="lokky")
    with pytest.raises(BenchmarkError, match="n_jobs"):
        run(small_spec(episodes=1), n_jobs=0)
    try:
        import ray  # noqa: F401
    except ImportError:
        with pytest.raises(BenchmarkError, match="needs ray"):
            run(small_spec(episodes=1), backend="ray")


def test_episode_fn_with_a_bad_return_value_is_an_error_not_a_crash():
    result = run(small_spec(episodes=1), episode_fn=bad_return, backend="sequential")
    assert result.errors["error"].str.contains("must return an EpisodeOutcome").all()


def bad_return(task):
    return 42


# -- summaries ---------------------------------------------------------------------------------
def test_summary_means_and_confidence_intervals_on_a_known_frame():
    frame = pd.DataFrame(
        {
            "episode": ["a", "b", "c", "d", "e", "f"],
            "scenario": ["s"] * 6,
            "controller": ["trust"] * 4 + ["none"] * 2,
            "mix": ["mixed"] * 6,
            "seed": [0, 1, 2, 3, 0, 1],
            "ego": pd.array([0, 0, 0, 0, 0, None], dtype="Int64"),
            "x": [1.0, 2.0, 3.0, 4.0, 7.0, math.nan],
            "flag": pd.array([True, False, True, True, True, None], dtype="boolean"),
            "ttc": [1.0, math.inf, 3.0, math.nan, 2.0, math.nan],
            "error": [None] * 5 + ["RuntimeError: x"],
        }
    )
    summary = BenchmarkResult(spec=None, episodes=frame).summary().set_index("controller")
    trust, none = summary.loc["trust"], summary.loc["none"]
    sd = np.std([1, 2, 3, 4], ddof=1)
    assert (trust["n"], trust["n_errors"]) == (4, 0)
    assert trust["x_mean"] == pytest.approx(2.5)
    assert trust["x_ci95"] == pytest.approx(1.96 * sd / 2)
    assert trust["flag_mean"] == pytest.approx(0.75)
    assert trust["ttc_mean"] == pytest.approx(2.0)  # inf and NaN left out
    assert trust["ttc_ci95"] == pytest.approx(1.96 * np.std([1, 3], ddof=1) / math.sqrt(2))
    assert (none["n"], none["n_errors"]) == (1, 1)
    assert none["x_mean"] == 7.0 and math.isnan(none["x_ci95"])
    assert list(summary.index) == ["trust", "none"]  # task order, not sorted
    with pytest.raises(BenchmarkError, match="did you mean 'controller'"):
        BenchmarkResult(spec=None, episodes=frame).summary(by=("contoller",))


def test_markdown_and_csv_exports(tmp_path, reference):
    text = reference.to_markdown(by=("controller",))
    assert text.startswith("| controller | n | success | collided |")
    assert "±" in text and "`min_ttc_s`:" in text
    paths = reference.to_csv(tmp_path)
    assert set(paths) == {"episodes", "summary"}
    assert len(pd.read_csv(paths["episodes"])) == len(reference.episodes)
    assert len(pd.read_csv(paths["summary"])) == 2 * 3 * 2


def test_plot_draws_one_bar_per_group(reference):
    ax = reference.plot("success", by=("controller",))
    assert len(ax.patches) == 3
    assert [t.get_text() for t in ax.get_xticklabels()] == ["trust", "fixed:0.5", "none"]


def test_spec_file_is_accepted(tmp_path, reference):
    path = tmp_path / "grid.yaml"
    path.write_text(
        "scenarios: [toy-merge-v0, toy-cross-v0]\ncontrollers: [trust, 'fixed:0.5', none]\n"
        "mixes: [mixed, mostly_aggressive]\nepisodes: 4\n"
    )
    result = run(str(path), backend="sequential")
    pd.testing.assert_frame_equal(result.episodes, reference.episodes)


def test_one_run_per_out_dir_and_a_dead_runs_lock_and_temp_files_are_taken_over(tmp_path):
    import subprocess
    import sys

    holder = (
        "import sys, time\n"
        "from trustcbf_highway.analysis.files import FolderLock\n"
        "FolderLock(sys.argv[1]).acquire(); print('locked', flush=True); time.sleep(60)\n"
    )
    spec = small_spec(episodes=1, scenarios=("toy-merge-v0",), controllers=("none",))
    run(spec, out_dir=tmp_path, backend="sequential")
    proc = subprocess.Popen([sys.executable, "-c", holder, str(tmp_path)], stdout=subprocess.PIPE,
                            text=True)  # fmt: skip
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(BenchmarkError, match=rf"in use by another run \(pid {proc.pid} "):
            run(spec, out_dir=tmp_path, backend="sequential")
        live_tmp = tmp_path / "episodes" / f".x.json.{proc.pid}-00ff.tmp"
        live_tmp.write_text("being written")
    finally:
        proc.kill()
        proc.wait()
    # the holder died without clean-up: its lock is free; its pid is dead, so its temp file goes
    again = run(spec, out_dir=tmp_path, backend="sequential")
    assert again.resumed == len(spec) and not live_tmp.exists()


# -- env keys scoped to one scenario -------------------------------------------------------------
def test_scoped_env_keys_apply_to_their_scenario_only():
    from trustcbf_highway.analysis.runner import scenario_env_config

    grid = ("trustcbf/merge-v0", "trustcbf/intersection-v0")
    cfg = {
        "intersection.destination": "o2",
        "vehicles_density": 1.5,
        "trustcbf/merge-v0.vehicles_density": 2.0,
    }
    assert scenario_env_config(cfg, grid[1], grid) == {"destination": "o2", "vehicles_density": 1.5}
    assert scenario_env_config(cfg, grid[0], grid) == {"vehicles_density": 2.0}
    spec = BenchmarkSpec(scenarios=grid, controllers=("none",), seeds=(0,), env_config=cfg)
    by_scenario = {t.scenario: t.env_config for t in spec.tasks()}
    assert by_scenario[grid[1]]["destination"] == "o2"
    assert "destination" not in by_scenario[grid[0]]


def test_scoped_env_key_outside_the_grid_is_refused():
    with pytest.raises(ConfigError, match="scoped to 'trustcbf/intersection-v0', which is not in"):
        BenchmarkSpec(
            scenarios=("trustcbf/merge-v0",),
            controllers=("none",),
            seeds=(0,),
            env_config={"intersection.destination": "o2"},
        )
    with pytest.raises(ConfigError, match="unknown scenario 'intersectoin'"):
        BenchmarkSpec(
            scenarios=("trustcbf/merge-v0",),
            controllers=("none",),
            seeds=(0,),
            env_config={"intersectoin.destination": "o2"},
        )


def test_a_truncated_episode_file_is_set_aside_and_rerun(tmp_path, reference):
    spec = small_spec()
    run(spec, out_dir=tmp_path, backend="sequential")
    bad = tmp_path / "episodes" / f"{spec.tasks()[3].key}.json"
    bad.write_text(bad.read_text()[:40])  # a crash mid-write on an old run, or a full disk
    with pytest.warns(RuntimeWarning, match="counted as missing"):
        loaded = BenchmarkResult.load(tmp_path)  # a report still reads the others
    assert loaded.missing == (spec.tasks()[3].key,)
    with pytest.warns(RuntimeWarning, match=r"moved to .*\.json\.corrupt; its episode runs again"):
        resumed = run(spec, out_dir=tmp_path, backend="sequential")
    assert (tmp_path / "episodes" / f"{bad.name}.corrupt").exists()
    assert resumed.resumed == len(spec) - 1
    pd.testing.assert_frame_equal(resumed.episodes, reference.episodes)


def _counting(calls):
    def episode(task):
        calls.append(task.key)
        return toy_episode(task)

    return episode


@pytest.mark.parametrize(
    "grown",
    [
        {"episodes": 3},
        {"seeds": (0, 1, 7)},
        {"controllers": ("trust", "fixed:0.5", "none", "fixed:5")},
        {"mixes": ("mixed", "mostly_aggressive", "mostly_cooperative")},
        {"scenarios": ("toy-merge-v0", "toy-cross-v0", "toy-third-v0")},
    ],
)
def test_a_spec_that_only_adds_to_the_grid_extends_the_run(tmp_path, grown):
    spec = small_spec(episodes=2)
    first = run(spec, out_dir=tmp_path, backend="sequential")
    bigger = small_spec(**{"episodes": None if "seeds" in grown else 2, **grown})
    calls: list[str] = []
    result = run(bigger, out_dir=tmp_path, backend="sequential", episode_fn=_counting(calls))
    old_keys = {t.key for t in spec.tasks()}
    assert set(calls) == {t.key for t in bigger.tasks()} - old_keys  # only the new episodes ran
    assert result.resumed == len(spec)
    assert BenchmarkSpec.from_file(tmp_path / "spec.yaml") == bigger
    kept = result.episodes[result.episodes["episode"].isin(first.episodes["episode"])]
    pd.testing.assert_frame_equal(kept.reset_index(drop=True), first.episodes)
