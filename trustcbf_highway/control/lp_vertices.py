"""Eq. (LP) for a batch of neighbours by vertex enumeration (one or two inputs), and DAQP's batch path."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np

from trustcbf_highway.control.qp_problem import _NAN, _lp_outcome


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
