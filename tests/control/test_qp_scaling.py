"""The public QP/LP API is scale-invariant: scaling a row of ``A u >= b`` by any factor in
1e-6..1e6 changes no verdict and no answer. Reference: the unscaled problem solved by scipy
(HiGHS for feasibility and LPs) and cvxpy/Clarabel (QPs), independent of the package's solvers."""

import math

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog

from trustcbf_highway.control.qp import (
    ProblemError,
    QPProblem,
    solve_lp_max,
    solve_qp,
    solve_safe,
)

BOX = 2.0
SOLVERS = ("daqp", "cvxpy")


def _problem(seed, n, m):
    rng = np.random.default_rng(seed)
    M = rng.normal(size=(n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    f = rng.normal(size=n) * 3.0
    A = rng.normal(size=(m, n))
    b = rng.normal(size=m) * 1.5
    c = rng.normal(size=n)
    scale = 10.0 ** rng.uniform(-6.0, 6.0, size=m)
    return H, f, A, b, c, scale


def _margin(A, b):
    """Largest t with A_i u / |A_i| - t >= b_i / |A_i| in the box (> 0: strictly feasible)."""
    norm = np.linalg.norm(A, axis=1)
    An, bn = A / norm[:, None], b / norm
    n = A.shape[1]
    res = linprog(
        np.r_[np.zeros(n), -1.0],
        A_ub=np.c_[-An, np.ones(len(b))],
        b_ub=-bn,
        bounds=[(-BOX, BOX)] * n + [(None, 10.0)],
        method="highs",
    )
    assert res.status == 0
    return -res.fun


def _reference_qp(H, f, A, b):
    u = cp.Variable(H.shape[0])
    prob = cp.Problem(
        cp.Minimize(0.5 * cp.quad_form(u, cp.psd_wrap(H)) + f @ u),
        [A @ u >= b, u >= -BOX, u <= BOX],
    )
    prob.solve(solver=cp.CLARABEL)
    return np.asarray(u.value)


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 3),
    m=st.integers(1, 5),
    solver=st.sampled_from(SOLVERS),
)
def test_scaled_rows_give_the_reference_answer(seed, n, m, solver):
    H, f, A, b, c, scale = _problem(seed, n, m)
    margin = _margin(A, b)
    assume(abs(margin) > 1e-4)  # clearly feasible or clearly infeasible
    As, bs = A * scale[:, None], b * scale
    p = QPProblem(H=H, f=f, A=As, b=bs, lb=-BOX, ub=BOX)
    sol = solve_qp(p, solver)
    value, u_lp, lp_status = solve_lp_max(c, As, bs, -BOX, BOX, solver)
    if margin < 0:  # infeasible
        assert sol.status == "infeasible"
        assert lp_status == "infeasible"
        safe = solve_safe(p, solver)
        assert safe.status == "relaxed" and safe.slack > 0
        return
    ref = _reference_qp(H, f, A, b)
    assert sol.status == "optimal"
    np.testing.assert_allclose(sol.u, ref, atol=2e-5)
    assert sol.is_feasible(p)
    safe = solve_safe(p, solver)
    assert safe.status == "optimal" and safe.is_feasible(p)
    np.testing.assert_allclose(safe.u, ref, atol=2e-5)
    res = linprog(-c, A_ub=-A, b_ub=-b, bounds=[(-BOX, BOX)] * n, method="highs")
    assert lp_status == "optimal"
    assert value == pytest.approx(-res.fun, rel=1e-6, abs=1e-6)
    assert p.constraint_violation(u_lp) <= 1e-6


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("factor", [1e-6, 1.0, 1e6])
def test_tiny_rows_that_contradict_each_other_are_infeasible(solver, factor):
    """u1 >= 1 and u1 <= 0.5, both scaled by 1e-6: daqp used to answer "optimal", u = 0."""
    A = np.array([[1.0, 0.0], [-1.0, 0.0]]) * factor
    b = np.array([1.0, -0.5]) * factor
    p = QPProblem(H=np.eye(2), f=np.zeros(2), A=A, b=b, lb=-5, ub=5)
    assert solve_qp(p, solver).status == "infeasible"
    assert solve_lp_max([1.0, 0.0], A, b, -5, 5, solver)[2] == "infeasible"
    safe = solve_safe(p, solver)
    assert safe.status == "relaxed"
    assert safe.slack == pytest.approx(0.25, rel=1e-4)  # the slack is a distance in u


def test_feasibility_is_judged_relative_to_the_row_norm():
    A = np.array([[1e-6, 0.0]])
    p = QPProblem(H=np.eye(1 + 1), f=np.zeros(2), A=A, b=[1e-6])  # u1 >= 1
    assert p.constraint_violation([0.0, 0.0]) == pytest.approx(1.0)
    big = QPProblem(H=np.eye(2), f=np.zeros(2), A=A * 1e12, b=[1e6])
    assert big.constraint_violation([1.0 - 1e-9, 0.0]) == pytest.approx(1e-9, rel=1e-3)


def test_a_non_psd_cost_is_refused():
    with pytest.raises(ProblemError, match="positive semidefinite.*smallest eigenvalue -1"):
        QPProblem(H=np.diag([1.0, -1.0]), f=np.zeros(2))
    with pytest.raises(ProblemError, match="positive semidefinite"):
        QPProblem(H=[[1.0, 2.0], [2.0, 1.0]], f=np.zeros(2))
    QPProblem(H=np.zeros((2, 2)), f=np.zeros(2))  # an LP is a PSD QP
    QPProblem(H=np.diag([1e6, 1e-12]), f=np.zeros(2))  # tiny positive eigenvalue is fine
    assert math.isnan(QPProblem(H=np.full((2, 2), np.nan), f=np.zeros(2)).H[0, 0])
