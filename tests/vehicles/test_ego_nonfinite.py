"""A NaN in one frame of the ego's neighbour estimates: one fallback frame, counted in the metrics,
and the episode goes on with the controller's memory as it was."""

import dataclasses

import gymnasium as gym
import numpy as np

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.analysis.metrics import episode_metrics, step_records
from trustcbf_highway.analysis.runner import zero_action


def _episode(spoil_call=None):
    env = gym.make(
        "trustcbf/merge-v0", config={"duration": 4.0, "vehicles_count": 4, "controller": "trust"}
    )
    env.reset(seed=1)
    ego = env.unwrapped.controlled_vehicles[0]
    update, calls, seen = ego.tracker.update, [0], {}

    def spoiled(ids, P, V, dt):
        est = update(ids, P, V, dt)
        calls[0] += 1
        if calls[0] == spoil_call and len(ids):
            y = est.y.copy()
            y[0, 0] = np.nan
            est = dataclasses.replace(est, y=y)
            seen["alpha"] = ego.controller.alpha_of(ids).copy()
            seen["ids"] = ids.copy()
        elif calls[0] == (spoil_call or 0) + 1 and "ids" in seen:
            seen["alpha_after"] = ego.controller.alpha_of(seen["ids"]).copy()
        return est

    ego.tracker.update = spoiled
    infos, action = [], zero_action(env.action_space)
    while True:
        _, _, terminated, truncated, info = env.step(action)
        infos.append(info["trustcbf"])
        if terminated or truncated:
            break
    env.close()
    ego_steps, pair_steps = step_records(infos, "e")
    return episode_metrics(ego_steps, pair_steps, 1.0), ego_steps, seen


def test_one_nan_reading_is_counted_and_costs_one_frame():
    clean, clean_steps, _ = _episode()
    spoiled, steps, seen = _episode(spoil_call=20)
    assert "ids" in seen, "the spoiled frame had no neighbour in view; pick another frame"
    assert int(clean["nonfinite_inputs"].iloc[0]) == 0
    assert int(spoiled["nonfinite_inputs"].iloc[0]) == 1
    # α memory was not touched by the bad frame
    np.testing.assert_array_equal(seen["alpha_after"], seen["alpha"])
    # only the spoiled frame may fall back; later policy steps decide normally
    assert int(spoiled["fallback_steps"].iloc[0]) <= int(clean["fallback_steps"].iloc[0]) + 1
    late = steps[steps["t_s"] > steps["t_s"].iloc[3]]
    assert not late["fallback"].any() or clean_steps["fallback"].any()
