"""The footprint backstop's κ per car (``tactical_rows.backstop_kappas``): conservative against
cars still in reach of a conflict before the ego clears it (the fake-yield exploit, issue 14)."""

import numpy as np
import pytest

from trustcbf_highway.control.controller import ControllerConfig, Neighbours
from trustcbf_highway.control.crossing_order import CrossingOrder, OrderResult
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.tactical import ConflictSet, TacticalConfig
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST, REASONS
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene
from trustcbf_highway.control.tactical_rows import backstop_kappas
from trustcbf_highway.errors import ConfigError

CFG = TacticalConfig(backstop_kappa=4.0, backstop_kappa_reach=2.0)


def test_a_car_standing_at_its_zone_edge_is_in_reach_a_far_one_and_a_passed_one_not():
    # ego 2 m before a 10 m conflict at 3 m/s; car 0 stands 3 m before it (the fake-yielder's
    # spot), car 1 stands 60 m away, car 2 has no conflict left (behind the ego, or past)
    c = ConflictSet.build([0, 1], [2.0, 2.0], [12.0, 12.0], [3.0, 60.0], [13.0, 70.0],
                          priority=[-1, -1])  # fmt: skip
    res = CrossingOrder(CFG).decide(c, 3.0, np.zeros(2), np.ones(2))
    assert res.t_arrive[0] < res.t_clear[0] < res.t_arrive[1]
    assert res.order.tolist() == [EGO_FIRST, EGO_FIRST]  # trusted, standing: both yield
    kappa = backstop_kappas(c, res, 3, CFG)
    assert kappa.tolist() == [2.0, 4.0, 4.0]
    # a car without a usable path is taken as in reach
    deg = backstop_kappas(c, res, 3, CFG, np.array([False, False, True]))
    assert deg.tolist() == [2.0, 4.0, 2.0]


def _result(order, reason, t_arrive, committed=False):
    n = len(order)
    return OrderResult(np.array(order), np.array([REASONS.index(r) for r in reason]),
                       np.full(n, committed), np.full(n, 2.0), np.array(t_arrive, float))  # fmt: skip


def test_the_reach_test_is_the_orders_gap_test_with_its_margin():
    c = ConflictSet.build([0], [0.0], [10.0], [5.0], [15.0])
    margin = CFG.time_margin_s  # t_clear 2 s
    at = backstop_kappas(c, _result([EGO_FIRST], ["trusted-yield"], [2.0 + margin]), 1, CFG)
    inside = backstop_kappas(c, _result([EGO_FIRST], ["trusted-yield"], [1.9 + margin]), 1, CFG)
    assert at.tolist() == [4.0] and inside.tolist() == [2.0]


def test_only_where_the_backstop_is_the_guard_and_the_car_is_not_held_behind():
    c = ConflictSet.build([0], [3.0], [10.0], [1.0], [11.0])
    # the ego waits behind its stopping row: the row guards, not the backstop
    wait = backstop_kappas(c, _result([OTHER_FIRST], ["wait"], [0.5]), 1, CFG)
    # ... unless it is committed (no stopping row any more)
    late = backstop_kappas(c, _result([OTHER_FIRST], ["other-inside"], [0.0], True), 1, CFG)
    # a car queued behind a car the ego passes first, or held behind the ego (peer rule)
    queued = backstop_kappas(c, _result([EGO_FIRST], ["queued"], [0.5]), 1, CFG)
    peer = backstop_kappas(c, _result([EGO_FIRST], ["peer"], [0.5]), 1, CFG)
    prio = backstop_kappas(c, _result([EGO_FIRST], ["priority"], [0.5]), 1, CFG)
    assert [wait[0], late[0], queued[0], peer[0], prio[0]] == [4.0, 2.0, 4.0, 4.0, 2.0]


def test_without_a_reach_kappa_every_car_gets_backstop_kappa():
    c = ConflictSet.build([0], [0.0], [10.0], [1.0], [11.0])
    cfg = TacticalConfig(backstop_kappa=4.0)
    res = _result([EGO_FIRST], ["trusted-yield"], [0.1])
    assert backstop_kappas(c, res, 2, cfg).tolist() == [4.0, 4.0]
    empty = _result([], [], [])
    assert backstop_kappas(ConflictSet.empty(), empty, 0, CFG).shape == (0,)


def test_the_reach_kappa_must_not_exceed_backstop_kappa():
    with pytest.raises(ConfigError, match="backstop_kappa_reach .*must be <= backstop_kappa"):
        TacticalConfig(backstop_kappa=2.0, backstop_kappa_reach=4.0)
    with pytest.raises(ConfigError, match="backstop_kappa_reach"):
        TacticalConfig.from_dict({"backstop_kappa_reach": 0.0})


def _step(tac: dict, car_in: float):
    """One decision: the ego (south of a crossing, heading north at 6 m/s, 4 m before its
    conflict) passes first beside a trusted car standing ``car_in`` m before the same conflict,
    just west of the ego's path (the fake-yield attack's waiting spot, 3 m: in reach)."""
    dyn = KinematicBicycle(a_min=-6.0, a_max=4.0, omega_max=1.5)
    cfg = ControllerConfig(mode="fixed", alpha=2.0, trust_model="optimistic")
    ctrl = TacticalController(dyn, cfg, TacticalConfig(**tac))
    x = np.array([0.0, -7.0, np.pi / 2, 6.0])
    P = np.array([[-3.0 - car_in, 0.0]])
    nb = Neighbours(ids=np.array([7]), y=np.c_[P, np.zeros((1, 2))], y_hat=np.zeros((1, 4)),
                    radius=np.full(1, 0.5), uncertain=np.array([False, False, True, True]),
                    extras={"heading": np.zeros(1)})  # fmt: skip
    c = ConflictSet.build([0], [4.0], [14.0], [car_in], [car_in + 10.0], priority=[-1])
    lb, ub = np.array([-6.0, 0.0]), np.array([4.0, 0.0])
    return ctrl.decide(x, np.array([4.0, 0.0]), nb, TacticalScene(c, np.zeros(1)), 1 / 15,
                       lb=lb, ub=ub)  # fmt: skip


@pytest.mark.parametrize("car_in", [1.5, 3.0])
def test_the_ego_passing_a_car_in_reach_uses_the_conservative_kappa(car_in):
    """Fails without the rule: the step would be the κ = 4 one."""
    new = _step({"backstop_kappa": 4.0, "backstop_kappa_reach": 2.0}, car_in)
    k2 = _step({"backstop_kappa": 2.0}, car_in)
    k4 = _step({"backstop_kappa": 4.0}, car_in)
    assert new.order.reasons() == ["trusted-yield"]
    assert new.u[0] == pytest.approx(k2.u[0]) and new.h[0] == pytest.approx(k2.h[0])
    assert new.u[0] < k4.u[0] - 0.1  # the backstop binds earlier: the ego brakes (or speeds less)


def test_the_ego_passing_a_car_out_of_reach_keeps_backstop_kappa():
    new = _step({"backstop_kappa": 4.0, "backstop_kappa_reach": 2.0}, 40.0)
    k4 = _step({"backstop_kappa": 4.0}, 40.0)
    assert new.u[0] == pytest.approx(k4.u[0]) and new.h[0] == pytest.approx(k4.h[0])
