"""QP/LP layer: hand-computed optima, slack relaxation, fallback, daqp vs cvxpy agreement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.qp import (
    ProblemError,
    QPProblem,
    QPSolution,
    solve_lp_max,
    solve_lp_max_many,
    solve_qp,
    solve_safe,
)
from trustcbf_highway.control.solvers import register_solver, unregister_solver
from trustcbf_highway.errors import SolverError, SolverNotFoundError

SOLVERS = ("daqp", "cvxpy")
NO_ROWS = (np.zeros((0, 2)), np.zeros(0))


# -- QPProblem ------------------------------------------------------------------------------------
def test_problem_defaults_and_broadcast_bounds():
    p = QPProblem(H=[[1, 0], [0, 1]], f=[0, 0], lb=-2, ub=3)
    assert p.n == 2 and p.m == 0
    assert p.A.shape == (0, 2) and p.b.shape == (0,)
    np.testing.assert_array_equal(p.lb, [-2.0, -2.0])
    np.testing.assert_array_equal(p.ub, [3.0, 3.0])
    assert p.H.dtype == np.float64 and p.H.flags.c_contiguous
    q = QPProblem(H=np.eye(2), f=np.zeros(2))
    assert np.all(q.lb == -np.inf) and np.all(q.ub == np.inf)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        (dict(H=np.eye(3), f=np.zeros(2)), r"H must have shape \(2, 2\), got shape \(3, 3\)"),
        (dict(H=np.eye(2), f=np.zeros((2, 1))), r"f must have a 1-D array, got shape \(2, 1\)"),
        (dict(H=np.zeros((0, 0)), f=np.zeros(0)), "at least one element"),
        (
            dict(H=np.eye(2), f=np.zeros(2), A=np.ones((1, 3)), b=[0.0]),
            r"A must have shape \(m, 2\)",
        ),
        (dict(H=np.eye(2), f=np.zeros(2), A=np.ones((2, 2)), b=[0.0]), r"b must have shape \(2,\)"),
        (dict(H=np.eye(2), f=np.zeros(2), A=np.ones((1, 2))), "b is required when A is given"),
        (dict(H=np.eye(2), f=np.zeros(2), b=[1.0]), "b must be empty when A is None"),
        (dict(H=np.eye(2), f=np.zeros(2), lb=[0, 0, 0]), r"lb must have shape \(2,\)"),
        (dict(H=[[1, 1], [0, 1]], f=np.zeros(2)), r"H must be symmetric, got max \|H - H\^T\| = 1"),
        (dict(H=np.eye(2), f=["a", "b"]), "f must be an array of numbers"),
    ],
)
def test_problem_validation_errors(kwargs, match):
    with pytest.raises(ProblemError, match=match) as info:
        QPProblem(**kwargs)
    assert isinstance(info.value, ValueError) and isinstance(info.value, SolverError)


def test_problem_symmetry_tolerance_and_large_n():
    H = np.eye(2)
    H[0, 1], H[1, 0] = 0.3, 0.3 + 1e-13
    QPProblem(H=H, f=np.zeros(2))  # rounding-level asymmetry is fine
    H6 = np.eye(6)
    H6[0, 5] = 0.5
    with pytest.raises(ProblemError, match="symmetric"):
        QPProblem(H=H6, f=np.zeros(6))
    QPProblem(H=H6 + H6.T, f=np.zeros(6))


def test_problem_accepts_non_finite_data():
    p = QPProblem(H=np.full((2, 2), np.nan), f=np.zeros(2), lb=np.nan)
    assert not p.is_finite()
    assert QPProblem(H=np.eye(2), f=np.zeros(2), lb=-np.inf).is_finite()


def test_objective_and_constraint_violation():
    p = QPProblem(H=2 * np.eye(2), f=[1.0, -1.0], A=[[1.0, 1.0]], b=[1.0], lb=-1, ub=1)
    assert p.objective([1.0, 2.0]) == pytest.approx(0.5 * 2 * 5 + 1 - 2)
    assert p.constraint_violation([0.5, 0.5]) == 0.0
    # row: 1 - 0.25 = 0.75 over its norm sqrt(2) (the distance to the half-space)
    assert p.constraint_violation([0.0, 0.25]) == pytest.approx(0.75 / math.sqrt(2))
    assert p.constraint_violation([3.0, 0.0]) == pytest.approx(2.0)  # upper bound
    assert math.isnan(p.constraint_violation([np.nan, 0.0]))


# -- hand-computed QPs ----------------------------------------------------------------------------
@pytest.mark.parametrize("solver", SOLVERS)
def test_qp_optimum_on_a_bound(solver):
    # min 0.5|u - (2, 0)|^2 on the box [-1, 1]^2 -> (1, 0)
    p = QPProblem(H=np.eye(2), f=[-2.0, 0.0], lb=-1, ub=1)
    sol = solve_qp(p, solver=solver)
    assert sol.is_optimal() and sol.solver == solver
    np.testing.assert_allclose(sol.u, [1.0, 0.0], atol=1e-7)
    assert sol.objective == pytest.approx(-1.5, abs=1e-7)
    assert sol.is_feasible(p) and sol.primal_residual(p) <= 1e-8
    assert sol.slack == 0.0 and sol.solve_time_s > 0 and sol.iterations >= 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_qp_optimum_on_a_row(solver):
    # min 0.5|u|^2 s.t. u1 + u2 >= 1 -> (0.5, 0.5), objective 0.25
    p = QPProblem(H=np.eye(2), f=np.zeros(2), A=[[1.0, 1.0]], b=[1.0], lb=-5, ub=5)
    sol = solve_safe(p, solver=solver)
    assert sol.status == "optimal"
    np.testing.assert_allclose(sol.u, [0.5, 0.5], atol=1e-7)
    assert sol.objective == pytest.approx(0.25, abs=1e-7)


@pytest.mark.parametrize("solver", SOLVERS)
def test_infeasible_qp_reports_status(solver):
    # u >= 2 and u <= 0
    p = QPProblem(H=np.eye(1), f=np.zeros(1), A=[[1.0], [-1.0]], b=[2.0, 0.0], lb=-10, ub=10)
    sol = solve_qp(p, solver=solver)
    assert sol.status == "infeasible" and not sol.is_optimal()
    assert np.isnan(sol.u).all() and math.isnan(sol.objective) and sol.message
    assert not sol.is_feasible(p)


@pytest.mark.parametrize("solver", SOLVERS)
def test_relaxed_slack_shared_by_rows(solver):
    # min 0.5 u^2 + w s^2, u + s >= 2, -u + s >= 0  ->  u = 1, s = 1 (KKT: l1 = w + 1/2, l2 = w - 1/2)
    p = QPProblem(H=np.eye(1), f=np.zeros(1), A=[[1.0], [-1.0]], b=[2.0, 0.0], lb=-10, ub=10)
    sol = solve_safe(p, solver=solver)
    assert sol.status == "relaxed" and not sol.is_optimal()
    assert sol.slack == pytest.approx(1.0, abs=1e-7)
    np.testing.assert_allclose(sol.u, [1.0], atol=1e-7)
    assert sol.objective == pytest.approx(0.5, abs=1e-6)  # without the slack penalty
    assert sol.primal_residual(p) == pytest.approx(1.0, abs=1e-7)


@pytest.mark.parametrize("solver", SOLVERS)
def test_relaxed_keeps_bounds_hard(solver):
    # u >= 5 but u <= 3: the bound holds, the row takes slack 2
    p = QPProblem(H=np.eye(1), f=np.zeros(1), A=[[1.0]], b=[5.0], lb=-10, ub=3)
    sol = solve_safe(p, solver=solver, slack_weight=100.0)
    assert sol.status == "relaxed"
    np.testing.assert_allclose(sol.u, [3.0], atol=1e-7)
    assert sol.slack == pytest.approx(2.0, abs=1e-6)


@pytest.mark.parametrize("solver", SOLVERS)
def test_doubly_infeasible_falls_back_clipped(solver):
    # empty box (lb > ub): neither the QP nor the relaxed QP has a solution
    p = QPProblem(
        H=np.eye(2), f=np.zeros(2), A=[[1.0, 0.0]], b=[0.0], lb=[0.0, 1.0], ub=[2.0, -1.0]
    )
    sol = solve_safe(p, solver=solver, fallback_u=[5.0, 0.0])
    assert sol.status == "fallback"
    np.testing.assert_array_equal(sol.u, [2.0, -1.0])  # clipped; the upper bound wins
    assert "infeasible" in sol.message


@pytest.mark.parametrize("solver", SOLVERS)
@pytest.mark.parametrize("where", ["H", "f", "A", "b", "lb", "ub"])
def test_nan_data_falls_back(solver, where):
    data = dict(H=np.eye(2), f=[1.0, 0.0], A=[[1.0, 1.0]], b=[0.5], lb=[-1.0, -1.0], ub=[1.0, 1.0])
    arr = np.array(data[where], dtype=float)
    arr.flat[0] = np.nan
    if where == "H":
        arr = np.full((2, 2), np.nan)
    data[where] = arr
    p = QPProblem(**data)
    sol = solve_safe(p, solver=solver, fallback_u=[-3.0, np.nan])
    assert sol.status == "fallback" and "non-finite" in sol.message
    assert np.isfinite(sol.u).all()
    if where not in ("lb", "ub"):
        np.testing.assert_array_equal(sol.u, [-1.0, 0.0])  # clipped; NaN -> 0
    plain = solve_qp(p, solver=solver)
    assert plain.status == "error" and np.isnan(plain.u).all()


def test_inf_in_data_falls_back_without_warning():
    p = QPProblem(H=np.eye(2), f=[np.inf, -np.inf], A=[[np.inf, -np.inf]], b=[0.0], lb=-1, ub=1)
    with np.errstate(all="raise"):
        sol = solve_safe(p, fallback_u=[0.5, 0.5])
    assert sol.status == "fallback"


@pytest.mark.parametrize("solver", SOLVERS)
def test_impossible_row_is_infeasible_then_falls_back(solver):
    p = QPProblem(H=np.eye(2), f=np.zeros(2), A=[[1.0, 0.0]], b=[np.inf], lb=-1, ub=1)
    assert not p.is_finite()
    assert solve_qp(p, solver=solver).status == "infeasible"
    assert solve_safe(p, solver=solver, fallback_u=[0.5, 0.0]).status == "fallback"


def test_no_fallback_gives_error_with_zero_clipped():
    p = QPProblem(
        H=np.eye(2), f=np.zeros(2), A=[[1.0, 0.0]], b=[0.0], lb=[0.5, 1.0], ub=[2.0, -1.0]
    )
    sol = solve_safe(p)
    assert sol.status == "error"
    np.testing.assert_array_equal(sol.u, [0.5, -1.0])


def test_solver_exception_becomes_status():
    def broken(H, f, A, b, lb, ub):
        raise np.linalg.LinAlgError("boom")

    register_solver("broken", broken)
    try:
        p = QPProblem(H=np.eye(2), f=np.zeros(2), A=[[1.0, 0.0]], b=[0.0], lb=-1, ub=1)
        sol = solve_qp(p, solver="broken")
        assert sol.status == "error" and "LinAlgError: boom" in sol.message
        sol = solve_safe(p, solver="broken", fallback_u=[0.2, 0.0])
        assert sol.status == "fallback"
        np.testing.assert_array_equal(sol.u, [0.2, 0.0])
    finally:
        unregister_solver("broken")


def test_solve_safe_argument_errors():
    p = QPProblem(H=np.eye(2), f=np.zeros(2))
    with pytest.raises(SolverNotFoundError, match="did you mean 'daqp'"):
        solve_safe(p, solver="daqq")
    with pytest.raises(SolverNotFoundError, match="did you mean 'daqp'"):
        solve_qp(p, solver="daqq")
    with pytest.raises(ProblemError, match="slack_weight must be a positive finite number, got 0"):
        solve_safe(p, slack_weight=0)
    with pytest.raises(ProblemError, match=r"fallback_u must have shape \(2,\), got shape \(3,\)"):
        solve_safe(p, fallback_u=np.zeros(3))
    with pytest.raises(ProblemError, match="problem must be a QPProblem, got dict"):
        solve_qp({"H": np.eye(2)})


def test_solution_methods():
    p = QPProblem(H=np.eye(2), f=np.zeros(2), A=[[1.0, 0.0]], b=[1.0], lb=-1, ub=1)
    sol = QPSolution(u=np.array([0.9, 0.0]), status="relaxed", slack=0.1)
    assert not sol.is_optimal()
    assert sol.primal_residual(p) == pytest.approx(0.1)
    assert sol.is_feasible(p, eps=0.2) and not sol.is_feasible(p)


# -- LP -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("solver", SOLVERS)
def test_lp_known_vertex(solver):
    # max u1 + 2 u2 s.t. u1 + u2 <= 4, 0 <= u <= 3  ->  (1, 3), value 7
    value, u, status = solve_lp_max([1.0, 2.0], [[-1.0, -1.0]], [-4.0], 0.0, 3.0, solver=solver)
    assert status == "optimal"
    assert value == pytest.approx(7.0, abs=1e-9)
    np.testing.assert_allclose(u, [1.0, 3.0], atol=1e-7)


@pytest.mark.parametrize("solver", SOLVERS)
def test_lp_infeasible_rows_fall_back_to_box(solver):
    # u1 >= 2 and u1 <= 1 cannot hold; the box [0, 3]^2 alone gives 3 + 2*3 = 9
    value, u, status = solve_lp_max(
        [1.0, 2.0], [[1.0, 0.0], [-1.0, 0.0]], [2.0, -1.0], 0, 3, solver
    )
    assert status == "infeasible" and value == 9.0
    np.testing.assert_array_equal(u, [3.0, 3.0])


def test_lp_without_rows_is_closed_form():
    calls = []

    def spy(*args):
        calls.append(args)
        raise AssertionError("the box LP must not call the solver")

    register_solver("spy", spy)
    try:
        c, lb, ub = [1.0, -2.0, 0.0], [0.0, -1.0, -1.0], [3.0, 2.0, 2.0]
        value, u, status = solve_lp_max(c, np.zeros((0, 3)), [], lb, ub, solver="spy")
    finally:
        unregister_solver("spy")
    assert not calls
    assert status == "optimal" and value == 5.0
    np.testing.assert_array_equal(u, [3.0, -1.0, 0.0])  # zero cost -> point nearest 0


@pytest.mark.parametrize("solver", SOLVERS)
def test_lp_unbounded(solver):
    value, u, status = solve_lp_max([1.0, 2.0], [[-1.0, 0.0]], [-4.0], -np.inf, np.inf, solver)
    assert status == "unbounded" and value == math.inf
    value, _, status = solve_lp_max([1.0, 0.0], *NO_ROWS, [0.0, 0.0], [np.inf, 1.0])
    assert status == "unbounded" and value == math.inf


def test_lp_argument_errors():
    with pytest.raises(ProblemError, match=r"lb must be <= ub elementwise, got lb=\[2.0, 0.0\]"):
        solve_lp_max([1.0, 0.0], *NO_ROWS, [2.0, 0.0], [1.0, 1.0])
    with pytest.raises(ProblemError, match=r"A must have shape \(m, 2\), got shape \(1, 3\)"):
        solve_lp_max([1.0, 0.0], [[1.0, 2.0, 3.0]], [0.0], 0.0, 1.0)
    with pytest.raises(SolverNotFoundError, match="did you mean 'daqp'"):
        solve_lp_max([1.0, 0.0], *NO_ROWS, 0.0, 1.0, solver="daqq")


def test_lp_nan_is_error_with_box_value():
    value, _, status = solve_lp_max([1.0, 1.0], [[np.nan, 1.0]], [0.0], 0.0, 1.0)
    assert status == "error" and value == 2.0
    with np.errstate(all="raise"):  # no floating-point warnings on the way
        value, _, status = solve_lp_max([np.inf, 1.0], [[1.0, 1.0]], [0.0], 0.0, 1.0)
    assert status == "error"


@pytest.mark.parametrize("scale", [1e-4, 1.0, 1e3])
def test_lp_badly_scaled_cost_is_accurate(scale):
    """DAQP's default proximal LP loses accuracy for small costs; the backend normalises."""
    rng = np.random.default_rng(3)
    for _ in range(20):
        A = rng.standard_normal((15, 3))
        u0 = rng.uniform(-500, 500, 3)
        b = A @ u0 - rng.exponential(1000, 15)
        c = scale * rng.standard_normal(3)
        v_daqp, u, status = solve_lp_max(c, A, b, -1e3, 1e3)
        v_ref, _, ref_status = solve_lp_max(c, A, b, -1e3, 1e3, solver="cvxpy")
        assert status == ref_status == "optimal"
        assert v_daqp == pytest.approx(v_ref, rel=1e-7, abs=1e-9 * scale)


# -- daqp vs cvxpy on random problems -------------------------------------------------------------
def _random_problem(seed: int, n: int, m: int, infeasible: bool) -> QPProblem:
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.1 * np.eye(n)
    f = 3.0 * rng.standard_normal(n)
    lb = -rng.uniform(0.5, 3.0, n)
    ub = rng.uniform(0.5, 3.0, n)
    u0 = rng.uniform(lb, ub)  # feasible by construction
    A = rng.standard_normal((m, n))
    margin = rng.exponential(0.5, m) * (rng.random(m) < 0.7)
    b = A @ u0 - margin
    if infeasible:  # a . u >= beta and a . u <= beta - gap
        a = rng.standard_normal(n)
        beta = float(a @ u0)
        gap = 0.2 * (1.0 + np.linalg.norm(a))
        A = np.vstack([A, a, -a])
        b = np.concatenate([b, [beta, gap - beta]])
    return QPProblem(H=H, f=f, A=A, b=b, lb=lb, ub=ub)


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(2, 4),
    m=st.integers(0, 30),
    infeasible=st.booleans(),
)
def test_daqp_agrees_with_cvxpy(seed, n, m, infeasible):
    p = _random_problem(seed, n, m, infeasible)
    fast, ref = solve_qp(p, "daqp"), solve_qp(p, "cvxpy")
    assert fast.status == ref.status == ("infeasible" if infeasible else "optimal")
    if not infeasible:
        np.testing.assert_allclose(fast.u, ref.u, atol=1e-6)
        assert fast.objective == pytest.approx(ref.objective, abs=1e-6)
        assert fast.is_feasible(p, eps=1e-8)


@given(seed=st.integers(0, 2**32 - 1), n=st.integers(2, 4), m=st.integers(1, 30))
def test_lp_daqp_agrees_with_cvxpy(seed, n, m):
    p = _random_problem(seed, n, m, infeasible=False)
    c = np.random.default_rng(seed + 1).standard_normal(n)
    v_fast, u_fast, s_fast = solve_lp_max(c, p.A, p.b, p.lb, p.ub)
    v_ref, _, s_ref = solve_lp_max(c, p.A, p.b, p.lb, p.ub, solver="cvxpy")
    assert s_fast == s_ref == "optimal"
    assert v_fast == pytest.approx(v_ref, rel=1e-7, abs=1e-8)
    assert p.constraint_violation(u_fast) <= 1e-8


# -- Eq. (LP) batches: vertex enumeration vs the solver ------------------------------------------
def _random_lp_batch(seed: int, n: int, r: int, p: int, infeasible: bool):
    """p LPs with r shared rows on a box (feasible around u0 unless ``infeasible``)."""
    rng = np.random.default_rng(seed)
    lb = -rng.uniform(0.1, 5.0, n)
    ub = rng.uniform(0.1, 5.0, n)
    u0 = rng.uniform(lb, ub)
    A = rng.standard_normal((r, n))
    b = A @ u0 - rng.exponential(1.0, r) * (rng.random(r) < 0.7)
    if infeasible:  # a . u >= beta and a . u <= beta - gap: every LP keeps both rows
        a = rng.standard_normal(n)
        beta = float(a @ u0)
        A = np.vstack([A, a, -a])
        b = np.concatenate([b, [beta, 0.2 * (1.0 + np.linalg.norm(a)) - beta]])
    C = rng.standard_normal((p, n))
    exclude = rng.choice(r, p, replace=False) if rng.random() < 0.8 else None
    return C, A, b, lb, ub, exclude


@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(1, 2),
    r=st.integers(1, 30),
    frac=st.floats(0.0, 1.0),
    infeasible=st.booleans(),
)
def test_lp_vertices_agree_with_daqp(seed, n, r, frac, infeasible):
    p = 1 + int(frac * (r - 1))
    C, A, b, lb, ub, ex = _random_lp_batch(seed, n, r, p, infeasible)
    v_vert, U_vert, s_vert = solve_lp_max_many(C, A, b, lb, ub, exclude=ex, method="vertices")
    v_daqp, U_daqp, s_daqp = solve_lp_max_many(C, A, b, lb, ub, exclude=ex, method="solver")
    assert s_vert == s_daqp
    if infeasible:  # no admissible vertex: the solver's fallback, bit for bit
        assert s_vert == ["infeasible"] * p
        np.testing.assert_array_equal(v_vert, v_daqp)
        np.testing.assert_array_equal(U_vert, U_daqp)
        return
    assert s_vert == ["optimal"] * p
    np.testing.assert_allclose(v_vert, v_daqp, rtol=1e-7, atol=1e-9)
    for i in range(p):  # each maximiser is feasible for its own LP and attains the value
        keep = np.ones(len(b), bool)
        if ex is not None:
            keep[ex[i]] = False
        prob = QPProblem(H=np.eye(n), f=np.zeros(n), A=A[keep], b=b[keep], lb=lb, ub=ub)
        assert prob.constraint_violation(U_vert[i]) <= 1e-8
        assert C[i] @ U_vert[i] == pytest.approx(v_vert[i], rel=1e-12, abs=1e-12)


def test_lp_vertices_known_optimum():
    # rows u1 + u2 <= 4 (row 0) and u1 - u2 >= -2 (row 1) on the box 0 <= u <= 3:
    # LP 0: max u1 + 2 u2 without row 0 -> (3, 3), value 9
    # LP 1: max u1 + u2/2 without row 1 -> (3, 1), value 3.5
    # LP 2: max -u1 - u2 without row 0 -> (0, 0), value 0
    A = [[-1.0, -1.0], [1.0, -1.0]]
    b = [-4.0, -2.0]
    C = [[1.0, 2.0], [1.0, 0.5], [-1.0, -1.0]]
    values, U, statuses = solve_lp_max_many(C, A, b, 0.0, 3.0, exclude=[0, 1, 0], method="vertices")
    assert statuses == ["optimal"] * 3
    np.testing.assert_allclose(values, [9.0, 3.5, 0.0], rtol=0, atol=1e-12)
    np.testing.assert_allclose(U, [[3.0, 3.0], [3.0, 1.0], [0.0, 0.0]], rtol=0, atol=1e-12)
    # with both rows, max u1 + 2 u2 is at their intersection (1, 3), value 7
    values, U, statuses = solve_lp_max_many(C[:1], A, b, 0.0, 3.0, method="vertices")
    assert values.tolist() == [7.0] and U.tolist() == [[1.0, 3.0]]  # both rows: (1, 3)
    # one input: max 2u s.t. u <= 1.5 (row 0), u >= 2 (row 1, infeasible with row 0), 0 <= u <= 3
    A1, b1 = [[-1.0], [1.0]], [-1.5, 2.0]
    values, U, statuses = solve_lp_max_many([[2.0], [-1.0]], A1, b1, 0.0, 3.0, exclude=[1, 0])
    assert statuses == ["optimal"] * 2
    np.testing.assert_allclose(values, [3.0, -2.0], rtol=0, atol=1e-15)
    np.testing.assert_allclose(U, [[1.5], [2.0]], rtol=0, atol=1e-15)


def test_lp_vertices_fall_back_to_the_solver():
    calls = []
    lb, ub = np.array([-1.0, -1.0]), np.array([1.0, 1.0])
    A = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0]])
    b = np.array([0.5, 0.0, 0.0])  # rows 0 and 1 (u1 >= 0.5, u1 <= 0) contradict each other
    C = np.array([[1.0, 1.0], [1.0, -1.0], [0.0, 1.0]])
    ref = solve_lp_max_many(C, A, b, lb, ub, exclude=[0, 1, 2], method="solver")
    got = solve_lp_max_many(C, A, b, lb, ub, exclude=[0, 1, 2], method="vertices")
    # LPs 0 and 1 leave out one of the contradicting rows (vertices); LP 2 keeps both (solver)
    assert got[2] == ref[2] == ["optimal", "optimal", "infeasible"]
    np.testing.assert_allclose(got[0], ref[0], rtol=1e-12)
    assert got[0][2] == ref[0][2] and got[1][2].tolist() == ref[1][2].tolist()

    def spy(H, f, A, b, lb, ub):  # a solver that is not DAQP: "auto" never enumerates
        calls.append(A.shape)
        return np.zeros(2), "infeasible", 0, math.nan, "spy"

    register_solver("spy", spy)
    try:
        solve_lp_max_many(C, A, b, lb, ub, solver="spy", exclude=[0, 1, 2])
        assert len(calls) == 3
        calls.clear()  # "vertices" with any solver: only the undone LP reaches it
        solve_lp_max_many(C, A, b, lb, ub, solver="spy", exclude=[0, 1, 2], method="vertices")
        assert calls == [(2, 2)]
    finally:
        unregister_solver("spy")
    # non-finite data or an unbounded box: the solver path, statuses as solve_lp_max
    for A_, lb_ in ((np.vstack([A[:1], [np.nan, 1.0]]), lb), (A[:2], np.array([-np.inf, -1.0]))):
        got = solve_lp_max_many(C[:2], A_, b[:2], lb_, ub, exclude=[0, 1], method="vertices")
        ref = solve_lp_max_many(C[:2], A_, b[:2], lb_, ub, exclude=[0, 1], method="solver")
        assert got[2] == ref[2]
        np.testing.assert_array_equal(got[0], ref[0])


def test_lp_method_errors():
    args = ([[1.0, 0.0]], [[1.0, 1.0]], [0.0], 0.0, 1.0)
    with pytest.raises(ProblemError, match="method must be one of 'auto', 'solver', 'vertices'"):
        solve_lp_max_many(*args, method="simplex")
    with pytest.raises(ProblemError, match="method='vertices' needs at most 2 inputs, got n = 3"):
        solve_lp_max_many([[1.0, 0.0, 0.0]], [[1.0, 1.0, 1.0]], [0.0], 0.0, 1.0, method="vertices")
    with pytest.raises(ProblemError, match=r"lb must be <= ub elementwise"):
        solve_lp_max_many(*args[:3], [2.0, 0.0], [1.0, 1.0], method="vertices")


def test_lp_auto_method_choice(monkeypatch):
    """auto = vertices for few rows and two inputs with DAQP, the solver otherwise (and always
    with cvxpy): a spy on the enumeration tells the paths apart."""
    from trustcbf_highway.control import lp as lp_module  # where the batch path looks it up

    calls = []
    real = lp_module._lp_many_vertices

    def spy(*args, **kwargs):
        calls.append(args[0].shape)
        return real(*args, **kwargs)

    monkeypatch.setattr(lp_module, "_lp_many_vertices", spy)
    for r, n, solver, enumerates in (
        (10, 2, "daqp", True),
        (40, 2, "daqp", False),
        (8, 3, "daqp", False),
        (10, 2, "cvxpy", False),
    ):
        C, A, b, lb, ub, _ = _random_lp_batch(r, n, r, r, infeasible=False)
        ex = np.arange(r)
        calls.clear()
        auto = solve_lp_max_many(C, A, b, lb, ub, solver=solver, exclude=ex)
        assert bool(calls) == enumerates, (r, n, solver)
        want = solve_lp_max_many(
            C, A, b, lb, ub, solver=solver, exclude=ex,
            method="vertices" if enumerates else "solver",
        )  # fmt: skip
        np.testing.assert_array_equal(auto[0], want[0])
        assert auto[2] == want[2]


def test_lp_vertices_overflowing_vertex_goes_to_the_solver():
    """Two nearly parallel rows put their vertex at ±inf (X/W overflows): no penalty can
    outweigh it, so the LP must be solved by DAQP, not reported as unbounded-optimal."""
    for row, rhs in (([1e-160, 0.0], -1e150), ([1e-310, 0.0], -1.0)):
        got = solve_lp_max_many(
            [[-1.0, 0.0]], [row], [rhs], [-10, -10], [10, 10], method="vertices"
        )
        ref = solve_lp_max([-1.0, 0.0], [row], [rhs], [-10, -10], [10, 10])
        assert np.isfinite(got[0]).all() and got[0][0] == pytest.approx(ref[0])
        assert got[2] == [ref[2]]


def test_unchecked_problem_is_the_validated_one():
    """QPProblem._unchecked (the controller's arrays) = QPProblem on the same float arrays."""
    p = _random_problem(7, 2, 6, infeasible=False)
    q = QPProblem._unchecked(p.H, p.f, p.A, p.b, p.lb, p.ub)
    assert (q.n, q.m) == (p.n, p.m) and q.is_finite()
    a, b = solve_safe(p), solve_safe(q)
    assert a.status == b.status == "optimal"
    np.testing.assert_array_equal(a.u, b.u)
    with pytest.raises(AttributeError):  # still frozen
        q.H = np.eye(2)
