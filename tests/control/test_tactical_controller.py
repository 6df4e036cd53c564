"""The tactical controller's step decides what the old code decided (the speed-up of issue 14).

Every test runs the package's :meth:`TacticalController.decide` and the old code kept in
``tactical_oracle.py`` (the old step, crossing order and road-trust update) side by side on the same inputs, each with its own state (hysteresis,
α, liveness guard), and checks the order, the reasons, the QP rows and the control: random
state sequences with every optional input, and the states of recorded env episodes
(intersection, merge, main road; every trust model).
"""

from __future__ import annotations

import copy

import gymnasium as gym
import numpy as np
import pytest
import tactical_oracle as oracle_mod
from hypothesis import given, settings
from hypothesis import strategies as st
from tactical_oracle import OracleCrossingOrder, OracleRoadTrust, as_oracle

import trustcbf_highway  # noqa: F401  (registers the envs)
import trustcbf_highway.control.tactical_controller as tc_mod
from trustcbf_highway.analysis.runner import parse_controller
from trustcbf_highway.control.barriers import StaticEval
from trustcbf_highway.control.controller import Neighbours
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.road_trust import RoadTrust
from trustcbf_highway.control.tactical import ConflictSet, CrossingOrder, TacticalConfig
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene

TOL = 1e-9
MIXES = {
    "mixed": {"cooperative": 1 / 3, "aggressive": 1 / 3, "indifferent": 1 / 3},
    "attack-heavy": {"cooperative": 0.2, "aggressive": 0.6, "indifferent": 0.2},
    "all-cooperative": {"cooperative": 1.0},
}
DT = 1.0 / 15.0


# -- comparison -------------------------------------------------------------------------------
def _same(a, b, name: str, tol: float = 0.0) -> None:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, f"{name}: shape {a.shape} vs {b.shape}"
    if a.dtype.kind in "fc" or b.dtype.kind in "fc":
        a, b = a.astype(float), b.astype(float)
        both_nan = np.isnan(a) & np.isnan(b)
        same_inf = np.isinf(a) & (a == b)
        with np.errstate(invalid="ignore"):  # inf - inf: judged by same_inf
            ok = both_nan | same_inf | (np.abs(a - b) <= tol)
        assert ok.all(), f"{name}: {a[~ok]} vs {b[~ok]}"
    else:
        assert (a == b).all(), f"{name}: {a} vs {b}"


def assert_same_decision(new, old, rows_new=None, rows_old=None) -> None:
    """Same order, reasons, rows and control (1e-9); the per-car diagnostics alike."""
    for name in ("order", "reason", "committed"):
        _same(getattr(new.order, name), getattr(old.order, name), f"order.{name}")
    for name in ("t_clear", "t_arrive"):
        _same(getattr(new.order, name), getattr(old.order, name), f"order.{name}", TOL)
    _same(new.car_order, old.car_order, "car_order")
    assert new.n_rows == old.n_rows and new.status == old.status
    assert new.stalled == old.stalled and new.stalls == old.stalls
    _same(new.u, old.u, "u", TOL)
    for name in ("h", "h0", "h_stop", "alpha", "alpha_next", "rho", "ids"):
        _same(getattr(new, name), getattr(old, name), name, TOL)
    assert abs(new.slack - old.slack) <= TOL
    if rows_new is not None:
        assert len(rows_new) == len(rows_old) == 1
        for (A1, b1), (A0, b0) in zip(rows_new, rows_old):
            _same(A1, A0, "A", TOL)
            _same(b1, b0, "b", TOL)


@pytest.fixture
def rows(monkeypatch):
    """Capture the QP rows each implementation sends to the solver."""
    got = {"new": [], "old": []}

    def spy(key, fn):
        def wrapped(problem, *a, **k):
            got[key].append((problem.A.copy(), problem.b.copy()))
            return fn(problem, *a, **k)

        return wrapped

    # the rows before the solver's own normalisation (solve_safe's first step)
    monkeypatch.setattr(tc_mod, "_unit_problem", spy("new", tc_mod._unit_problem))
    monkeypatch.setattr(oracle_mod, "solve_safe", spy("old", oracle_mod.solve_safe))
    return got


# -- random state sequences -------------------------------------------------------------------
def _random_step(m: int, rng: np.random.Generator, base=None):
    """One step of an ego approaching crossing traffic; with ``base`` a small drift of it (the
    order's hysteresis and the guard see a sequence)."""
    if base is None:
        v = rng.uniform(0.0, 9.0)
        x = np.array([2.0, rng.uniform(-40.0, -5.0), np.pi / 2, v])
        ang = rng.uniform(0, 2 * np.pi, m)
        r = rng.uniform(3.0, 60.0, m)
        pos = np.c_[x[0] + r * np.cos(ang), x[1] + r * np.sin(ang)]
        heading = rng.choice([0.0, np.pi / 2, np.pi, -np.pi / 2, 0.3], m)
        speed = rng.choice([0.0, 0.05, 0.3, 2.0, 6.0, 12.0, 16.0], m) * rng.uniform(0.8, 1.2, m)
        n_c = rng.integers(0, 3, m)
        car = np.repeat(np.arange(m), n_c)
        n = len(car)
        ego_in = rng.choice([-1.0, 0.5, 3.0, 10.0, 25.0], n) + rng.uniform(-1, 1, n)
        oth_in = rng.choice([-3.0, -0.5, 0.0, 2.0, 10.0, 40.0], n) + rng.uniform(-1, 1, n)
        cs = ConflictSet.build(car, ego_in, ego_in + rng.uniform(0, 16, n), oth_in,
                               oth_in + rng.uniform(0, 16, n), rng.integers(-1, 2, n),
                               np.arange(n) + 7)  # fmt: skip
        base = dict(x=x, pos=pos, heading=heading, speed=speed, cs=cs, n=n)
    else:
        base = dict(base)
        x = base["x"].copy()
        x[3] = max(x[3] + rng.normal(0, 0.7), 0.0)
        x[1] += x[3] * DT
        base["x"] = x
        base["speed"] = np.maximum(base["speed"] + rng.normal(0, 0.5, m), 0.0)
        base["speed"][rng.random(m) < 0.2] = 0.0
        cs = base["cs"]
        d_e, d_o = x[3] * DT, rng.uniform(0, 1.0, len(cs))
        cs = ConflictSet(cs.car, cs.ego_in - d_e, cs.ego_out - d_e, cs.other_in - d_o,
                         cs.other_out - d_o, cs.priority, cs.key)  # fmt: skip
        base["cs"] = cs
    m_ = len(base["speed"])
    vel = np.c_[base["speed"] * np.cos(base["heading"]), base["speed"] * np.sin(base["heading"])]
    acc = np.clip(rng.normal(0.0, 1.5, (m_, 2)), -6.0, 4.0)
    nb = Neighbours(
        ids=np.arange(m_) * 3 + 1, y=np.hstack([base["pos"], vel]), y_hat=np.hstack([vel, acc]),
        radius=0.1 * np.linalg.norm(acc, axis=1) + 0.5, uncertain=np.array([0, 0, 1, 1], bool),
        accel=acc if rng.random() < 0.8 else None,
        accel_nominal=acc + rng.normal(0.0, 0.5, (m_, 2)),
        extras={"heading": base["heading"], "h0": rng.uniform(-0.5, 40.0, m_)},
    )  # fmt: skip
    n = len(base["cs"])
    ql = np.where(rng.random(m_) < 0.4, rng.integers(-1, max(m_, 1), m_), -1)
    scene = TacticalScene(
        base["cs"], base["speed"], leader=int(rng.integers(-1, m_)) if m_ else -1,
        leader_gap_m=float(rng.choice([rng.uniform(1, 30), np.inf])),
        degenerate=rng.random(m_) < 0.1 if rng.random() < 0.5 else None,
        rho=rng.uniform(-1.2, 1.2, m_),
        queue_leader=ql if rng.random() < 0.7 else None, queue_gap=rng.uniform(2.0, 20.0, m_),
        stop_line_m=float(rng.choice([np.inf, rng.uniform(-2, 20)])),
        speed_limit=np.where(rng.random(m_) < 0.2, np.nan, rng.choice([8.0, 12.0], m_))
        if rng.random() < 0.7 else None,
        forced=rng.choice([0, 0, 0, 1, -1], n) if rng.random() < 0.3 else None,
    )  # fmt: skip
    u_ref = np.array([rng.uniform(-2.0, 3.0), rng.uniform(-0.2, 0.2)])
    v = base["x"][3]
    lb = np.array([max(-6.0, -v / DT), -1.0])
    ub = np.array([3.0, 1.0])
    static = None
    if rng.random() < 0.3:
        static = [StaticEval(np.array([rng.uniform(-1, 5)]), np.array([[0.0, 1.0, 0.0, 0.1]]))]
    return base, (base["x"], u_ref, nb, scene, DT), dict(static=static, lb=lb, ub=ub)


@pytest.mark.parametrize("trust_model", ["road", "optimistic", "pessimistic", "oracle"])
@pytest.mark.parametrize("mode", ["trust", "fixed"])
def test_random_sequences_decide_as_the_old_code(trust_model, mode, rows):
    rng = np.random.default_rng(hash((trust_model, mode)) % 2**32)
    dyn = KinematicBicycle(a_min=-6.0, a_max=3.0, omega_max=1.5)
    cfg = {"mode": mode, "alpha": 2.0, "trust_model": trust_model,
           "rates": {"alpha_min": 1.0, "alpha_max": 4.0, "k_alpha": 1.0}}  # fmt: skip
    for episode in range(12):
        tac = {"stall_time_s": 0.2, "stall_release_any_s": 0.4,
               "release_distrusted": bool(episode % 3 == 0),
               "yield_needs_braking": bool(episode % 2),
               # the backstop's κ per car (conservative against cars in reach) in half of them
               "backstop_kappa": 4.0, "backstop_kappa_reach": 2.0 if episode % 4 < 2 else None}  # fmt: skip
        new = TacticalController(dyn, cfg, tac)
        old = as_oracle(copy.deepcopy(new))
        m = int(rng.choice([0, 1, 2, 5, 10, 20]))
        base = None
        for _ in range(20):
            base, args, kwargs = _random_step(m, rng, base)
            rows["new"].clear(), rows["old"].clear()
            d_new = new.decide(*args, **kwargs)
            d_old = old.decide(*args, **kwargs)
            assert_same_decision(d_new, d_old, rows["new"], rows["old"])
        assert new.order._last == old.order._last
        assert new.guard._released == old.guard._released
        assert new._alpha == old._alpha
        assert new.estimator._evidence == old.estimator._evidence
        assert new.estimator._rho == old.estimator._rho


def test_the_oracle_is_the_old_code():
    """The test's premise: the oracle is a different implementation, not the package's."""
    assert OracleCrossingOrder.decide is not CrossingOrder.decide
    assert OracleRoadTrust.evaluate is not RoadTrust.evaluate
    assert type(as_oracle(TacticalController(KinematicBicycle())).estimator) is OracleRoadTrust
    assert as_oracle(TacticalController(KinematicBicycle())).decide.__func__ is not (
        TacticalController.decide
    )


# -- recorded env episodes --------------------------------------------------------------------
def _twin(monkeypatch, checked: list) -> None:
    """Every TacticalController.decide also runs the old code on a copy of the controller taken
    just before the step, and compares."""
    real = TacticalController.decide

    def decide(self, *args, **kwargs):
        if type(self).__name__.startswith("Oracle"):
            return real(self, *args, **kwargs)
        twin = as_oracle(copy.deepcopy(self))
        d_new = real(self, *args, **kwargs)
        d_old = type(twin).decide(twin, *args, **kwargs)
        assert_same_decision(d_new, d_old)
        checked.append(len(args[2]))
        return d_new

    monkeypatch.setattr(TacticalController, "decide", decide)


@pytest.mark.parametrize(
    ("env_id", "controller", "mix"),
    [
        ("trustcbf/intersection-v0", "tactical", "mixed"),
        ("trustcbf/intersection-v0", "tactical-oracle", "attack-heavy"),
        ("trustcbf/intersection-v0", "tactical-fixed:2", "all-cooperative"),
        ("trustcbf/merge-v0", "tactical", "mixed"),
        ("trustcbf/merge-v0", "tactical-pessimistic", "attack-heavy"),
        ("trustcbf/merge-main-v0", "tactical", "mixed"),
        ("trustcbf/merge-main-v0", "tactical-optimistic", "mixed"),
    ],
)
def test_recorded_episodes_decide_as_the_old_code(env_id, controller, mix, monkeypatch):
    checked: list[int] = []
    _twin(monkeypatch, checked)
    cfg = {**parse_controller(controller).env_config(), "duration": 5.0}
    cfg["traffic_mix"] = MIXES[mix]
    env = gym.make(env_id, config=cfg)
    for seed in (0, 3):
        env.reset(seed=seed)
        done = False
        while not done:
            _, _, term, trunc, _ = env.step(None)
            done = term or trunc
    env.close()
    assert len(checked) > 50 and max(checked) > 0


# -- the order alone, on edge values (hypothesis) ---------------------------------------------
_EDGE = st.sampled_from([0.0, -0.0, 1e-300, 0.3, 0.5, 1.0, 2.0, 9.0, 15.0, 40.0, -1.0, -2.5])


@settings(max_examples=150)
@given(
    n_cars=st.integers(1, 4),
    data=st.data(),
    other_accel_cfg=st.sampled_from([0.0, 4.0]),
    yield_evidence=st.sampled_from([0.0, 0.2]),
)
def test_the_order_decides_as_the_old_code_on_edge_values(
    n_cars, data, other_accel_cfg, yield_evidence
):
    cfg = TacticalConfig(other_accel_mps2=other_accel_cfg, yield_evidence_mps2=yield_evidence)
    n = data.draw(st.integers(1, 6))
    car = data.draw(st.lists(st.integers(0, n_cars - 1), min_size=n, max_size=n))
    ego_in = np.array(data.draw(st.lists(_EDGE, min_size=n, max_size=n)))
    oth_in = np.array(data.draw(st.lists(_EDGE, min_size=n, max_size=n)))
    lengths = np.array(data.draw(st.lists(st.sampled_from([0.0, 1.0, 8.0]), min_size=n,
                                          max_size=n)))  # fmt: skip
    cs = ConflictSet.build(car, ego_in, ego_in + lengths, oth_in, oth_in + lengths[::-1],
                           data.draw(st.lists(st.integers(-1, 1), min_size=n, max_size=n)),
                           np.arange(n))  # fmt: skip
    special = st.sampled_from([0.0, -0.0, 0.3, 0.5, 8.0, 16.0, np.nan, np.inf, -np.inf, -1.0])
    speed = np.array(data.draw(st.lists(special, min_size=n_cars, max_size=n_cars)))
    speed = np.where(np.isfinite(speed), speed, 3.0)  # speeds are finite (ConflictSet alike)
    rho = np.array(data.draw(st.lists(st.sampled_from([-1.0, -0.3, 0.0, 0.3, 1.0, np.nan]),
                                      min_size=n_cars, max_size=n_cars)))  # fmt: skip
    limit = np.array(data.draw(st.lists(special, min_size=n_cars, max_size=n_cars)))
    accel = np.array(data.draw(st.lists(special, min_size=n_cars, max_size=n_cars)))
    ego_v = data.draw(st.sampled_from([0.0, 0.4, 3.0, 9.0, 12.0]))
    new, old = CrossingOrder(cfg), OracleCrossingOrder(cfg)
    for step in range(3):  # hysteresis
        kwargs = dict(speed_limit=limit if step != 1 else None, other_accel=accel,
                      released=np.array([k % 2 == 0 for k in range(n_cars)]),
                      queue_leader=np.array([k - 1 for k in range(n_cars)]),
                      queue_gap=np.full(n_cars, 6.0))  # fmt: skip
        with np.errstate(all="ignore"):
            r_new = new.decide(cs, ego_v, speed, rho, **kwargs)
            r_old = old.decide(cs, ego_v, speed, rho, **kwargs)
        for name in ("order", "reason", "committed", "t_clear", "t_arrive"):
            _same(getattr(r_new, name), getattr(r_old, name), name)
        assert new._last == old._last
