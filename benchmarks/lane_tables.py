"""Per-frame lane tables of the road: one numpy pass per straight lane vs a Python call per car.

``ContactRecordingRoad._lane_table`` lists the objects on a lane and their ``s`` once per frame
(the leader/follower searches of traffic and egos share it). On straight lanes it now projects
every object at once (``scenarios.contacts._straight_lane_rows``); this script times whole
``env.step`` calls of benchmark episodes with that and with the per-object loop it replaced,
interleaved in one process (thread CPU time), and checks that both give identical trajectories.

    python benchmarks/lane_tables.py [--seeds 3] [--steps 60] [--vehicles 8,32]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import trustcbf_highway  # noqa: E402
from trustcbf_highway.scenarios import contacts as base  # noqa: E402  (the lane tables)

trustcbf_highway.register_envs()


def _loop_rows(lane, objs):
    rows = []
    for v in objs:
        s_v, lat_v = lane.local_coordinates(v.position)
        if lane.on_lane(v.position, s_v, lat_v, margin=1):
            rows.append((v, s_v))
    return rows


def episode(env_id: str, seed: int, steps: int, cars: int) -> tuple[float, np.ndarray]:
    env = gym.make(env_id, config={"controller": "trust-road", "vehicles_count": cars,
                                   "compute_observation": False})  # fmt: skip
    env.reset(seed=seed)
    t0, trace = time.thread_time(), []
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        trace.append(np.array([v.position for v in env.unwrapped.road.vehicles]).ravel()[:8])
        if term or trunc:
            break
    spent = time.thread_time() - t0
    env.close()
    return spent / len(trace), np.concatenate(trace)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=int, default=3)
    p.add_argument("--steps", type=int, default=60)
    p.add_argument("--vehicles", default="8,32")
    a = p.parse_args()
    vectorised = base._straight_lane_rows
    print("| env | cars | per-object loop [ms/step] | one pass [ms/step] | ratio | same trajectory |")
    print("|---|--:|--:|--:|--:|---|")
    for env_id in ("trustcbf/merge-v0", "trustcbf/intersection-v0"):
        for cars in (int(c) for c in a.vehicles.split(",")):
            t_loop, t_vec, same = [], [], True
            for seed in range(a.seeds):
                base._straight_lane_rows = _loop_rows
                tl, xl = episode(env_id, seed, a.steps, cars)
                base._straight_lane_rows = vectorised
                tv, xv = episode(env_id, seed, a.steps, cars)
                t_loop.append(tl), t_vec.append(tv)
                same = same and np.array_equal(xl, xv)
            ml, mv = 1e3 * np.median(t_loop), 1e3 * np.median(t_vec)
            print(f"| {env_id} | {cars} | {ml:.1f} | {mv:.1f} | {ml / mv:.2f} | {same} |")


if __name__ == "__main__":
    main()
