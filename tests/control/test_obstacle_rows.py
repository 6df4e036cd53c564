"""Obstacle rows (``stopping_rows(obstacle=...)``, ``TacticalScene.obstacle_m``): a car's body
on the ego's path is stopped for whatever the order — the creeping fake-yielder of held-out
seed 9106 (issue 14)."""

import numpy as np
import pytest

from trustcbf_highway.control.controller import ControllerConfig, Neighbours
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.tactical import ConflictSet, TacticalConfig
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene
from trustcbf_highway.control.tactical_rows import stopping_rows
from trustcbf_highway.errors import ConfigError

CFG = TacticalConfig()


def test_an_obstacle_gets_a_stopping_row_even_where_the_ego_goes_first_or_is_committed():
    c = ConflictSet.build([0, 1], [8.0, 20.0], [18.0, 30.0], [3.0, 3.0], [13.0, 13.0])
    order = np.array([EGO_FIRST, EGO_FIRST])
    committed = np.array([True, False])
    alpha = np.array([2.0, 3.0, 4.0])
    none = stopping_rows(c, order, 6.0, alpha, CFG, committed)
    assert len(none[0]) == 0
    cars, a_coef, b, h = stopping_rows(c, order, 6.0, alpha, CFG, committed,
                                       obstacle=np.array([7.0, np.inf, 12.0]))  # fmt: skip
    assert cars.tolist() == [0, 2]
    expect = np.array([7.0, 12.0]) - 36.0 / (2 * CFG.stop_brake_mps2) - CFG.stop_margin_m
    assert h == pytest.approx(expect)
    assert b == pytest.approx(-alpha[[0, 2]] * expect + 6.0)
    assert a_coef == pytest.approx(np.full(2, -6.0 / CFG.stop_brake_mps2))


def test_the_nearer_of_a_conflict_entry_and_an_obstacle_is_the_stopping_point():
    c = ConflictSet.build([0], [10.0], [20.0], [3.0], [13.0])
    order = np.array([OTHER_FIRST])
    alpha = np.array([2.0])
    for obstacle, entry in ((6.0, 6.0), (15.0, 10.0), (np.inf, 10.0)):
        cars, _, _, h = stopping_rows(c, order, 0.0, alpha, CFG, obstacle=np.array([obstacle]))
        assert cars.tolist() == [0]
        assert h[0] == pytest.approx(entry - CFG.stop_margin_m)


def test_the_stop_line_does_not_move_an_obstacle():
    c = ConflictSet.empty()
    cars, _, _, h = stopping_rows(c, np.zeros(0, int), 0.0, np.ones(1), CFG, stop_line_m=2.0,
                                  obstacle=np.array([9.0]))  # fmt: skip
    assert h[0] == pytest.approx(9.0 - CFG.stop_margin_m)


def _step(obstacle):
    """The ego at 6 m/s passes first beside a trusted car that stands at its zone's edge."""
    dyn = KinematicBicycle(a_min=-6.0, a_max=4.0, omega_max=1.5)
    cfg = ControllerConfig(mode="fixed", alpha=2.0, trust_model="optimistic")
    ctrl = TacticalController(dyn, cfg, TacticalConfig())
    x = np.array([0.0, -7.0, np.pi / 2, 6.0])
    P = np.array([[-6.0, 0.0]])
    nb = Neighbours(ids=np.array([7]), y=np.c_[P, np.zeros((1, 2))], y_hat=np.zeros((1, 4)),
                    radius=np.full(1, 0.5), uncertain=np.array([False, False, True, True]),
                    extras={"heading": np.zeros(1)})  # fmt: skip
    c = ConflictSet.build([0], [4.0], [14.0], [3.0], [13.0], priority=[-1])
    scene = TacticalScene(c, np.zeros(1), obstacle_m=obstacle)
    lb, ub = np.array([-6.0, 0.0]), np.array([4.0, 0.0])
    return ctrl.decide(x, np.array([4.0, 0.0]), nb, scene, 1 / 15, lb=lb, ub=ub)


def test_the_ego_brakes_for_a_body_on_its_path_and_not_for_one_beside_it():
    free = _step(None)
    beside = _step(np.array([np.inf]))
    blocked = _step(np.array([5.5]))  # 5.5 m ahead: 3.6 m to stop at 5 m/s², margin 1.5 m
    assert free.order.reasons() == ["trusted-yield"]
    assert beside.u[0] == pytest.approx(free.u[0])
    assert np.isnan(free.h_stop[0]) and np.isnan(beside.h_stop[0])
    assert blocked.h_stop[0] == pytest.approx(5.5 - 3.6 - 1.5)
    # the row: -(v/b) a >= -α h + v  →  a <= -(6 - 2 · 0.4) · 5 / 6
    assert blocked.u[0] == pytest.approx(-(6.0 - 2.0 * 0.4) * 5.0 / 6.0, abs=1e-6)
    assert blocked.u[0] < free.u[0] - 0.5


def test_obstacle_m_of_the_wrong_length_is_refused():
    with pytest.raises(ConfigError, match="obstacle_m needs 1 entries"):
        _step(np.array([1.0, 2.0]))


def test_obstacle_settings_are_checked():
    with pytest.raises(ConfigError, match="obstacle_speed_mps"):
        TacticalConfig.from_dict({"obstacle_speed_mps": 0.0})
    with pytest.raises(ConfigError, match="obstacle_lookahead_m"):
        TacticalConfig.from_dict({"obstacle_lookahead_m": -1.0})


def test_degenerate_of_the_wrong_length_is_refused():
    dyn = KinematicBicycle(a_min=-6.0, a_max=4.0, omega_max=1.5)
    ctrl = TacticalController(dyn, ControllerConfig(mode="fixed", alpha=2.0,
                                                    trust_model="optimistic"), TacticalConfig())  # fmt: skip
    nb = Neighbours(ids=np.array([7]), y=np.zeros((1, 4)), y_hat=np.zeros((1, 4)),
                    radius=np.full(1, 0.5), uncertain=np.array([False, False, True, True]))  # fmt: skip
    scene = TacticalScene(ConflictSet.empty(), np.zeros(1), degenerate=np.zeros(2, bool))
    with pytest.raises(ConfigError, match="degenerate needs 1 entries"):
        ctrl.decide(np.array([0.0, -7.0, np.pi / 2, 6.0]), np.zeros(2), nb, scene, 1 / 15)
