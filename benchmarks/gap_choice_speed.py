"""Decision time of the tactical layer on a merge: gap choice as the order vs the layer's own order.

Times ``TacticalController.decide`` at 10 neighbours (random merge-like states: the ego on the
merge lane, cars in the two main lanes), once with the layer's ``CrossingOrder`` and once with
the merge's ``GapOrder`` (vehicles/merge_gaps.py), side by side, and prints medians, p99 and the
ratio; then the ordering step alone (``GapOrder.decide`` — which runs ``CrossingOrder`` and the
gap choice — against ``CrossingOrder.decide`` on the same conflicts). Run:
``PYTHONPATH=$PWD python benchmarks/gap_choice_speed.py``.

``--oracle`` also times the old code (before the speed-up of issue 14; test oracles in
``tests/control/tactical_oracle.py`` and ``gaps_oracle.py``: the old controller step, crossing
order and gap choice; ``GapSet.build`` and ``GapOrder`` itself are the package's in both),
interleaved with the new, and prints the ratios old / new.
"""

from __future__ import annotations

import argparse
import copy
import os
import sys
import time
from pathlib import Path

import numpy as np

from trustcbf_highway.control.controller import Neighbours
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.gaps import GapConfig
from trustcbf_highway.control.tactical import ConflictSet, CrossingOrder, TacticalConfig
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene
from trustcbf_highway.vehicles.merge_gaps import (
    MERGE_POINT_X,
    MERGE_ZONE_END,
    MERGE_ZONE_START,
    GapOrder,
)


def _state(m: int, rng: np.random.Generator):
    x_e = float(rng.uniform(180.0, 260.0))
    x = np.array([x_e, 8.0, 0.0, float(rng.uniform(10.0, 22.0))])
    px = x_e + rng.uniform(-60.0, 60.0, m)
    py = rng.choice([0.0, 4.0], m)
    vx = rng.uniform(15.0, 22.0, m)
    y = np.stack([px, py, vx, np.zeros(m)], axis=1)
    y_hat = np.concatenate([y[:, 2:], np.zeros((m, 2))], axis=1)
    nb = Neighbours(ids=np.arange(m) + 1, y=y, y_hat=y_hat, radius=np.full(m, 0.3),
                    uncertain=True, accel=np.zeros((m, 2)), accel_nominal=np.zeros((m, 2)),
                    extras={"heading": np.zeros(m)})  # fmt: skip
    lane1 = np.flatnonzero(py == 4.0)
    behind = lane1[(px[lane1] <= x_e) & (px[lane1] < MERGE_POINT_X + 3.5)]
    n = len(behind)
    e_in = MERGE_POINT_X - x_e - 3.5
    cs = ConflictSet.build(car=behind, ego_in=np.full(n, e_in), ego_out=np.full(n, e_in + 7),
                           other_in=MERGE_POINT_X - px[behind] - 3.5,
                           other_out=MERGE_POINT_X - px[behind] + 3.5)  # fmt: skip
    scene = TacticalScene(cs, vx)
    return x, nb, scene, (x_e, lane1, px[lane1], vx[lane1], lane1 + 1)


def _old(ctrl: TacticalController) -> TacticalController:
    """A copy of ``ctrl`` running the old step, crossing order and gap choice (test oracles)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))
    from gaps_oracle import OracleGapChooser
    from tactical_oracle import as_oracle

    old = as_oracle(copy.deepcopy(ctrl))
    if isinstance(old.order, GapOrder):
        old.order.chooser.__class__ = OracleGapChooser
    return old


def _time(ctrl: TacticalController, states, gap: bool, repeat: int) -> np.ndarray:
    out = []
    u_ref = np.array([0.5, 0.0])
    for x, nb, scene, prep in states:
        for _ in range(repeat):
            t0 = time.perf_counter()
            if gap:
                ctrl.order.prepare(prep[0], prep[1], prep[2], prep[3], prep[4],
                                   (MERGE_ZONE_START, MERGE_ZONE_END))  # fmt: skip
            ctrl.decide(x, u_ref, nb, scene, 1.0 / 15.0)
            out.append(time.perf_counter() - t0)
    return np.array(out) * 1e6


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--states", type=int, default=100)
    p.add_argument("--repeat", type=int, default=5)
    p.add_argument("--neighbours", type=int, default=10)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--oracle", action="store_true", help="also time the old code")
    a = p.parse_args(argv)
    load0 = os.getloadavg()[0]
    rng = np.random.default_rng(a.seed)
    states = [_state(a.neighbours, rng) for _ in range(a.states)]
    dyn = KinematicBicycle()
    cfg = {"mode": "fixed", "alpha": 2.0, "trust_model": "optimistic",
           "input_weight": (1.0, 100.0)}  # fmt: skip
    plain = TacticalController(dyn, cfg, TacticalConfig())
    merge = TacticalController(dyn, cfg, TacticalConfig())
    merge.order = GapOrder(merge.tactical, GapConfig())
    variants = {"CrossingOrder": (plain, False), "GapOrder (merge)": (merge, True)}
    if a.oracle:
        variants["CrossingOrder (old)"] = (_old(plain), False)
        variants["GapOrder (merge, old)"] = (_old(merge), True)
    # interleave the variants so that machine load hits all alike
    times: dict[str, list] = {name: [] for name in variants}
    for k in range(0, len(states), 10):
        for name, (ctrl, gap) in variants.items():
            times[name].append(_time(ctrl, states[k:k + 10], gap, a.repeat))
    t = {name: np.concatenate(v) for name, v in times.items()}
    print(f"{a.neighbours} neighbours, {len(t['CrossingOrder'])} decisions each [µs], load (1 min) "
          f"{load0:.1f}")
    print(f"{'order':<24}{'median':>10}{'p99':>10}")
    for name, v in t.items():
        print(f"{name:<24}{np.median(v):>10.0f}{np.percentile(v, 99):>10.0f}")
    med = {name: float(np.median(v)) for name, v in t.items()}
    print(f"ratio of medians GapOrder / CrossingOrder: "
          f"{med['GapOrder (merge)'] / med['CrossingOrder']:.2f}")
    if a.oracle:
        print(f"ratio of medians old / new: CrossingOrder "
              f"{med['CrossingOrder (old)'] / med['CrossingOrder']:.2f}, GapOrder "
              f"{med['GapOrder (merge, old)'] / med['GapOrder (merge)']:.2f}")
    # the ordering step alone, interleaved per state
    steps = {"CrossingOrder": CrossingOrder(TacticalConfig()),
             "GapOrder": GapOrder(TacticalConfig(), GapConfig())}  # fmt: skip
    if a.oracle:
        steps["CrossingOrder (old)"] = _old_step(CrossingOrder(TacticalConfig()))
        steps["GapOrder (old)"] = _old_step(GapOrder(TacticalConfig(), GapConfig()))
    alone: dict[str, list] = {name: [] for name in steps}
    for x, _, scene, prep in states:
        m = len(scene.other_speed)
        rho = np.zeros(m)
        for _ in range(a.repeat):
            for name, step in steps.items():
                t0 = time.perf_counter()
                if isinstance(step, GapOrder):
                    step.prepare(prep[0], prep[1], prep[2], prep[3], prep[4],
                                 (MERGE_ZONE_START, MERGE_ZONE_END))  # fmt: skip
                step.decide(scene.conflicts, float(x[3]), scene.other_speed, rho)
                alone[name].append(time.perf_counter() - t0)
    md = {name: float(np.median(v)) * 1e6 for name, v in alone.items()}
    print("ordering step alone [µs]: " + ", ".join(f"{k} {v:.0f}" for k, v in md.items())
          + f"; ratio GapOrder / CrossingOrder {md['GapOrder'] / md['CrossingOrder']:.2f}")
    if a.oracle:
        print(f"ordering step alone, old / new: CrossingOrder "
              f"{md['CrossingOrder (old)'] / md['CrossingOrder']:.2f}, GapOrder "
              f"{md['GapOrder (old)'] / md['GapOrder']:.2f}")


def _old_step(step):
    """The old crossing order (and gap choice) in ``step`` (test oracles)."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "control"))
    from gaps_oracle import OracleGapChooser
    from tactical_oracle import OracleCrossingOrder

    if isinstance(step, GapOrder):
        step.crossing.__class__ = OracleCrossingOrder
        step.chooser.__class__ = OracleGapChooser
    else:
        step.__class__ = OracleCrossingOrder
    return step

if __name__ == "__main__":
    main()
