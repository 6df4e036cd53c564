"""Time one :meth:`TacticalController.decide` (the tactical layer + its CBF-QP) beside the
Euclidean controller's decision on the same neighbours (docs/tactical.md).

States: an ego approaching a four-way intersection (acceleration-only QP, steering pinned) and m
crossing cars at 20–80 m, each with two path conflicts (its possible paths), random trust, one
leader on the ego's path; the backstop sees the cars within 15 m. Per m: median and p99 wall
time per decision [µs] for ``tactical`` (road-aware trust, trust-tuned α) and
``tactical-fixed``, and — on the same neighbours with the ellipse barrier — the existing
``trust`` (paper trust + LPs) and ``fixed`` modes, with the ratio tactical / fixed. Target
(issue): tactical ≤ 150 µs median at 10 neighbours. Timings depend on the machine's load;
compare ratios measured side by side.

``--oracle`` also times ``tactical (old)``: the layer's step as it was before the speed-up of
issue 14, kept as a test oracle in ``tests/control/tactical_oracle.py``, and prints the ratio
old / new. Every controller decides every state in turn (the order rotates per state), so that
load changes of the machine hit all alike.

Usage::

    python benchmarks/tactical_speed.py [--states 100] [--repeat 5] [--seed 0] [--oracle]
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

from trustcbf_highway.control.barriers import EllipseBarrier
from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.tactical import ConflictSet
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene

DT = 1.0 / 15.0
UNCERTAIN = np.array([False, False, True, True])
RATES = {"alpha_min": 1.0, "alpha_max": 4.0, "k_alpha": 1.0}


def make_states(m: int, count: int, rng: np.random.Generator) -> list[tuple]:
    states = []
    for _ in range(count):
        v = rng.uniform(0.0, 9.0)
        x = np.array([2.0, rng.uniform(-40.0, -5.0), np.pi / 2, v])
        ang = rng.uniform(0, 2 * np.pi, m)
        r = rng.uniform(8.0, 80.0, m)
        pos = np.c_[x[0] + r * np.cos(ang), r * np.sin(ang)]
        heading = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2], m)
        speed = rng.uniform(0.0, 10.0, m)
        vel = np.c_[speed * np.cos(heading), speed * np.sin(heading)]
        acc = np.clip(rng.normal(0.0, 1.5, (m, 2)), -6.0, 4.0)
        nb = Neighbours(
            ids=np.arange(m), y=np.hstack([pos, vel]), y_hat=np.hstack([vel, acc]),
            radius=0.1 * np.linalg.norm(acc, axis=1) + 0.5, uncertain=UNCERTAIN, accel=acc,
            accel_nominal=acc + rng.normal(0.0, 0.5, (m, 2)),
            extras={"heading": heading, "h0": (r / 5.5) ** 2 - 1.0},
        )  # fmt: skip
        car = np.repeat(np.arange(m), 2)
        ego_in = rng.uniform(-2.0, 40.0, 2 * m)
        oth_in = rng.uniform(-2.0, 60.0, 2 * m)
        cs = ConflictSet.build(car, ego_in, ego_in + rng.uniform(8, 16, 2 * m), oth_in,
                               oth_in + rng.uniform(8, 16, 2 * m),
                               rng.integers(-1, 2, 2 * m), np.arange(2 * m))  # fmt: skip
        scene = TacticalScene(cs, speed, leader=0, leader_gap_m=float(rng.uniform(5, 30)),
                              queue_leader=np.full(m, -1), queue_gap=np.full(m, np.inf))  # fmt: skip
        u_ref = np.array([rng.uniform(-1.0, 3.0), 0.0])
        lb = np.array([max(-6.0, -v / DT), 0.0])
        ub = np.array([3.0, 0.0])
        states.append((x, u_ref, nb, scene, lb, ub))
    return states


OLD = "tactical (old)"


def _oracle(ctrl: TacticalController) -> TacticalController:
    """A copy of ``ctrl`` that runs the old code (tests/control/tactical_oracle.py)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))
    from tactical_oracle import as_oracle

    return as_oracle(copy.deepcopy(ctrl))


def controllers(oracle: bool = False) -> dict:
    dyn = KinematicBicycle(a_min=-6.0, a_max=3.0, omega_max=1.5)
    tac = {"mode": "trust", "alpha": 2.0, "trust_model": "road", "rates": RATES,
           "input_weight": (1.0, 1.0)}  # fmt: skip
    shape = EllipseBarrier(5.5, 3.8)
    new = TacticalController(dyn, tac)
    return {
        "tactical": new,
        **({OLD: _oracle(new)} if oracle else {}),
        "tactical-fixed": TacticalController(dyn, {**tac, "mode": "fixed"}),
        "trust (ellipse)": TrustCBFController(dyn, shape, ControllerConfig(mode="trust",
                                                                           alpha=1.0)),
        "fixed (ellipse)": TrustCBFController(dyn, shape, ControllerConfig(mode="fixed")),
    }


def time_one(name: str, ctrl, state: tuple, repeat: int) -> list[float]:
    """Wall times [µs] of ``repeat`` decisions of one controller on one state (from reset)."""
    x, u_ref, nb, scene, lb, ub = state
    out = []
    for _ in range(repeat):
        ctrl.reset()
        t0 = time.perf_counter()
        if name.startswith("tactical"):
            ctrl.decide(x, u_ref, nb, scene, DT, lb=lb, ub=ub)
        else:
            ctrl.decide(x, u_ref, nb, DT, lb=lb, ub=ub)
        out.append((time.perf_counter() - t0) * 1e6)
    return out


def time_all(ctrls: dict, states: list[tuple], repeat: int) -> dict[str, np.ndarray]:
    """Every controller on every state, interleaved: the order of the controllers rotates."""
    names = list(ctrls)
    out: dict[str, list[float]] = {n: [] for n in names}
    for k, state in enumerate(states):
        for n in names[k % len(names):] + names[:k % len(names)]:
            out[n] += time_one(n, ctrls[n], state, repeat)
    return {n: np.array(t) for n, t in out.items()}


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--m", default="2,5,10,20", help="neighbour counts")
    parser.add_argument("--oracle", action="store_true", help="also time the old code")
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    ctrls = controllers(args.oracle)
    rows = []
    load0 = os.getloadavg()
    for m in [int(v) for v in args.m.split(",")]:
        states = make_states(m, args.states, rng)
        time_all(ctrls, states[:3], 1)  # warm-up
        t = time_all(ctrls, states, args.repeat)
        med = {name: float(np.median(v)) for name, v in t.items()}
        rows += [(m, name, med[name], float(np.percentile(v, 99))) for name, v in t.items()]
        rows.append((m, "ratio tactical / fixed (ellipse)",
                     med["tactical"] / med["fixed (ellipse)"], float("nan")))  # fmt: skip
        if OLD in med:
            rows.append((m, "ratio tactical (old) / tactical", med[OLD] / med["tactical"],
                         float("nan")))  # fmt: skip
    load = os.getloadavg()
    print(f"{args.states} states x {args.repeat} per m, interleaved; load (1 min) "
          f"{load0[0]:.1f} before, {load[0]:.1f} after\n")
    print("| m | controller | median [us] | p99 [us] |\n|--:|---|--:|--:|")
    for m, name, med, p99 in rows:
        if name.startswith("ratio"):
            print(f"| {m} | {name} | {med:.2f} | |")
        else:
            print(f"| {m} | {name} | {med:.0f} | {p99:.0f} |")
    ten = [r for r in rows if r[0] == 10 and r[1] == "tactical"]
    if ten:
        verdict = "met" if ten[0][2] <= 150 else "NOT met"
        print(f"\ntactical median at m = 10: {ten[0][2]:.0f} us (target <= 150 us): {verdict}")


if __name__ == "__main__":
    main()
