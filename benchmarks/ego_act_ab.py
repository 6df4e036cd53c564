"""Old vs new ego act, side by side: the same benchmark episodes run alternately on two source trees.

Each round starts one child interpreter per tree (``PYTHONPATH`` set to it), in alternating
order, and the child steps the same episodes (same seeds, the runner's ``compute_observation=False``)
timing with thread CPU time

* ``act``   our egos' ``act`` per call [µs],
* ``step``  one ``env.step`` [ms] (traffic, ``road.step`` and everything else included).

The table gives the median over rounds of each tree and the ratio old / new; the
alternation spreads load changes of the shared machine over both trees. A fingerprint of the
trajectories (positions of every vehicle at every step) is compared too: the two trees must drive
the same episodes.

Usage::

    git worktree add /tmp/wt-base <old commit>
    python benchmarks/ego_act_ab.py --old /tmp/wt-base --new . --cars 8,32 --rounds 3
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import statistics
import subprocess
import sys
import time

MIX = {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3}
CONTROLLERS = {
    "trust-road": {"controller": "trust", "trust_model": "road"},
    "fixed:5": {"controller": "fixed", "alpha": 5.0},
}


def child(env_id: str, controller: str, cars: int, seeds: list[int], steps: int) -> dict:
    """Run the episodes in this interpreter; return the timings and the fingerprint."""
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    import gymnasium as gym
    import numpy as np

    import trustcbf_highway  # noqa: F401  (registers the env IDs)

    cfg = {"vehicles_count": cars, "traffic_mix": MIX, "compute_observation": False,
           **CONTROLLERS[controller]}  # fmt: skip
    env = gym.make(env_id, config=cfg)
    clock = time.thread_time
    act_s, acts, step_s, n_steps = 0.0, 0, 0.0, 0
    digest = hashlib.sha256()
    for seed in seeds:
        env.reset(seed=seed)
        for ego in env.unwrapped.controlled_vehicles:
            method = ego.act

            def act(*args, _method=method, **kwargs):
                nonlocal act_s, acts
                t0 = clock()
                try:
                    return _method(*args, **kwargs)
                finally:
                    act_s += clock() - t0
                    acts += 1

            ego.act = act
        for _ in range(steps):
            t0 = clock()
            _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
            step_s += clock() - t0
            n_steps += 1
            for v in env.unwrapped.road.vehicles:
                digest.update(np.asarray(v.position, float).tobytes())
            if term or trunc:
                break
    env.close()
    return {"act_us": act_s / max(acts, 1) * 1e6, "step_ms": step_s / max(n_steps, 1) * 1e3,
            "acts": acts, "steps": n_steps, "fingerprint": digest.hexdigest()[:16]}  # fmt: skip


def _run(tree: str, args: list[str]) -> dict:
    env = {**os.environ, "PYTHONPATH": os.path.abspath(tree), "SDL_VIDEODRIVER": "dummy"}
    out = subprocess.run(
        [sys.executable, os.path.abspath(__file__), "--child", *args],
        capture_output=True, text=True, env=env, check=True,
    )  # fmt: skip
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=False, help="source tree of the old version")
    parser.add_argument("--new", default=".", help="source tree of the new version")
    parser.add_argument("--envs", default="trustcbf/merge-v0")
    parser.add_argument("--controller", default="trust-road", choices=tuple(CONTROLLERS))
    parser.add_argument("--cars", default="8,32", help="vehicles_count values")
    parser.add_argument("--seeds", type=int, default=2, help="episodes (seeds 0..n-1)")
    parser.add_argument("--steps", type=int, default=60, help="env.steps per episode at most")
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--env", help=argparse.SUPPRESS)
    parser.add_argument("--n", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    seeds = list(range(args.seeds))
    if args.child:
        print(json.dumps(child(args.env, args.controller, args.n, seeds, args.steps)))
        return
    if not args.old:
        parser.error("--old is required")
    load0 = os.getloadavg()[0]
    print(f"thread CPU time; seeds {seeds}, ≤ {args.steps} steps, {args.rounds} rounds, "
          f"controller {args.controller}, load before {load0:.2f}\n")  # fmt: skip
    print("| env | cars | old act µs | new act µs | act old/new | old step ms | new step ms "
          "| step old/new | same episodes |")
    print("|---|--:|--:|--:|--:|--:|--:|--:|---|")
    for env_id in args.envs.split(","):
        for cars in (int(c) for c in args.cars.split(",")):
            child_args = ["--env", env_id, "--n", str(cars), "--seeds", str(args.seeds),
                          "--steps", str(args.steps), "--controller", args.controller]  # fmt: skip
            res: dict[str, list[dict]] = {"old": [], "new": []}
            for r in range(args.rounds):
                order = ("old", "new") if r % 2 == 0 else ("new", "old")
                for which in order:
                    res[which].append(_run(getattr(args, which), child_args))
            med = {w: {k: statistics.median(x[k] for x in res[w]) for k in ("act_us", "step_ms")}
                   for w in res}  # fmt: skip
            same = len({x["fingerprint"] for w in res for x in res[w]}) == 1
            print(f"| {env_id} | {cars} | {med['old']['act_us']:.0f} | {med['new']['act_us']:.0f} "
                  f"| {med['old']['act_us'] / med['new']['act_us']:.2f} | "
                  f"{med['old']['step_ms']:.2f} | {med['new']['step_ms']:.2f} | "
                  f"{med['old']['step_ms'] / med['new']['step_ms']:.2f} | {same} |", flush=True)
    print(f"\nload after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
