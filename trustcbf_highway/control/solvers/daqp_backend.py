"""DAQP backend: the fast default QP/LP solver of the controller.

DAQP (``daqp.solve(H, f, A, bupper, blower, sense)``) minimises ``0.5 x'Hx + f'x`` subject to
``blower <= A x <= bupper``, where the first ``n`` entries of ``bupper``/``blower`` are simple
bounds on ``x``. This module maps the package's one-sided convention ``A u >= b`` onto it with
as little Python work as possible, because it runs once per vehicle (QP) and once per neighbour
(LP) at every control step.

Facts about DAQP 0.11 this module relies on (each is covered by a test):

* "no bound" is the finite value ``1e30`` (``DAQP_INF``); infinite bounds are clipped to it.
* The wrapper reads ``H`` and ``f`` through raw pointers without checking their strides, so a
  strided ``f`` or a non-contiguous ``H`` is silently misread; it also refuses read-only arrays.
  All data is therefore copied into one fresh contiguous buffer (cheap for controller sizes).
* NaN in ``A``, ``b`` or the bounds is silently ignored (the row is dropped, exit flag 1), and
  NaN off the diagonal of ``H`` goes unnoticed too; one dot product of the copy buffer with
  itself detects non-finite data, which is reported as ``"error"``.
* Exit flags: 1 optimal, 2 soft optimal (soft constraints only, unused here), -1 infeasible,
  -2 cycling, -3 unbounded, -4 iteration limit, -5 non-convex (H not PSD), -6 overdetermined
  initial active set.
* LPs (``H = 0``) are solved by proximal-point iterations. With the default ``eps_prox``
  (``-1e-6``) the optimal value is only accurate to about ``1e-6`` relative, and much worse for
  a badly scaled cost (a cost of norm ``1e-4`` on a box of size ``1e3`` gave 8 % error). The LP
  cost is therefore normalised to unit 2-norm and solved with ``eps_prox = -1`` (automatic
  regularisation of weight 1), which gives ``~1e-14`` relative accuracy at the same speed.
"""

from __future__ import annotations

import math

import daqp
import numpy as np

__all__ = ["solve", "DAQP_INF", "EXIT_FLAGS"]

#: DAQP's "no bound" value (``DAQP_INF`` in its C sources).
#: Capability flag of the solver registry (solvers.lp_batch_backend): qp.solve_lp_max_many
#: solves batches of LPs with this module's ``solve`` by calling daqp directly.
LP_BATCH = True
DAQP_INF = 1e30

#: DAQP exit flag -> (status, message).
EXIT_FLAGS: dict[int, tuple[str, str]] = {
    1: ("optimal", ""),
    2: ("optimal", "daqp: soft optimal"),
    -1: ("infeasible", "daqp: infeasible"),
    -2: ("error", "daqp: cycling detected"),
    -3: ("unbounded", "daqp: unbounded"),
    -4: ("error", "daqp: iteration limit reached"),
    -5: ("error", "daqp: non-convex problem (H is not positive semidefinite)"),
    -6: ("error", "daqp: overdetermined initial active set"),
}

_LP_EPS_PROX = -1.0
# All-zero constraint senses (0 = inequality). DAQP only reads this array: its fast path passes
# the pointer to the C solver, which copies the senses into its own workspace (tested).
_SENSE = np.zeros(1024, dtype=np.intc)
_NAN = math.nan
_daqp_solve = daqp.solve


def solve(
    H: np.ndarray | None,
    f: np.ndarray,
    A: np.ndarray,
    b: np.ndarray,
    lb: np.ndarray,
    ub: np.ndarray,
) -> tuple[np.ndarray, str, int, float, str]:
    """Solve ``min 0.5 u'Hu + f'u  s.t.  A u >= b, lb <= u <= ub`` with DAQP.

    Parameters
    ----------
    H : ndarray, shape (n, n), or None
        Symmetric PSD cost matrix; ``None`` for a linear program.
    f : ndarray, shape (n,)
        Linear cost.
    A : ndarray, shape (m, n)
        Constraint rows (``m`` may be 0).
    b : ndarray, shape (m,)
        Row lower bounds (``-inf`` disables a row).
    lb, ub : ndarray, shape (n,)
        Simple bounds (``+-inf`` for none).

    Returns
    -------
    u : ndarray, shape (n,)
        Solution (meaningful only for ``status == "optimal"``).
    status : str
        ``"optimal"``, ``"infeasible"``, ``"unbounded"`` or ``"error"``.
    iterations : int
        DAQP active-set iterations.
    objective : float
        ``0.5 u'Hu + f'u`` at ``u`` (NaN unless optimal).
    message : str
        Empty when optimal, otherwise what DAQP reported.
    """
    n = f.shape[0]
    m = b.shape[0]
    k = n + m
    nh = n * n
    # One buffer: [bupper (k) | blower (k) | f (n) | H (n*n) | A (m*n)].
    buf = np.empty(2 * k + n + nh + m * n)
    buf[:n] = ub
    buf[n:k] = DAQP_INF
    buf[k : k + n] = lb
    buf[k + n : 2 * k] = b
    o = 2 * k
    if H is None:
        scale = math.sqrt(f.dot(f))
        if 0.0 < scale < math.inf:
            np.multiply(f, 1.0 / scale, out=buf[o : o + n])
        else:
            buf[o : o + n] = f
        buf[o + n : o + n + nh] = 0.0
    else:
        buf[o : o + n] = f
        buf[o + n : o + n + nh] = H.ravel()
    buf[o + n + nh :] = A.ravel()
    # One dot product detects NaN/inf anywhere (squares avoid inf - inf); the exact checks run
    # only when it is not finite: infinite bounds (legal, clipped) or non-finite data (illegal).
    if not math.isfinite(buf.dot(buf)):
        if not np.isfinite(buf[o:]).all():
            return np.full(n, _NAN), "error", 0, _NAN, "non-finite value in H, f or A"
        bounds = buf[:o]
        if np.isnan(bounds).any():
            return np.full(n, _NAN), "error", 0, _NAN, "NaN in b, lb or ub"
        np.minimum(bounds, DAQP_INF, out=bounds)
        np.maximum(bounds, -DAQP_INF, out=bounds)
    sense = _SENSE[:k] if k <= 1024 else np.zeros(k, dtype=np.intc)
    Hd = buf[o + n : o + n + nh].reshape(n, n)
    Ad = buf[o + n + nh :].reshape(m, n)
    fd = buf[o : o + n]
    if H is None:
        x, fval, flag, info = _daqp_solve(
            Hd, fd, Ad, buf[:k], buf[k:o], sense, eps_prox=_LP_EPS_PROX
        )
    else:
        x, fval, flag, info = _daqp_solve(Hd, fd, Ad, buf[:k], buf[k:o], sense)
    if flag == 1:
        if H is None:
            fval = float(f.dot(x))
        return x, "optimal", info["iterations"], fval, ""
    status, message = EXIT_FLAGS.get(flag, ("error", f"daqp: exit flag {flag}"))
    if status == "optimal":
        if H is None:
            fval = float(f.dot(x))
        return x, status, info["iterations"], fval, message
    return x, status, info["iterations"], _NAN, message
