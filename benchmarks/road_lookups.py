"""Episode time with the road's two look-up savings against highway-env's own code, side by side.

The savings (issue 21, both the package's default): the pruned closest-lane look-up
(``scenarios.lane_lookup``) and, on the regulated intersection road, one trajectory prediction
per vehicle per priority pass (``ContactRecordingRegulatedRoad.enforce_road_rules``). The same
episodes (seed, controller, 8 cars, mixed traffic) are stepped twice in one process, alternately:
once as the package runs them and once with highway-env's ``RoadNetwork.get_closest_lane_index``
and ``RegulatedRoad.enforce_road_rules`` restored on that episode's road; every vehicle's
position is checked equal at every step and the ratio of wall times is printed (absolute times
vary 4–5× between these machines).

    PYTHONPATH=$PWD python benchmarks/road_lookups.py --seeds 2 --steps 60
"""

from __future__ import annotations

import argparse
import time
import types

import gymnasium as gym
import numpy as np
from highway_env.road.regulation import RegulatedRoad

from trustcbf_highway import register_envs
from trustcbf_highway.analysis.episode import _without_observation, zero_action
from trustcbf_highway.analysis.runner import BenchmarkSpec

ENVS = ("trustcbf/intersection-v0", "trustcbf/merge-v0", "trustcbf/merge-main-v0")
#: an untimed episode first, so that the first timed one does not pay the imports and caches
#: (a tuning-range seed, not a held-out one)
WARM_UP_SEED = 1000


def _episode(env_id: str, controller: str, seed: int, steps: int, pruned: bool):
    spec = BenchmarkSpec(scenarios=[env_id], controllers=[controller],
                         mixes={"mixed": {"cooperative": 1 / 3, "aggressive": 1 / 3,
                                          "indifferent": 1 / 3}},
                         seeds=[seed], duration_s=steps / 5.0, vehicles_count=8)  # fmt: skip
    (task,) = spec.tasks()
    env = gym.make(env_id, config=_without_observation(env_id, task.make_config()))
    env.reset(seed=seed)
    road = env.unwrapped.road
    if not pruned:  # highway-env's own code on this road
        road.network.__dict__.pop("get_closest_lane_index", None)
        if isinstance(road, RegulatedRoad):
            road.enforce_road_rules = types.MethodType(RegulatedRoad.enforce_road_rules, road)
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
    print("| env | controller | highway-env's look-ups [s] | the package's [s] | speed-up |")
    print("|---|---|--:|--:|--:|")
    for env_id in args.envs.split(","):
        for ctrl in args.controllers.split(","):
            _episode(env_id, ctrl, WARM_UP_SEED, min(args.steps, 10), True)  # imports, caches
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
