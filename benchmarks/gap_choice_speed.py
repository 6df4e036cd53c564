"""Decision time of the tactical layer on a merge: gap choice as the order vs the layer's own order.

Times ``TacticalController.decide`` at 10 neighbours (random merge-like states: the ego on the
merge lane, cars in the two main lanes), once with the layer's ``CrossingOrder`` and once with
the merge's ``GapOrder`` (vehicles/merge_gaps.py), side by side, and prints medians, p99 and the
ratio; then the ordering step alone (``GapOrder.decide`` — which runs ``CrossingOrder`` and the
gap choice — against ``CrossingOrder.decide`` on the same conflicts). Run:
``PYTHONPATH=$PWD python benchmarks/gap_choice_speed.py``.
"""

from __future__ import annotations

import argparse
import time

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
    a = p.parse_args(argv)
    rng = np.random.default_rng(a.seed)
    states = [_state(a.neighbours, rng) for _ in range(a.states)]
    dyn = KinematicBicycle()
    cfg = {"mode": "fixed", "alpha": 2.0, "trust_model": "optimistic",
           "input_weight": (1.0, 100.0)}  # fmt: skip
    plain = TacticalController(dyn, cfg, TacticalConfig())
    merge = TacticalController(dyn, cfg, TacticalConfig())
    merge.order = GapOrder(merge.tactical, GapConfig())
    # interleave the two so that machine load hits both alike
    t_plain, t_gap = [], []
    for k in range(0, len(states), 10):
        t_plain.append(_time(plain, states[k:k + 10], False, a.repeat))
        t_gap.append(_time(merge, states[k:k + 10], True, a.repeat))
    t_plain, t_gap = np.concatenate(t_plain), np.concatenate(t_gap)
    print(f"{a.neighbours} neighbours, {len(t_plain)} decisions each [µs]")
    print(f"{'order':<22}{'median':>10}{'p99':>10}")
    for name, t in (("CrossingOrder", t_plain), ("GapOrder (merge)", t_gap)):
        print(f"{name:<22}{np.median(t):>10.0f}{np.percentile(t, 99):>10.0f}")
    print(f"ratio of medians GapOrder / CrossingOrder: {np.median(t_gap) / np.median(t_plain):.2f}")
    # the ordering step alone, interleaved per state
    cross = CrossingOrder(TacticalConfig())
    gap = GapOrder(TacticalConfig(), GapConfig())
    o_plain, o_gap = [], []
    for x, _, scene, prep in states:
        m = len(scene.other_speed)
        rho = np.zeros(m)
        for _ in range(a.repeat):
            t0 = time.perf_counter()
            cross.decide(scene.conflicts, float(x[3]), scene.other_speed, rho)
            o_plain.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            gap.prepare(prep[0], prep[1], prep[2], prep[3], prep[4],
                        (MERGE_ZONE_START, MERGE_ZONE_END))  # fmt: skip
            gap.decide(scene.conflicts, float(x[3]), scene.other_speed, rho)
            o_gap.append(time.perf_counter() - t0)
    o_plain, o_gap = np.array(o_plain) * 1e6, np.array(o_gap) * 1e6
    print(f"ordering step alone [µs]: CrossingOrder {np.median(o_plain):.0f}, GapOrder "
          f"{np.median(o_gap):.0f}, ratio {np.median(o_gap) / np.median(o_plain):.2f}")


if __name__ == "__main__":
    main()
