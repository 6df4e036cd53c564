"""Tactical layer on hand-built geometry: crossing paths, a left turn against oncoming traffic,
a merge point (no highway-env)."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.controller import ControllerConfig, Neighbours
from trustcbf_highway.control.dynamics import KinematicBicycle
from trustcbf_highway.control.tactical import (
    EGO_FIRST,
    NO_CONFLICT,
    OTHER_FIRST,
    ConflictSet,
    CrossingOrder,
    LivenessGuard,
    TacticalConfig,
    car_orders,
    peer_order,
    rear_end_row,
    stopping_rows,
    travel_time,
)
from trustcbf_highway.control.tactical_controller import TacticalController, TacticalScene
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.paths import conflict_intervals

WIDEN = 3.5


def _line(p0, p1, step=0.5):
    p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
    length = np.linalg.norm(p1 - p0)
    s = np.linspace(0, length, int(length / step) + 1)
    return s, p0 + s[:, None] / length * (p1 - p0)


def _arc(center, radius, phi0, phi1, step=0.5):
    length = abs(phi1 - phi0) * radius
    s = np.linspace(0, length, int(length / step) + 1)
    phi = phi0 + (phi1 - phi0) * s / length
    return s, np.c_[center[0] + radius * np.cos(phi), center[1] + radius * np.sin(phi)]


def _crossing_conflict(ego_pos, other_pos):
    """Ego drives north on x = 0 from y = ego_pos; the other east on y = 0 from x = other_pos."""
    s_e, p_e = _line((0, ego_pos), (0, 60))
    s_o, p_o = _line((other_pos, 0), (60, 0))
    ((a_in, a_out, b_in, b_out),) = conflict_intervals(s_e, p_e, s_o, p_o, 3.2)
    return ConflictSet.build([0], [a_in - WIDEN], [a_out + WIDEN], [b_in - WIDEN], [b_out + WIDEN])


# -- geometry ---------------------------------------------------------------------------------
def test_crossing_straight_paths_meet_around_the_crossing_point():
    s_e, p_e = _line((0, -30), (0, 30))
    s_o, p_o = _line((-20, 0), (40, 0))
    out = conflict_intervals(s_e, p_e, s_o, p_o, 3.2)
    assert out.shape == (1, 4)
    a_in, a_out, b_in, b_out = out[0]
    assert a_in == pytest.approx(30 - 3.2, abs=0.5) and a_out == pytest.approx(30 + 3.2, abs=0.5)
    assert b_in == pytest.approx(20 - 3.2, abs=0.5) and b_out == pytest.approx(20 + 3.2, abs=0.5)


def test_parallel_lanes_4m_apart_never_conflict():
    s_e, p_e = _line((0, 0), (100, 0))
    s_o, p_o = _line((100, 4), (0, 4))  # oncoming lane
    assert conflict_intervals(s_e, p_e, s_o, p_o, 3.2).shape == (0, 4)


def test_left_turn_crosses_the_oncoming_lane():
    # ego from the south turns left (west) on a quarter circle; oncoming car goes south on x = -2
    s_e, p_e = _arc((-11.0, 11.0 - 11.0), 13.0, 0.0, np.pi / 2)
    s_o, p_o = _line((-2, 40), (-2, -40))
    out = conflict_intervals(s_e, p_e, s_o, p_o, 3.2)
    assert out.shape == (1, 4)
    crossing = np.array([-2.0, np.sqrt(13.0**2 - 9.0**2)])
    a_mid, b_mid = out[0, :2].mean(), out[0, 2:].mean()
    k = np.argmin(abs(s_e - a_mid))
    assert np.linalg.norm(p_e[k] - crossing) < 1.5  # oblique crossing: interval not symmetric
    assert b_mid == pytest.approx(40 - crossing[1], abs=1.5)


def test_merge_point_interval_ends_where_the_paths_join():
    # ramp joins the main lane at x = 50 at a shallow angle
    s_m, p_m = _line((0, 0), (100, 0))
    s_r, p_r = _line((0, -10), (50, 0))
    out = conflict_intervals(s_r, p_r, s_m, p_m, 3.2)
    assert out.shape == (1, 4)
    assert out[0, 1] == pytest.approx(s_r[-1])  # up to the end of the ramp
    assert 50.0 <= out[0, 3] <= 50.0 + 3.2 + 0.5  # until the ramp's end is 3.2 m behind


def test_bad_geometry_is_rejected():
    with pytest.raises(ConfigError, match="distance_m"):
        conflict_intervals(np.zeros(1), np.zeros((1, 2)), np.zeros(1), np.zeros((1, 2)), 0.0)
    with pytest.raises(ConfigError, match="ego_in needs 1"):
        ConflictSet.build([0], [1.0, 2.0], [3.0], [1.0], [2.0])
    with pytest.raises(ConfigError, match="in <= out"):
        ConflictSet.build([0], [5.0], [3.0], [1.0], [2.0])


# -- timing -----------------------------------------------------------------------------------
def test_travel_time_accelerating_then_capped():
    # 0 -> 10 m/s at 2 m/s² takes 5 s and 25 m; 15 m more at 10 m/s: 1.5 s
    assert travel_time(np.array([40.0]), np.array([0.0]), 2.0, 10.0)[0] == pytest.approx(6.5)
    assert travel_time(np.array([4.0]), np.array([0.0]), 2.0, 10.0)[0] == pytest.approx(2.0)
    assert travel_time(np.array([-1.0]), np.array([3.0]), 2.0, 10.0)[0] == 0.0
    assert travel_time(np.array([5.0]), np.array([0.0]), 0.0, 10.0)[0] == np.inf


@given(st.floats(0, 80), st.floats(0, 15), st.floats(0.5, 5), st.floats(5, 20))
def test_travel_time_is_monotone_in_distance(d, v0, a, vmax):
    t1, t2 = travel_time(np.array([d, d + 1.0]), np.array([v0, v0]), a, vmax)
    assert t2 >= t1 >= 0


# -- order ------------------------------------------------------------------------------------
def test_crossing_far_car_lets_the_ego_go_first_near_car_not():
    order = CrossingOrder()
    far = _crossing_conflict(-20, -80)  # ego 20 m before, other 80 m before
    res = order.decide(far, 8.0, np.array([8.0]), np.array([0.0]))
    assert res.order[0] == EGO_FIRST and res.reasons() == ["physics"]
    order.reset()
    near = _crossing_conflict(-30, -12)
    res = order.decide(near, 8.0, np.array([8.0]), np.array([0.0]))
    assert res.order[0] == OTHER_FIRST


def test_trust_decides_against_a_slow_car_that_could_still_accelerate():
    c = _crossing_conflict(-25, -15)  # other 15 m before the crossing, rolling at 2 m/s
    v_other = np.array([2.0])
    got = {}
    for name, rho in (("trusted", 0.9), ("neutral", 0.0), ("distrusted", -0.9)):
        got[name] = CrossingOrder().decide(c, 6.0, v_other, np.array([rho])).order[0]
    assert got["trusted"] == EGO_FIRST
    assert got["neutral"] == OTHER_FIRST  # equal priority, the other car is nearer
    assert got["distrusted"] == OTHER_FIRST


def test_priority_lets_the_ego_pass_a_neutral_car_but_not_a_distrusted_one():
    c = ConflictSet.build([0], [20.0], [32.0], [18.0], [30.0], priority=[1])
    assert CrossingOrder().decide(c, 6.0, np.array([6.0]), np.array([0.0])).order[0] == EGO_FIRST
    assert CrossingOrder().decide(c, 6.0, np.array([6.0]), np.array([-0.9])).order[0] == OTHER_FIRST
    # the other car can no longer stop before its entry: priority does not help
    fast = ConflictSet.build([0], [20.0], [32.0], [8.0], [20.0], priority=[1])
    assert (
        CrossingOrder().decide(fast, 6.0, np.array([10.0]), np.array([0.0])).order[0] == OTHER_FIRST
    )


def test_left_turn_against_oncoming_waits_and_a_car_inside_goes_first():
    # ego turns left across the oncoming lane; an oncoming car is inside the conflict
    c = ConflictSet.build([0], [6.0], [16.0], [-2.0], [7.0], priority=[-1])
    res = CrossingOrder().decide(c, 3.0, np.array([8.0]), np.array([0.9]))
    assert res.order[0] == OTHER_FIRST and res.reasons() == ["other-inside"]


def test_hysteresis_keeps_ego_first_against_a_small_change():
    order = CrossingOrder(TacticalConfig(hysteresis_s=0.5, time_margin_s=1.0))
    c0 = ConflictSet.build([0], [20.0], [30.0], [80.0], [90.0], priority=[-1], key=[7])
    r0 = order.decide(c0, 8.0, np.array([8.0]), np.array([0.0]))
    slack = r0.t_arrive[0] - r0.t_clear[0]
    assert r0.order[0] == EGO_FIRST and slack > 1.5
    # the other car comes 0.3 s nearer than needed to switch from scratch
    fresh = CrossingOrder(TacticalConfig(hysteresis_s=0.5, time_margin_s=1.0))
    d = 80.0
    while True:
        c = ConflictSet.build([0], [20.0], [30.0], [d], [d + 10], priority=[-1], key=[7])
        r = fresh.decide(c, 8.0, np.array([8.0]), np.array([0.0]))
        fresh.reset()
        if r.t_arrive[0] - r.t_clear[0] < 1.3:
            break
        d -= 0.2
    assert fresh.decide(c, 8.0, np.array([8.0]), np.array([0.0])).order[0] == OTHER_FIRST
    assert order.decide(c, 8.0, np.array([8.0]), np.array([0.0])).order[0] == EGO_FIRST


def test_committed_ego_keeps_going_first():
    order = CrossingOrder()
    c = ConflictSet.build([0], [30.0], [40.0], [80.0], [90.0], key=[1])
    assert order.decide(c, 10.0, np.array([8.0]), np.array([0.0])).order[0] == EGO_FIRST
    # a car appears fast and near; the ego (10 m/s, 5 m before the entry) cannot stop any more
    c2 = ConflictSet.build([0], [5.0], [15.0], [10.0], [20.0], key=[1])
    res = order.decide(c2, 10.0, np.array([12.0]), np.array([-1.0]))
    assert res.committed[0] and res.order[0] == EGO_FIRST


def test_a_law_abiding_car_is_capped_at_its_speed_limit_a_speeding_one_not():
    # other 60 m before the crossing at 9 m/s, lane limit 10 m/s; ego 25 m before at 8 m/s
    c = ConflictSet.build([0], [25.0], [37.0], [60.0], [72.0], priority=[-1])
    limit = np.array([10.0])
    capped = CrossingOrder().decide(c, 8.0, np.array([9.0]), np.array([0.0]), speed_limit=limit)
    free = CrossingOrder().decide(c, 8.0, np.array([9.0]), np.array([0.0]))
    assert capped.t_arrive[0] == pytest.approx(travel_time(np.array([60.0]), np.array([9.0]),
                                                           4.0, 10.0)[0])  # fmt: skip
    assert capped.t_arrive[0] > free.t_arrive[0]
    assert capped.order[0] == EGO_FIRST and free.order[0] == OTHER_FIRST
    # faster than its limit (plus the tolerance), or distrusted: the 15 m/s worst case again
    speeding = CrossingOrder().decide(c, 8.0, np.array([12.0]), np.array([0.0]), speed_limit=limit)
    assert speeding.t_arrive[0] == pytest.approx(
        travel_time(np.array([60.0]), np.array([12.0]), 4.0, 15.0)[0])
    bad = CrossingOrder().decide(c, 8.0, np.array([9.0]), np.array([-0.9]), speed_limit=limit)
    assert bad.t_arrive[0] == pytest.approx(free.t_arrive[0])


def test_a_forced_order_wins_over_every_rule():
    c = ConflictSet.build([0, 1], [5.0, 30.0], [15.0, 40.0], [-2.0, 90.0], [8.0, 100.0])
    res = CrossingOrder().decide(c, 3.0, np.array([8.0, 8.0]), np.array([0.0, 0.0]),
                                 forced=np.array([EGO_FIRST, OTHER_FIRST]))  # fmt: skip
    assert res.order.tolist() == [EGO_FIRST, OTHER_FIRST]
    assert res.reasons() == ["peer", "peer"]


# -- the peer rule between egos ----------------------------------------------------------------
_CFG = TacticalConfig()


def test_peer_rule_first_to_arrive_then_priority_then_id():
    assert peer_order(10.0, 30.0, 8.0, 8.0, 0, 1, 2, _CFG) == EGO_FIRST
    assert peer_order(30.0, 10.0, 8.0, 8.0, 1, 1, 2, _CFG) == OTHER_FIRST
    # a tie (same arrival time): priority, then the lower id
    assert peer_order(20.0, 20.0, 8.0, 8.0, -1, 1, 2, _CFG) == OTHER_FIRST
    assert peer_order(20.0, 20.0, 8.0, 8.0, 0, 1, 2, _CFG) == EGO_FIRST
    assert peer_order(20.0, 20.0, 8.0, 8.0, 0, 3, 2, _CFG) == OTHER_FIRST
    # an ego that can no longer stop goes first even if it arrives later
    assert peer_order(3.0, 1.0, 9.0, 0.0, -1, 5, 2, _CFG) == EGO_FIRST


def test_peer_rule_hysteresis_keeps_a_decision_within_the_tie():
    # 0.8 s later than the other: from scratch the other goes first; kept if it went first
    assert peer_order(20.0, 13.6, 8.0, 8.0, 0, 1, 2, _CFG) == OTHER_FIRST
    assert peer_order(20.0, 13.6, 8.0, 8.0, 0, 1, 2, _CFG, previous=EGO_FIRST) == EGO_FIRST
    assert peer_order(20.0, 5.0, 8.0, 8.0, 0, 1, 2, _CFG, previous=EGO_FIRST) == OTHER_FIRST


def test_peer_rule_an_ego_held_by_traffic_lets_the_other_go():
    assert peer_order(5.0, 30.0, 0.0, 8.0, 1, 1, 2, _CFG) == EGO_FIRST
    assert peer_order(5.0, 30.0, 0.0, 8.0, 1, 1, 2, _CFG, held_ego=True) == OTHER_FIRST
    assert peer_order(5.0, 30.0, 0.0, 8.0, 1, 1, 2, _CFG, previous=EGO_FIRST,
                      held_ego=True) == OTHER_FIRST  # fmt: skip
    # but not against an ego that can no longer stop
    assert peer_order(0.5, 30.0, 1.0, 8.0, 1, 1, 2, _CFG, held_ego=True) == EGO_FIRST


@given(st.floats(-5, 60), st.floats(-5, 60), st.floats(0, 12), st.floats(0, 12),
       st.sampled_from([-1, 0, 1]), st.sampled_from([0, EGO_FIRST, OTHER_FIRST]),
       st.booleans(), st.booleans())
def test_peer_rule_is_antisymmetric_so_two_egos_never_wait_for_each_other(
    d1, d2, v1, v2, prio, prev, held1, held2
):
    a = peer_order(d1, d2, v1, v2, prio, 1, 2, _CFG, previous=prev, held_ego=held1,
                   held_other=held2)  # fmt: skip
    b = peer_order(d2, d1, v2, v1, -prio, 2, 1, _CFG, previous=-prev, held_ego=held2,
                   held_other=held1)  # fmt: skip
    assert {a, b} == {EGO_FIRST, OTHER_FIRST}


def test_merge_point_order_against_lead_and_lag():
    # ramp ego meets the main lane 40 m ahead; lead car 10 m before the point, lag 60 m before
    c = ConflictSet.build([0, 1], [40.0, 40.0], [48.0, 48.0], [10.0, 60.0], [18.0, 68.0])
    res = CrossingOrder().decide(c, 15.0, np.array([15.0, 15.0]), np.array([0.0, 0.9]))
    assert res.order.tolist() == [OTHER_FIRST, EGO_FIRST]
    assert car_orders(c, res.order, 3).tolist() == [OTHER_FIRST, EGO_FIRST, NO_CONFLICT]


# -- rows ---------------------------------------------------------------------------------------
def test_stopping_row_is_the_nearest_entry_per_car_and_exact():
    cfg = TacticalConfig()
    c = ConflictSet.build([0, 0, 1], [20.0, 35.0, 50.0], [30.0, 45.0, 60.0], [5, 5, 5],
                          [15, 15, 15])  # fmt: skip
    order = np.array([OTHER_FIRST, OTHER_FIRST, EGO_FIRST])
    cars, a_coef, b, h = stopping_rows(c, order, 8.0, np.array([2.0, 2.0]), cfg)
    assert cars.tolist() == [0]
    assert h[0] == pytest.approx(20.0 - 64.0 / 10.0 - 1.5)
    # ḣ = -v - (v/b) a ≥ -α h  <=>  a_coef a ≥ b
    assert a_coef[0] == pytest.approx(-8.0 / 5.0) and b[0] == pytest.approx(-2.0 * h[0] + 8.0)


def test_rear_end_row():
    cfg = TacticalConfig(headway_s=1.0, standstill_gap_m=2.0)
    a_coef, b, h = rear_end_row(15.0, 8.0, 6.0, 1.0, cfg)
    assert h == pytest.approx(15.0 - 8.0 - 2.0)
    assert a_coef == -1.0 and b == pytest.approx(-h - 6.0 + 8.0)


# -- liveness guard -----------------------------------------------------------------------------
def test_guard_breaks_a_mutual_wait_with_a_lower_priority_standing_car():
    cfg = TacticalConfig()
    order, guard = CrossingOrder(cfg), LivenessGuard(cfg)
    c = ConflictSet.build([0], [3.0], [15.0], [4.0], [16.0], priority=[1])
    ids, speeds, rho = np.array([11]), np.array([0.0]), np.array([-0.5])  # neither trusted
    for _ in range(40):  # 4 s at 10 Hz, the ego stands
        res = order.decide(c, 0.0, speeds, rho, guard.released_mask(ids))
        guard.update(0.1, 0.0, ids, c, res, speeds, rho)
    assert guard.stalls == 1
    res = order.decide(c, 0.0, speeds, np.array([0.0]), guard.released_mask(ids))
    assert res.order[0] == EGO_FIRST


def test_guard_does_not_fire_while_a_moving_car_arrives_first():
    cfg = TacticalConfig()
    order, guard = CrossingOrder(cfg), LivenessGuard(cfg)
    c = ConflictSet.build([0], [3.0], [15.0], [10.0], [22.0], priority=[1])
    ids, speeds, rho = np.array([11]), np.array([8.0]), np.array([-0.9])
    for _ in range(40):
        res = order.decide(c, 0.0, speeds, rho, guard.released_mask(ids))
        guard.update(0.1, 0.0, ids, c, res, speeds, rho)
    assert guard.stalls == 0 and not guard.released_mask(ids)[0]


def test_config_rejects_unknown_and_inconsistent_keys():
    with pytest.raises(ConfigError, match="unknown key 'trust_treshold'.*trust_threshold"):
        TacticalConfig.from_dict({"trust_treshold": 0.2})
    with pytest.raises(ConfigError, match="distrust_threshold"):
        TacticalConfig(trust_threshold=0.0, distrust_threshold=0.1)


# -- the controller -----------------------------------------------------------------------------
def _controller(trust_model="road", **kw):
    dyn = KinematicBicycle(a_min=-6.0, a_max=3.0, omega_max=1.5)
    cfg = ControllerConfig(mode="trust", alpha=2.0, trust_model=trust_model,
                           rates={"alpha_min": 1.0, "alpha_max": 4.0})  # fmt: skip
    return TacticalController(dyn, cfg, TacticalConfig(**kw)), dyn


def _nb(P, V, ids=None):
    P, V = np.atleast_2d(P).astype(float), np.atleast_2d(V).astype(float)
    m = len(P)
    return Neighbours(
        ids=np.arange(10, 10 + m) if ids is None else np.asarray(ids), y=np.c_[P, V],
        y_hat=np.c_[V, np.zeros((m, 2))], radius=np.full(m, 0.5),
        uncertain=np.array([False, False, True, True]),
    )  # fmt: skip


def test_controller_stops_before_a_crossing_it_takes_second():
    ctrl, dyn = _controller()
    # ego at (0, -14) heading north at 8 m/s; a car 12 m west of the crossing heading east
    x = np.array([0.0, -14.0, np.pi / 2, 8.0])
    nb = _nb([[-12.0, 0.0]], [[8.0, 0.0]])
    c = _crossing_conflict(-14, -12)
    scene = TacticalScene(c, other_speed=np.array([8.0]))
    lb, ub = np.array([-6.0, 0.0]), np.array([3.0, 0.0])
    dec = ctrl.decide(x, np.array([2.0, 0.0]), nb, scene, 1 / 15, lb=lb, ub=ub)
    assert dec.car_order.tolist() == [OTHER_FIRST]
    assert dec.u[0] < -3.0  # brakes instead of accelerating at 2 m/s²
    h = dec.h_stop[0]
    assert np.isfinite(h)
    # the row holds at the solution: -(v/b) a >= -α h + v
    assert -(8.0 / 5.0) * dec.u[0] >= -2.0 * h + 8.0 - 1e-6 or dec.status != "optimal"


def test_controller_goes_first_when_the_gap_is_large_and_reports_orders():
    ctrl, _ = _controller()
    x = np.array([0.0, -20.0, np.pi / 2, 8.0])
    nb = _nb([[-80.0, 0.0], [30.0, 30.0]], [[8.0, 0.0], [0.0, -8.0]])
    c = _crossing_conflict(-20, -80)
    dec = ctrl.decide(x, np.array([2.0, 0.0]), nb, TacticalScene(c, np.array([8.0, 8.0])), 1 / 15,
                      lb=np.array([-6.0, 0.0]), ub=np.array([3.0, 0.0]))  # fmt: skip
    assert dec.car_order.tolist() == [EGO_FIRST, NO_CONFLICT]
    assert dec.u[0] == pytest.approx(2.0)
    assert dec.status == "optimal" and dec.h.shape == (2,)


def test_controller_ablations_and_oracle_input():
    x = np.array([0.0, -25.0, np.pi / 2, 6.0])
    nb = _nb([[-15.0, 0.0]], [[2.0, 0.0]])
    c = _crossing_conflict(-25, -15)
    scene = TacticalScene(c, np.array([2.0]))
    orders = {}
    for model in ("optimistic", "pessimistic"):
        ctrl, _ = _controller(model)
        orders[model] = ctrl.decide(x, np.array([1.0, 0.0]), nb, scene, 0.1).car_order[0]
    assert orders == {"optimistic": EGO_FIRST, "pessimistic": OTHER_FIRST}
    ctrl, _ = _controller("oracle")
    with pytest.raises(ConfigError, match="oracle"):
        ctrl.decide(x, np.array([1.0, 0.0]), nb, scene, 0.1)
    dec = ctrl.decide(
        x, np.array([1.0, 0.0]), nb, TacticalScene(c, np.array([2.0]), rho=np.ones(1)), 0.1
    )
    assert dec.car_order[0] == EGO_FIRST and dec.rho[0] == 1.0


def test_controller_alpha_follows_trust_on_every_row():
    ctrl, _ = _controller("pessimistic")
    x = np.array([0.0, -25.0, np.pi / 2, 6.0])
    nb = _nb([[-15.0, 0.0]], [[2.0, 0.0]])
    scene = TacticalScene(_crossing_conflict(-25, -15), np.array([2.0]))
    a = [ctrl.decide(x, np.array([1.0, 0.0]), nb, scene, 0.1).alpha[0] for _ in range(5)]
    assert a[0] == 2.0 and all(np.diff(a) < 0)  # ρ = -1 lowers α (Eq. alpha_dot)


def test_controller_with_no_neighbours_and_bad_modes():
    ctrl, _ = _controller()
    dec = ctrl.decide(np.array([0, 0, 0, 5.0]), np.array([1.0, 0.0]), Neighbours.empty(),
                      TacticalScene(ConflictSet.empty(), np.zeros(0)), 0.1)  # fmt: skip
    assert dec.u[0] == pytest.approx(1.0) and dec.status == "optimal"
    dyn = KinematicBicycle()
    with pytest.raises(ConfigError, match="mode must be 'trust' or 'fixed'"):
        TacticalController(dyn, ControllerConfig(mode="none"))
    with pytest.raises(ConfigError, match="unknown key 'horizon'"):
        TacticalController(dyn, None, {"horizon": 3})


def test_stop_line_moves_the_stopping_point_back_but_not_forward():
    cfg = TacticalConfig()
    c = ConflictSet.build([0], [20.0], [30.0], [5.0], [15.0])
    order = np.array([OTHER_FIRST])
    _, _, _, h_line = stopping_rows(c, order, 0.0, np.array([2.0]), cfg, stop_line_m=12.0)
    _, _, _, h_far = stopping_rows(c, order, 0.0, np.array([2.0]), cfg, stop_line_m=40.0)
    _, _, _, h_past = stopping_rows(c, order, 0.0, np.array([2.0]), cfg, stop_line_m=np.inf)
    assert h_line[0] == pytest.approx(12.0 - 1.5)
    assert h_far[0] == h_past[0] == pytest.approx(20.0 - 1.5)


def test_behind_a_car_inside_the_ego_stops_at_the_entry_not_at_the_stop_line():
    cfg = TacticalConfig()
    # car 0 is inside its conflict (passing), car 1 still approaches its own
    c = ConflictSet.build([0, 1], [20.0, 25.0], [30.0, 35.0], [-3.0, 5.0], [8.0, 15.0])
    order = np.array([OTHER_FIRST, OTHER_FIRST])
    behind = np.array([True, False])
    cars, _, _, h = stopping_rows(c, order, 0.0, np.array([2.0, 2.0]), cfg, stop_line_m=12.0,
                                  behind=behind)  # fmt: skip
    assert cars.tolist() == [0, 1]
    assert h.tolist() == pytest.approx([20.0 - 1.5, 12.0 - 1.5])


def test_a_car_queued_behind_a_yielding_car_cannot_arrive_first():
    # car 0 stands at its yield point (trusted); car 1 follows it 4 m behind at 3 m/s
    c = ConflictSet.build(
        [0, 1], [10.0, 10.0], [22.0, 22.0], [2.0, 11.0], [14.0, 23.0], priority=[-1, -1]
    )
    speeds, rho = np.array([0.0, 3.0]), np.array([0.9, 0.0])
    plain = CrossingOrder().decide(c, 5.0, speeds, rho)
    assert plain.order.tolist() == [EGO_FIRST, OTHER_FIRST]
    queued = CrossingOrder().decide(c, 5.0, speeds, rho, queue_leader=np.array([-1, 0]),
                                    queue_gap=np.array([np.inf, 4.0]))  # fmt: skip
    assert queued.order.tolist() == [EGO_FIRST, EGO_FIRST]
    assert queued.reasons()[1] == "queued"


def test_footprint_axes_follow_the_relative_heading():
    from trustcbf_highway.control.tactical import footprint_axes

    cfg = TacticalConfig(backstop_margin_m=0.5, backstop_corner=1.0)
    a, b = footprint_axes(np.array([0.0, np.pi / 2, np.pi]), 0.0, cfg)
    assert a.tolist() == pytest.approx([5.5, 4.0, 5.5])  # same / crossing / oncoming
    assert b.tolist() == pytest.approx([2.5, 4.0, 2.5])


def test_backstop_separates_a_diagonal_corner_contact():
    """A standing car at 30° whose corner sticks into the ego's lane (as measured in an
    indifferent-traffic crash): the backstop must already be violated when the bodies touch."""
    from trustcbf_highway.control.tactical import footprint_axes
    from trustcbf_highway.control.tactical_controller import FootprintEllipse

    cfg = TacticalConfig()
    ego_heading, car_heading = -1.6, 0.53
    r = np.array([3.4, 3.4])  # ego centre minus car centre [m] at contact
    a, b = footprint_axes(np.array([car_heading]), ego_heading, cfg)
    h0 = FootprintEllipse(a, b, np.array([car_heading])).h0(r[None, :])
    assert h0[0] < 0.0


def test_a_trusted_car_rolling_on_is_not_yet_yielding():
    # a trusted car 8 m before its entry at 2 m/s: braking → yields; rolling on → not yet
    c = ConflictSet.build([0], [10.0], [24.0], [8.0], [22.0], priority=[-1])
    rho, v = np.array([1.0]), np.array([2.0])
    braking = CrossingOrder().decide(c, 4.0, v, rho, other_accel=np.array([-1.0]))
    rolling = CrossingOrder().decide(c, 4.0, v, rho, other_accel=np.array([0.0]))
    assert braking.order[0] == EGO_FIRST and braking.reasons() == ["trusted-yield"]
    assert rolling.order[0] == OTHER_FIRST
    # standing at its yield point it yields whatever its acceleration reads
    stand = CrossingOrder().decide(c, 4.0, np.array([0.0]), rho, other_accel=np.array([0.0]))
    assert stand.order[0] == EGO_FIRST


def test_the_braking_requirement_can_be_switched_off():
    c = ConflictSet.build([0], [10.0], [24.0], [8.0], [22.0], priority=[-1])
    order = CrossingOrder(TacticalConfig(yield_needs_braking=False))
    res = order.decide(c, 4.0, np.array([2.0]), np.array([1.0]), other_accel=np.array([0.0]))
    assert res.order[0] == EGO_FIRST
