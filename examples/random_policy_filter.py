"""A uniformly random policy with and without the trust-tuned CBF safety filter.

Both runs use the same seeds: ``env.reset(seed=s)`` and ``env.action_space.seed(s)``, so the
policy sends the same action sequence with and without the filter (further episodes of a seed
continue from the seeded generators). Prints, per run, collisions (with who was at fault, from
``info["trustcbf"]["egos"][0]["ego_at_fault"]``, and what was hit), episodes that left the road
(off road or the wrong way for more than 1 s, which ends the episode), goals reached, the ego's
mean speed and the filter's mean intervention.

    python examples/random_policy_filter.py --seeds 20 --mix coop-indiff
    python examples/random_policy_filter.py --seeds 20 --mix aggressive
    python examples/random_policy_filter.py --mix cooperative=0.3,indifferent=0.3,aggressive=0.4
"""

from __future__ import annotations

import argparse
import time
from collections import Counter

import gymnasium as gym
import numpy as np

import trustcbf_highway  # noqa: F401  (registers the trustcbf/* IDs)
from trustcbf_highway.analysis.presets import resolve_scenario
from trustcbf_highway.errors import TrustCBFError
from trustcbf_highway.safety_filter import TrustCBFSafetyFilter

MIXES = {
    "coop-indiff": {"cooperative": 0.5, "indifferent": 0.5, "aggressive": 0.0},
    "aggressive": {"cooperative": 0.25, "indifferent": 0.25, "aggressive": 0.5},
    "default": {"cooperative": 0.25, "indifferent": 0.5, "aggressive": 0.25},
}


def parse_mix(text: str) -> dict[str, float]:
    if text in MIXES:
        return dict(MIXES[text])
    mix = {"cooperative": 0.0, "indifferent": 0.0, "aggressive": 0.0}
    for part in text.split(","):
        label, _, value = part.partition("=")
        if label.strip() not in mix or not value:
            raise argparse.ArgumentTypeError(
                f"--mix: {part!r}; use a preset ({', '.join(MIXES)}) or label=fraction,..."
            )
        mix[label.strip()] = float(value)
    return mix


def parse_seeds(text: str) -> list[int]:
    """``20`` → 0..19; ``5-9`` → 5..9; ``1,4,7`` → those."""
    if "," in text:
        seeds = [int(s) for s in text.split(",") if s.strip()]
    elif "-" in text:
        lo, hi = text.split("-")
        seeds = list(range(int(lo), int(hi) + 1))
    else:
        seeds = list(range(int(text)))
    if not seeds:
        raise argparse.ArgumentTypeError(f"--seeds {text!r} selects no seed")
    return seeds


def run(args: argparse.Namespace, filtered: bool) -> dict:
    config = {
        "traffic_mix": args.mix,
        "duration": args.duration,
        "vehicles_count": args.vehicles_count,
    }
    env = TrustCBFSafetyFilter(
        gym.make(args.env, config=config), controller=args.controller, filter=filtered
    )  # a bad --controller raises ConfigError naming the names the filter takes
    out = {"episodes": 0, "collisions": 0, "at_fault": 0, "not_at_fault": 0, "goals": 0,
           "left_road": 0}  # fmt: skip
    hit: Counter = Counter()
    speeds, interventions, crash_log = [], [], []
    for seed in args.seeds:
        env.action_space.seed(seed)
        for episode in range(args.episodes):
            env.reset(seed=seed if episode == 0 else None)
            done, ep_speed = False, []
            while not done:
                _, _, terminated, truncated, info = env.step(env.action_space.sample())
                done = terminated or truncated
                ego = info["trustcbf"]["egos"][0]
                ep_speed.append(ego["speed_mps"])
                interventions.append(info["safety_filter"]["cbf_intervention_mean"])
            out["episodes"] += 1
            speeds.append(float(np.mean(ep_speed)))
            out["goals"] += bool(ego["goal_reached"])
            out["left_road"] += ego.get("failure") is not None  # off road / wrong way > 1 s
            if ego["crashed"]:
                out["collisions"] += 1
                fault = ego["ego_at_fault"]
                out["at_fault" if fault else "not_at_fault"] += 1
                hit[ego["collision_label"]] += 1
                crash_log.append(
                    (
                        seed,
                        episode,
                        round(info["trustcbf"]["time_s"], 1),
                        ego["collision_label"],
                        fault,
                    )
                )
    env.close()
    out["mean_speed"] = float(np.mean(speeds))
    out["mean_cbf_intervention"] = float(np.mean(interventions))
    out["hit"] = dict(hit)
    out["crash_log"] = crash_log
    return out


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--seeds", type=parse_seeds, default=parse_seeds("20"),
                   help="N (0..N-1), A-B or a,b,c (default 20)")  # fmt: skip
    p.add_argument("--mix", type=parse_mix, default=parse_mix("coop-indiff"),
                   help=f"traffic mix: {', '.join(MIXES)} or label=fraction,... (default coop-indiff)")  # fmt: skip
    p.add_argument("--episodes", type=int, default=1, help="episodes per seed (default 1)")
    p.add_argument("--env", default="trustcbf/merge-v0",
                   help="scenario: merge, merge-main, intersection or an env ID (default merge-v0)")  # fmt: skip
    p.add_argument("--controller", default="trust-road",
                   help="the filter's controller: trust-road (default), trust or fixed:<α>")  # fmt: skip
    p.add_argument("--duration", type=float, default=20.0, help="episode length [s]")
    p.add_argument("--vehicles-count", type=int, default=8)
    args = p.parse_args(argv)
    try:
        args.env = resolve_scenario(args.env)
        for filtered in (False, True):  # bad settings fail here, before any episode runs
            TrustCBFSafetyFilter(gym.make(args.env), controller=args.controller, filter=filtered)
    except TrustCBFError as err:
        p.error(str(err))  # exit code 2, the message without a traceback
    print(f"{args.env}  mix={args.mix}  seeds={args.seeds[0]}..{args.seeds[-1]} "
          f"({len(args.seeds)})  episodes/seed={args.episodes}  duration={args.duration:g} s  "
          f"vehicles={args.vehicles_count}")  # fmt: skip
    for filtered in (False, True):
        t0 = time.perf_counter()
        r = run(args, filtered)
        name = f"filter ({args.controller})" if filtered else "no filter"
        print(
            f"{name:>14}: collisions {r['collisions']}/{r['episodes']} "
            f"(ego at fault {r['at_fault']}, not at fault {r['not_at_fault']}; hit {r['hit']})  "
            f"left the road {r['left_road']}/{r['episodes']}  "
            f"goal {r['goals']}/{r['episodes']}  mean speed {r['mean_speed']:.2f} m/s  "
            f"mean CBF intervention {r['mean_cbf_intervention']:.3f}  "
            f"[{time.perf_counter() - t0:.1f} s]"
        )
        for seed, episode, t, label, fault in r["crash_log"]:
            print(f"{'':>16}seed {seed} ep {episode}: t={t} s hit {label}, ego at fault={fault}")


if __name__ == "__main__":
    main()
