"""Cost of the API-boundary checks of :meth:`TrustCBFController.decide` (issue 20), side by side.

One process, the states of ``benchmarks/controller_speed.py`` (KinematicBicycle ego, ellipse
barrier, m neighbours on a three-lane highway, daqp). Two variants of the *same* code are timed
alternately, state by state, so that load on the machine hits both alike:

``checked``
    ``decide`` as shipped: shapes, ids, bounds, ``dt``, radii and finiteness checked once
    (``controller._checked_inputs``) and the backend's "optimal" answer verified against the
    unit-norm rows (``qp._verified``).
``unchecked``
    the same ``decide`` with those two functions replaced by what the code did before issue 20
    (the array conversions, the ``u_ref`` shape and finiteness test, the bound intersection; no
    verification).

Prints, for every mode and neighbour count, the median over states of each variant's fastest of
``--repeat`` decisions per state [µs] (robust to other jobs preempting single calls on a shared
machine), their ratio, the plain medians over all calls, and checks that both variants decide
the same (max |Δu|).

Usage::

    python benchmarks/decide_checks.py [--states 60] [--repeat 5] [--seed 0]
"""

from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))

from controller_speed import COUNTS, DT, make_controller, make_states  # noqa: E402

from trustcbf_highway.control import controller as controller_module  # noqa: E402
from trustcbf_highway.control import decision_inputs  # noqa: E402
from trustcbf_highway.control import qp as qp_module  # noqa: E402

_CHECKED = controller_module._checked_inputs
_VERIFIED = qp_module._verified


def _old_inputs(dyn, x, u_ref, nb, dt, lb, ub):
    """What decide did before issue 20 (no neighbour, bound or dt checks)."""
    x = np.asarray(x, dtype=float)
    u_ref = np.asarray(u_ref, dtype=float)
    lb = dyn.u_min if lb is None else np.maximum(np.asarray(lb, float), dyn.u_min)
    ub = dyn.u_max if ub is None else np.minimum(np.asarray(ub, float), dyn.u_max)
    ub = np.maximum(ub, lb)
    if u_ref.shape != (dyn.input_dim,):
        raise ValueError("u_ref shape")
    if not decision_inputs.finite(x, u_ref):
        raise ValueError("not finite")
    u_ref = np.minimum(np.maximum(u_ref, lb), ub)  # keep the decisions comparable
    return x, u_ref, lb, ub, np.asarray(nb.ids, dtype=int), 0


def _no_verification(p, u, status, message):
    return status, message


def _use(checked: bool) -> None:
    controller_module._checked_inputs = _CHECKED if checked else _old_inputs
    qp_module._verified = _VERIFIED if checked else _no_verification


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--states", type=int, default=60)
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    rng = np.random.default_rng(args.seed)
    print("| mode | m | checked | unchecked | ratio | checked median (all) | unchecked median "
          "(all) | max abs du |")  # fmt: skip
    print("|---|--:|--:|--:|--:|--:|--:|--:|")
    for m in COUNTS:
        states = make_states(m, args.states, rng)
        for mode in ("trust", "fixed", "none"):
            ctrl = make_controller(mode, "daqp")
            times = {True: [], False: []}
            u = {True: [], False: []}
            gc.collect()
            for x, u_ref, nb, lb in states:
                for _ in range(args.repeat):
                    for checked in (True, False):  # alternate, state by state
                        _use(checked)
                        ctrl.reset()
                        t0 = time.perf_counter()
                        ctrl.decide(x, u_ref, nb, DT, lb=lb)
                        times[checked].append(time.perf_counter() - t0)
                for checked in (True, False):  # the same decision from the same memory
                    _use(checked)
                    ctrl.reset()
                    u[checked].append(ctrl.decide(x, u_ref, nb, DT, lb=lb).u)
            _use(True)
            best = {
                k: 1e6 * float(np.median(np.min(np.reshape(v, (len(states), -1)), axis=1)))
                for k, v in times.items()
            }
            med = {k: 1e6 * float(np.median(v)) for k, v in times.items()}
            du = float(np.max(np.abs(np.array(u[True]) - np.array(u[False]))))
            print(f"| {mode} | {m} | {best[True]:.1f} | {best[False]:.1f} | "
                  f"{best[True] / best[False]:.3f} | {med[True]:.0f} | {med[False]:.0f} | "
                  f"{du:.1e} |")  # fmt: skip
    print(
        "µs per decision (wall); checked/unchecked: median over states of the fastest of "
        "--repeat calls; both variants in this process, alternated call by call"
    )


if __name__ == "__main__":
    main()
