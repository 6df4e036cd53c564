"""The benchmark runner skips highway-env's observation of our envs, and nothing else changes."""

from __future__ import annotations

import pandas as pd

from trustcbf_highway.analysis.runner import (
    BenchmarkSpec,
    EpisodeTask,
    _without_observation,
    run_benchmark,
    run_episode,
)

TIMING = ("solve_time_us_p50", "solve_time_us_p99")


def test_runner_switches_the_observation_off_only_for_envs_that_have_the_key():
    assert _without_observation("trustcbf/merge-v0", {"a": 1}) == {
        "a": 1,
        "compute_observation": False,
    }
    assert _without_observation("trustcbf/merge-rl-v0", {})["compute_observation"] is False
    # the user's explicit choice wins
    assert _without_observation("trustcbf/merge-v0", {"compute_observation": True}) == {
        "compute_observation": True
    }
    assert _without_observation("CartPole-v1", {}) == {}  # not a highway-env style env
    assert _without_observation("no-such-env-v0", {}) == {}  # gym.make reports it later


def test_run_episode_never_builds_the_observation(monkeypatch):
    from highway_env.envs.common.observation import KinematicObservation

    def boom(self):
        raise AssertionError("observation computed")

    monkeypatch.setattr(KinematicObservation, "observe", boom)
    task = EpisodeTask("trustcbf/merge-v0", "trust", "mixed", {"cooperative": 1.0}, 0, 1.0, 3)
    outcome = run_episode(task)
    assert outcome.error is None and outcome.rows
    forced = EpisodeTask(
        "trustcbf/merge-v0", "trust", "mixed", {"cooperative": 1.0}, 0, 1.0, 3,
        env_config={"compute_observation": True},
    )  # fmt: skip
    assert "observation computed" in run_episode(forced).error


def test_tables_identical_with_and_without_the_observation():
    common = dict(
        scenarios=("trustcbf/merge-v0", "trustcbf/intersection-v0"),
        controllers=("trust", "fixed:5", "idm"),
        mixes=("mixed",),
        seeds=(4,),
        duration_s=2.0,
        vehicles_count=4,
        record_steps=True,
    )
    skipped = run_benchmark(BenchmarkSpec(**common), n_jobs=1, progress=False)
    computed = run_benchmark(
        BenchmarkSpec(**common, env_config={"compute_observation": True}), n_jobs=1, progress=False
    )
    assert skipped.errors.empty and computed.errors.empty
    pd.testing.assert_frame_equal(
        skipped.episodes.drop(columns=list(TIMING)), computed.episodes.drop(columns=list(TIMING))
    )
    pd.testing.assert_frame_equal(
        skipped.steps.drop(columns="solve_time_us"), computed.steps.drop(columns="solve_time_us")
    )
    pd.testing.assert_frame_equal(skipped.pairs, computed.pairs)
