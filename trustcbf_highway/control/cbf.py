"""Worst-case CBF constraint rows (Eq. (CBF), Eq. (actual_motion); docs/design.md §1.2–1.3).

For ego i and neighbour j the CBF condition of Eq. (CBF) is

    ∂h_ij/∂x_i ẋ_i + min_{y ∈ F̂_j} ∂h_ij/∂x_j y ≥ -α_ij h_ij,

with F̂_j a ball of radius b_j around the estimate ŷ_j of ẋ_j (Assumption 2). With
A = ∂h_ij/∂x_j the minimiser is closed-form, the *actual motion* of Eq. (actual_motion):

    a_j = ŷ_j - b_j A/‖A‖,     min = A ŷ_j - b_j ‖A‖,

so the constraint is one linear row in u per neighbour:

    L_g h u ≥ -α h - L_f h - A ŷ_j + b_j ‖A‖.

The ball may cover only some components of ẋ_j (``uncertain``): for double-integrator traffic
the velocity is observed and only the acceleration is uncertain (docs/design.md §2), then ‖A‖ above is
the norm of A restricted to those components and a_j moves only along them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.barriers import BarrierEval, StaticEval

__all__ = ["CBFRows", "actual_motion", "worst_case_rows", "static_rows"]

_EPS = 1e-12


@dataclass(frozen=True)
class CBFRows:
    """Linear constraints ``A u ≥ b`` plus the pieces the trust metric reuses.

    Attributes
    ----------
    A : (m, k) ndarray
        L_g h for each neighbour.
    b : (m,) ndarray
        -α h - L_f h - min_{y∈F̂_j} ∂h/∂x_j y.
    Lf : (m,) ndarray
        L_f h = ∂h/∂x_i f(x_i).
    worst : (m,) ndarray
        min_{y∈F̂_j} ∂h/∂x_j y = ∂h/∂x_j a_j.
    a_j : (m, n_j) ndarray
        Actual (worst-case) motion of each neighbour, Eq. (actual_motion).
    """

    A: np.ndarray
    b: np.ndarray
    Lf: np.ndarray
    worst: np.ndarray
    a_j: np.ndarray


def actual_motion(
    dh_dyj: np.ndarray, y_hat: np.ndarray, radius: np.ndarray, uncertain: np.ndarray | None = None
) -> np.ndarray:
    """a_j = argmin_{y ∈ F̂_j} ∂h/∂x_j y = ŷ_j - b_j A_u/‖A_u‖ (Eq. (actual_motion)).

    Parameters
    ----------
    dh_dyj : (m, n_j) ndarray
        A = ∂h_ij/∂x_j.
    y_hat : (m, n_j) ndarray
        Estimate ŷ_j of ẋ_j.
    radius : (m,) ndarray
        Ball radius b_j ≥ 0.
    uncertain : (n_j,) bool ndarray, optional
        Components the ball covers (default all). ``A_u`` is A with the others zeroed.
        Where ‖A_u‖ = 0 the worst case equals ŷ_j.

    This is the package's one implementation of the equation (the tests check it against an
    equation-by-equation oracle, ``tests/control/trust_oracle.py``).
    """
    # A_u: A with the components outside the ball zeroed
    A_u = dh_dyj if uncertain is None else dh_dyj * np.asarray(uncertain)  # x·True = x·1.0
    norm = np.sqrt(_rowdot(A_u, A_u))
    scale = np.zeros(norm.shape)  # b_j/‖A_u‖, 0 where ‖A_u‖ ≤ ε
    np.divide(radius, norm, out=scale, where=norm > _EPS)
    return y_hat - scale[:, None] * A_u


#: ``[X[i].dot(Y[i]) for i]``: ``np.vecdot`` (numpy >= 2), else einsum.
_rowdot = getattr(np, "vecdot", lambda X, Y: np.einsum("mj,mj->m", X, Y))


def _row_norm(A: np.ndarray) -> np.ndarray:
    """‖A_k‖ per row: ``np.linalg.norm(A, axis=1)`` (the same sum) without its Python overhead."""
    return np.sqrt(np.add.reduce(A * A, axis=1))


def worst_case_rows(
    bar: BarrierEval,
    f_x: np.ndarray,
    g_x: np.ndarray,
    y_hat: np.ndarray,
    radius: np.ndarray,
    alpha: np.ndarray,
    uncertain: np.ndarray | None = None,
) -> CBFRows:
    """One linear row per neighbour: ``L_g h u ≥ -α h - L_f h - min_{F̂_j} A y`` (Eq. (CBF)).

    Parameters
    ----------
    bar : BarrierEval
        h and gradients for m neighbours.
    f_x : (n_i,) ndarray
        Ego drift f(x_i).
    g_x : (n_i, k) ndarray
        Ego input matrix g(x_i).
    y_hat, radius, uncertain
        See :func:`actual_motion`.
    alpha : (m,) ndarray
        α_ij > 0.
    """
    a_j = actual_motion(bar.dh_dyj, y_hat, radius, uncertain)
    worst = _rowdot(bar.dh_dyj, a_j)
    Lf = bar.dh_dxi @ f_x
    A = bar.dh_dxi @ g_x
    b = -np.asarray(alpha) * bar.h
    b -= Lf
    b -= worst  # -α h - L_f h - min A y
    return CBFRows(A=A, b=b, Lf=Lf, worst=worst, a_j=a_j)


def static_rows(
    st: StaticEval, f_x: np.ndarray, g_x: np.ndarray, alpha: float | np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Rows ``L_g h u ≥ -α h - L_f h`` for static barriers (road edges, lane end); no trust."""
    return st.dh_dxi @ g_x, -np.asarray(alpha) * st.h - st.dh_dxi @ f_x
