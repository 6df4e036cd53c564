"""Time one full :meth:`TrustCBFController.decide` (Algorithm 1) with the daqp and cvxpy backends.

Before → after the second hot-path optimisation (issue #3; daqp path, µs per decision; split =
QP / LPs / trust estimator / rest of a trust-mode decision; cvxpy columns: after):

| mode | m | median before | median after | p99 before | p99 after | speed-up | cvxpy median | cvxpy/daqp | QP / LPs / trust / rest before | ... after |
|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|
| trust | 1 | 182 | **108** | 290 | 189 | 1.7× | 5779 | 54× | 23 / 12 / 68 / 82 | 15 / 6 / 28 / 61 |
| fixed | 1 | 76 | **57** | 153 | 125 | 1.3× | 5631 | 99× | - | - |
| none | 1 | 31 | **24** | 64 | 47 | 1.3× | 25 | 1× | - | - |
| trust | 5 | 248 | **140** | 372 | 355 | 1.8× | 28051 | 201× | 25 / 62 / 73 / 91 | 19 / 35 / 32 / 80 |
| fixed | 5 | 84 | **61** | 161 | 132 | 1.4× | 5635 | 92× | - | - |
| none | 5 | 34 | **26** | 63 | 47 | 1.3× | 28 | 1× | - | - |
| trust | 10 | 281 | **148** | 437 | 416 | 1.9× | 50726 | 343× | 25 / 88 / 74 / 94 | 17 / 36 / 31 / 68 |
| fixed | 10 | 87 | **63** | 162 | 138 | 1.4× | 5728 | 91× | - | - |
| none | 10 | 34 | **26** | 67 | 55 | 1.3× | 28 | 1× | - | - |
| trust | 20 | 373 | **186** | 548 | 553 | 2.0× | 96021 | 516× | 34 / 173 / 83 / 131 | 19 / 56 / 34 / 83 |
| fixed | 20 | 91 | **68** | 194 | 161 | 1.3× | 5773 | 84× | - | - |
| none | 20 | 35 | **26** | 68 | 46 | 1.3× | 29 | 1× | - | - |

Measured on a shared 2-CPU machine with ``--states 60 --repeat 5``, alternating four runs of the
old code (commit 188a661) and four of the new one, load average 0.9–1.0 (other jobs running):
every median and p99 is the best of the four runs, the split is that of the run with the best
trust-mode median, so the p99 values mostly show those jobs preempting the benchmark. What
changed: the m LPs of Eq. (LP) are solved by one vectorised vertex enumeration
(``lp_method="auto"``: two inputs, DAQP, at most 28 rows) instead of m ``daqp.solve`` calls;
``PaperTrust`` evaluates Eqs. (rho_d), (rho_theta), (trust) in one fused pass
(``trust.paper_trust_scores``); the order-2 barrier with a shared ellipse is two matrix
products; the controller skips re-validating the arrays it builds itself (QP, LPs, Decision)
and steps α (Eq. (alpha_dot)) without ``update_alpha``'s conversions.

Targets: with 10 neighbours the median is **148 µs ≤ 150 µs**, met only just: four such
rounds on the final code and the commits just before it (the same hot path up to
micro-changes) gave best-of-four medians of 146, 149, 149 and 148 µs, and single runs
146–183 µs (one of 235 µs during a burst of other jobs), so on a busier machine a single run
can exceed 150 µs. The daqp path is 54–516× faster than the cvxpy path (target ≥ 20×).
Decisions agree with the old code to rounding: over 200 benchmark states per m, max |Δu| ≤
1.3e-12, max |Δρ| ≤ 5.8e-13, max |Δα_next| ≤ 3.9e-14, identical statuses and
LP-infeasibility counts; against ``lp_method="solver"`` (one DAQP LP per neighbour) u is
identical and |Δρ| ≤ 5.8e-13. (An earlier pass, up to commit 188a661, had taken the m = 10
median from 440 to 320 µs, best of several runs at load 3–8.)

One decision is one pass of Algorithm 1: the high-order ellipse barrier for every neighbour, the
worst-case CBF rows (Eq. (actual_motion), Eq. (CBF)), the CBF-QP, one LP per neighbour
(Eq. (LP)), the paper's trust metric (Eqs. (rho_d), (rho_theta), (trust)) and the α update
(Eq. (alpha_dot)). The ego is a :class:`KinematicBicycle` with an ``EllipseBarrier(10, 3)``
high-order barrier (κ = 1); the neighbours are double integrators on a three-lane highway
(within ±60 m of the ego, 15–30 m/s, acceleration estimate uncertain with radius
0.1|â| + 0.2 m/s², docs/design.md §7). Both backends decide on the *same* states in the same run, and
each decision starts from the same α (the controller is reset before it, outside the timing).

Reported per neighbour count m: median and p99 wall time per decision [µs], the cvxpy/daqp
ratio of the medians, and for daqp a breakdown of the median decision into the QP
(``Decision.qp_time_s``), the m LPs, the trust estimator and the rest (barriers, rows,
normalisation, α update, bookkeeping). Modes ``fixed`` (standard CBF: QP only) and ``none``
(no filter) are timed too. ``max|Δu|`` and ``max|Δρ|`` compare the two backends' decisions.

Usage::

    python benchmarks/controller_speed.py [--states 100] [--repeat 10] [--seed 0]
"""

from __future__ import annotations

import argparse
import gc
import json
import time
from collections.abc import Callable

import numpy as np

from trustcbf_highway.control.barriers import EllipseBarrier
from trustcbf_highway.control.controller import Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import KinematicBicycle

COUNTS = (1, 5, 10, 20)
DT = 1.0 / 15.0
LANES = (-4.0, 0.0, 4.0)
UNCERTAIN = np.array([False, False, True, True])
SHAPE = EllipseBarrier(10.0, 3.0)


def make_states(m: int, count: int, rng: np.random.Generator) -> list[tuple]:
    """``count`` highway states ``(x, u_ref, neighbours, lb)`` with ``m`` neighbours each.

    Neighbours lie within ±60 m of the ego in one of three lanes, at 15–30 m/s, outside the
    ego's safety ellipse (h0 > 0.1); their acceleration estimate is uncertain.
    """
    states = []
    for _ in range(count):
        v = rng.uniform(15.0, 30.0)
        x = np.array([0.0, 0.0, rng.uniform(-0.05, 0.05), v])
        pos = np.empty((m, 2))
        for k in range(m):
            while True:
                p = np.array([rng.uniform(-60.0, 60.0), rng.choice(LANES) + rng.normal(0, 0.3)])
                if (p[0] / 10.0) ** 2 + (p[1] / 3.0) ** 2 > 1.1:
                    break
            pos[k] = p
        vel = np.column_stack([rng.uniform(15.0, 30.0, m), rng.normal(0.0, 0.3, m)])
        acc = np.clip(rng.normal(0.0, 1.5, (m, 2)), -6.0, 4.0) * np.array([1.0, 0.2])
        nb = Neighbours(
            ids=np.arange(m),
            y=np.hstack([pos, vel]),
            y_hat=np.hstack([vel, acc]),
            radius=0.1 * np.linalg.norm(acc, axis=1) + 0.2,
            uncertain=UNCERTAIN,
            accel=acc,
        )
        u_ref = np.array([rng.uniform(-1.0, 2.0), rng.uniform(-0.05, 0.05)])
        lb = np.array([-v / DT, -0.3])  # no reversing within one step
        states.append((x, u_ref, nb, lb))
    return states


def make_controller(mode: str, solver: str) -> TrustCBFController:
    cfg = {"mode": mode, "solver": solver, "alpha": 1.0, "input_weight": (1.0, 625.0)}
    return TrustCBFController(KinematicBicycle(), SHAPE, cfg)


class _Timed:
    """Wrap a callable and accumulate its wall time [s] (for the daqp breakdown)."""

    def __init__(self, fn: Callable):
        self.fn = fn
        self.total = 0.0

    def __call__(self, *args, **kwargs):
        t0 = time.perf_counter()
        try:
            return self.fn(*args, **kwargs)
        finally:
            self.total += time.perf_counter() - t0


def time_decisions(ctrl: TrustCBFController, states: list[tuple], repeat: int):
    """Wall times [µs] of ``repeat`` decisions per state, and the last decision per state."""
    samples = np.empty(len(states) * repeat)
    decisions = []
    k = 0
    gc.collect()
    for x, u_ref, nb, lb in states:
        for _ in range(repeat):
            ctrl.reset()
            t0 = time.perf_counter()
            dec = ctrl.decide(x, u_ref, nb, DT, lb=lb)
            samples[k] = time.perf_counter() - t0
            k += 1
        decisions.append(dec)
    return samples * 1e6, decisions


def breakdown(states: list[tuple], repeat: int) -> dict[str, float]:
    """Median per-decision split [µs] of the daqp trust path: QP, LPs, trust, rest."""
    ctrl = make_controller("trust", "daqp")
    lp = ctrl._lp_max = _Timed(ctrl._lp_max)
    est = ctrl.estimator.evaluate = _Timed(ctrl.estimator.evaluate)
    parts = {"total": [], "QP": [], "LPs": [], "trust": []}
    for x, u_ref, nb, lb in states:
        for _ in range(repeat):
            ctrl.reset()
            lp.total = est.total = 0.0
            t0 = time.perf_counter()
            dec = ctrl.decide(x, u_ref, nb, DT, lb=lb)
            parts["total"].append(time.perf_counter() - t0)
            parts["QP"].append(dec.qp_time_s)
            parts["LPs"].append(lp.total)
            parts["trust"].append(est.total)
    med = {key: float(np.median(v)) * 1e6 for key, v in parts.items()}
    med["rest"] = med["total"] - med["QP"] - med["LPs"] - med["trust"]
    return med


def _stats(samples: np.ndarray) -> tuple[float, float]:
    return float(np.median(samples)), float(np.percentile(samples, 99))


def run(count: int, repeat: int, seed: int) -> list[dict]:
    rng = np.random.default_rng(seed)
    warm = make_states(3, 2, rng)
    for solver in ("daqp", "cvxpy"):  # imports, first cvxpy compile
        time_decisions(make_controller("trust", solver), warm, 1)
    results = []
    for m in COUNTS:
        states = make_states(m, count, rng)
        for mode in ("trust", "fixed", "none"):
            row = {"mode": mode, "m": m}
            dec = {}
            for solver in ("daqp", "cvxpy"):
                reps = repeat if solver == "daqp" else 1
                t, dec[solver] = time_decisions(make_controller(mode, solver), states, reps)
                row[solver] = _stats(t)
            row["du"] = max(float(np.abs(a.u - b.u).max()) for a, b in zip(*dec.values()))
            drho = [np.abs(a.rho - b.rho) for a, b in zip(*dec.values())]
            row["drho"] = max((float(d.max()) for d in drho if np.isfinite(d).all()), default=0)
            if mode == "trust":
                row["split"] = breakdown(states, repeat)
            results.append(row)
    return results


def format_table(results: list[dict]) -> str:
    """The results as a Markdown table (times in µs)."""
    lines = [
        "| mode | m | daqp median | daqp p99 | cvxpy median | cvxpy p99 | cvxpy/daqp "
        "| QP | LPs | trust | rest | max|Δu| | max|Δρ| |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for r in results:
        s = r.get("split")
        split = (
            f"{s['QP']:.0f} | {s['LPs']:.0f} | {s['trust']:.0f} | {s['rest']:.0f}"
            if s
            else "- | - | - | -"
        )
        lines.append(
            f"| {r['mode']} | {r['m']} | {r['daqp'][0]:.0f} | {r['daqp'][1]:.0f} "
            f"| {r['cvxpy'][0]:.0f} | {r['cvxpy'][1]:.0f} | {r['cvxpy'][0] / r['daqp'][0]:.0f}× "
            f"| {split} | {r['du']:.1e} | {r['drho']:.1e} |"
        )
    return "\n".join(lines)


def format_comparison(before: list[dict], after: list[dict]) -> str:
    """Before/after Markdown table of the daqp decision times (µs) and the cvxpy/daqp ratio."""
    lines = [
        "| mode | m | median before | median after | p99 before | p99 after | speed-up "
        "| cvxpy median | cvxpy/daqp | QP / LPs / trust / rest before | ... after |",
        "|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    old = {(r["mode"], r["m"]): r for r in before}
    for r in after:
        o = old[(r["mode"], r["m"])]
        splits = [
            " / ".join(f"{x['split'][k]:.0f}" for k in ("QP", "LPs", "trust", "rest"))
            if "split" in x
            else "-"
            for x in (o, r)
        ]
        lines.append(
            f"| {r['mode']} | {r['m']} | {o['daqp'][0]:.0f} | **{r['daqp'][0]:.0f}** "
            f"| {o['daqp'][1]:.0f} | {r['daqp'][1]:.0f} | {o['daqp'][0] / r['daqp'][0]:.1f}× "
            f"| {r['cvxpy'][0]:.0f} | {r['cvxpy'][0] / r['daqp'][0]:.0f}× "
            f"| {splits[0]} | {splits[1]} |"
        )
    return "\n".join(lines)


def recorded_table() -> str:
    """The before/after table at the top of this module's docstring."""
    doc = __doc__ or ""
    start = doc.index("| mode |")
    return doc[start : doc.index("\n\n", start)]


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=100, help="states per neighbour count")
    parser.add_argument("--repeat", type=int, default=10, help="timed daqp decisions per state")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", help="also write the results to this file")
    parser.add_argument("--before", help="results file (--json) of an earlier run to compare with")
    args = parser.parse_args(argv)
    print("Recorded (module docstring):")
    print(recorded_table())
    print()
    results = run(args.states, args.repeat, args.seed)
    print("This run:")
    print(format_table(results))
    print("times in µs per decision (wall); split = median daqp trust-mode decision")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh)
    if args.before:
        with open(args.before) as fh:
            print()
            print(format_comparison(json.load(fh), results))


if __name__ == "__main__":
    main()
