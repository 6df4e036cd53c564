"""Solver registry (names, soft imports, custom backends) and the backend contract."""

from __future__ import annotations

import math

import numpy as np
import pytest

from trustcbf_highway.control import solvers
from trustcbf_highway.control.solvers import (
    available_solvers,
    get_solver,
    register_solver,
    unregister_solver,
)
from trustcbf_highway.errors import ConfigError, SolverError, SolverNotFoundError

BUILTINS = ("daqp", "cvxpy")


# -- registry -------------------------------------------------------------------------------------
def test_builtins_are_available_in_order():
    names = available_solvers()
    assert isinstance(names, tuple)
    assert names[:2] == BUILTINS


@pytest.mark.parametrize("name", ["daqp", "DAQP", " cvxpy "])
def test_get_solver_is_case_insensitive_and_cached(name):
    fn = get_solver(name)
    assert callable(fn)
    assert get_solver(name.strip().lower()) is fn


def test_unknown_name_suggests_closest():
    with pytest.raises(SolverNotFoundError, match=r"unknown solver 'daqq'.*did you mean 'daqp'\?"):
        get_solver("daqq")


def test_unknown_name_lists_registered_solvers():
    with pytest.raises(SolverNotFoundError, match="registered solvers are: daqp, cvxpy") as info:
        get_solver("gurobi")
    assert "did you mean" not in str(info.value)
    # one except clause catches every solver problem
    assert isinstance(info.value, SolverError) and isinstance(info.value, KeyError)


def test_non_string_name():
    with pytest.raises(SolverNotFoundError, match="must be a string, got 3"):
        get_solver(3)
    with pytest.raises(SolverNotFoundError, match="must be a string"):
        get_solver(["daqp"])


def test_missing_package_says_pip_install(monkeypatch):
    entry = ("trustcbf_highway_no_such_module", "solve", ("no_such_pkg_xyz",), "pip install xyz")
    monkeypatch.setitem(solvers._BUILTIN, "fake", entry)
    assert "fake" not in available_solvers()
    with pytest.raises(SolverNotFoundError, match=r"'fake' needs no_such_pkg_xyz.*pip install xyz"):
        get_solver("fake")


def test_register_custom_solver():
    calls = []

    def backend(H, f, A, b, lb, ub):
        calls.append(f.shape)
        return np.zeros(f.shape[0]), "optimal", 0, 0.0, ""

    register_solver("Mine", backend)
    try:
        assert "mine" in available_solvers()
        assert get_solver("mine") is backend
        with pytest.raises(ConfigError, match="already registered; pass replace=True"):
            register_solver("mine", backend)
        register_solver("mine", backend, replace=True)
        with pytest.raises(ConfigError, match="'daqp' is already registered"):
            register_solver("daqp", backend)
    finally:
        unregister_solver("mine")
    assert "mine" not in available_solvers()
    with pytest.raises(SolverNotFoundError, match="unknown solver 'mine'"):
        get_solver("mine")
    with pytest.raises(SolverNotFoundError, match="was not added with register_solver"):
        unregister_solver("daqp")


def test_register_validates_arguments():
    with pytest.raises(ConfigError, match="non-empty string, got ''"):
        register_solver("", lambda *a: None)
    with pytest.raises(ConfigError, match="must be callable, got int"):
        register_solver("x", 3)


# -- backend contract (every built-in backend) ----------------------------------------------------
def _data(n=2, m=3, seed=0):
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((n, n))
    H = M @ M.T + 0.5 * np.eye(n)
    f = rng.standard_normal(n)
    A = rng.standard_normal((m, n))
    b = A @ np.zeros(n) - 0.5
    return H, f, A, b, -np.ones(n), np.ones(n)


@pytest.mark.parametrize("name", BUILTINS)
def test_backend_result_tuple(name):
    H, f, A, b, lb, ub = _data()
    u, status, iterations, objective, message = get_solver(name)(H, f, A, b, lb, ub)
    assert status == "optimal" and message == ""
    assert u.shape == (2,) and isinstance(iterations, int)
    assert objective == pytest.approx(0.5 * u @ H @ u + f @ u, abs=1e-9)


@pytest.mark.parametrize("name", BUILTINS)
@pytest.mark.parametrize("where", ["H", "f", "A", "b", "lb", "ub"])
def test_backend_reports_nan_as_error(name, where):
    data = dict(zip(["H", "f", "A", "b", "lb", "ub"], _data()))
    arr = data[where].copy()
    arr.flat[-1] = math.nan
    if where == "H":  # keep H symmetric; DAQP ignores a NaN off the diagonal on its own
        arr = np.array([[1.0, math.nan], [math.nan, 1.0]])
    data[where] = arr
    u, status, _, objective, message = get_solver(name)(**data)
    assert status == "error", message
    assert math.isnan(objective) and message


@pytest.mark.parametrize("name", BUILTINS)
def test_backend_infinite_bounds_and_inactive_rows(name):
    H, f, A, b, _, _ = _data()
    b = b.copy()
    b[0] = -math.inf  # row disabled
    lb = np.array([-math.inf, -1.0])
    ub = np.array([math.inf, 1.0])
    u, status, _, _, _ = get_solver(name)(H, f, A, b, lb, ub)
    ref, ref_status, _, _, _ = get_solver(name)(H, f, A[1:], b[1:], np.array([-1e30, -1.0]), ub)
    assert status == ref_status == "optimal"
    np.testing.assert_allclose(u, ref, atol=1e-7)


def test_daqp_nonconvex_is_error_with_message():
    H = np.diag([-1.0, 1.0])
    no_rows = np.zeros((0, 2)), np.zeros(0)
    u, status, _, _, message = get_solver("daqp")(H, np.zeros(2), *no_rows, -np.ones(2), np.ones(2))
    assert status == "error" and "non-convex" in message


def test_daqp_accepts_read_only_and_strided_inputs():
    """daqp.solve refuses read-only arrays and misreads a strided f; the backend copies."""
    H, f, A, b, lb, ub = _data()
    ref = get_solver("daqp")(H, f, A, b, lb, ub)[0]
    ro = [x.copy() for x in (H, f, A, b, lb, ub)]
    for x in ro:
        x.flags.writeable = False
    np.testing.assert_allclose(get_solver("daqp")(*ro)[0], ref, atol=1e-12)
    f_strided = np.repeat(f, 2)[::2]
    assert not f_strided.flags.c_contiguous
    np.testing.assert_allclose(get_solver("daqp")(H, f_strided, A, b, lb, ub)[0], ref, atol=1e-12)


def test_daqp_preallocated_sense_stays_zero():
    """The shared sense array is only read by DAQP (regression guard for a daqp upgrade)."""
    from trustcbf_highway.control.solvers import daqp_backend

    H, f, A, b, lb, ub = _data(m=6)
    f = 10 * f  # push the optimum onto the constraints
    get_solver("daqp")(H, f, A, b, lb, ub)
    get_solver("daqp")(None, f, A, b, lb, ub)
    assert not daqp_backend._SENSE.any()
