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

import itertools
import math
import sys
import time
from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.control.solvers import get_solver
from trustcbf_highway.errors import SolverError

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

#: Values of the ``method`` argument of :func:`solve_lp_max_many`.
LP_METHODS = ("auto", "solver", "vertices")

#: Possible values of :attr:`QPSolution.status`.
STATUSES = ("optimal", "relaxed", "infeasible", "unbounded", "error", "fallback")

_NAN = math.nan
_INF = math.inf
_perf_counter = time.perf_counter
# Relative tolerance on |H - H^T| (scaled by the diagonal) before H counts as asymmetric.
_SYM_RTOL = 1e-9
# Relative tolerance on the smallest eigenvalue of H (scaled by the largest |eigenvalue|).
_PSD_RTOL = 1e-10
# Tolerance of the feasibility checks, on row residuals divided by the row norms and on bounds.
FEASIBILITY_TOL = 1e-6


class ProblemError(SolverError, ValueError):
    """A QP/LP is malformed (shape, dtype, asymmetric H, bad option); the message names it."""


# -- array validation ---------------------------------------------------------------------------
def _vector(x: Any, name: str, n: int | None = None, *, scalar_ok: bool = False) -> np.ndarray:
    """``x`` as a C-contiguous float64 vector of length ``n`` (scalars broadcast if allowed)."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"{name} must be an array of numbers, got {x!r}") from exc
    if not arr.flags.c_contiguous:
        arr = np.ascontiguousarray(arr)
    if arr.ndim != 1:
        if arr.ndim == 0 and scalar_ok and n is not None:
            return np.full(n, float(arr))
        want = f"shape ({n},)" if n is not None else "a 1-D array"
        raise ProblemError(f"{name} must have {want}, got shape {arr.shape}")
    if n is not None and arr.shape[0] != n:
        raise ProblemError(f"{name} must have shape ({n},), got shape {arr.shape}")
    return arr


def _matrix(x: Any, name: str, rows: int | None, cols: int) -> np.ndarray:
    """``x`` as a C-contiguous float64 matrix of shape ``(rows, cols)`` (rows free if None)."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"{name} must be an array of numbers, got {x!r}") from exc
    if not arr.flags.c_contiguous:
        arr = np.ascontiguousarray(arr)
    want = f"({'m' if rows is None else rows}, {cols})"
    if arr.ndim != 2 or arr.shape[1] != cols or (rows is not None and arr.shape[0] != rows):
        raise ProblemError(f"{name} must have shape {want}, got shape {arr.shape}")
    return arr


def _min_eigenvalue(H: np.ndarray) -> tuple[float, float]:
    """Smallest eigenvalue of the symmetric ``H`` and the largest |eigenvalue| (NaN if H is not
    finite)."""
    if not np.isfinite(H).all():
        return _NAN, _NAN
    eig = np.linalg.eigvalsh(0.5 * (H + H.T))
    return float(eig[0]), float(np.abs(eig).max())


def unit_rows(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``A u >= b`` with every row scaled to unit 2-norm (the same feasible set).

    Returns ``(A / ‖A_i‖, b / ‖A_i‖, ‖A_i‖)``. Rows with a zero or non-finite norm are left as
    they are (a zero row ``0 >= b`` is satisfied or not whatever ``u`` is; non-finite data is
    reported by the solve functions). The norm is computed without overflow for rows of any
    magnitude (scaled by the row's largest entry first).
    """
    if A.shape[0] == 0:
        return A, b, np.ones(0)
    with np.errstate(all="ignore"):
        big = np.abs(A).max(axis=1)
        safe = np.where((big > 0.0) & np.isfinite(big), big, 1.0)
        norm = safe * np.sqrt(((A / safe[:, None]) ** 2).sum(axis=1))
        ok = (norm > 0.0) & np.isfinite(norm)
        scale = np.where(ok, norm, 1.0)
        return A / scale[:, None], b / scale, scale


def _is_symmetric(H: np.ndarray) -> bool:
    """True if ``|H_ij - H_ji| <= rtol (1 + |H_ii| + |H_jj|)`` for all i, j (NaN passes)."""
    n = H.shape[0]
    if n <= 4:  # a Python loop beats numpy for the controller's 2x2 and 3x3 matrices
        for i in range(n):
            for j in range(i + 1, n):
                hij, hji = H.item(i, j), H.item(j, i)
                if hij == hji:
                    continue
                gap = abs(hij - hji)
                if gap > _SYM_RTOL * (1.0 + abs(H.item(i, i)) + abs(H.item(j, j))):
                    return False
        return True
    d = np.abs(np.diag(H))
    return not bool((np.abs(H - H.T) > _SYM_RTOL * (1.0 + d[:, None] + d[None, :])).any())


# -- problem and solution -----------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class QPProblem:
    """``min_u 0.5 u'Hu + f'u  s.t.  A u >= b,  lb <= u <= ub`` (validated on construction).

    Parameters
    ----------
    H : array_like, shape (n, n)
        Symmetric positive (semi-)definite cost matrix (checked: the smallest eigenvalue must be
        ``>= -1e-10`` times the largest |eigenvalue|).
    f : array_like, shape (n,)
        Linear cost.
    A : array_like, shape (m, n), optional
        Constraint rows, one CBF condition per row; default: no rows (m = 0).
    b : array_like, shape (m,), optional
        Row lower bounds, ``A u >= b``; ``-inf`` disables a row. Required iff ``A`` has rows.
    lb, ub : array_like, shape (n,) or float, optional
        Simple input bounds (a scalar applies to every input); default ``-inf`` / ``+inf``.

    Notes
    -----
    Arrays are converted to C-contiguous float64 (no copy when they already are). They are not
    copied otherwise, so do not modify them after construction. NaN and inf values are accepted
    here (a QP built from a broken state must still reach :func:`solve_safe`, which falls back);
    only shapes, dtypes, the symmetry of ``H`` and (for finite ``H``) that it is positive
    semidefinite are checked. ``lb > ub`` is allowed and makes the problem infeasible. The
    solve functions normalise every row of ``A u >= b`` to unit norm before the backend sees it
    (:func:`unit_rows`), so scaling a row by any positive factor changes nothing but
    :attr:`QPSolution.slack`'s units.

    Raises
    ------
    ProblemError
        If a shape does not match, a value is not numeric or ``H`` is not symmetric positive
        semidefinite.
    """

    H: np.ndarray
    f: np.ndarray
    A: np.ndarray | None = None
    b: np.ndarray | None = None
    lb: np.ndarray | float | None = None
    ub: np.ndarray | float | None = None

    def __post_init__(self) -> None:
        f = _vector(self.f, "f")
        n = f.shape[0]
        if n == 0:
            raise ProblemError("f must have at least one element, got shape (0,)")
        H = _matrix(self.H, "H", n, n)
        if not _is_symmetric(H):
            gap = float(np.nanmax(np.abs(H - H.T)))
            raise ProblemError(
                f"H must be symmetric, got max |H - H^T| = {gap:.3g} "
                f"(allowed: {_SYM_RTOL:g} relative to the diagonal)"
            )
        low, top = _min_eigenvalue(H)
        if low < -_PSD_RTOL * max(top, 1e-300):
            raise ProblemError(
                f"H must be positive semidefinite (convex QP), got smallest eigenvalue {low:.3g} "
                f"(largest |eigenvalue| {top:.3g})"
            )
        if self.A is None:
            if self.b is not None and np.size(self.b) != 0:
                raise ProblemError(f"b must be empty when A is None, got {self.b!r}")
            A = np.zeros((0, n))
            b = np.zeros(0)
        else:
            A = _matrix(self.A, "A", None, n)
            if self.b is None:
                raise ProblemError(f"b is required when A is given (A has shape {A.shape})")
            b = _vector(self.b, "b", A.shape[0])
        lb = _vector(-_INF if self.lb is None else self.lb, "lb", n, scalar_ok=True)
        ub = _vector(_INF if self.ub is None else self.ub, "ub", n, scalar_ok=True)
        setattr_ = object.__setattr__
        setattr_(self, "H", H)
        setattr_(self, "f", f)
        setattr_(self, "A", A)
        setattr_(self, "b", b)
        setattr_(self, "lb", lb)
        setattr_(self, "ub", ub)

    @classmethod
    def _unchecked(
        cls,
        H: np.ndarray,
        f: np.ndarray,
        A: np.ndarray,
        b: np.ndarray,
        lb: np.ndarray,
        ub: np.ndarray,
    ) -> QPProblem:
        """A problem from arrays that already are what ``__post_init__`` would make of them.

        For callers that build every array themselves, per control step (the controller):
        float64, C-contiguous, shapes ``(n, n)``, ``(n,)``, ``(m, n)``, ``(m,)``, ``(n,)``,
        ``(n,)`` and a symmetric ``H``. Nothing is checked or converted.
        """
        self = object.__new__(cls)
        self.__dict__.update(H=H, f=f, A=A, b=b, lb=lb, ub=ub)  # frozen: no __setattr__
        return self

    @property
    def n(self) -> int:
        """Number of inputs."""
        return self.f.shape[0]

    @property
    def m(self) -> int:
        """Number of rows of ``A``."""
        return self.b.shape[0]

    def objective(self, u: Any) -> float:
        """``0.5 u'Hu + f'u`` at ``u`` (array_like, shape (n,))."""
        u = np.asarray(u, dtype=np.float64)
        return float(0.5 * u.dot(self.H.dot(u)) + self.f.dot(u))

    def constraint_violation(self, u: Any) -> float:
        """Largest violation of ``A u >= b`` and ``lb <= u <= ub`` at ``u`` (0 if feasible).

        Row violations are measured relative to the row norms, ``(b_i - A_i u) / ‖A_i‖`` (the
        distance of ``u`` to the half-space, in the units of ``u``), so that scaling a row does
        not change the verdict; a zero row counts ``b_i`` itself.

        Parameters
        ----------
        u : array_like, shape (n,)

        Returns
        -------
        float
            ``max(0, max((b - A u) / ‖A_i‖), max(lb - u), max(u - ub))``; NaN if ``u`` or the
            data contain NaN (so a NaN never counts as feasible).
        """
        u = np.asarray(u, dtype=np.float64)
        A, b, _ = unit_rows(self.A, self.b)
        with np.errstate(invalid="ignore"):
            gaps = np.concatenate((self.lb - u, u - self.ub, b - A.dot(u)))
        worst = float(np.max(gaps))  # np.max propagates NaN
        return worst if math.isnan(worst) else max(worst, 0.0)

    def is_finite(self) -> bool:
        """True if ``H``, ``f``, ``A`` are finite and ``b``, ``lb``, ``ub`` are usable.

        Usable means no NaN and no impossible infinity: ``b`` and ``lb`` may be ``-inf`` (no
        constraint) but not ``+inf``, ``ub`` may be ``+inf`` but not ``-inf``.
        """
        return bool(
            np.isfinite(self.H).all()
            and np.isfinite(self.f).all()
            and np.isfinite(self.A).all()
            and (self.b < _INF).all()
            and (self.lb < _INF).all()
            and (self.ub > -_INF).all()
        )


@dataclass(eq=False, slots=True)
class QPSolution:
    """Result of :func:`solve_qp` / :func:`solve_safe`.

    Attributes
    ----------
    u : ndarray, shape (n,)
        Input to apply; NaN for ``"infeasible"``, ``"unbounded"`` and ``"error"``.
    status : str
        ``"optimal"`` (the QP was solved), ``"relaxed"`` (solved with a slack on the rows,
        ``slack > 0``), ``"infeasible"``, ``"unbounded"``, ``"error"`` (numerical trouble or
        non-finite data; see ``message``) or ``"fallback"`` (``u`` is the caller's fallback input
        clipped to the bounds).
    slack : float
        Slack added to every row in the relaxed QP (``A u + slack >= b``), 0 if none.
    iterations : int
        Solver iterations, summed over all attempts.
    solve_time_s : float
        Wall time of the backend calls [s] (``time.perf_counter``), summed over all attempts.
    solver : str
        Backend name.
    objective : float
        ``0.5 u'Hu + f'u`` of the original problem at ``u`` (excludes the slack penalty).
    message : str
        Empty, or what went wrong in the last failed attempt.
    """

    u: np.ndarray
    status: str
    slack: float = 0.0
    iterations: int = 0
    solve_time_s: float = 0.0
    solver: str = ""
    objective: float = _NAN
    message: str = ""

    def is_optimal(self) -> bool:
        """True if the QP itself (no slack, no fallback) was solved to optimality."""
        return self.status == "optimal"

    def primal_residual(self, problem: QPProblem) -> float:
        """Largest constraint violation of :attr:`u` in ``problem`` (NaN if ``u`` has NaN)."""
        return problem.constraint_violation(self.u)

    def is_feasible(self, problem: QPProblem, eps: float = FEASIBILITY_TOL) -> bool:
        """True if :attr:`u` satisfies every row and bound of ``problem`` up to ``eps`` (rows
        relative to their norms, :meth:`QPProblem.constraint_violation`)."""
        return self.primal_residual(problem) <= eps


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


# -- linear program -----------------------------------------------------------------------------
def _box_max(c: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[float, np.ndarray, str]:
    """Closed-form ``max c.u s.t. lb <= u <= ub`` (zero cost entries pick the point nearest 0)."""
    value = 0.0
    us = []
    for ci, lo, hi in zip(c.tolist(), lb.tolist(), ub.tolist()):
        if lo > hi:
            raise ProblemError(
                f"lb must be <= ub elementwise, got lb={lb.tolist()}, ub={ub.tolist()}"
            )
        if ci > 0.0:
            ui = hi
        elif ci < 0.0:
            ui = lo
        else:  # zero (or NaN) cost
            ui = min(max(0.0, lo), hi)
        if ci != 0.0:
            value += ci * ui
        us.append(ui)
    u = np.array(us)
    if math.isnan(value):
        return value, u, "error"
    return value, u, ("unbounded" if value == _INF else "optimal")


def solve_lp_max(
    c: Any, A: Any, b: Any, lb: Any, ub: Any, solver: str = "daqp"
) -> tuple[float, np.ndarray, str]:
    """Maximise ``c . u`` subject to ``A u >= b`` and ``lb <= u <= ub``.

    Parameters
    ----------
    c : array_like, shape (n,)
        Objective (e.g. the gradient of a neighbour's barrier with respect to its input).
    A : array_like, shape (m, n)
        Constraint rows (``m`` may be 0).
    b : array_like, shape (m,)
        Row lower bounds.
    lb, ub : array_like, shape (n,) or float
        Input bounds; must satisfy ``lb <= ub``.
    solver : str, optional
        Backend name (default ``"daqp"``).

    Returns
    -------
    value : float
        Optimal ``c . u``; ``+inf`` if unbounded.
    u : ndarray, shape (n,)
        A maximiser.
    status : str
        ``"optimal"``, ``"unbounded"``, ``"infeasible"`` or ``"error"``.

    Notes
    -----
    With no rows the box solution is computed in closed form (the backend is not called, but
    its name is still checked). If the rows are infeasible (or the solver fails) the function
    returns the maximum over the input bounds alone, with status ``"infeasible"`` (or
    ``"error"``): as for the paper's LP, the achievable rate then falls back to what the input
    bounds allow, which is an upper bound of the LP value. The DAQP backend solves the LP with a
    normalised cost; values agree with an interior-point reference to ~1e-12 relative.

    Raises
    ------
    ProblemError
        If a shape does not match or ``lb > ub`` somewhere.
    SolverNotFoundError
        If ``solver`` is unknown or not installed.
    """
    fn = get_solver(solver)
    c = _vector(c, "c")
    n = c.shape[0]
    A = _matrix(A, "A", None, n)
    b = _vector(b, "b", A.shape[0])
    lb = _vector(lb, "lb", n, scalar_ok=True)
    ub = _vector(ub, "ub", n, scalar_ok=True)
    if A.shape[0] == 0:
        return _box_max(c, lb, ub)
    A, b, _ = unit_rows(A, b)  # scale-invariant: the backend sees unit rows
    try:
        u, status, _, objective, _ = fn(None, -c, A, b, lb, ub)
    except Exception:  # treated like any other solver failure
        u, status, objective = None, "error", _NAN
    return _lp_outcome(c, lb, ub, u, status, objective)


def _lp_outcome(
    c: np.ndarray, lb: np.ndarray, ub: np.ndarray, u: Any, status: str, objective: float
) -> tuple[float, np.ndarray, str]:
    """Result of :func:`solve_lp_max` from the backend's ``u``, status and ``-c . u``."""
    if status == "optimal" and math.isfinite(objective):
        return -objective, u, status
    value, u, box_status = _box_max(c, lb, ub)
    if box_status == "error" or status not in ("infeasible", "unbounded"):
        return value, u, "error"
    if status == "unbounded":  # only consistent if the box itself is unbounded
        return value, u, ("unbounded" if box_status == "unbounded" else "error")
    return value, u, "infeasible"


# -- a batch of LPs sharing their rows (Eq. (LP) for every neighbour) ---------------------------
_DAQP_BACKEND = "trustcbf_highway.control.solvers.daqp_backend"


def _rowdot_loop(X: np.ndarray, Y: np.ndarray) -> np.ndarray:
    return np.array([x.dot(y) for x, y in zip(X, Y)])


#: ``[X[i].dot(Y[i]) for i]``, bit for bit (numpy >= 2: ``np.vecdot``, the same inner loop).
_rowdot = getattr(np, "vecdot", _rowdot_loop)


def _sq_finite(*arrays: np.ndarray) -> bool:
    """True if the sum of squares of all entries is finite (no NaN/inf, nothing near overflow)."""
    total = 0.0
    for x in arrays:
        flat = x.ravel()
        total += flat.dot(flat)
    return math.isfinite(total)


def solve_lp_max_many(
    C: Any,
    A: Any,
    b: Any,
    lb: Any,
    ub: Any,
    solver: str = "daqp",
    exclude: Any = None,
    method: str = "auto",
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Solve ``p`` LPs ``max C[i] . u  s.t.  A_i u >= b_i, lb <= u <= ub`` that share rows.

    ``A_i, b_i`` are ``A, b`` without row ``exclude[i]`` (all rows if ``exclude`` is None). For
    Eq. (LP) of the paper, LP j maximises ``∂h_j/∂x_i ẋ_i`` over the barrier rows of the other
    neighbours (``exclude = arange(m)``) and the static rows stacked after them.

    Two methods (``method``):

    ``"solver"``
        Each result is what ``solve_lp_max(C[i], A_i, b_i, lb, ub, solver)`` returns, to the
        last bit (statuses and fallbacks as there). With the built-in DAQP backend and finite
        data the whole batch is prepared with a few array operations and ``daqp.solve`` is
        called directly on views of it, with the backend's arrays, options and cost
        normalisation; an LP that is not solved to optimality there, and every LP with another
        backend, goes through :func:`solve_lp_max`.
    ``"vertices"`` (one or two inputs, ``n <= 2``)
        One vectorised vertex enumeration for the whole batch: the rows ``G u >= g`` of
        ``[A; I; -I] u >= [b; lb; -ub]`` are intersected pairwise (n = 2; each row alone for
        n = 1), and each candidate vertex ``v`` is checked against every row at once (slack
        ``G v - g``). LP ``i`` takes the best ``C[i] . v`` over the candidates that violate no
        row but (possibly) its own left-out row. The candidates of LP ``i`` contain every vertex
        of its polytope (bounded by the box) and are feasible points of it, so the maximum over
        them is the LP optimum. It agrees with DAQP to ~1e-12 relative (rows are checked with
        a tolerance of ~1e-9 relative to their terms); the maximiser may differ where the
        optimum is not unique. An LP without an admissible candidate (infeasible, or too
        degenerate for the tolerance), and the whole batch if the data or the bounds are not
        finite, go through the ``"solver"`` method, so statuses and fallbacks are exactly those
        of :func:`solve_lp_max`.
    ``"auto"`` (default)
        ``"vertices"`` with the DAQP backend when ``n <= 2`` and there are at most
        ``_VERTEX_MAX_ROWS`` (28) rows including the 2n bounds (the candidates grow as the
        square of the rows, DAQP calls linearly), else ``"solver"``; other backends (the cvxpy
        reference) always use ``"solver"``.

    Parameters
    ----------
    C : array_like, shape (p, n)
        One objective per LP.
    A : array_like, shape (r, n)
        Shared constraint rows.
    b : array_like, shape (r,)
        Row lower bounds.
    lb, ub : array_like, shape (n,) or float
        Input bounds (as :func:`solve_lp_max`).
    solver : str, optional
        Backend name (default ``"daqp"``).
    exclude : array_like of int, shape (p,), optional
        The row of ``A`` that LP ``i`` leaves out, in ``[0, r)``.
    method : {"auto", "solver", "vertices"}, optional
        How the batch is solved (see above).

    Returns
    -------
    values : ndarray, shape (p,)
        Optimal values (``+inf`` if unbounded, the box value on failure).
    U : ndarray, shape (p, n)
        Maximisers.
    statuses : list of str
        Status of each LP, as :func:`solve_lp_max`.

    Raises
    ------
    ProblemError
        If a shape does not match, an ``exclude`` index is out of range, ``lb > ub``
        somewhere (as :func:`solve_lp_max`), ``method`` is unknown or ``method="vertices"``
        with more than two inputs.
    SolverNotFoundError
        If ``solver`` is unknown or not installed.
    """
    fn = get_solver(solver)
    if method not in LP_METHODS:
        raise ProblemError(
            f"method must be one of {', '.join(map(repr, LP_METHODS))}, got {method!r}"
        )
    try:
        C = np.asarray(C, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"C must be an array of numbers, got {C!r}") from exc
    if C.ndim != 2:
        raise ProblemError(f"C must have shape (p, n), got shape {C.shape}")
    C = _matrix(C, "C", None, C.shape[1])
    p, n = C.shape
    if method == "vertices" and n > 2:
        raise ProblemError(f"method='vertices' needs at most 2 inputs, got n = {n}")
    A = _matrix(A, "A", None, n)
    r = A.shape[0]
    b = _vector(b, "b", r)
    lb = _vector(lb, "lb", n, scalar_ok=True)
    ub = _vector(ub, "ub", n, scalar_ok=True)
    ex = None
    if exclude is not None:
        ex = np.asarray(exclude)
        if ex.shape != (p,) or (p and ex.dtype.kind not in "iu"):
            raise ProblemError(f"exclude must hold {p} integer row indices, got {exclude!r}")
        if p and (ex.min() < 0 or ex.max() >= r):
            raise ProblemError(f"exclude must index rows of A in [0, {r}), got {ex.tolist()}")
    A, b, _ = unit_rows(A, b)  # scale-invariant, as solve_lp_max
    return _lp_batch(fn, solver, C, A, b, lb, ub, ex, method)


def _lp_batch(
    fn: Any,
    solver: str,
    C: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    ex: np.ndarray | None,
    method: str,
    own: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """:func:`solve_lp_max_many` on validated data (float64, C-contiguous, shapes checked).

    ``fn`` is the backend of ``solver``. ``own=True`` (the controller's Eq. (LP)) means
    ``ex = arange(p)``, LP i leaves out row i; ``ex`` is then ignored.
    """
    p, n = C.shape
    r = A.shape[0]
    statuses = ["optimal"] * p
    if p and r - (ex is not None or own) > 0 and method != "solver":
        backend = sys.modules.get(_DAQP_BACKEND)
        if method == "vertices" or (
            backend is not None and fn is backend.solve and n <= 2 and r + 2 * n <= _VERTEX_MAX_ROWS
        ):  # "auto" as documented
            got = _lp_many_vertices(C, A, b, lb, ub, ex, own)
            if got is not None and not got[2]:
                return got[0], got[1], statuses
            return _lp_rest(fn, solver, C, A, b, lb, ub, ex, own, got)
    return _lp_rest(fn, solver, C, A, b, lb, ub, ex, own, None)


def _lp_rest(fn, solver, C, A, b, lb, ub, ex, own, got) -> tuple[np.ndarray, np.ndarray, list]:
    """The solver path of :func:`_lp_batch` for the LPs vertex enumeration left (or all).

    ``got`` is what :func:`_lp_many_vertices` returned (None: not run, or data not finite).
    """
    p, n = C.shape
    r = A.shape[0]
    values = np.empty(p)
    U = np.zeros((p, n))
    statuses = ["optimal"] * p
    if r - (ex is not None or own) <= 0:  # no rows left: closed form (as solve_lp_max)
        for i in range(p):
            values[i], U[i], statuses[i] = _box_max(C[i], lb, ub)
        return values, U, statuses
    backend = sys.modules.get(_DAQP_BACKEND)
    is_daqp = backend is not None and fn is backend.solve
    todo: Any = range(p)
    if got is not None:  # finite data; the LPs in got[2] are left
        value, U_v, todo = got
        values[:] = value
        U[:] = U_v
        finite = True
    else:
        finite = p and _sq_finite(C, A, b, lb, ub)
    if own:
        ex = np.arange(p)
    idx = None  # rows of LP i: idx[i] (all rows but ex[i], in order, as np.delete)
    if ex is not None:
        J = np.arange(r - 1)
        idx = J + (J >= ex[:, None])  # idx[i, j] = j, or j + 1 from the left-out row on
    if finite and is_daqp and len(todo) == p:
        todo = _lp_many_daqp(backend, C, A, b, lb, ub, idx, values, U, statuses)
    elif finite and is_daqp and todo:  # the LPs vertex enumeration left, as one batch
        sub = np.asarray(todo)
        v_s, U_s, s_s = np.empty(len(sub)), np.zeros((len(sub), n)), ["optimal"] * len(sub)
        idx_s = None if idx is None else idx[sub]
        rest = _lp_many_daqp(backend, C[sub], A, b, lb, ub, idx_s, v_s, U_s, s_s)
        values[sub], U[sub] = v_s, U_s
        for i, status in zip(todo, s_s):
            statuses[i] = status
        todo = [todo[j] for j in rest]
    for i in todo:
        A_i, b_i = (A, b) if idx is None else (A[idx[i]], b[idx[i]])
        values[i], U[i], statuses[i] = solve_lp_max(C[i], A_i, b_i, lb, ub, solver=solver)
    return values, U, statuses


# -- Eq. (LP) by vertex enumeration (one or two inputs) --------------------------------------
#: ``"auto"`` enumerates vertices up to this many rows (A and the 2n bounds): candidates and
#: slack checks grow as rows^2 and rows^3, DAQP calls only linearly. Measured for Eq. (LP) with
#: two inputs (one LP per row): 62 vs 157 µs at 28 rows, 190 vs 200 µs at 34 rows, and beyond
#: that multi-threaded BLAS products can make the enumeration much slower.
_VERTEX_MAX_ROWS = 28
# A row G_r u >= g_r counts as violated by more than
# _FEAS_RTOL (1 + (|G_r|_1 + |g_r|)(2 + 2 max|bounds|)), relative to the size of its terms.
_FEAS_RTOL = 1e-9
# Penalty of a violated row in the objective of a candidate. Finite data (_sq_finite) have
# |C| < 1e154, so with candidates within _FAR_POINT every |C . v| < 1e190 stays far below it.
# A vertex of two nearly parallel rows (|W| ~ 1e-300) can lie beyond _FAR_POINT or overflow to
# ±inf, where no penalty outweighs C . v: a non-finite best value sends the LP to the solver.
# Skipped candidates sit at _FAR_POINT, outside every box up to _FAR_MAX.
_PENALTY = 1e200
_FAR_POINT = 1e35
_FAR_MAX = 1e30
_VERTEX_CACHE: dict[tuple[int, int], Any] = {}
_PENALTY_CACHE: dict[tuple[int, int, int, bool], np.ndarray] = {}


def _vertex_plan(k: int, n: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cached data for ``k`` rows ``L = [G | -g]`` of width ``n + 1`` (n = 1 or 2).

    Returns a (k, n + 1) template whose last 2n rows are the box rows ``[I | 0; -I | 0]``;
    for n = 2, flat indices ``IDX`` (4, 3, P) into ``L.ravel()`` over all pairs ``a < b`` such
    that ``L[a] x L[b]`` (the homogeneous intersection point of the two lines) is
    ``T[0] T[1] - T[2] T[3]`` with ``T = L.ravel()[IDX]``; and the (n + 1, P) start of the
    candidates ``(v, 1)`` with ``v = _FAR_POINT`` (outside any box the enumeration accepts).
    """
    plan = _VERTEX_CACHE.get((k, n))
    if plan is None:
        template = np.zeros((k, n + 1))
        template[k - 2 * n : k - n, :n] = np.eye(n)
        template[k - n :, :n] = -np.eye(n)
        idx = np.zeros((4, 3, 0), dtype=np.intp)
        if n == 2:
            ia, ib = np.triu_indices(k, 1)
            rot1, rot2 = np.array([1, 2, 0])[:, None], np.array([2, 0, 1])[:, None]
            idx = np.stack((3 * ia + rot1, 3 * ib + rot2, 3 * ia + rot2, 3 * ib + rot1))
        top = np.full((n + 1, k if n == 1 else k * (k - 1) // 2), _FAR_POINT)
        top[n] = 1.0  # candidates (v, 1), v outside the box until computed
        plan = (template, idx, top)
        if len(_VERTEX_CACHE) < 512:
            _VERTEX_CACHE[(k, n)] = plan
    return plan


def _lp_many_vertices(
    C: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
    ex: np.ndarray | None,
    own: bool = False,
) -> tuple[np.ndarray, np.ndarray, list[int]] | None:
    """Vertex enumeration of :func:`solve_lp_max_many` (``n <= 2``, finite data and bounds).

    Every row is written as ``L_r . (u, 1) >= 0`` with ``L = [A | -b; I | -lb; -I | ub]``. For
    n = 2 the candidate of rows a, b is the cross product ``L_a x L_b = (X, Y, W)``, i.e.
    ``u = (X, Y)/W`` by Cramer's rule (W = det); for n = 1 each row alone gives ``u = b_r/A_r``.
    Candidates of parallel rows (W = 0) are put outside the box, where a bound row rejects them
    (nearly parallel rows give far-away or inexact points, which the slack check judges like
    any other: a candidate only counts if it satisfies the rows within the tolerance). One
    matrix product gives all slacks ``L (u, 1)``, and a second one both the objectives and a
    penalty: ``[C | 0 | -BIG E] @ [V; 1; violated]`` with ``E[i, r] = 0`` for the row LP i
    leaves out and 1 otherwise, so a candidate that violates a row of LP i loses ``BIG``.

    Returns the values (p,) and maximisers (p, n) and the LPs it left (no admissible candidate:
    infeasible, or degenerate beyond the tolerance; their entries are meaningless), which the
    caller hands to the solver; None if the data are not finite in the sense of
    :func:`_sq_finite`. ``ex`` (p,) is the row each LP leaves out, or None; ``own`` means
    ``ex = arange(p)``.
    """
    p, n = C.shape
    lo, hi = lb.tolist(), ub.tolist()
    r = A.shape[0]
    k = r + 2 * n
    template, idx, top = _vertex_plan(k, n)
    L = template.copy()  # box rows [I | 0; -I | 0] at the bottom
    L[:r, :n] = A
    np.negative(b, out=L[:r, n])
    L[r:, n] = (-lo[0], -lo[1], hi[0], hi[1]) if n == 2 else (-lo[0], hi[0])  # I u >= lb, ...
    flat, c_flat = L.ravel(), C.ravel()
    if not math.isfinite(flat.dot(flat) + c_flat.dot(c_flat)):  # = _sq_finite(C, A, b, lb, ub)
        return None
    far = 2.0 * max(map(abs, lo + hi)) + 1.0  # scale of the box (for the tolerance)
    if far > _FAR_MAX or any(x > y for x, y in zip(lo, hi)):
        # the far point must lie well outside the box; with lb > ub the solver path raises as
        # solve_lp_max does
        return np.zeros(p), np.zeros((p, n)), list(range(p))
    with np.errstate(all="ignore"):  # (X, Y)/W may overflow for |W| ~ 1e-300: far away
        VA = np.empty((n + 1 + k, top.shape[1]))  # [V; 1; violated]
        VA[: n + 1] = top  # rows G_r = 0 (n = 1), parallel rows (n = 2): outside the box
        if n == 1:  # an interval: u = g_r / G_r for every row with G_r != 0
            nz = L[:, 0] != 0.0
            np.divide(L[:, 1], L[:, 0], out=VA[0], where=nz)
            np.negative(VA[0], out=VA[0], where=nz)
        else:
            T = L.ravel()[idx]  # (4, 3, P)
            XYW = T[0] * T[1]
            XYW -= T[2] * T[3]  # (X, Y, W) = L_a x L_b per pair
            W = XYW[2]
            np.divide(XYW[:2], W, out=VA[:2], where=W != 0.0)
        tol = np.abs(L).sum(axis=1)
        tol *= -_FEAS_RTOL * (1.0 + far)
        tol -= _FEAS_RTOL
        slack = L @ VA[: n + 1]  # (k, P): G v - g
        np.less(slack, tol[:, None], out=VA[n + 1 :])  # 1.0 where violated
        CA = _penalty_rows(p, n, k, own)  # [0 | 0 | -BIG E], a fresh copy
        CA[:, :n] = C
        if ex is not None and not own:
            CA[np.arange(p), n + 1 + ex] = 0.0
        CV = CA @ VA  # (p, P): C[i] . v, minus the penalty if v violates a row of LP i
    best = CV.argmax(axis=1)
    value = CV.max(axis=1)
    U = VA[:n].T[best]
    if value.min() > -0.5 * _PENALTY and value.max() < math.inf:
        return value, U, []
    # no admissible candidate, NaN from overflowing products of huge (finite) data, or an
    # overflowed vertex (|W| tiny: X/W = ±inf, which no penalty can outweigh)
    bad = ~((value > -0.5 * _PENALTY) & (value < math.inf))
    return value, U, np.flatnonzero(bad).tolist()


def _penalty_rows(p: int, n: int, k: int, own: bool) -> np.ndarray:
    """A copy of ``[0 (p, n) | 0 | -BIG (p, k)]``, with ``[i, n + 1 + i] = 0`` if ``own``."""
    key = (p, n, k, own)
    template = _PENALTY_CACHE.get(key)
    if template is None:
        template = np.zeros((p, n + 1 + k))
        template[:, n + 1 :] = -_PENALTY
        if own:
            template[np.arange(p), n + 1 + np.arange(p)] = 0.0
        if len(_PENALTY_CACHE) < 512:
            _PENALTY_CACHE[key] = template
    return template.copy()


def _lp_many_daqp(backend, C, A, b, lb, ub, idx, values, U, statuses) -> list[int]:
    """Direct DAQP calls of :func:`solve_lp_max_many`; returns the LPs it left undone.

    Mirrors ``solve_lp_max(C[i], ...)`` through ``daqp_backend.solve(None, -C[i], A_i, b_i, lb,
    ub)`` for finite data: bounds ``[ub | DAQP_INF]`` and ``[lb | b_i]``, cost ``-C[i]`` scaled
    to unit norm, ``H = 0``, the backend's ``eps_prox`` and exit flags; objective ``-C[i] . u``
    of the unscaled cost.
    """
    p, n = C.shape
    k = n + (A.shape[0] if idx is None else idx.shape[1])
    bu = np.empty(k)  # the same upper bounds for every LP (DAQP only reads them)
    bu[:n] = ub
    bu[n:] = backend.DAQP_INF
    BL = np.empty((p, k))
    BL[:, :n] = lb
    BL[:, n:] = b if idx is None else b[idx]
    rows = A.copy() if idx is None else A[idx]  # (r, n) shared, or (p, r - 1, n)
    F = -C
    scale = np.sqrt(_rowdot(F, F))  # finite: the data passed _sq_finite
    if scale.all():
        Fn = F * (1.0 / scale)[:, None]  # the backend's np.multiply(f, 1.0 / scale)
    else:  # a zero cost is passed as it is
        Fn = F.copy()
        pos = scale > 0.0
        Fn[pos] = F[pos] * (1.0 / scale[pos])[:, None]
    H = np.zeros((n, n))
    sense = np.zeros(k, dtype=np.intc)
    solve, eps_prox = backend.daqp.solve, backend._LP_EPS_PROX
    row_sets = itertools.repeat(rows, p) if idx is None else rows
    other = {}  # LPs that did not end with exit flag 1, and their results
    for i, (f, A_i, bl) in enumerate(zip(Fn, row_sets, BL)):
        try:
            x, _, flag, _ = solve(H, f, A_i, bu, bl, sense, eps_prox=eps_prox)
        except Exception:  # a backend failure: status "error"
            x, flag = None, None
        if flag == 1:
            U[i] = x
            continue
        status = "error" if flag is None else backend.EXIT_FLAGS.get(flag, ("error", ""))[0]
        objective = float(F[i].dot(x)) if status == "optimal" else _NAN
        other[i] = _lp_outcome(C[i], lb, ub, x, status, objective)
    objective = _rowdot(F, U)  # the backend's f . x with f = -c
    np.negative(objective, out=values)
    for i, (value, u, status) in other.items():
        values[i], U[i], statuses[i] = value, u, status
        objective[i] = 0.0  # done
    if math.isfinite(objective.sum()):
        return []
    # exit flag 1 with a non-finite objective: left to solve_lp_max (status "error")
    return np.flatnonzero(~np.isfinite(objective)).tolist()
