"""Wrong-way and off-road driving end the episode as a failure (scenarios/failures.py)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.analysis.metrics import episode_metrics, step_records
from trustcbf_highway.scenarios.failures import FAILURE_TIME_S, FailureMonitor, road_status

REFERENCE = {"controller": "none", "action_mode": "reference", "vehicles_count": 0}


def _place(env, position, heading, speed=8.0):
    ego = env.unwrapped.controlled_vehicles[0]
    ego.position = np.asarray(position, float)
    ego.heading = float(heading)
    ego.speed = speed
    return ego


def _run(env, n=20):
    infos, terminated = [], False
    for _ in range(n):
        _, _, terminated, truncated, info = env.step(np.zeros(2))
        infos.append(info)
        if terminated or truncated:
            break
    return infos, terminated


def test_road_status_on_the_intersection(make_env):
    env = make_env("trustcbf/intersection-v0", vehicles_count=0)
    env.reset(seed=0)
    net = env.unwrapped.road.network
    north = np.pi / 2  # highway-env's y axis points "south" on screen; the approach o0 -> ir0 heads -y
    approach = net.get_lane(("o0", "ir0", 0))
    psi = float(approach.heading_at(50.0))
    assert road_status(net, approach.position(50.0, 0.0), psi) is None
    assert road_status(net, approach.position(50.0, 0.0), psi + np.pi) == "wrong_way"
    oncoming = net.get_lane(("il0", "o0", 0))  # beside the approach, the other way
    assert road_status(net, oncoming.position(50.0, 0.0), psi) == "wrong_way"
    assert road_status(net, np.array([20.0, 20.0]), north) == "off_road"  # a kerb corner
    assert road_status(net, np.array([0.0, 0.0]), psi) is None  # junction centre


def test_wrong_way_ends_the_episode_as_a_failure(make_env):
    env = make_env("trustcbf/intersection-v0", duration=10.0, **REFERENCE)
    env.reset(seed=0)
    lane = env.unwrapped.road.network.get_lane(("il0", "o0", 0))
    _place(env, lane.position(30.0, 0.0), float(lane.heading_at(30.0)) + np.pi, speed=2.0)
    infos, terminated = _run(env)
    assert terminated
    entry = infos[-1]["trustcbf"]["egos"][0]
    assert entry["failure"] == "wrong_way" and not entry["goal_reached"] and not entry["crashed"]
    assert infos[-1]["trustcbf"]["time_s"] == pytest.approx(FAILURE_TIME_S + 0.2)
    assert [i["trustcbf"]["egos"][0]["failure"] for i in infos[:-1]] == [None] * (len(infos) - 1)
    ego_steps, pair_steps = step_records(infos, "e")
    row = episode_metrics(ego_steps, pair_steps, 0.2).iloc[0]
    assert row["failure"] == "wrong_way" and not row["success"]


@pytest.mark.parametrize("controller", ["idm", "none"])
def test_off_road_fails_for_every_controller(make_env, controller):
    env = make_env("trustcbf/merge-main-v0", controller=controller, vehicles_count=0)
    env.reset(seed=0)
    _place(env, (100.0, -12.0), 0.0, speed=5.0)  # far left of the main road, on no lane
    infos, terminated = _run(env)
    assert terminated and infos[-1]["trustcbf"]["egos"][0]["failure"] == "off_road"


def test_normal_driving_never_fails(make_env):
    for env_id in ("trustcbf/intersection-v0", "trustcbf/merge-v0"):
        env = make_env(env_id, vehicles_count=0, duration=6.0)
        env.reset(seed=1)
        infos, _ = _run(env, 30)
        assert all(i["trustcbf"]["egos"][0]["failure"] is None for i in infos), env_id


@settings(max_examples=50, deadline=None)
@given(st.lists(st.sampled_from([None, "wrong_way", "off_road"]), min_size=1, max_size=40))
def test_monitor_fails_exactly_after_a_bad_run_of_one_second(statuses):
    monitor, run_start, expected = FailureMonitor(), None, None
    for k, status in enumerate(statuses):
        t = 0.2 * k
        got = monitor.update(status, t)
        if expected is None:
            run_start = None if status is None else (t if run_start is None else run_start)
            if run_start is not None and t - run_start >= FAILURE_TIME_S - 1e-9:
                expected = status
        assert got == expected
