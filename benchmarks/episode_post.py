"""An episode's post-processing beside its simulation: contract check, step records, metrics.

The runner checks every step's ``info["trustcbf"]`` (``check_step_info``), flattens the episode
into two frames (``step_records``) and computes its metrics (``episode_metrics``). This script
runs a few episodes, keeps their infos, and times, interleaved in one process (thread CPU time):

* the simulation itself (``env.step``);
* the contract check and the records as they are, and as they were before 2026-12-22 (a
  recursive type check per value; frames built by inference, then cast — pandas 3 infers text
  columns as strings first) — the old forms are kept here only for this comparison;
* the metrics.

    python benchmarks/episode_post.py [--seeds 3] [--repeat 3]
"""

from __future__ import annotations

import argparse
import os
import time
import types
from typing import Union, get_args, get_origin

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import pandas as pd  # noqa: E402

import trustcbf_highway  # noqa: E402
from trustcbf_highway.analysis.metrics import episode_metrics  # noqa: E402
from trustcbf_highway.analysis.records import (  # noqa: E402
    EGO_STEP_DTYPES,
    PAIR_STEP_DTYPES,
    cast_frame,
    step_records,
)
from trustcbf_highway.controllers import parse_controller  # noqa: E402
from trustcbf_highway.scenarios import step_info as si  # noqa: E402

trustcbf_highway.register_envs()
CASES = (
    ("trustcbf/merge-v0", "trust-road"),
    ("trustcbf/merge-main-v0", "fixed:5"),
    ("trustcbf/intersection-v0", "tactical"),
)
MIXED = {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3}


def _old_check_value(value, tp, where):  # the recursive check as it was
    origin = get_origin(tp)
    if origin is Union or origin is types.UnionType:
        args = get_args(tp)
        if value is None and type(None) in args:
            return
        (inner,) = [a for a in args if a is not type(None)]
        return _old_check_value(value, inner, where)
    if origin is tuple:
        for i, v in enumerate(value):
            _old_check_value(v, get_args(tp)[0], f"{where}[{i}]")
        return
    if isinstance(tp, type) and issubclass(tp, si._Record):
        hints = si._hints(tp)  # cached, as it was
        for name in si._field_names(tp):
            if name in value:
                _old_check_value(value[name], hints[name], f"{where}.{name}")
        return
    if type(value) is not tp:
        raise AssertionError(where)


def _old_check_all(infos):
    for record in infos:
        _old_check_value(record, si.StepInfo, "")


def _check_all(infos):
    for record in infos:
        si.check_step_info(record)


def _old_records(infos):
    ego, pairs = step_records(infos, "ep")
    return (cast_frame(pd.DataFrame({c: list(ego[c]) for c in ego.columns}), EGO_STEP_DTYPES),
            cast_frame(pd.DataFrame({c: list(pairs[c]) for c in pairs.columns}), PAIR_STEP_DTYPES))  # fmt: skip


def _cpu(fn, *args):
    t = time.thread_time()
    out = fn(*args)
    return time.thread_time() - t, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=3)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    sums = dict.fromkeys(("simulation", "check old", "check new", "records old", "records new",
                          "metrics"), 0.0)  # fmt: skip
    steps = 0
    for env_id, ctrl in CASES:
        for seed in range(args.seeds):
            cfg = {**parse_controller(ctrl).env_config(), "compute_observation": False,
                   "traffic_mix": MIXED}  # fmt: skip
            env = gym.make(env_id, config=cfg)
            env.reset(seed=seed)
            infos, t0 = [], time.thread_time()
            while True:
                _, _, term, trunc, info = env.step(None)
                infos.append(info["trustcbf"])
                if term or trunc:
                    break
            sums["simulation"] += time.thread_time() - t0
            env.close()
            steps += len(infos)
            for _ in range(args.repeat):  # interleaved: old, new, old, new ...
                sums["check old"] += _cpu(_old_check_all, infos)[0] / args.repeat
                sums["check new"] += _cpu(_check_all, infos)[0] / args.repeat
                sums["records old"] += _cpu(_old_records, infos)[0] / args.repeat
                dt, (ego, pairs) = _cpu(step_records, infos, "ep")
                sums["records new"] += dt / args.repeat
                sums["metrics"] += _cpu(episode_metrics, ego, pairs, 0.2)[0] / args.repeat  # fmt: skip
    sim = sums["simulation"]
    old = sums["check old"] + sums["records old"] + sums["metrics"]
    new = sums["check new"] + sums["records new"] + sums["metrics"]
    print(f"{len(CASES) * args.seeds} episodes, {steps} steps; CPU seconds, share of the simulation")
    for k, v in sums.items():
        print(f"  {k:12s} {v:7.3f} s  {v / sim:6.1%}")
    print(f"post-processing: old {old / sim:.1%} of the simulation, new {new / sim:.1%} "
          f"({old / new:.2f}x less); check {sums['check old'] / sums['check new']:.1f}x, "
          f"records {sums['records old'] / sums['records new']:.1f}x")  # fmt: skip


if __name__ == "__main__":
    main()
