"""cvxpy backend: a slow, independent reference for the DAQP backend.

The problem is rebuilt and solved with CLARABEL (interior point, tolerances tightened to
``1e-10`` so that solutions agree with DAQP's active-set solutions to ~1e-8) and, if CLARABEL is
not installed, fails or is inaccurate, with OSQP (``eps = 1e-9``, polished). Same interface and
statuses as :func:`trustcbf_highway.control.solvers.daqp_backend.solve`. A call costs
milliseconds (mostly cvxpy's canonicalisation), so use it to cross-check, not in the loop.

For degenerate LPs (a whole edge optimal) CLARABEL returns a point inside the optimal face
rather than a vertex; the optimal value still agrees with DAQP.
"""

from __future__ import annotations

import math
import warnings

import cvxpy as cp
import numpy as np

__all__ = ["solve", "SOLVER_OPTIONS"]

#: Solver -> keyword options for ``cvxpy.Problem.solve``, tried in this order.
SOLVER_OPTIONS: dict[str, dict[str, float | int | bool]] = {
    "CLARABEL": {
        "tol_gap_abs": 1e-10,
        "tol_gap_rel": 1e-10,
        "tol_feas": 1e-10,
        "tol_infeas_abs": 1e-10,
        "tol_infeas_rel": 1e-10,
        "tol_ktratio": 1e-8,
        "max_iter": 500,
    },
    "OSQP": {
        "eps_abs": 1e-9,
        "eps_rel": 1e-9,
        "max_iter": 200_000,
        "polishing": True,
    },
}

_STATUS = {
    cp.OPTIMAL: "optimal",
    cp.INFEASIBLE: "infeasible",
    cp.INFEASIBLE_INACCURATE: "infeasible",
    cp.UNBOUNDED: "unbounded",
    cp.UNBOUNDED_INACCURATE: "unbounded",
}


def solve(
    H: np.ndarray | None,
    f: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> tuple[np.ndarray, str, int, float, str]:
    """Solve ``min 0.5 u'Hu + f'u  s.t.  A u >= b, lb <= u <= ub`` with cvxpy.

    Parameters and return values as in
    :func:`trustcbf_highway.control.solvers.daqp_backend.solve`.
    """
    n = f.shape[0]
    nan_u = np.full(n, math.nan)
    data_ok = np.isfinite(f).all() and np.isfinite(A).all()
    data_ok = data_ok and (H is None or np.isfinite(H).all())
    if not data_ok:
        return nan_u, "error", 0, math.nan, "non-finite value in H, f or A"
    if np.isnan(b).any() or np.isnan(lb).any() or np.isnan(ub).any():
        return nan_u, "error", 0, math.nan, "NaN in b, lb or ub"
    if (b == math.inf).any() or (lb == math.inf).any() or (ub == -math.inf).any():
        return nan_u, "infeasible", 0, math.nan, "a row or bound demands +-inf"

    u = cp.Variable(n)
    objective = f @ u if H is None else 0.5 * cp.quad_form(u, cp.psd_wrap(H)) + f @ u
    constraints = []
    rows = b > -math.inf
    if rows.any():
        constraints.append(A[rows] @ u >= b[rows])
    lo = np.flatnonzero(lb > -math.inf)
    hi = np.flatnonzero(ub < math.inf)
    if lo.size:
        constraints.append(u[lo] >= lb[lo])
    if hi.size:
        constraints.append(u[hi] <= ub[hi])
    problem = cp.Problem(cp.Minimize(objective), constraints)

    installed = set(cp.installed_solvers())
    message = "no cvxpy QP solver (CLARABEL or OSQP) is installed"
    status = "error"
    for name, options in SOLVER_OPTIONS.items():
        if name not in installed:
            continue
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                problem.solve(solver=name, **options)
        except cp.error.SolverError as exc:
            message = f"cvxpy/{name}: {exc}"
            continue
        status = _STATUS.get(problem.status, "error")
        iterations = int(problem.solver_stats.num_iters or 0)
        if status == "optimal":
            x = np.asarray(u.value, dtype=np.float64).reshape(n)
            value = float(f.dot(x)) if H is None else float(0.5 * x.dot(H.dot(x)) + f.dot(x))
            return x, status, iterations, value, ""
        message = f"cvxpy/{name}: {problem.status}"
        if status in ("infeasible", "unbounded"):
            return nan_u, status, iterations, math.nan, message
    return nan_u, status, 0, math.nan, message
