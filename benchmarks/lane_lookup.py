"""Episode time with the pruned closest-lane look-up against highway-env's loop, side by side.

The same episodes (seed, controller, mix) are stepped twice in one process, alternately: once
with ``scenarios.lane_lookup`` installed (the package's default) and once with highway-env's
``RoadNetwork.get_closest_lane_index`` restored; the trajectories are checked equal step by step
and the ratio of wall times is printed (absolute times vary 4–5× between these machines).

    PYTHONPATH=$PWD python benchmarks/lane_lookup.py --seeds 2 --steps 60
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

from trustcbf_highway import register_envs
from trustcbf_highway.analysis.episode import _without_observation, zero_action
from trustcbf_highway.analysis.runner import BenchmarkSpec

ENVS = ("trustcbf/intersection-v0", "trustcbf/merge-v0", "trustcbf/merge-main-v0")


def _episode(env_id: str, controller: str, seed: int, steps: int, pruned: bool):
    spec = BenchmarkSpec(scenarios=[env_id], controllers=[controller],
                         mixes={"mixed": {"cooperative": 1 / 3, "aggressive": 1 / 3,
                                          "indifferent": 1 / 3}},
                         seeds=[seed], duration_s=steps / 5.0, vehicles_count=8)  # fmt: skip
    (task,) = spec.tasks()
    env = gym.make(env_id, config=_without_observation(env_id, task.make_config()))
    env.reset(seed=seed)
    net = env.unwrapped.road.network
    if not pruned:
        net.__dict__.pop("get_closest_lane_index", None)
    act = zero_action(env.action_space)
    states = []
    t0 = time.perf_counter()
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(act)
        states.append(np.concatenate([v.position for v in env.unwrapped.road.vehicles]))
        if term or trunc:
            break
    elapsed = time.perf_counter() - t0
    env.close()
    return elapsed, states


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=2)
    ap.add_argument("--steps", type=int, default=60)
    ap.add_argument("--controllers", default="fixed:5,tactical,idm")
    ap.add_argument("--envs", default=",".join(ENVS))
    args = ap.parse_args()
    register_envs()
    print("| env | controller | highway-env loop [s] | pruned [s] | speed-up |")
    print("|---|---|--:|--:|--:|")
    for env_id in args.envs.split(","):
        for ctrl in args.controllers.split(","):
            old = new = 0.0
            for seed in range(args.seeds):
                t_new, s_new = _episode(env_id, ctrl, seed, args.steps, True)
                t_old, s_old = _episode(env_id, ctrl, seed, args.steps, False)
                if len(s_new) != len(s_old) or any(
                    a.shape != b.shape or not np.array_equal(a, b) for a, b in zip(s_new, s_old)
                ):
                    raise SystemExit(f"{env_id} {ctrl} seed {seed}: trajectories differ")
                old, new = old + t_old, new + t_new
            print(f"| {env_id} | {ctrl} | {old:.2f} | {new:.2f} | {old / new:.2f}× |")


if __name__ == "__main__":
    main()
