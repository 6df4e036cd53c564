"""Old vs new ego act, side by side in one process: the same episodes stepped alternately.

``--old TREE`` is a source tree of the old version (e.g. a ``git worktree`` of the old commit).
Its package is copied to a temporary directory as ``trustcbf_highway_old`` (every
``trustcbf_highway`` in its sources renamed), so that both versions load into this interpreter.
For every episode (same seed, the runner's ``compute_observation=False``) one env of each
version is built from its env class and the two are stepped **alternately, one env.step each**,
so that load changes of the shared machine hit both alike. Thread CPU time of

* ``act``   our egos' ``act`` per call [µs],
* ``step``  one ``env.step`` [ms] (traffic, ``road.step`` and everything else included)

is summed per version (the garbage collector paused while stepping, run between episodes); the
table gives the totals per call and the ratio old / new. After every
step the positions of every vehicle of both envs are compared: the two versions must drive the
same episodes (``same episodes``).

Usage::

    git worktree add /tmp/wt-base <old commit>
    python benchmarks/ego_act_ab.py --old /tmp/wt-base --cars 8,32 --seeds 4
"""

from __future__ import annotations

import argparse
import gc
import importlib
import os
import re
import shutil
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import numpy as np  # noqa: E402

MIX = {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3}
CONTROLLERS = {
    "trust-road": {"controller": "trust", "trust_model": "road"},
    "fixed:5": {"controller": "fixed", "alpha": 5.0},
}
ENV_CLASSES = {
    "trustcbf/merge-v0": ("scenarios.merge", "TrustMergeEnv"),
    "trustcbf/merge-main-v0": ("scenarios.merge", "TrustMergeMainEnv"),
    "trustcbf/intersection-v0": ("scenarios.intersection", "TrustIntersectionEnv"),
}
OLD = "trustcbf_highway_old"


def load_old(tree: str) -> str:
    """Copy ``tree``'s package as :data:`OLD` (renamed throughout) into a temporary directory on
    ``sys.path``; returns the directory."""
    src = Path(tree).resolve() / "trustcbf_highway"
    root = Path(tempfile.mkdtemp(prefix="ego_ab_"))
    dst = root / OLD
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns("__pycache__"))
    word = re.compile(r"\btrustcbf_highway\b")
    for path in dst.rglob("*.py"):
        path.write_text(word.sub(OLD, path.read_text(encoding="utf-8")), encoding="utf-8")
    sys.path.insert(0, str(root))
    return str(root)


class Timed:
    """One version's env with thread-CPU timers on ``env.step`` and on its egos' ``act``."""

    def __init__(self, package: str, env_id: str, cfg: dict) -> None:
        module, name = ENV_CLASSES[env_id]
        cls = getattr(importlib.import_module(f"{package}.{module}"), name)
        self.env = cls(config=cfg)
        self.act_s = self.step_s = 0.0
        self.acts = self.steps = 0

    def reset(self, seed: int) -> None:
        self.env.reset(seed=seed)
        for ego in self.env.controlled_vehicles:
            method = ego.act

            def act(*args, _method=method, **kwargs):
                t0 = time.thread_time()
                try:
                    return _method(*args, **kwargs)
                finally:
                    self.act_s += time.thread_time() - t0
                    self.acts += 1

            ego.act = act

    def step(self) -> bool:
        t0 = time.thread_time()
        _, _, term, trunc, _ = self.env.step(np.zeros(self.env.action_space.shape))
        self.step_s += time.thread_time() - t0
        self.steps += 1
        return bool(term or trunc)

    def positions(self) -> np.ndarray:
        return np.array([v.position for v in self.env.road.vehicles], float)


def compare(env_id: str, controller: str, cars: int, seeds: list[int], steps: int) -> dict:
    cfg = {"vehicles_count": cars, "traffic_mix": MIX, "compute_observation": False,
           **CONTROLLERS[controller]}  # fmt: skip
    old, new = Timed(OLD, env_id, dict(cfg)), Timed("trustcbf_highway", env_id, dict(cfg))
    same = True
    for seed in seeds:
        old.reset(seed)
        new.reset(seed)
        gc.collect()
        gc.disable()  # no collection pause lands on one version's step
        for k in range(steps):
            first, second = (old, new) if k % 2 == 0 else (new, old)
            done = first.step()
            done = second.step() or done
            pos_old, pos_new = old.positions(), new.positions()
            same = same and pos_old.shape == pos_new.shape and bool((pos_old == pos_new).all())
            if done:
                break
        gc.enable()
    return {
        "old_act_us": old.act_s / max(old.acts, 1) * 1e6,
        "new_act_us": new.act_s / max(new.acts, 1) * 1e6,
        "old_step_ms": old.step_s / max(old.steps, 1) * 1e3,
        "new_step_ms": new.step_s / max(new.steps, 1) * 1e3,
        "steps": new.steps,
        "same": same,
    }


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--old", required=True, help="source tree of the old version")
    parser.add_argument("--envs", default="trustcbf/merge-v0")
    parser.add_argument("--controller", default="trust-road", choices=tuple(CONTROLLERS))
    parser.add_argument("--cars", default="8,32", help="vehicles_count values")
    parser.add_argument("--seeds", type=int, default=2, help="episodes (seeds 0..n-1)")
    parser.add_argument("--steps", type=int, default=60, help="env.steps per episode at most")
    args = parser.parse_args(argv)
    load_old(args.old)
    import trustcbf_highway

    print(f"old: {args.old}; new: {Path(trustcbf_highway.__file__).parents[1]}; thread CPU "
          f"time; seeds 0..{args.seeds - 1}, ≤ {args.steps} steps; controller "
          f"{args.controller}; load before {os.getloadavg()[0]:.2f}\n")  # fmt: skip
    print("| env | cars | steps | old act µs | new act µs | act old/new | old step ms "
          "| new step ms | step old/new | same episodes |")
    print("|---|--:|--:|--:|--:|--:|--:|--:|--:|---|")
    for env_id in args.envs.split(","):
        for cars in (int(c) for c in args.cars.split(",")):
            r = compare(env_id, args.controller, cars, list(range(args.seeds)), args.steps)
            print(f"| {env_id} | {cars} | {r['steps']} | {r['old_act_us']:.0f} | "
                  f"{r['new_act_us']:.0f} | {r['old_act_us'] / r['new_act_us']:.2f} | "
                  f"{r['old_step_ms']:.2f} | {r['new_step_ms']:.2f} | "
                  f"{r['old_step_ms'] / r['new_step_ms']:.2f} | {r['same']} |", flush=True)
    print(f"\nload after {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
