"""Time ``env.step`` of our three envs with the ego driven by IDM, trust (daqp) and trust (cvxpy).

Per env ID, three envs (controller ``"idm"``, ``"trust"`` + daqp, ``"trust"`` + cvxpy) are reset
with the same seeds and stepped *round-robin* (the order rotates every step), so that load
changes of the machine hit all three alike. The first ``--warmup`` steps of a warm-up episode
are not timed; an episode that ends before ``--steps`` steps contributes fewer samples.

Table 1: wall time of ``env.step`` [ms] (median, p90, median per simulation frame; there are
``simulation_frequency / policy_frequency`` frames per step) and the median thread CPU time,
then the ratios trust-daqp / idm and trust-cvxpy / trust-daqp of the medians and p90s. The
issue's target: trust (daqp) adds at most 25 % to the step time of the plain highway-env driver
(the ``"idm"`` ego) on ``trustcbf/merge-v0``.

Table 2: where a step's time goes (means per step [ms], measured by timing wrappers on the
instances, package code untouched): the ego's ``act`` summed over the frames, the other vehicles'
``act`` (``road.act`` minus the ego), ``road.step`` (motion + collisions), the observation, the
info dict (``_info``, incl. the ego's ``info["trustcbf"]`` records) and the rest (reward,
termination, highway-env bookkeeping). Also the median ego decision per frame [µs] as measured
here and as reported in ``info["trustcbf"]["egos"][0]["solve_time_us"]`` (the last frame's).

If the target is missed (or with ``--profile``), one trust (daqp) ``trustcbf/merge-v0`` episode is
run under cProfile, enabled only inside the ego's ``act``: the top functions by cumulative time,
with calls and µs per call and per ``act`` (cProfile inflates small calls; the unprofiled ``act``
time is printed alongside).

Usage::

    SDL_VIDEODRIVER=dummy python benchmarks/env_step.py [--seeds 3] [--steps 40] [--profile]
"""

from __future__ import annotations

import argparse
import cProfile
import gc
import os
import pstats
import statistics
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import trustcbf_highway  # noqa: E402, F401  (registers the env IDs)

ENV_IDS = ("trustcbf/merge-v0", "trustcbf/merge-main-v0", "trustcbf/intersection-v0")
VARIANTS: dict[str, dict[str, Any]] = {
    "idm-plain": {
        "controller": "idm"
    },  # + the ego's act replaced by plain_idm_act (no diagnostics)
    "idm": {"controller": "idm"},
    "trust-daqp": {"controller": "trust", "solver": "daqp"},
    "trust-cvxpy": {"controller": "trust", "solver": "cvxpy"},
    "tactical": {"controller": "tactical"},  # the tactical layer (docs/tactical.md)
}
TARGET = 1.25
PARTS = ("ego_act", "traffic_act", "road_step", "observe", "info")
_clock = time.perf_counter


class StepTimer:
    """Timing wrappers on one env's instances (re-installed after every reset)."""

    def __init__(self) -> None:
        self.acc: dict[str, float] = defaultdict(float)
        self.ego_frames: list[float] = []
        self.profiler: cProfile.Profile | None = None

    def _wrap(
        self,
        obj: Any,
        name: str,
        key: str,
        per_call: list[float] | None = None,
        profiler: cProfile.Profile | None = None,
    ) -> None:
        current = vars(obj).get(name)  # an instance override (idm-plain) or our own wrapper
        if current is None:
            method = getattr(type(obj), name).__get__(obj)
        else:
            method = getattr(current, "__wrapped__", current)
        acc = self.acc

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = _clock()
            if profiler is not None:
                profiler.enable()
            try:
                return method(*args, **kwargs)
            finally:
                if profiler is not None:
                    profiler.disable()
                dt = _clock() - t0
                acc[key] += dt
                if per_call is not None:
                    per_call.append(dt)

        timed.__wrapped__ = method  # type: ignore[attr-defined]
        setattr(obj, name, timed)

    def install(self, env: gym.Env) -> None:
        u = env.unwrapped
        self._wrap(u.controlled_vehicles[0], "act", "ego_act", self.ego_frames, self.profiler)
        self._wrap(u.road, "act", "road_act")
        self._wrap(u.road, "step", "road_step")
        self._wrap(u.observation_type, "observe", "observe")
        self._wrap(u, "_info", "info")

    def take(self) -> dict[str, float]:
        out = dict(self.acc)
        self.acc.clear()
        return out


def make_env(env_id: str, variant: str) -> gym.Env:
    return gym.make(env_id, config=dict(VARIANTS[variant]))


def plain_idm_act(ego: Any) -> Callable[..., None]:
    """The ``"idm"`` ego's ``act`` without its diagnostics: highway-env's ``IDMVehicle.act``.

    Same driving as :class:`IDMEgoVehicle` (incl. leaving the merge lane), so the same
    trajectories; only the per-frame barrier/neighbour records of ``info["trustcbf"]`` are gone.
    """
    from highway_env.vehicle.behavior import IDMVehicle

    def act(action: Any = None) -> None:
        if ego.scenario == "merge" and ego.lane_index == ("b", "c", 2):
            ego.target_lane_index = ("b", "c", 1)
        IDMVehicle.act(ego)

    return act


def reset(env: gym.Env, variant: str, seed: int) -> None:
    env.reset(seed=seed)
    if variant == "idm-plain":
        ego = env.unwrapped.controlled_vehicles[0]
        ego.act = plain_idm_act(ego)


def percentile(xs: list[float], q: float) -> float:
    return float(np.percentile(xs, q)) if xs else float("nan")


def run_env(env_id: str, seeds: list[int], steps: int, warmup: int) -> dict[str, dict]:
    """Round-robin timing of the three variants of one env ID."""
    names = list(VARIANTS)
    envs = {n: make_env(env_id, n) for n in names}
    timers = {n: StepTimer() for n in names}
    u0 = envs[names[0]].unwrapped
    frames = int(u0.config["simulation_frequency"] // u0.config["policy_frequency"])
    res: dict[str, dict] = {
        n: {"wall": [], "cpu": [], "parts": defaultdict(float), "solve_us": [], "frames": frames}
        for n in names
    }
    for n in names:  # warm-up (imports, solver set-up, caches)
        reset(envs[n], n, 10_000)
        for _ in range(warmup):
            envs[n].step(envs[n].action_space.sample())
    k = 0
    for seed in seeds:
        live = {}
        for n in names:
            reset(envs[n], n, seed)
            timers[n].install(envs[n])
            timers[n].ego_frames.clear()
            live[n] = True
        gc.collect()
        for _ in range(steps):
            order = names[k % len(names) :] + names[: k % len(names)]
            k += 1
            for n in order:
                if not live[n]:
                    continue
                env, timer = envs[n], timers[n]
                action = np.zeros(env.action_space.shape)
                timer.take()
                c0, t0 = time.thread_time(), _clock()
                _, _, term, trunc, info = env.step(action)
                wall, cpu = _clock() - t0, time.thread_time() - c0
                r = res[n]
                r["wall"].append(wall)
                r["cpu"].append(cpu)
                parts = timer.take()
                parts["traffic_act"] = parts.pop("road_act", 0.0) - parts.get("ego_act", 0.0)
                parts["rest"] = wall - sum(parts.get(p, 0.0) for p in PARTS)
                for p, v in parts.items():
                    r["parts"][p] += v
                r["solve_us"].append(float(info["trustcbf"]["egos"][0]["solve_time_us"]))
                live[n] = not (term or trunc)
        for n in names:
            res[n].setdefault("ego_frames", []).extend(timers[n].ego_frames)
            ego = envs[n].unwrapped.controlled_vehicles[0]
            res[n].setdefault("ends", []).append(tuple(np.round(ego.position, 6)))
    for env in envs.values():
        env.close()
    return res


def ratio_ci(num: list[float], den: list[float], reps: int = 2000) -> tuple[float, float]:
    """95 % bootstrap interval of median(num) / median(den) (steps resampled)."""
    rng = np.random.default_rng(0)
    a, b = np.asarray(num), np.asarray(den)
    ra = np.median(rng.choice(a, (reps, len(a))), axis=1)
    rb = np.median(rng.choice(b, (reps, len(b))), axis=1)
    lo, hi = np.percentile(ra / rb, [2.5, 97.5])
    return float(lo), float(hi)


def format_tables(results: dict[str, dict[str, dict]]) -> str:
    ms = 1e3
    lines = [
        "Table 1: env.step wall time [ms] (cpu = thread CPU time)",
        "",
        "| env | controller | steps | median | p90 | median/frame | cpu median |",
        "|---|---|--:|--:|--:|--:|--:|",
    ]
    ratios = []
    for env_id, res in results.items():
        for n, r in res.items():
            med = statistics.median(r["wall"]) * ms
            lines.append(
                f"| {env_id} | {n} | {len(r['wall'])} | {med:.2f} | "
                f"{percentile(r['wall'], 90) * ms:.2f} | {med / r['frames']:.2f} | "
                f"{statistics.median(r['cpu']) * ms:.2f} |"
            )

        def stat(n: str, q: float, key: str = "wall", res: dict = res) -> float:
            return percentile(res[n][key], q)

        lo, hi = ratio_ci(res["trust-daqp"]["wall"], res["idm"]["wall"])
        same = res["idm"]["ends"] == res["idm-plain"]["ends"]
        ratios.append(
            f"| {env_id} | {stat('trust-daqp', 50) / stat('idm', 50):.2f} [{lo:.2f}, {hi:.2f}] | "
            f"{stat('trust-daqp', 90) / stat('idm', 90):.2f} | "
            f"{stat('trust-daqp', 50, 'cpu') / stat('idm', 50, 'cpu'):.2f} | "
            f"{stat('trust-daqp', 50) / stat('idm-plain', 50):.2f}{'' if same else ' (!)'} | "
            f"{stat('trust-daqp', 50, 'cpu') / stat('idm-plain', 50, 'cpu'):.2f} | "
            f"{stat('idm', 50) / stat('idm-plain', 50):.2f} | "
            f"{stat('trust-cvxpy', 50) / stat('trust-daqp', 50):.2f} | "
            f"{stat('trust-cvxpy', 90) / stat('trust-daqp', 90):.2f} |"
        )
    if all("tactical" in res for res in results.values()):
        ratios.append("")
        ratios.append("| env | tactical/idm median [95% CI] | p90 | cpu median |")
        ratios.append("|---|--:|--:|--:|")
        for env_id, res in results.items():
            lo, hi = ratio_ci(res["tactical"]["wall"], res["idm"]["wall"])
            ratios.append(
                f"| {env_id} | {percentile(res['tactical']['wall'], 50) / percentile(res['idm']['wall'], 50):.2f}"
                f" [{lo:.2f}, {hi:.2f}] | "
                f"{percentile(res['tactical']['wall'], 90) / percentile(res['idm']['wall'], 90):.2f} | "
                f"{percentile(res['tactical']['cpu'], 50) / percentile(res['idm']['cpu'], 50):.2f} |"
            )
    lines += [
        "",
        "Ratios (target: trust-daqp/idm median <= 1.25 on trustcbf/merge-v0)",
        "",
        "| env | trust-daqp/idm median [95% CI] | p90 | cpu median "
        "| trust-daqp/idm-plain median | cpu median | idm/idm-plain median "
        "| trust-cvxpy/trust-daqp median | p90 |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|",
        *ratios,
        "",
        "idm-plain: the idm ego with its act replaced by highway-env's IDMVehicle.act (no "
        "info diagnostics);",
        "same trajectories as idm (checked on the final positions; '(!)' if not).",
        "",
        "Table 2: mean time per env.step [ms] by part; ego decision per frame [us]",
        "",
        "| env | controller | ego act | traffic act | road.step | observe | info | rest | total "
        "| ego share | ego/frame median | info solve_time_us median |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for env_id, res in results.items():
        for n, r in res.items():
            steps = len(r["wall"])
            mean = {p: v / steps * ms for p, v in r["parts"].items()}
            total = sum(r["wall"]) / steps * ms
            cells = " | ".join(f"{mean.get(p, 0.0):.2f}" for p in (*PARTS, "rest"))
            lines.append(
                f"| {env_id} | {n} | {cells} | {total:.2f} | {mean['ego_act'] / total:.0%} | "
                f"{statistics.median(r['ego_frames']) * 1e6:.0f} | "
                f"{statistics.median(r['solve_us']):.0f} |"
            )
    return "\n".join(lines)


def _where(func: tuple[str, int, str]) -> str:
    path, line, name = func
    for marker in ("site-packages/", "trustcbf_highway/"):
        if marker in path:
            prefix = "" if marker == "site-packages/" else "trustcbf_highway/"
            path = prefix + path.split(marker, 1)[1]
            break
    return f"{path}:{line}:{name}" if line else name


def profile_merge(seed: int, top: int) -> str:
    """cProfile of the ego's ``act`` over one trust (daqp) merge-v0 episode."""
    env = make_env("trustcbf/merge-v0", "trust-daqp")
    env.reset(seed=10_000)
    for _ in range(5):
        env.step(np.zeros(env.action_space.shape))
    timer = StepTimer()
    env.reset(seed=seed)
    timer.install(env)  # unprofiled pass first, for the real per-act time
    done, steps = False, 0
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
        done, steps = term or trunc, steps + 1
    plain = statistics.median(timer.ego_frames) * 1e6
    plain_mean = sum(timer.ego_frames) / len(timer.ego_frames) * 1e6
    profiler = cProfile.Profile()
    timer = StepTimer()
    timer.profiler = profiler
    env.reset(seed=seed)
    timer.install(env)
    done = False
    while not done:
        _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
        done = term or trunc
    env.close()
    acts = len(timer.ego_frames)
    profiled = sum(timer.ego_frames) / acts * 1e6
    stats = pstats.Stats(profiler)
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][3], reverse=True)  # type: ignore[attr-defined]
    lines = [
        f"cProfile of the ego's act, trustcbf/merge-v0 trust-daqp seed {seed}: {steps} steps, "
        f"{acts} acts; act unprofiled median {plain:.0f} us, mean {plain_mean:.0f} us; "
        f"profiled mean {profiled:.0f} us",
        "(cum/own: profiled times; '~ unprof.': % of act x the unprofiled median act)",
        "",
        "| function | calls/act | cum us/call | cum us/act | % of act | ~ unprof. us/act "
        "| own us/act |",
        "|---|--:|--:|--:|--:|--:|--:|",
    ]
    for func, (_cc, nc, tt, ct, _callers) in rows[:top]:
        lines.append(
            f"| {_where(func)} | {nc / acts:.1f} | {ct / nc * 1e6:.1f} | {ct / acts * 1e6:.1f} | "
            f"{ct / acts * 1e6 / profiled:.0%} | {ct / acts * 1e6 / profiled * plain:.0f} | "
            f"{tt / acts * 1e6:.1f} |"
        )
    stats.calc_callees()
    callees = stats.all_callees  # type: ignore[attr-defined]
    for parent in ("act", "decide"):
        funcs = [f for f in callees if f[2] == parent and "trustcbf_highway" in f[0]]
        funcs = [f for f in funcs if stats.stats[f][1] >= acts]  # type: ignore[attr-defined]
        if not funcs:
            continue
        kids = sorted(callees[funcs[0]].items(), key=lambda kv: kv[1][3], reverse=True)
        lines += ["", f"Callees of {_where(funcs[0])} (cum us per act, profiled; % of act):", ""]
        lines += [
            f"- {_where(f)}: {v[3] / acts * 1e6:.0f} us ({v[3] / acts * 1e6 / profiled:.0%}), "
            f"{v[1] / acts:.1f} calls"
            for f, v in kids[:10]
        ]
    own = sorted(rows, key=lambda kv: kv[1][2], reverse=True)
    lines += ["", "Top by own time:", "", "| function | calls/act | own us/call | own us/act |"]
    lines.append("|---|--:|--:|--:|")
    for func, (_cc, nc, tt, _ct, _callers) in own[:top]:
        lines.append(
            f"| {_where(func)} | {nc / acts:.1f} | {tt / nc * 1e6:.2f} | {tt / acts * 1e6:.1f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=3, help="episodes (seeds 0..n-1) per env")
    parser.add_argument("--steps", type=int, default=40, help="timed env.steps per episode")
    parser.add_argument("--warmup", type=int, default=5, help="untimed steps of a warm-up episode")
    parser.add_argument("--envs", default=",".join(ENV_IDS), help="comma list of env IDs")
    parser.add_argument("--profile", action="store_true", help="profile even if the target is met")
    parser.add_argument("--profile-seed", type=int, default=0)
    parser.add_argument("--top", type=int, default=15)
    args = parser.parse_args(argv)
    seeds = list(range(args.seeds))
    t0 = _clock()
    results: dict[str, dict[str, dict]] = {}
    for env_id in args.envs.split(","):
        results[env_id] = run_env(env_id, seeds, args.steps, args.warmup)
    load = os.getloadavg()
    print(
        f"seeds {seeds}, {args.steps} steps each, {os.cpu_count()} CPUs, "
        f"load {load[0]:.1f}/{load[1]:.1f}, {_clock() - t0:.0f} s\n"
    )
    print(format_tables(results))
    merge = results.get("trustcbf/merge-v0")
    worst = float("nan")
    if merge:
        print()
        for base in ("idm", "idm-plain"):
            for key in ("wall", "cpu"):
                ratio = statistics.median(merge["trust-daqp"][key]) / statistics.median(
                    merge[base][key]
                )
                worst = ratio if not worst >= ratio else worst
                verdict = "met" if ratio <= TARGET else "NOT met"
                print(
                    f"merge-v0: trust-daqp/{base} median {key} = {ratio:.2f} "
                    f"(target <= {TARGET}): {verdict}"
                )
    if args.profile or worst > TARGET:
        print()
        print(profile_merge(args.profile_seed, args.top))


if __name__ == "__main__":
    main()
