"""A QP or LP of the controller as data: :class:`QPProblem` (checked arrays, unit rows) and :class:`QPSolution`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.errors import SolverError

STATUSES = ("optimal", "relaxed", "infeasible", "unbounded", "error", "fallback")

_NAN = math.nan
_INF = math.inf
# Relative tolerance on |H - H^T| (scaled by the diagonal) before H counts as asymmetric.
_SYM_RTOL = 1e-9
# Relative tolerance on the smallest eigenvalue of H (scaled by the largest |eigenvalue|).
_PSD_RTOL = 1e-10
# Tolerance of the feasibility checks, on row residuals divided by the row norms and on bounds.
FEASIBILITY_TOL = 1e-6


class ProblemError(SolverError, ValueError):
    """A QP/LP is malformed (shape, dtype, asymmetric H, bad option); the message names it."""


# -- array validation ---------------------------------------------------------------------------
def _float64(x: Any, name: str) -> np.ndarray:
    """``x`` as a C-contiguous float64 array; :class:`ProblemError` naming ``name`` if it is not
    an array of numbers."""
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ProblemError(f"{name} must be an array of numbers, got {x!r}") from exc
    return arr if arr.flags.c_contiguous else np.ascontiguousarray(arr)


def _vector(x: Any, name: str, n: int | None = None, *, scalar_ok: bool = False) -> np.ndarray:
    """``x`` as a C-contiguous float64 vector of length ``n`` (scalars broadcast if allowed)."""
    arr = _float64(x, name)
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
    arr = _float64(x, name)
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


# -- LP results shared by the single and the batched LP ---------------------------------------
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
