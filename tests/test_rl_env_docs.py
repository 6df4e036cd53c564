"""docs/environments.md's table of the RL envs' observation, action and reward matches the envs."""

from __future__ import annotations

import math
from pathlib import Path

import gymnasium as gym
import pytest

import trustcbf_highway  # noqa: F401  (registers the IDs)
from trustcbf_highway.safety_filter import RL_ENV_IDS

DOC = (Path(__file__).resolve().parents[1] / "docs" / "environments.md").read_text()
UNITS = {"x": "m", "y": "m", "vx": "m/s", "vy": "m/s"}


def _num(v: float) -> str:
    return f"{float(v):g}" if float(v) != int(v) else str(int(v))


def _row(env_id: str) -> str:
    env = gym.make(env_id)
    try:
        env.reset(seed=0)
        base = env.unwrapped
        obs_t, act_t = base.observation_type, base.action_type
        features = []
        for f in obs_t.features:
            lo_hi = obs_t.features_range.get(f)
            features.append(
                f if lo_hi is None else f"{f} ∈ [{_num(lo_hi[0])}, {_num(lo_hi[1])}] {UNITS[f]}"
            )
        coords = (
            "absolute (the junction centre is the origin)"
            if obs_t.absolute
            else "relative to the ego (its own row absolute)"
        )
        a_lo, a_hi = act_t.acceleration_range
        d_lo, d_hi = act_t.steering_range
        action = (
            f"[a, δ] ∈ [-1, 1]²: a ∈ [{_num(a_lo)}, {_num(a_hi)}] m/s², "
            f"δ ∈ [{d_lo:.3f}, {d_hi:.3f}] rad"
        )
        if base.SCENARIO == "intersection":
            action += "; δ is replaced by the route follower's steering"
        shape = ", ".join(str(n) for n in env.observation_space.shape)
        return (
            f"| `{env_id}` | Box ({shape}) {env.observation_space.dtype} | {', '.join(features)} "
            f"| {coords} | {action} |"
        )
    finally:
        env.close()


@pytest.mark.parametrize("env_id", list(RL_ENV_IDS))
def test_observation_and_action_row_matches_the_env(env_id: str) -> None:
    row = _row(env_id)
    assert row in DOC.splitlines(), f"docs/environments.md lacks or misstates:\n{row}"


def test_reward_formulas_match_the_configs() -> None:
    merge = gym.make("trustcbf/merge-rl-v0").unwrapped.config
    lo = merge["collision_reward"] + merge["merging_speed_reward"]
    hi = merge["high_speed_reward"] + merge["right_lane_reward"]
    v_lo, v_hi = merge["reward_speed_range"]
    formula = (
        f"r = lmap({_num(merge['collision_reward'])}·crashed + "
        f"{_num(merge['right_lane_reward'])}·right_lane + "
        f"{_num(merge['high_speed_reward'])}·clip(lmap(v, [{_num(v_lo)}, {_num(v_hi)}] m/s"
    )
    assert formula.replace("-", "−") in DOC.replace("\n  ", " ")
    assert f"[{_num(lo)}, {_num(hi)}] → [0, 1]".replace("-", "−") in DOC.replace("\n  ", " ")
    assert f"− {_num(-merge['merging_speed_reward'])}·Σ_ramp" in DOC.replace("\n  ", " ") or (
        f"−{_num(-merge['merging_speed_reward'])}·Σ_ramp" in DOC.replace("\n  ", " ")
    )
    inter = gym.make("trustcbf/intersection-rl-v0").unwrapped.config
    assert inter["normalize_reward"] is False
    v_lo, v_hi = inter["reward_speed_range"]
    text = DOC.replace("\n  ", " ")
    assert (
        f"{_num(inter['arrived_reward'])} once the ego reached its own exit, else "
        f"−{_num(-inter['collision_reward'])}·(crashed or failed) + "
        f"{_num(inter['high_speed_reward'])}·clip(lmap(v, [{_num(v_lo)}, {_num(v_hi)}] m/s"
    ) in text
    assert math.isclose(inter["simulation_frequency"] / inter["policy_frequency"], 3)
