import numpy as np
import pytest

from trustcbf_highway.control.barriers import (
    DiscBarrier,
    EllipseBarrier,
    HalfPlaneBarrier,
    StoppingDistanceBarrier,
    kinematics,
    pairwise_barrier,
)
from trustcbf_highway.control.cbf import actual_motion, worst_case_rows
from trustcbf_highway.control.dynamics import (
    DoubleIntegrator,
    KinematicBicycle,
    KinematicUnicycle,
    SingleIntegrator,
)
from trustcbf_highway.errors import ConfigError


def _fd(fun, x, eps=1e-6):
    return np.stack([(fun(x + eps * e) - fun(x - eps * e)) / (2 * eps) for e in np.eye(len(x))], -1)


CASES = [
    (SingleIntegrator(), np.array([0.3, -0.2]), 2, DiscBarrier(0.5)),
    (KinematicUnicycle(), np.array([0.3, -0.2, 0.7]), 2, DiscBarrier(0.5)),
    (KinematicBicycle(), np.array([0.0, 1.0, 0.1, 20.0]), 4, EllipseBarrier(10, 3, 0.05)),
    (
        DoubleIntegrator(),
        np.array([1.0, 2.0, 3.0, -1.0]),
        4,
        EllipseBarrier(6, 2, [0.3, -0.4, 1.0]),
    ),
]


@pytest.mark.parametrize("dyn,x,nj,shape", CASES, ids=lambda c: type(c).__name__)
def test_gradients_match_finite_differences(dyn, x, nj, shape):
    rng = np.random.default_rng(0)
    y = rng.normal(size=(3, nj)) * 5
    ev = pairwise_barrier(shape, dyn, x, y, kappa=1.3)
    np.testing.assert_allclose(
        ev.dh_dxi,
        _fd(lambda xx: pairwise_barrier(shape, dyn, xx, y, kappa=1.3).h, x),
        rtol=1e-5,
        atol=1e-5,
    )
    for k in range(3):

        def hk(yk, k=k):
            yy = y.copy()
            yy[k] = yk
            return pairwise_barrier(shape, dyn, x, yy, kappa=1.3).h[k]

        np.testing.assert_allclose(ev.dh_dyj[k], _fd(hk, y[k]), rtol=1e-5, atol=1e-5)


def test_disc_and_ellipse_values_by_hand():
    si = SingleIntegrator()
    ev = pairwise_barrier(DiscBarrier(1.0), si, np.array([0.0, 0.0]), np.array([[3.0, 4.0]]))
    assert ev.h[0] == pytest.approx(24.0)
    # ellipse with a = 10 along x, b = 3 across: car 4 m to the side in the next lane is outside
    el = EllipseBarrier(10.0, 3.0, 0.0)
    ev = pairwise_barrier(el, si, np.array([0.0, 0.0]), np.array([[0.0, 4.0], [5.0, 0.0]]))
    np.testing.assert_allclose(ev.h, [16 / 9 - 1, 0.25 - 1])


def test_high_order_value_by_hand():
    bic = KinematicBicycle()
    # ego at origin, 10 m/s along x; neighbour 20 m ahead at 5 m/s; disc R = 5
    ev = pairwise_barrier(
        DiscBarrier(5.0), bic, np.array([0, 0, 0, 10.0]), np.array([[20, 0, 5, 0.0]]), kappa=0.5
    )
    h0 = 400 - 25
    h0dot = 2 * (-20) * (10 - 5)
    assert ev.h0[0] == pytest.approx(h0)
    assert ev.h[0] == pytest.approx(h0dot + 0.5 * h0)


def test_high_order_needs_velocities():
    with pytest.raises(ConfigError, match="needs neighbour velocities"):
        pairwise_barrier(DiscBarrier(1.0), KinematicBicycle(), np.zeros(4), np.zeros((1, 2)))


def test_actual_motion_closed_form():
    A = np.array([[1.0, 0.0], [0.0, 0.0]])
    a = actual_motion(A, np.array([[2.0, 0.0], [1.0, 1.0]]), np.array([0.5, 0.5]))
    np.testing.assert_allclose(a, [[1.5, 0.0], [1.0, 1.0]])
    # the worst case is the minimiser of A·y over the ball: check against sampled ball points
    rng = np.random.default_rng(0)
    A = rng.normal(size=(1, 4))
    yh = rng.normal(size=(1, 4))
    a = actual_motion(A, yh, np.array([0.7]))
    pts = yh + 0.7 * (lambda z: z / np.linalg.norm(z, axis=1, keepdims=True))(
        rng.normal(size=(5000, 4))
    )
    assert (A @ a.T).item() <= (pts @ A.T).min() + 1e-12
    # restricted ball: only components 2,3 move
    mask = np.array([False, False, True, True])
    a2 = actual_motion(A, yh, np.array([0.7]), mask)
    np.testing.assert_allclose(a2[0, :2], yh[0, :2])
    assert np.linalg.norm(a2 - yh) == pytest.approx(0.7)


def test_worst_case_row_is_the_cbf_condition():
    si = SingleIntegrator()
    x = np.array([0.0, 0.0])
    y = np.array([[2.0, 0.0]])
    ev = pairwise_barrier(DiscBarrier(1.0), si, x, y)
    rows = worst_case_rows(
        ev, si.f(x), si.g(x), np.array([[-1.0, 0.0]]), np.array([0.1]), np.array([0.8])
    )
    # h = 3, dh/dxi = (-4, 0), dh/dyj = (4, 0); worst a_j = (-1.1, 0); A y = -4.4
    np.testing.assert_allclose(rows.A, [[-4.0, 0.0]])
    assert rows.b[0] == pytest.approx(-0.8 * 3 + 4.4)
    np.testing.assert_allclose(rows.a_j, [[-1.1, 0.0]])


def test_static_barriers():
    bic = KinematicBicycle()
    x = np.array([0.0, 1.0, 0.0, 10.0])
    hp = HalfPlaneBarrier((0.0, 1.0), 0.0, kappa=2.0).evaluate(bic, x)
    assert hp.h[0] == pytest.approx(2.0)
    sd = StoppingDistanceBarrier((1.0, 0.0), s_end=30.0, b_max=5.0, margin=2.0)
    ev = sd.evaluate(bic, x)
    assert ev.h[0] == pytest.approx(28 - 100 / 10)
    num = _fd(lambda xx: sd.evaluate(bic, xx).h, x)
    np.testing.assert_allclose(ev.dh_dxi, num, atol=1e-5)
    with pytest.raises(ConfigError, match="velocity state"):
        sd.evaluate(SingleIntegrator(), np.zeros(2))


@pytest.mark.parametrize(
    ("model", "x"),
    [
        (KinematicBicycle(), np.array([3.0, -1.0, 0.7, 12.0])),
        (SingleIntegrator(), np.array([2.0, 5.0])),
    ],
)
def test_static_barriers_with_shared_kinematics_equal_their_own(model, x):
    """One kinematics for several static barriers gives what each computes itself, bit for bit,
    on every evaluation of the same barrier object (its unit normal is cached)."""
    kin = kinematics(model, x)
    barriers = [HalfPlaneBarrier((0.3, -2.0), 1.5, kappa=0.7), HalfPlaneBarrier((1.0, 0.0), -4.0)]
    if model.relative_degree == 2:
        barriers.append(StoppingDistanceBarrier((0.6, 0.8), s_end=40.0, b_max=4.0, margin=1.0))
    for bar in barriers:
        for _ in range(2):
            own, shared = bar.evaluate(model, x), bar.evaluate(model, x, kin)
            assert np.array_equal(own.h, shared.h) and np.array_equal(own.dh_dxi, shared.dh_dxi)
    with pytest.raises(ConfigError, match="HalfPlaneBarrier.normal must be non-zero"):
        HalfPlaneBarrier((0.0, 0.0), 0.0).evaluate(model, x, kin)


def test_ellipse_compact_matrix_follows_reassigned_axes_and_heading():
    """The cached 2×2 matrix of a scalar-heading ellipse equals matrices() after every change."""
    e = EllipseBarrier(10.0, 3.0, 0.3)
    for change in (None, ("semi_long", 6.0), ("semi_lat", 2.0), ("heading", np.asarray(1.1))):
        if change is not None:
            setattr(e, *change)
        M, c = e.compact(3)
        np.testing.assert_allclose(M, e.matrices(1)[0][0], rtol=1e-15)
        assert c == 1.0
    e.heading[...] = 0.0  # in place, same array object
    np.testing.assert_allclose(e.compact(1)[0], e.matrices(1)[0][0], rtol=1e-15)


def test_one_heading_for_all_gives_the_per_neighbour_matrices_bit_for_bit():
    from trustcbf_highway.control.barriers import rotated_ellipse_matrices

    for phi in (0.0, 0.3, -2.9, 1e-9):
        M, c = rotated_ellipse_matrices(np.float64(phi), 6.0, 2.5, 4)
        M_each, c_each = rotated_ellipse_matrices(np.full(4, phi), 6.0, 2.5, 4)
        assert M.tolist() == M_each.tolist() and c.tolist() == c_each.tolist()
        M_list, _ = rotated_ellipse_matrices(np.array([phi]), 6.0, 2.5, 4)  # broadcast (1,)
        assert M_list.tolist() == M_each.tolist()
