"""Time the DAQP and cvxpy backends on controller-shaped QPs and LPs.

The problems look like the CBF-QP of the controller: 2 inputs (acceleration [m/s^2], steering
[rad]) with box bounds, cost ``|u - u_ref|_W^2`` and 1/5/10/20 unit-norm rows ``A u >= b``,
built so that most optima sit on rows. Each solver gets the same problems in the same run;
times are wall times of :func:`solve_safe` / :func:`solve_lp_max` (including this package's
Python overhead), and ``daqp raw`` is the bare ``daqp.solve`` call on prebuilt arrays.

Usage::

    python benchmarks/qp_solvers.py [--problems 200] [--repeat 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import daqp
import numpy as np

from trustcbf_highway.control.qp import QPProblem, solve_lp_max, solve_safe

ROWS = (1, 5, 10, 20)
LB = np.array([-6.0, -0.5])
UB = np.array([3.0, 0.5])
W = np.diag([1.0, 20.0])


def make_problems(m: int, count: int, rng: np.random.Generator) -> list[QPProblem]:
    """``count`` feasible controller-shaped QPs with ``m`` rows."""
    problems = []
    for _ in range(count):
        u0 = rng.uniform(LB, UB)
        A = rng.standard_normal((m, 2))
        A /= np.linalg.norm(A, axis=1, keepdims=True)
        b = A @ u0 - rng.exponential(0.3, m)
        u_ref = rng.uniform(LB - 2.0, UB + 2.0)
        problems.append(QPProblem(H=2.0 * W, f=-2.0 * W @ u_ref, A=A, b=b, lb=LB, ub=UB))
    return problems


def _time_us(fn, repeat: int) -> np.ndarray:
    out = np.empty(repeat)
    for r in range(repeat):
        t0 = time.perf_counter()
        fn()
        out[r] = time.perf_counter() - t0
    return out * 1e6


def _raw_daqp(p: QPProblem):
    n, m = p.n, p.m
    bu = np.concatenate([p.ub, np.full(m, 1e30)])
    bl = np.concatenate([p.lb, p.b])
    sense = np.zeros(n + m, dtype=np.intc)
    H, f, A = p.H.copy(), p.f.copy(), p.A.copy()
    return lambda: daqp.solve(H, f, A, bu, bl, sense)


def run(count: int, repeat: int, seed: int) -> list[dict]:
    """Benchmark rows: kind, m, per-solver median/p99 [us] and the max solution difference."""
    rng = np.random.default_rng(seed)
    results = []
    solve_safe(make_problems(1, 1, rng)[0], solver="cvxpy")  # import + first compile
    for m in ROWS:
        problems = make_problems(m, count, rng)
        costs = [rng.standard_normal(2) for _ in problems]
        t_raw = np.concatenate([_time_us(_raw_daqp(p), repeat) for p in problems])
        t = {"daqp": [], "cvxpy": []}
        t_lp = {"daqp": [], "cvxpy": []}
        du = dv = 0.0
        for p, c in zip(problems, costs):
            t["daqp"].append(_time_us(lambda p=p: solve_safe(p, solver="daqp"), repeat))
            t["cvxpy"].append(_time_us(lambda p=p: solve_safe(p, solver="cvxpy"), 1))
            args = (c, p.A, p.b, p.lb, p.ub)
            t_lp["daqp"].append(_time_us(lambda a=args: solve_lp_max(*a, solver="daqp"), repeat))
            t_lp["cvxpy"].append(_time_us(lambda a=args: solve_lp_max(*a, solver="cvxpy"), 1))
            a, b = solve_safe(p, solver="daqp"), solve_safe(p, solver="cvxpy")
            du = max(du, float(np.max(np.abs(a.u - b.u))))
            va, vb = solve_lp_max(*args)[0], solve_lp_max(*args, solver="cvxpy")[0]
            dv = max(dv, abs(va - vb))
        for kind, times, diff in (("QP", t, du), ("LP", t_lp, dv)):
            row = {"kind": kind, "m": m, "diff": diff}
            for name, samples in times.items():
                s = np.concatenate(samples)
                row[name] = (float(np.median(s)), float(np.percentile(s, 99)))
            if kind == "QP":
                row["raw"] = (float(np.median(t_raw)), float(np.percentile(t_raw, 99)))
            results.append(row)
    return results


def print_table(results: list[dict]) -> None:
    head = (
        f"{'kind':<4} {'rows':>4} {'daqp raw med':>12} {'daqp med':>9} {'daqp p99':>9} "
        f"{'cvxpy med':>10} {'cvxpy p99':>10} {'ratio':>7} {'max diff':>9}"
    )
    print(head)
    print("-" * len(head))
    for r in results:
        raw = f"{r['raw'][0]:12.1f}" if "raw" in r else f"{'-':>12}"
        ratio = r["cvxpy"][0] / r["daqp"][0]
        print(
            f"{r['kind']:<4} {r['m']:>4} {raw} {r['daqp'][0]:9.1f} {r['daqp'][1]:9.1f} "
            f"{r['cvxpy'][0]:10.1f} {r['cvxpy'][1]:10.1f} {ratio:6.0f}x {r['diff']:9.1e}"
        )
    print("times in microseconds (wall, per call); ratio = cvxpy median / daqp median;")
    print("max diff = max |u_daqp - u_cvxpy| (QP) or |value_daqp - value_cvxpy| (LP)")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problems", type=int, default=200, help="problems per row count")
    parser.add_argument("--repeat", type=int, default=20, help="timed daqp calls per problem")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    print_table(run(args.problems, args.repeat, args.seed))


if __name__ == "__main__":
    main()
