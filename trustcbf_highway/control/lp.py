"""The LP of the paper, Eq. (LP): :func:`solve_lp_max` for one neighbour, :func:`solve_lp_max_many` for all."""

from __future__ import annotations

from typing import Any

import numpy as np

from trustcbf_highway.control.lp_vertices import (
    _VERTEX_MAX_ROWS,
    _lp_many_daqp,
    _lp_many_vertices,
    _sq_finite,
)
from trustcbf_highway.control.qp_problem import (
    _NAN,
    ProblemError,
    _box_max,
    _lp_outcome,
    _matrix,
    _vector,
    unit_rows,
)
from trustcbf_highway.control.solvers import get_solver, lp_batch_backend

#: Values of the ``method`` argument of :func:`solve_lp_max_many`.
LP_METHODS = ("auto", "solver", "vertices")


#: Possible values of :attr:`QPSolution.status`.
# -- linear program -----------------------------------------------------------------------------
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


# -- a batch of LPs sharing their rows (Eq. (LP) for every neighbour) ---------------------------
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
        if method == "vertices" or (
            lp_batch_backend(fn) is not None and n <= 2 and r + 2 * n <= _VERTEX_MAX_ROWS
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
    backend = lp_batch_backend(fn)
    is_daqp = backend is not None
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
