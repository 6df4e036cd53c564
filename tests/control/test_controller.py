import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.barriers import DiscBarrier, EllipseBarrier, HalfPlaneBarrier
from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import KinematicBicycle, KinematicUnicycle, SingleIntegrator
from trustcbf_highway.errors import ConfigError


def _nb(pos, vel, radius=0.0, ids=None):
    pos = np.atleast_2d(np.asarray(pos, float))
    vel = np.atleast_2d(np.asarray(vel, float))
    ids = np.arange(len(pos)) if ids is None else np.asarray(ids)
    return Neighbours(ids=ids, y=pos, y_hat=vel, radius=np.full(len(pos), radius))


def test_none_mode_passes_reference_through_clipped():
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), {"mode": "none"})
    dec = ctrl.decide(np.zeros(2), np.array([5.0, 0.0]), _nb([[1.5, 0]], [[0, 0]]), 0.05)
    np.testing.assert_allclose(dec.u, [2.0, 0.0])
    assert dec.status == "none" and np.isnan(dec.rho).all() and dec.h[0] == pytest.approx(1.25)


def test_qp_filters_towards_obstacle_by_hand():
    """SI ego at 0, static neighbour at (2, 0), R = 1: h = 3, row -4 u_x >= -α h."""
    ctrl = TrustCBFController(SingleIntegrator(), DiscBarrier(1.0), {"mode": "fixed", "alpha": 1.0})
    dec = ctrl.decide(np.zeros(2), np.array([2.0, 0.0]), _nb([[2.0, 0]], [[0, 0]]), 0.05)
    # -4 u_x >= -3  ->  u_x <= 0.75
    np.testing.assert_allclose(dec.u, [0.75, 0.0], atol=1e-6)
    assert dec.status == "optimal"
    assert np.isnan(dec.rho).all()
    np.testing.assert_allclose(dec.alpha, [1.0])


def test_lp_of_eq_lp_known_optimum():
    """Neighbour 0 at (2,0), neighbour 1 at (0,2), both static, α = 1, |u| <= 2.

    Row for 1: -4 u_y >= -3 -> u_y <= 0.75. LP for 0: max -4 u_x s.t. u_y <= 0.75, bounds
    -> u_x = -2, value 8; b_half_0 = -α h - 8 = -11; ŷ = 0 so d = (A·0 + 11)/‖A‖ = 11/4.
    """
    cfg = {"mode": "trust", "alpha": 1.0, "trust": {"rho_d_bar": 0.5, "beta": 1.0}}
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), cfg)
    dec = ctrl.decide(np.zeros(2), np.zeros(2), _nb([[2.0, 0], [0, 2.0]], [[0, 0], [0, 0]]), 0.05)
    np.testing.assert_allclose(dec.d, [11 / 4, 11 / 4], atol=1e-6)
    np.testing.assert_allclose(dec.rho_d, np.tanh(11 / 4), atol=1e-6)


def test_trust_raises_alpha_for_a_car_moving_away_and_lowers_it_for_a_chaser():
    cfg = {
        "mode": "trust",
        "alpha": 1.0,
        "rates": {"k_alpha": 2.0},
        "trust": {"rho_d_bar": 0.5, "beta": 1.0},
    }
    ctrl = TrustCBFController(SingleIntegrator(v_max=2.0), DiscBarrier(1.0), cfg)
    # neighbour 0 flees, neighbour 1 rushes at the ego
    nb = Neighbours(
        ids=np.array([0, 1]),
        y=np.array([[3.0, 0.0], [-1.6, 0.0]]),
        y_hat=np.array([[2.0, 0.0], [3.0, 0.0]]),
        radius=np.array([0.1, 0.1]),
        n_hat=np.array([[1.0, 0.0], [1.0, 0.0]]),
    )
    for _ in range(10):
        dec = ctrl.decide(np.zeros(2), np.zeros(2), nb, 0.05)
    assert dec.alpha_next[0] > 1.0 > dec.alpha_next[1]
    assert dec.rho[0] > 0 > dec.rho[1]


def test_fixed_mode_keeps_alpha_and_infeasible_never_raises():
    ctrl = TrustCBFController(SingleIntegrator(v_max=0.1), DiscBarrier(1.0), {"mode": "fixed"})
    # boxed in and already violating: infeasible with |u| <= 0.1
    nb = _nb([[0.5, 0], [-0.5, 0], [0, 0.5], [0, -0.5]], np.zeros((4, 2)))
    dec = ctrl.decide(np.zeros(2), np.zeros(2), nb, 0.05)
    assert dec.status in ("relaxed", "fallback")
    assert np.all(np.isfinite(dec.u)) and np.all(np.abs(dec.u) <= 0.1 + 1e-9)


def test_bicycle_infeasible_qp_brakes_as_hard_as_it_can():
    """Stopped car 12 m ahead, ego at 20 m/s, |a| <= 0.5: h = -4.36 and the best ḣ is 3.32."""
    dyn = KinematicBicycle(a_min=-0.5, a_max=0.5, omega_max=0.01)
    ctrl = TrustCBFController(dyn, EllipseBarrier(10, 3), {"mode": "fixed", "alpha": 1.0})
    nb = Neighbours(
        ids=np.array([7]),
        y=np.array([[12.0, 0.0, 0.0, 0.0]]),
        y_hat=np.zeros((1, 4)),
        radius=np.array([0.0]),
        uncertain=np.array([False, False, True, True]),
    )
    dec = ctrl.decide(np.array([0.0, 0.0, 0.0, 20.0]), np.array([0.5, 0.0]), nb, 1 / 15)
    assert dec.h[0] == pytest.approx(0.44 - 4.8)
    assert dec.status in ("relaxed", "fallback")
    assert dec.u[0] == pytest.approx(-0.5, abs=1e-6)


def test_unicycle_static_barrier_and_records():
    ctrl = TrustCBFController(KinematicUnicycle(), DiscBarrier(0.5), {"mode": "trust"})
    st_ = HalfPlaneBarrier((0.0, 1.0), -0.5).evaluate(
        ctrl.dynamics, np.array([0.0, 0.0, -np.pi / 2])
    )
    dec = ctrl.decide(
        np.array([0.0, 0.0, -np.pi / 2]),
        np.array([2.0, 0.0]),
        _nb([[3.0, 3.0]], [[0.0, 0.0]]),
        0.05,
        static=[st_],
    )
    # heading straight down at the half-plane y >= -0.5: speed must be limited
    assert dec.u[0] < 2.0
    rec = dec.neighbour_records()[0]
    assert set(rec) >= {"id", "h", "alpha", "rho", "rho_d", "rho_theta", "d"}


def test_config_errors():
    with pytest.raises(
        ConfigError, match="unknown key 'alpah' in ControllerConfig; did you mean 'alpha'"
    ):
        ControllerConfig.from_dict({"alpah": 1})
    with pytest.raises(ConfigError, match=r"must lie in \[rates.alpha_min, rates.alpha_max\]"):
        ControllerConfig(alpha=50.0)
    with pytest.raises(ConfigError, match="input_weight needs 2 entries"):
        TrustCBFController(SingleIntegrator(), DiscBarrier(1.0), {"input_weight": (1.0,)})
    with pytest.raises(ConfigError, match="solver must be one of"):
        ControllerConfig(solver="gurobi")
    with pytest.raises(ConfigError, match="lp_method must be one of .*did you mean 'vertices'"):
        ControllerConfig(lp_method="vertex")


@pytest.mark.parametrize("u_ref", [[1.0], 1.0, [1.0, 0.0, 0.0]])
def test_wrong_shaped_reference_input_is_rejected(u_ref):
    ctrl = TrustCBFController(SingleIntegrator(), DiscBarrier(1.0))
    nb = Neighbours(np.array([1]), np.array([[3.0, 0.0]]), np.zeros((1, 2)), np.zeros(1))
    with pytest.raises(ConfigError, match=r"u_ref must have shape \(2,\) for SingleIntegrator"):
        ctrl.decide(np.zeros(2), np.asarray(u_ref), nb, 0.1)


def test_empty_neighbourhood():
    ctrl = TrustCBFController(KinematicBicycle(), EllipseBarrier(10, 3))
    dec = ctrl.decide(np.array([0, 0, 0, 10.0]), np.array([1.0, 0.1]), Neighbours.empty(), 1 / 15)
    np.testing.assert_allclose(dec.u, [1.0, 0.1], atol=1e-6)
    assert dec.neighbour_records() == []


@given(st.integers(0, 10_000), st.integers(1, 6))
def test_random_states_never_nan(seed, m):
    rng = np.random.default_rng(seed)
    dyn = KinematicBicycle()
    ctrl = TrustCBFController(dyn, EllipseBarrier(10, 3), {"mode": "trust", "alpha": 1.0})
    x = np.array([*rng.normal(0, 20, 2), rng.uniform(-np.pi, np.pi), rng.uniform(0, 30)])
    y = np.hstack([rng.normal(0, 20, (m, 2)), rng.normal(0, 10, (m, 2))])
    yh = np.hstack([y[:, 2:], rng.normal(0, 3, (m, 2))])
    nb = Neighbours(
        ids=np.arange(m),
        y=y,
        y_hat=yh,
        radius=rng.uniform(0, 1, m),
        uncertain=np.array([False, False, True, True]),
    )
    for _ in range(2):
        dec = ctrl.decide(x, rng.normal(0, 1, 2), nb, 1 / 15)
        for arr in (
            dec.u,
            dec.h,
            dec.alpha,
            dec.alpha_next,
            dec.rho,
            dec.rho_d,
            dec.rho_theta,
            dec.d,
        ):
            assert np.all(np.isfinite(arr))
        assert np.all(dec.u >= dyn.u_min - 1e-7) and np.all(dec.u <= dyn.u_max + 1e-7)


# -- optimised hot path vs straightforward reference computations (benchmarks/controller_speed.py)
def _highway_state(rng, m):
    """A bicycle ego and m double-integrator neighbours on a three-lane road."""
    x = np.array([0.0, 0.0, rng.uniform(-0.05, 0.05), rng.uniform(15.0, 30.0)])
    pos = np.column_stack([rng.uniform(-60, 60, m), rng.choice([-4.0, 0.0, 4.0], m)])
    vel = np.column_stack([rng.uniform(15, 30, m), rng.normal(0, 0.3, m)])
    acc = rng.normal(0, 1.5, (m, 2))
    nb = Neighbours(
        ids=np.arange(m),
        y=np.hstack([pos, vel]),
        y_hat=np.hstack([vel, acc]),
        radius=0.1 * np.linalg.norm(acc, axis=1) + 0.2,
        uncertain=np.array([False, False, True, True]),
    )
    return x, nb


def _reference_lp_max(rows, A_all, b_all, lb, ub, solver):
    """The per-neighbour loop of Eq. (LP): one solve_lp_max per j with row j deleted."""
    from trustcbf_highway.control.qp import solve_lp_max

    out, statuses = [], []
    for j in range(len(rows.b)):
        A_o, b_o = np.delete(A_all, j, axis=0), np.delete(b_all, j)
        value, _, status = solve_lp_max(rows.A[j], A_o, b_o, lb, ub, solver=solver)
        out.append(rows.Lf[j] + value)
        statuses.append(status)
    return np.array(out), statuses


@pytest.mark.parametrize("solver", ["daqp", "cvxpy"])
@pytest.mark.parametrize("seed", range(4))
def test_batched_lps_equal_per_lp_reference(seed, solver):
    """solve_lp_max_many (one batch, LP j without row j) = one solve_lp_max per LP."""
    from trustcbf_highway.control.barriers import pairwise_barrier
    from trustcbf_highway.control.cbf import static_rows, worst_case_rows
    from trustcbf_highway.control.controller import _normalise_rows
    from trustcbf_highway.control.qp import solve_lp_max, solve_lp_max_many

    rng = np.random.default_rng(seed)
    dyn = KinematicBicycle()
    ctrl = TrustCBFController(dyn, EllipseBarrier(10, 3), {"solver": solver})
    m = (1, 4, 8, 12)[seed] if solver == "daqp" else 3
    x, nb = _highway_state(rng, m)
    bar = pairwise_barrier(ctrl.shape, dyn, x, nb.y)
    rows = worst_case_rows(bar, dyn.f(x), dyn.g(x), nb.y_hat, nb.radius, np.ones(m), nb.uncertain)
    edges = [HalfPlaneBarrier((0.0, 1.0), -6.0), HalfPlaneBarrier((0.0, -1.0), -6.0)]
    st_rows = [static_rows(e.evaluate(dyn, x), dyn.f(x), dyn.g(x), 1.0) for e in edges]
    A = np.vstack([rows.A, *(a for a, _ in st_rows)])
    b = np.concatenate([rows.b, *(c for _, c in st_rows)])
    A_all, b_all = _normalise_rows(A, b)
    lb, ub = dyn.u_min, dyn.u_max
    for A_, b_ in ((A_all, b_all), (A_all[:m], b_all[:m])):  # with and without static rows
        got, bad = ctrl._lp_max(rows, A_, b_, lb, ub)
        want, statuses = _reference_lp_max(rows, A_, b_, lb, ub, solver)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-9)
        assert bad == sum(s != "optimal" for s in statuses)
    # no row left out, and rows that make every LP infeasible (-> box value, "infeasible")
    C = rng.normal(size=(3, 2))
    A_bad = np.vstack([A_all, [1.0, 0.0], [-1.0, 0.0]])
    b_bad = np.concatenate([b_all, [1.0, 0.0]])  # a >= 1 and a <= 0
    for A_, b_, ex in ((A_all, b_all, None), (A_bad, b_bad, [0, 2, 1])):
        values, U, statuses = solve_lp_max_many(C, A_, b_, lb, ub, solver=solver, exclude=ex)
        for i in range(3):
            keep = np.ones(len(b_), bool) if ex is None else np.arange(len(b_)) != ex[i]
            v, u, s = solve_lp_max(C[i], A_[keep], b_[keep], lb, ub, solver=solver)
            assert statuses[i] == s and abs(values[i] - v) <= 1e-9
            if solver == "daqp":
                np.testing.assert_allclose(U[i], u, rtol=0, atol=1e-9)
        if ex is not None:
            assert statuses == ["infeasible"] * 3


@pytest.mark.parametrize("mode", ["trust", "fixed"])
@pytest.mark.parametrize("seed", range(3))
def test_vertex_lps_decide_as_the_solver_path(seed, mode):
    """lp_method "auto" (vertex enumeration for the bicycle's 2 inputs) = "solver" (DAQP LPs)."""
    rng = np.random.default_rng(seed)
    edges = [HalfPlaneBarrier((0.0, 1.0), -6.0), HalfPlaneBarrier((0.0, -1.0), -6.0)]
    cfg = {"mode": mode, "alpha": 1.0, "diagnose_fixed": True}
    fast = TrustCBFController(KinematicBicycle(), EllipseBarrier(10, 3), cfg)
    ref = TrustCBFController(
        KinematicBicycle(), EllipseBarrier(10, 3), {**cfg, "lp_method": "solver"}
    )
    for step in range(40):
        m = int(rng.integers(1, 16))
        x, nb = _highway_state(rng, m)
        u_ref = rng.normal(0.0, 1.0, 2)
        static = [e.evaluate(fast.dynamics, x) for e in edges] if step % 2 else None
        a, b = (c.decide(x, u_ref, nb, 1 / 15, static=static) for c in (fast, ref))
        assert a.status == b.status and a.lp_infeasible == b.lp_infeasible
        for name in ("u", "alpha", "alpha_next", "rho", "rho_d", "rho_theta", "d", "h"):
            np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=1e-9, atol=1e-9)


def test_batched_lps_edge_cases():
    from trustcbf_highway.control.qp import ProblemError, solve_lp_max, solve_lp_max_many

    lb, ub = np.array([-1.0, -2.0]), np.array([3.0, 2.0])
    # one LP, its only row left out: the closed-form box solution
    values, U, statuses = solve_lp_max_many([[1.0, -1.0]], [[1.0, 1.0]], [0.0], lb, ub, exclude=[0])
    assert values.tolist() == [5.0] and U.tolist() == [[3.0, -2.0]] and statuses == ["optimal"]
    # NaN data: the generic path, status "error" with the box value (as solve_lp_max)
    values, _, statuses = solve_lp_max_many([[1.0, 1.0]], [[np.nan, 1.0]], [0.0], 0.0, 1.0)
    assert (values[0], statuses[0]) == solve_lp_max([1.0, 1.0], [[np.nan, 1.0]], [0.0], 0, 1)[::2]
    values, U, statuses = solve_lp_max_many(np.zeros((0, 2)), np.zeros((0, 2)), [], lb, ub)
    assert values.shape == (0,) and U.shape == (0, 2) and statuses == []
    with pytest.raises(ProblemError, match=r"exclude must index rows of A in \[0, 1\)"):
        solve_lp_max_many([[1.0, 0.0]], [[1.0, 1.0]], [0.0], lb, ub, exclude=[1])
    with pytest.raises(ProblemError, match="exclude must hold 1 integer row indices"):
        solve_lp_max_many([[1.0, 0.0]], [[1.0, 1.0]], [0.0], lb, ub, exclude=[0.0])
    with pytest.raises(ProblemError, match=r"C must have shape \(p, n\)"):
        solve_lp_max_many([1.0, 0.0], [[1.0, 1.0]], [0.0], lb, ub)


@pytest.mark.parametrize("heading", [0.0, 0.3, "per-neighbour"])
def test_explicit_barrier_arithmetic_equals_einsum_reference(heading):
    """pairwise_barrier's 2-D arithmetic = the (m, 2, 2) einsum form of its docstring."""
    from trustcbf_highway.control.barriers import pairwise_barrier

    rng = np.random.default_rng(1)
    m, kappa = 7, 1.3
    dyn = KinematicBicycle()
    phi = rng.uniform(-0.5, 0.5, m) if heading == "per-neighbour" else heading
    for shape in (EllipseBarrier(10, 3, phi), DiscBarrier(4.0)):
        x, nb = _highway_state(rng, m)
        ev = pairwise_barrier(shape, dyn, x, nb.y, kappa=kappa)
        M, c = shape.matrices(m)
        r = dyn.position(x)[None, :] - nb.y[:, :2]
        v_rel = dyn.velocity(x)[None, :] - nb.y[:, 2:4]
        Mr = np.einsum("mij,mj->mi", M, r)
        h0 = np.einsum("mi,mi->m", r, Mr) - c
        g0 = 2.0 * Mr
        d_dp = 2.0 * np.einsum("mij,mj->mi", M, v_rel) + kappa * g0
        close = {"rtol": 1e-12, "atol": 1e-12}  # the same sums, up to their order (matmul)
        np.testing.assert_allclose(ev.h0, h0, **close)
        np.testing.assert_allclose(ev.h, np.einsum("mi,mi->m", g0, v_rel) + kappa * h0, **close)
        np.testing.assert_allclose(
            ev.dh_dxi, d_dp @ dyn.position_jacobian(x) + g0 @ dyn.velocity_jacobian(x), **close
        )
        np.testing.assert_allclose(ev.dh_dyj, -np.hstack([d_dp, g0]), **close)


@given(
    st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=12),
    st.floats(0.0, 1.0),
    st.sampled_from(["linear", "tanh"]),
    st.sampled_from([None, 0.3, 4.0]),
)
def test_update_alpha_is_the_written_out_euler_step(rho, dt, f_alpha, k_minus):
    """The α step the controller runs (rates.update_alpha) = Eq. (alpha_dot), one explicit Euler
    step and the clip, written out here as the oracle, bit for bit."""
    from trustcbf_highway.control.rates import RateConfig, update_alpha

    rates = RateConfig(f_alpha=f_alpha, k_alpha=1.5, k_alpha_minus=k_minus, alpha_max=5.0)
    rho = np.asarray(rho)
    alpha = np.linspace(0.01, 6.0, len(rho))
    r = np.clip(rho, -1.0, 1.0)
    r = np.tanh(r) if f_alpha == "tanh" else r
    k = np.where(r >= 0.0, rates.k_alpha, rates.gain_minus)
    want = np.clip(alpha + dt * (k * r), rates.alpha_min, rates.alpha_max)
    np.testing.assert_array_equal(update_alpha(alpha, rho, dt, rates), want)
    with pytest.raises(ConfigError, match="dt must be a finite number"):
        update_alpha(alpha, rho, -dt - 1e-3, rates)


def test_decision_and_context_carry_every_field():
    """decide builds Decision / TrustContext without __init__: every field must be set."""
    from dataclasses import fields

    from trustcbf_highway.control.controller import Decision
    from trustcbf_highway.control.estimators import PaperTrust, TrustContext

    seen = []

    class Spy(PaperTrust):
        def evaluate(self, ctx):
            seen.append(ctx)
            return super().evaluate(ctx)

    ctrl = TrustCBFController(KinematicBicycle(), EllipseBarrier(10, 3), estimator=Spy())
    x, nb = _highway_state(np.random.default_rng(5), 3)
    dec = ctrl.decide(x, np.zeros(2), nb, 1 / 15)
    assert isinstance(dec, Decision) and set(vars(dec)) == {f.name for f in fields(Decision)}
    (ctx,) = seen
    assert set(vars(ctx)) == {f.name for f in fields(TrustContext)}
    with pytest.raises(AttributeError):  # still frozen
        dec.u = np.zeros(2)
