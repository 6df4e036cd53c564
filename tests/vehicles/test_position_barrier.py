"""Every ego reports h0, the position barrier of its safety ellipse, for every observed car."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway

trustcbf_highway.register_envs()


@pytest.mark.parametrize("controller", ["trust-road", "fixed:5", "none", "idm"])
def test_h0_is_the_ellipse_around_the_ego_in_its_lane_frame(controller):
    env = gym.make("trustcbf/merge-main-v0", config={"controller": controller})
    env.reset(seed=2)
    info = env.step(env.action_space.sample())[4]["trustcbf"]
    ego_info = info["egos"][0]
    ego = env.unwrapped.controlled_vehicles[0]
    cars = {v.vid: v for v in env.unwrapped.road.vehicles if getattr(v, "vid", None) is not None}
    assert ego_info["neighbours"]
    lane = ego.road.network.get_lane(ego.lane_index)
    phi = lane.heading_at(lane.local_coordinates(ego.position)[0])
    c, s = math.cos(phi), math.sin(phi)
    others = [cars[nb["id"]] for nb in ego_info["neighbours"]]
    h0_now = ego._position_barrier(others)  # the state after the step: recompute exactly
    for nb, car, h0 in zip(ego_info["neighbours"], others, h0_now, strict=True):
        r = car.position - ego.position
        along, across = r[0] * c + r[1] * s, -r[0] * s + r[1] * c
        expected = (along / ego.semi_long) ** 2 + (across / ego.semi_lat) ** 2 - 1.0
        assert h0 == pytest.approx(expected, rel=1e-9, abs=1e-9)
        # the info was recorded one frame (1/15 s) earlier, before the road moved
        assert nb["h0"] == pytest.approx(expected, rel=0.05, abs=0.05)
    env.close()


def test_tactical_egos_report_h0_and_runs_score_it():
    from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark

    env = gym.make("trustcbf/intersection-v0", config={"controller": "tactical"})
    env.reset(seed=0)
    for _ in range(3):
        info = env.step(env.action_space.sample())[4]["trustcbf"]
    assert all(np.isfinite(nb["h0"]) for nb in info["egos"][0]["neighbours"])
    env.close()
    spec = BenchmarkSpec(scenarios=["trustcbf/merge-v0"], controllers=["fixed:5"], mixes=["mixed"], seeds=[0],
                         duration_s=3.0)  # fmt: skip
    result = run_benchmark(spec, backend="sequential", progress=False)
    assert np.isfinite(result.episodes["min_h0"]).all()
