"""Per-episode cost model of a benchmark episode: where one ``env.step`` goes, against the floor.

For every scenario and controller, the variants below are reset with the same seeds and stepped
*round-robin* (the order rotates every step, so load changes of the shared machine hit all of
them alike); timing wrappers on the instances (package code untouched) split each step into

* ``observe``   highway-env's observation (``observation_type.observe``),
* ``traffic``   the traffic's ``act`` (``road.act`` minus the egos' ``act``),
* ``road_step`` ``road.step`` (motion + collision checks),
* ``ego_act``   our egos' ``act`` (nominal input, trust, CBF-QP, diagnostics),
* ``info``      ``_info`` (``info["trustcbf"]``),
* ``rest``      everything else in ``env.step`` (reward, termination, gymnasium wrappers),
* ``records``   per step, the runner's post-processing of the episode
  (:func:`~trustcbf_highway.analysis.metrics.step_records` +
  :func:`~trustcbf_highway.analysis.metrics.episode_metrics` on the collected infos, timed once
  per episode and divided by its steps).

The runner's **benchmark episode** costs ``total - observe + records`` per step: it runs with
``compute_observation=False`` (``SkippedObservation`` costs ~1 µs; trajectories are unchanged,
tested) — checked here by the ``trust-road (runner)`` variant, which is run *with* the switch off.
The **floor** is the same traffic with highway-env's plain IDM ego (:func:`env_step.plain_idm_act`:
``IDMVehicle.act``, no diagnostics) and no observation: ``total - observe`` of the ``floor``
variant. ``ratio`` = benchmark episode / floor.

Growth: the same split for ``trust-road`` and ``floor`` with ``vehicles_count`` 4, 8, 16, 32
(merge-v0) and with 1, 2, 4 egos (intersection-v0, its ``MAX_EGOS``), with the exponent b of
``cost ∝ n^b`` fitted by least squares on log cost vs log n — n being the traffic actually placed
at reset (column ``traffic``: merge-v0 has room for 13 cars, so 16 and 32 both give 13) for the
car sweep and the number of egos for the ego sweep.

Usage::

    python benchmarks/cost_model.py                       # all three tables, default sizes
    python benchmarks/cost_model.py --seeds 2 --steps 20 --plot docs/img/cost_model.png
    python benchmarks/cost_model.py --only split          # split | cars | egos
    python benchmarks/cost_model.py --profile 8,32 --seeds 2   # cProfile of the ego's act only
"""

from __future__ import annotations

import argparse
import gc
import math
import os
import sys
import time
from collections import defaultdict
from collections.abc import Sequence
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402
from env_step import plain_idm_act  # noqa: E402

import trustcbf_highway  # noqa: E402, F401  (registers the env IDs)
from trustcbf_highway.analysis.metrics import episode_metrics, step_records  # noqa: E402

SCENARIOS = ("trustcbf/merge-v0", "trustcbf/merge-main-v0", "trustcbf/intersection-v0")
#: name -> env config of the variant (``plain`` replaces the egos' act by plain_idm_act)
CONTROLLERS: dict[str, dict[str, Any]] = {
    "floor": {"controller": "idm", "plain": True},
    "idm": {"controller": "idm"},
    "none": {"controller": "none"},
    "fixed:5": {"controller": "fixed", "alpha": 5.0},
    "trust": {"controller": "trust"},
    "trust-road": {"controller": "trust", "trust_model": "road"},
    "trust-road (runner)": {"controller": "trust", "trust_model": "road", "off": True},
    "tactical": {"controller": "tactical"},  # the tactical layer (docs/tactical.md)
    # the same with the layer's step as before the speed-up of issue 14 (its test oracle)
    "tactical (old)": {"controller": "tactical", "oracle": True},
}
PARTS = ("observe", "traffic", "road_step", "ego_act", "info", "rest", "records")
MIX = {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3}
TARGETS = {"trust-road": 1.4, "fixed:5": 1.3}
#: the untimed warm-up episode's seed (below the held-out seeds, which start at 9000)
WARM_UP_SEED = 1_000
#: Thread CPU time by default: unlike wall time it does not grow when the other jobs of a shared
#: machine take the cores (``--clock wall`` for wall time).
_CLOCKS = {"cpu": time.thread_time, "wall": time.perf_counter}
_clock = _CLOCKS["cpu"]


class Timers:
    """Timing wrappers on one env's instances (re-installed after every reset)."""

    def __init__(self) -> None:
        self.acc: dict[str, float] = defaultdict(float)

    def _wrap(self, obj: Any, name: str, key: str) -> None:
        current = vars(obj).get(name)  # an instance override (plain idm) or our own wrapper
        method = getattr(current, "__wrapped__", current) or getattr(type(obj), name).__get__(obj)
        acc, clock = self.acc, _clock

        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = clock()
            try:
                return method(*args, **kwargs)
            finally:
                acc[key] += clock() - t0

        timed.__wrapped__ = method  # type: ignore[attr-defined]
        setattr(obj, name, timed)

    def install(self, env: gym.Env) -> None:
        u = env.unwrapped
        for ego in u.controlled_vehicles:
            self._wrap(ego, "act", "ego_act")
        self._wrap(u.road, "act", "road_act")
        self._wrap(u.road, "step", "road_step")
        self._wrap(u.observation_type, "observe", "observe")
        self._wrap(u, "_info", "info")

    def take(self) -> dict[str, float]:
        out = dict(self.acc)
        self.acc.clear()
        return out


def _make(env_id: str, variant: dict[str, Any], extra: dict[str, Any]) -> gym.Env:
    cfg = {k: v for k, v in variant.items() if k not in ("plain", "off", "oracle")}
    cfg.update(extra)
    cfg["compute_observation"] = not variant.get("off", False)
    return gym.make(env_id, config=cfg)


def _reset(env: gym.Env, variant: dict[str, Any], seed: int) -> None:
    env.reset(seed=seed)
    if variant.get("plain"):
        for ego in env.unwrapped.controlled_vehicles:
            ego.act = plain_idm_act(ego)
    if variant.get("oracle"):  # tests/control/tactical_oracle.py: the old tactical step
        sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests",
                                        "control"))  # fmt: skip
        from tactical_oracle import as_oracle

        for ego in env.unwrapped.controlled_vehicles:
            as_oracle(ego.controller)


def measure(
    env_id: str,
    variants: Sequence[str],
    seeds: Sequence[int],
    steps: int,
    extra: dict[str, Any],
) -> dict[str, dict[str, float]]:
    """Round-robin timing of ``variants`` of one env; mean ms per step by part."""
    envs = {n: _make(env_id, CONTROLLERS[n], extra) for n in variants}
    sums: dict[str, dict[str, float]] = {n: defaultdict(float) for n in variants}
    counts = dict.fromkeys(variants, 0)
    for n in variants:  # warm-up: imports, solver set-up, caches
        _reset(envs[n], CONTROLLERS[n], WARM_UP_SEED)
        for _ in range(3):
            envs[n].step(np.zeros(envs[n].action_space.shape))
    k = 0
    for seed in seeds:
        timers = {n: Timers() for n in variants}
        infos: dict[str, list] = {n: [] for n in variants}
        live = dict.fromkeys(variants, True)
        for n in variants:
            _reset(envs[n], CONTROLLERS[n], seed)
            timers[n].install(envs[n])
            u = envs[n].unwrapped
            sums[n]["cars"] += len(u.road.vehicles) - len(u.controlled_vehicles)
        gc.collect()
        for _ in range(steps or 10_000):  # 0: every episode to its end
            if not any(live.values()):
                break
            order = list(variants[k % len(variants) :]) + list(variants[: k % len(variants)])
            k += 1
            for n in order:
                if not live[n]:
                    continue
                env, timer = envs[n], timers[n]
                action = np.zeros(env.action_space.shape)
                timer.take()
                t0 = _clock()
                _, _, term, trunc, info = env.step(action)
                wall = _clock() - t0
                parts = timer.take()
                parts["traffic"] = parts.pop("road_act", 0.0) - parts.get("ego_act", 0.0)
                parts["rest"] = wall - sum(parts.get(p, 0.0) for p in PARTS)
                for p, v in parts.items():
                    sums[n][p] += v
                sums[n]["total"] += wall
                counts[n] += 1
                infos[n].append(info["trustcbf"])
                live[n] = not (term or trunc)
        for n in variants:  # the runner's post-processing of what was collected
            t0 = _clock()
            ego_steps, pair_steps = step_records(infos[n], "ep")
            episode_metrics(ego_steps, pair_steps, 0.2)
            sums[n]["records"] += _clock() - t0
    for env in envs.values():
        env.close()
    out = {}
    for n in variants:
        mean = {p: v / counts[n] * 1e3 for p, v in sums[n].items() if p != "cars"}
        mean["cars"] = sums[n]["cars"] / len(seeds)  # traffic at reset (the envs cap it)
        mean.setdefault("observe", 0.0)
        mean["episode"] = mean["total"] - mean["observe"] + mean["records"]
        mean["steps"] = counts[n]
        out[n] = mean
    floor = out["floor"]["total"] - out["floor"]["observe"] if "floor" in out else math.nan
    for n in variants:
        out[n]["floor"] = floor
        out[n]["ratio"] = out[n]["episode"] / floor
    return out


def fit_exponent(ns: Sequence[float], costs: Sequence[float]) -> float:
    """b of cost ∝ n^b (least squares on log cost vs log n)."""
    return float(np.polyfit(np.log(ns), np.log(costs), 1)[0])


def split_table(results: dict[str, dict[str, dict[str, float]]]) -> str:
    head = (
        "| scenario | controller | steps | observe | traffic | road.step | ego act | info | rest "
        "| records | step total | benchmark episode | floor | ratio |"
    )
    lines = [head, "|---|---|--:|" + "--:|" * 11]
    for env_id, res in results.items():
        for n, r in res.items():
            cells = " | ".join(f"{r.get(p, 0.0):.2f}" for p in PARTS)
            lines.append(
                f"| {env_id.split('/')[-1]} | {n} | {r['steps']} | {cells} | {r['total']:.2f} "
                f"| {r['episode']:.2f} | {r['floor']:.2f} | **{r['ratio']:.2f}** |"
            )
    return "\n".join(lines)


def growth_table(
    label: str, rows: dict[int, dict[str, dict[str, float]]], variants: Sequence[str]
) -> tuple[str, dict[str, dict[str, float]]]:
    ns = sorted(rows)
    # the x of the fit: traffic actually placed at reset for the car sweep (the envs place fewer
    # than vehicles_count when the road is full), the ego count for the ego sweep
    xs = [rows[n][variants[0]]["cars"] if label == "cars" else n for n in ns]
    keys = ("ego_act", "traffic", "road_step", "info", "records", "observe", "episode")
    lines = [
        f"| {label} | traffic | controller | " + " | ".join(keys) + " | floor | ratio |",
        "|--:|--:|---|" + "--:|" * (len(keys) + 2),
    ]
    for n in ns:
        for v in variants:
            r = rows[n][v]
            cells = " | ".join(f"{r.get(k, 0.0):.2f}" for k in keys)
            lines.append(
                f"| {n} | {r['cars']:g} | {v} | {cells} | {r['floor']:.2f} | {r['ratio']:.2f} |"
            )
    exps: dict[str, dict[str, float]] = {}
    for v in variants:
        exps[v] = {
            k: fit_exponent(xs, [max(rows[n][v].get(k, 0.0), 1e-6) for n in ns])
            for k in (*keys, "floor")
            if all(rows[n][v].get(k, 0.0) > 0 for n in ns)
        }
        cells = " | ".join(f"{exps[v][k]:.2f}" if k in exps[v] else "–" for k in keys)
        floor_b = exps[v].get("floor", math.nan)
        lines.append(f"| exponent b | | {v} | {cells} | {floor_b:.2f} | |")
    return "\n".join(lines), exps


def plot(
    cars: dict[int, dict[str, dict[str, float]]],
    egos: dict[int, dict[str, dict[str, float]]],
    path: str,
) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for ax, rows, xlabel, variant in (
        (axes[0], cars, "traffic vehicles (merge-v0)", "trust-road"),
        (axes[1], egos, "controlled egos (intersection-v0)", "trust-road"),
    ):
        if not rows:
            ax.set_visible(False)
            continue
        ns = sorted(rows)
        bottom = np.zeros(len(ns))
        for part, colour in (
            ("traffic", "#8da0cb"),
            ("road_step", "#66c2a5"),
            ("ego_act", "#fc8d62"),
            ("info", "#e78ac3"),
            ("records", "#a6d854"),
            ("rest", "#b3b3b3"),
        ):
            vals = np.array([rows[n][variant].get(part, 0.0) for n in ns])
            ax.bar([str(n) for n in ns], vals, bottom=bottom, label=part, color=colour)
            bottom += vals
        floor = [rows[n][variant]["floor"] for n in ns]
        ax.plot([str(n) for n in ns], floor, "k_", markersize=28, mew=2, label="floor")
        obs = [rows[n][variant].get("observe", 0.0) for n in ns]
        ax.plot([str(n) for n in ns], bottom + np.array(obs), "kv", label="+ observation (skipped)")
        for x, (b, f) in enumerate(zip(bottom, floor)):
            ax.annotate(f"{b / f:.2f}x", (x, b), ha="center", va="bottom", fontsize=8)
        ax.set_xlabel(xlabel)
        ax.set_ylabel("ms per env.step")
        ax.set_title(f"{variant} benchmark episode vs floor", fontsize=9)
    axes[0].legend(fontsize=7, loc="upper left")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    print(f"wrote {path}")


def profile_ego(
    env_id: str, controller: str, cars: int, seeds: Sequence[int], top: int, sort: str = "cum"
) -> str:
    """cProfile of the egos' ``act`` only (enabled inside it), over whole episodes; rows by
    cumulative (``sort="cum"``) or own (``"own"``) time."""
    import cProfile
    import pstats

    variant = CONTROLLERS[controller]
    env = _make(env_id, {**variant, "off": True}, {"vehicles_count": cars, "traffic_mix": MIX})
    profiler = cProfile.Profile(time.thread_time)  # CPU time: preemption by other jobs left out
    acts, cpu = 0, 0.0
    for seed in seeds:
        _reset(env, variant, seed)
        placed = len(env.unwrapped.road.vehicles) - len(env.unwrapped.controlled_vehicles)
        for ego in env.unwrapped.controlled_vehicles:
            method = ego.act

            def act(*args: Any, _method: Any = method, **kwargs: Any) -> Any:
                nonlocal acts, cpu
                t0 = time.thread_time()
                profiler.enable()
                try:
                    return _method(*args, **kwargs)
                finally:
                    profiler.disable()
                    acts += 1
                    cpu += time.thread_time() - t0

            ego.act = act
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(np.zeros(env.action_space.shape))
            done = term or trunc
    env.close()
    stats = pstats.Stats(profiler)
    total = max(sum(v[3] for f, v in stats.stats.items() if f[2] == "act"), 1e-12)  # type: ignore[attr-defined]
    col = 3 if sort == "cum" else 2
    rows = sorted(stats.stats.items(), key=lambda kv: kv[1][col], reverse=True)  # type: ignore[attr-defined]
    lines = [
        f"cProfile of the ego's act: {env_id} {controller}, vehicles_count {cars} ({placed} "
        f"placed), seeds {list(seeds)}: {acts} acts, {cpu / max(acts, 1) * 1e3:.2f} ms CPU per act "
        "(profiled, thread CPU time; cProfile inflates small calls)",
        "",
        "| function | calls/act | cum ms/act | % of act | own ms/act |",
        "|---|--:|--:|--:|--:|",
    ]
    for (path, line, name), (_cc, nc, tt, ct, _callers) in rows[: top + 1]:
        where = path.split("site-packages/")[-1].split("trustcbf_highway/")[-1]
        lines.append(
            f"| {where}:{line}:{name} | {nc / acts:.1f} | {ct / acts * 1e3:.2f} | "
            f"{ct / total:.0%} | {tt / acts * 1e3:.3f} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=2, help="episodes (seeds 0..n-1) per env")
    parser.add_argument(
        "--steps", type=int, default=0, help="timed env.steps per episode (0: to its end)"
    )
    parser.add_argument("--vehicles", type=int, default=8, help="vehicles_count of the split")
    parser.add_argument("--envs", default=",".join(SCENARIOS))
    parser.add_argument("--controllers", default=",".join(CONTROLLERS))
    parser.add_argument("--cars", default="4,8,16,32", help="vehicles_count values (merge-v0)")
    parser.add_argument("--egos", default="1,2,4", help="controlled_vehicles (intersection-v0)")
    parser.add_argument("--only", choices=("split", "cars", "egos"), action="append")
    parser.add_argument("--plot", default=None, help="PNG of the growth tables")
    parser.add_argument("--clock", choices=tuple(_CLOCKS), default="cpu")
    parser.add_argument(
        "--profile", default=None, help="comma list of vehicles_count: profile the ego's act only"
    )
    parser.add_argument("--profile-controller", default="trust-road", choices=tuple(CONTROLLERS))
    parser.add_argument("--profile-top", type=int, default=15, help="rows of the profile")
    parser.add_argument("--profile-sort", choices=("cum", "own"), default="cum")
    args = parser.parse_args(argv)
    global _clock
    _clock = _CLOCKS[args.clock]
    if args.profile:
        for cars in (int(x) for x in args.profile.split(",")):
            env_id = args.envs.split(",")[0]
            print(profile_ego(env_id, args.profile_controller, cars, range(args.seeds),
                              args.profile_top, args.profile_sort))  # fmt: skip
            print()
        return
    only = set(args.only or ("split", "cars", "egos"))
    seeds = list(range(args.seeds))
    start = time.perf_counter()
    load0 = os.getloadavg()
    base = {"traffic_mix": MIX, "duration": 25.0}
    print(
        f"{args.clock} time; seeds {seeds} (timing only; no result is scored), "
        f"{args.steps or 'all'} steps each, "
        f"{os.cpu_count()} CPUs, load before {load0[0]:.2f}/{load0[1]:.2f}\n"
    )
    if "split" in only:
        controllers = args.controllers.split(",")
        if "floor" not in controllers:
            controllers.insert(0, "floor")
        results = {
            e: measure(e, controllers, seeds, args.steps, {**base, "vehicles_count": args.vehicles})
            for e in args.envs.split(",")
        }
        print(f"Split of one env.step [ms, mean per step], vehicles_count={args.vehicles}\n")
        print(split_table(results))
        print()
        for n, target in TARGETS.items():
            ratios = [res[n]["ratio"] for res in results.values() if n in res]
            if not ratios:  # the variant was not run
                continue
            worst = max(ratios)
            print(f"{n}: worst ratio to the floor {worst:.2f} (target <= {target}): "
                  f"{'met' if worst <= target else 'NOT met'}")  # fmt: skip
        print()
    grow_variants = ["floor", "trust-road"]
    cars: dict[int, dict[str, dict[str, float]]] = {}
    egos: dict[int, dict[str, dict[str, float]]] = {}
    if "cars" in only:
        for n in (int(x) for x in args.cars.split(",")):
            cars[n] = measure(
                "trustcbf/merge-v0", grow_variants, seeds, args.steps, {**base, "vehicles_count": n}
            )
        print("Growth with vehicles_count (merge-v0, 1 ego) [ms per step]\n")
        print(growth_table("cars", cars, grow_variants)[0])
        print()
    if "egos" in only:
        for n in (int(x) for x in args.egos.split(",")):
            extra = {**base, "vehicles_count": args.vehicles, "controlled_vehicles": n}
            if n > 1:
                extra["observation"] = {
                    "type": "MultiAgentObservation",
                    "observation_config": {"type": "Kinematics"},
                }
            egos[n] = measure("trustcbf/intersection-v0", grow_variants, seeds, args.steps, extra)
        print(f"Growth with controlled egos (intersection-v0, vehicles_count={args.vehicles}) "
              "[ms per step]\n")  # fmt: skip
        print(growth_table("egos", egos, grow_variants)[0])
        print()
    if args.plot:
        plot(cars, egos, args.plot)
    load1 = os.getloadavg()
    print(f"load after {load1[0]:.2f}/{load1[1]:.2f}; {time.perf_counter() - start:.0f} s wall")


if __name__ == "__main__":
    main()
