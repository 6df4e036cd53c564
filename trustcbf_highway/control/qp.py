"""Quadratic and linear programs of the CBF controller.

Every program here uses the CBF convention of one-sided rows ``A u >= b`` plus simple bounds
``lb <= u <= ub`` on the input ``u`` (e.g. ``u = (acceleration [m/s^2], steering [rad])``).

* :func:`solve_qp` solves a :class:`QPProblem` once and reports infeasibility in the status.
* :func:`solve_safe` is the controller's entry point: QP, then a slack-relaxed QP, then a
  fallback input; it never raises for numerical trouble.
* :func:`solve_lp_max` maximises ``c . u`` over the same kind of polytope (the LP of the paper
  that bounds what a neighbour can achieve); it is called once per neighbour per control step and
  is tuned for speed.
* :func:`solve_lp_max_many` solves a batch of such LPs that share their rows, each with one row
  left out (Eq. (LP) for all neighbours at once: LP j uses the barrier rows k != j). For one or
  two inputs the whole batch is solved by one vectorised vertex enumeration (``method=
  "vertices"``, the default with DAQP); otherwise, with the DAQP backend, the batch is prepared
  with a few array operations and DAQP is called directly.

Backends are looked up by name in :mod:`trustcbf_highway.control.solvers` (``"daqp"`` by default,
``"cvxpy"`` as a slow reference).

This module solves QPs; the problem and solution data live in
:mod:`~trustcbf_highway.control.qp_problem`, the LPs in :mod:`~trustcbf_highway.control.lp`
(their batched vertex enumeration in :mod:`~trustcbf_highway.control.lp_vertices`); all public
names are re-exported here. A batch of LPs goes to a backend's own batch path when the solver
registry says the backend has one (:func:`~trustcbf_highway.control.solvers.lp_batch_backend`).

Example
-------
>>> import numpy as np
>>> p = QPProblem(H=np.eye(2), f=np.zeros(2), A=np.array([[1.0, 1.0]]), b=np.array([1.0]),
...               lb=-np.ones(2), ub=np.ones(2))
>>> sol = solve_safe(p)
>>> sol.status, np.round(sol.u, 6).tolist()
('optimal', [0.5, 0.5])
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from trustcbf_highway.control.lp import LP_METHODS, solve_lp_max, solve_lp_max_many
from trustcbf_highway.control.qp_problem import (
    _INF,
    _NAN,
    FEASIBILITY_TOL,
    STATUSES,
    ProblemError,
    QPProblem,
    QPSolution,
    _vector,
    unit_rows,
)
from trustcbf_highway.control.solvers import get_solver

__all__ = [
    "ProblemError",
    "QPProblem",
    "QPSolution",
    "STATUSES",
    "solve_qp",
    "solve_safe",
    "solve_lp_max",
    "solve_lp_max_many",
    "LP_METHODS",
    "FEASIBILITY_TOL",
    "unit_rows",
]

_perf_counter = time.perf_counter


# -- solving ------------------------------------------------------------------------------------
def _call(fn: Any, H: Any, f: Any, A: Any, b: Any, lb: Any, ub: Any) -> tuple[Any, ...]:
    """Run a backend, turning exceptions into status ``"error"``; append the wall time [s]."""
    t0 = _perf_counter()
    try:
        u, status, iterations, objective, message = fn(H, f, A, b, lb, ub)
    except Exception as exc:  # a backend must not take the controller down
        u, status, iterations, objective = None, "error", 0, _NAN
        message = f"{type(exc).__name__}: {exc}"
    dt = _perf_counter() - t0
    if status == "optimal" and not math.isfinite(objective):
        status, message = "error", "solver returned a non-finite solution"
    return u, status, iterations, objective, message, dt


def _check_problem(problem: Any) -> None:
    if not isinstance(problem, QPProblem):
        raise ProblemError(f"problem must be a QPProblem, got {type(problem).__name__}")


def solve_qp(problem: QPProblem, solver: str = "daqp") -> QPSolution:
    """Solve ``problem`` once, without slack.

    Parameters
    ----------
    problem : QPProblem
    solver : str, optional
        Backend name (see :func:`~trustcbf_highway.control.solvers.available_solvers`).

    Returns
    -------
    QPSolution
        Status ``"optimal"``, ``"infeasible"``, ``"unbounded"`` or ``"error"`` (including
        non-finite data); never raises for these.

    Raises
    ------
    SolverNotFoundError
        If ``solver`` is unknown or not installed.
    ProblemError
        If ``problem`` is not a :class:`QPProblem`.
    """
    fn = get_solver(solver)
    _check_problem(problem)
    p = _unit_problem(problem)
    u, status, iterations, objective, message, dt = _call(fn, p.H, p.f, p.A, p.b, p.lb, p.ub)
    status, message = _verified(p, u, status, message)
    if status != "optimal":
        u, objective = np.full(p.f.shape[0], _NAN), _NAN
    name = solver.strip().lower()
    return QPSolution(u, status, 0.0, iterations, dt, name, objective, message)


def _unit_problem(p: QPProblem) -> QPProblem:
    """``p`` with unit-norm rows (:func:`unit_rows`); the same feasible set and optimum."""
    if p.A.shape[0] == 0:
        return p
    A, b, _ = unit_rows(p.A, p.b)
    return QPProblem._unchecked(p.H, p.f, A, b, p.lb, p.ub)


def _verified(p: QPProblem, u: Any, status: str, message: str) -> tuple[str, str]:
    """Demote an "optimal" backend answer that violates a (unit-norm) row by more than
    :data:`FEASIBILITY_TOL` (relative to 1 + ‖u‖∞) to "error"."""
    if status != "optimal" or p.A.shape[0] == 0:
        return status, message
    # the rows only (the failure mode of badly scaled rows); bounds are the backends' simple bounds
    with np.errstate(all="ignore"):
        gap = float((p.b - p.A.dot(u)).max())
    size = 1.0 + max(map(abs, u.tolist()))
    if not gap <= FEASIBILITY_TOL * size:
        return "error", f"solver answer violates the constraints by {gap:.3g}"
    return status, message


def _relaxed(problem: QPProblem, slack_weight: float) -> tuple[np.ndarray, ...]:
    """Data of ``min 0.5 u'Hu + f'u + w s^2  s.t.  A u + s >= b, lb <= u <= ub, s >= 0``."""
    p = problem
    n, m = p.n, p.m
    H = np.zeros((n + 1, n + 1))
    H[:n, :n] = p.H
    H[n, n] = 2.0 * slack_weight
    f = np.zeros(n + 1)
    f[:n] = p.f
    A = np.ones((m, n + 1))
    A[:, :n] = p.A
    lb = np.zeros(n + 1)
    lb[:n] = p.lb
    ub = np.full(n + 1, _INF)
    ub[:n] = p.ub
    return H, f, A, p.b, lb, ub


def _project_to_box(u: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray:
    """Clip ``u`` to ``[lb, ub]``, ignoring NaN bounds and replacing NaN inputs by 0.

    With ``lb > ub`` the upper bound wins (as :func:`numpy.clip`).
    """
    u = np.where(np.isnan(u), 0.0, u)
    u = np.maximum(u, np.where(np.isnan(lb), -_INF, lb))
    return np.minimum(u, np.where(np.isnan(ub), _INF, ub))


def solve_safe(
    problem: QPProblem,
    solver: str = "daqp",
    slack_weight: float = 1e4,
    fallback_u: Any = None,
) -> QPSolution:
    """Solve the controller's QP with graceful degradation; never raises for numerical trouble.

    1. The plain QP (status ``"optimal"``).
    2. If that fails (infeasible, or any other failure) and there are rows: the relaxed QP
       ``min 0.5 u'Hu + f'u + slack_weight * s^2  s.t.  A u + s >= b, s >= 0,
       lb <= u <= ub`` with one slack ``s`` shared by all rows; the input bounds stay hard
       (status ``"relaxed"``, :attr:`QPSolution.slack` = ``s``).
    3. If that fails too (e.g. ``lb > ub``), or the data are not finite (NaN/inf in ``H``, ``f``,
       ``A``, NaN or an impossible infinity in ``b``, ``lb``, ``ub``; see
       :meth:`QPProblem.is_finite`): ``fallback_u`` clipped to ``[lb, ub]`` (status
       ``"fallback"``). Without ``fallback_u`` the zero input clipped to the bounds is returned
       with status ``"error"``. NaN entries of ``fallback_u`` become 0 before clipping.

    Parameters
    ----------
    problem : QPProblem
    solver : str, optional
        Backend name (default ``"daqp"``).
    slack_weight : float, optional
        Weight ``w > 0`` of ``w s^2`` in the relaxed QP [cost units per (unit of u)^2]: the rows
        are normalised to unit norm first, so the slack is a distance in the units of ``u``.
    fallback_u : array_like, shape (n,), optional
        Input to use when no QP can be solved (e.g. full braking).

    Returns
    -------
    QPSolution
        ``iterations`` and ``solve_time_s`` are summed over the attempts.

    Raises
    ------
    SolverNotFoundError
        If ``solver`` is unknown or not installed.
    ProblemError
        If ``problem`` is not a :class:`QPProblem`, ``slack_weight`` is not a positive finite
        number or ``fallback_u`` does not have shape ``(n,)``.
    """
    fn = get_solver(solver)
    _check_problem(problem)
    p = problem
    try:
        weight = float(slack_weight)
    except (TypeError, ValueError):
        weight = _NAN
    if isinstance(slack_weight, bool) or not 0.0 < weight < _INF:
        raise ProblemError(f"slack_weight must be a positive finite number, got {slack_weight!r}")
    if fallback_u is not None:
        fallback_u = _vector(fallback_u, "fallback_u", p.f.shape[0])

    return _solve_safe(fn, solver, _unit_problem(p), weight, fallback_u)


def _solve_safe(
    fn: Any, solver: str, p: QPProblem, weight: float, fallback_u: np.ndarray | None
) -> QPSolution:
    """:func:`solve_safe` for a problem whose rows are already of unit norm (the controller
    normalises its rows itself) and checked arguments."""
    name = solver.strip().lower()
    u, status, iterations, objective, message, dt = _call(fn, p.H, p.f, p.A, p.b, p.lb, p.ub)
    if status == "optimal":
        status, message = _verified(p, u, status, message)
        if status == "optimal":
            return QPSolution(u, status, 0.0, iterations, dt, name, objective, message)
    total_it, total_t = iterations, dt
    finite = p.is_finite()  # only checked on this slow path
    if not finite:
        message = "non-finite problem data (see QPProblem.is_finite)"

    if finite and p.b.shape[0]:
        n = p.f.shape[0]
        x, status, iterations, _, relax_message, dt = _call(fn, *_relaxed(p, weight))
        total_it += iterations
        total_t += dt
        if status == "optimal":
            u = x[:n].copy()
            slack = max(float(x[n]), 0.0)
            relaxed = QPProblem._unchecked(p.H, p.f, p.A, p.b - slack, p.lb, p.ub)
            status, relax_message = _verified(relaxed, u, status, relax_message)
        if status == "optimal":
            return QPSolution(
                u, "relaxed", slack, total_it, total_t, name, p.objective(u), relax_message
            )
        message = f"{message}; relaxed QP: {relax_message or status}"

    if fallback_u is not None:
        u, status = _project_to_box(fallback_u, p.lb, p.ub), "fallback"
    else:
        u, status = _project_to_box(np.zeros(p.f.shape[0]), p.lb, p.ub), "error"
    with np.errstate(all="ignore"):
        objective = p.objective(u)
    return QPSolution(u, status, 0.0, total_it, total_t, name, objective, message)
