"""Gap choice on hand-built geometry: a gap that closes, a trusted vs a distrusted lag car,
hysteresis, switching back to a later gap (no highway-env)."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.gaps import (
    GapChoice,
    GapChooser,
    GapConfig,
    GapSet,
    gap_reference,
    mergers_first,
    reach,
)
from trustcbf_highway.control.tactical import EGO_FIRST, OTHER_FIRST
from trustcbf_highway.errors import ConfigError

ZONE = (230.0, 300.0)
WIDE = (100.0, 500.0)  # a zone that never binds


def test_reach_matches_kinematics():
    # 10 m/s, +2 m/s² to 14 m/s: 2 s accelerating (24 m), then 14 m/s
    assert reach(10.0, 2.0, 14.0, 2.0) == pytest.approx(24.0)
    assert reach(10.0, 2.0, 14.0, 3.0) == pytest.approx(38.0)
    # braking to a floor of 4 m/s: 2 s (16 m), then 4 m/s
    assert reach(8.0, -2.0, 4.0, 3.0) == pytest.approx(12.0 + 4.0)
    # braking to 0 stops
    assert reach(6.0, -3.0, 0.0, 10.0) == pytest.approx(6.0)
    # already beyond a cap: holds its speed
    assert reach(20.0, 2.0, 15.0, 1.0) == pytest.approx(20.0)


@given(st.floats(0, 30), st.floats(-6, 6), st.floats(0, 30), st.floats(0, 10), st.floats(0, 5))
def test_reach_is_monotone_in_time(v0, a, lim, t, dt):
    assert reach(v0, a, lim, t + dt) >= reach(v0, a, lim, t) - 1e-9


def _two_gaps(rho_lag):
    # lead 20 m ahead of the ego (projected), lag 15 m behind, one more car 45 m behind it
    cars = GapSet.build(
        s=[230.0, 195.0, 150.0], v=[20.0, 20.0, 20.0], rho=[0.0, rho_lag, 0.0], ids=[10, 11, 12]
    )
    return cars


def test_trusted_lag_lets_the_ego_in_front_distrusted_does_not():
    ego_s, ego_v = 210.0, 20.0
    trusted = GapChooser().choose(ego_s, ego_v, _two_gaps(0.9), ZONE)
    assert (trusted.lead_id, trusted.lag_id) == (10, 11)
    assert trusted.feasible
    assert trusted.order.tolist() == [OTHER_FIRST, EGO_FIRST, EGO_FIRST]
    distrusted = GapChooser().choose(ego_s, ego_v, _two_gaps(-0.9), ZONE)
    # a gap-closer behind the ego: the gap in front of it shrinks, the ego goes behind it
    assert (distrusted.lead_id, distrusted.lag_id) == (11, 12)
    assert distrusted.order.tolist() == [OTHER_FIRST, OTHER_FIRST, EGO_FIRST]
    # the distrusted lag's worst case leaves the front gap smaller
    ch = GapChooser()
    assert ch.lag_accel(np.array([-0.9]))[0] > ch.lag_accel(np.array([0.9]))[0]


def test_a_gap_that_closes_is_left_for_the_later_one():
    chooser = GapChooser()
    ego_s = 210.0
    first = chooser.choose(ego_s, 20.0, _two_gaps(0.0), ZONE)
    assert (first.lead_id, first.lag_id) == (10, 11)
    # the lag car closes up to 3 m behind its lead: the gap is gone
    closed = GapSet.build(
        s=[230.0, 222.0, 150.0], v=[20.0, 22.0, 20.0], rho=[0, 0, 0], ids=[10, 11, 12]
    )
    later = chooser.choose(ego_s, 20.0, closed, ZONE)
    assert later.switched
    assert (later.lead_id, later.lag_id) == (11, 12)
    assert np.isinf(later.cost[1])  # the closed gap is infeasible


def _sweep(chooser_factory, positions, cars):
    chooser = chooser_factory()
    return [chooser.choose(float(p), 20.0, cars, WIDE).lag_id for p in positions]


def test_hysteresis_delays_the_switch_between_two_good_gaps():
    # three cars 40 m apart: two feasible gaps; sweeping the ego backwards moves the best gap
    cars = GapSet.build(s=[290.0, 250.0, 210.0], v=[20.0] * 3, rho=[0.0] * 3, ids=[1, 2, 3])
    up = np.linspace(270.0, 235.0, 71)
    fresh = [GapChooser(GapConfig(hysteresis=0.0)).choose(float(p), 20.0, cars, WIDE).lag_id
             for p in up]  # fmt: skip
    assert fresh[0] == 2 and fresh[-1] == 3  # the best gap changes along the sweep
    k_fresh = fresh.index(3)
    sticky = _sweep(lambda: GapChooser(GapConfig(hysteresis=1.5)), up, cars)
    k_sticky = sticky.index(3) if 3 in sticky else len(up)
    assert k_sticky > k_fresh  # switches later: hysteresis
    # and it switches once, not back and forth
    assert all(a == 2 for a in sticky[:k_sticky]) and all(a == 3 for a in sticky[k_sticky:])


def test_hysteresis_does_not_keep_an_infeasible_gap():
    chooser = GapChooser(GapConfig(hysteresis=1e6))
    chooser.choose(210.0, 20.0, _two_gaps(0.0), ZONE)
    closed = GapSet.build(
        s=[230.0, 223.0, 150.0], v=[20.0, 20.0, 20.0], rho=[0, 0, 0], ids=[10, 11, 12]
    )
    assert chooser.choose(210.0, 20.0, closed, ZONE).lag_id == 12


def test_switching_back_to_the_later_gap_when_the_front_gap_becomes_infeasible_over_time():
    chooser = GapChooser()
    s_lag, v_lag = 195.0, 20.0
    seen = []
    ego_s, ego_v = 210.0, 20.0
    dt = 0.5
    for _ in range(10):
        cars = GapSet.build(
            s=[230.0 + 20.0 * dt * len(seen), s_lag, 150.0],
            v=[20, v_lag, 20],
            rho=[0, 0, 0],
            ids=[10, 11, 12],
        )
        ch = chooser.choose(ego_s, ego_v, cars, ZONE)
        seen.append(ch.lag_id)
        # the lag car accelerates hard towards its lead
        v_lag += 4.0 * dt
        s_lag += v_lag * dt
        ego_s += ego_v * dt
    assert seen[0] == 11
    assert seen[-1] == 12


def test_no_cars_is_the_empty_gap_and_reference_defers():
    ch = GapChooser().choose(200.0, 20.0, GapSet.build([], [], []), ZONE)
    assert ch.lead == ch.lag == -1 and ch.feasible and ch.open_now
    a, _, _ = gap_reference(200.0, 20.0, GapSet.build([], [], []), ch, GapConfig())
    assert a == np.inf


def test_reference_pulls_towards_the_gap():
    cars = GapSet.build(s=[280.0, 220.0], v=[20.0, 20.0], rho=[0.0, 0.0])
    chooser = GapChooser()
    for ego_s in (236.0, 250.0, 262.0):
        ch = chooser.choose(ego_s, 20.0, cars, WIDE)
        assert (ch.lead_id, ch.lag_id) == (0, 1)
        a, target, v_t = gap_reference(ego_s, 20.0, cars, ch, chooser.config)
        assert ch.lower_m <= target <= ch.upper_m
        assert np.sign(a) == np.sign(target - ego_s)
        assert v_t == pytest.approx(20.0)
    # a slower ego at the target accelerates to the gap's speed
    a, _, _ = gap_reference(250.0, 15.0, cars, chooser.choose(250.0, 15.0, cars, WIDE),
                            chooser.config)  # fmt: skip
    assert a > 0


def test_the_zone_limits_the_merge():
    # a gap that passes the zone before the ego can reach it is infeasible
    cars = GapSet.build(s=[320.0, 290.0], v=[20.0, 20.0], rho=[0.0, 0.0])
    ch = GapChooser().choose(150.0, 15.0, cars, (230.0, 300.0))
    assert ch.lead_id == 1  # behind both
    assert np.isinf(ch.cost[1])


def test_bad_input_is_named():
    with pytest.raises(ConfigError, match="GapSet.v needs 2 entries"):
        GapSet.build([1.0, 2.0], [1.0], [0.0, 0.0])
    with pytest.raises(ConfigError, match="zone needs start <= end"):
        GapChooser().choose(0.0, 1.0, GapSet.build([], [], []), (10.0, 0.0))
    with pytest.raises(ConfigError, match="distrust_threshold"):
        GapConfig(trust_threshold=-0.5, distrust_threshold=-0.3)
    with pytest.raises(ConfigError, match="unknown key"):
        GapConfig.from_dict({"hysteresys": 1.0})


def _mergers(rho, ahead=20.0, speed=15.0, before=False, room=3.0):
    return mergers_first(np.array([ahead]), np.array([speed]), np.array([room]),
                         np.array([rho]), np.array([before]), GapConfig())[0]  # fmt: skip


def test_mergers_first_main_road_priority_and_trust():
    # a distrusted merger ahead goes first (it may cut in whatever the ego does)
    assert _mergers(-0.9)
    # trusted and neutral ones take the main road's priority into account
    assert not _mergers(0.9)
    assert not _mergers(0.0)
    # behind or beside the ego, or standing (waiting): never first
    assert not _mergers(-0.9, ahead=3.0)
    assert not _mergers(-0.9, speed=0.5)
    # too close to let it in without an emergency stop: the backstop's
    assert not _mergers(-0.9, room=-1.0)


def test_mergers_first_hysteresis_keeps_an_untrusted_merger_first():
    # neutral again, but it went first at the last step: stays first ...
    assert _mergers(0.0, before=True)
    # ... until it is trusted, stands, or is no longer ahead
    assert not _mergers(0.5, before=True)
    assert not _mergers(0.0, speed=0.2, before=True)
    assert not _mergers(0.0, ahead=2.0, before=True)
    assert _mergers(-0.9, room=-1.0, before=True)  # once yielding, the room no longer counts


@given(st.floats(-1, 1), st.floats(0, 30), st.floats(-20, 80), st.floats(-20, 20), st.booleans())
def test_a_trusted_merger_never_goes_first(rho, speed, ahead, room, before):
    cfg = GapConfig()
    first = mergers_first(np.array([ahead]), np.array([speed]), np.array([room]),
                          np.array([rho]), np.array([before]), cfg)[0]  # fmt: skip
    if rho >= cfg.trust_threshold or ahead <= cfg.car_length_m:
        assert not first


def test_stacked_reach_matches_the_ego_and_car_rows():
    # the chooser's admissible interval at t = 0 is the plain geometry: lead bound and lag bound
    cfg = GapConfig()
    cars = GapSet.build(s=[240.0, 200.0], v=[20.0, 20.0], rho=[0.0, 0.0], ids=[1, 2])
    ch = GapChooser(cfg).choose(215.0, 20.0, cars, WIDE)
    assert ch.lead_id == 1 and ch.lag_id == 2
    L = cfg.car_length_m
    assert ch.upper_m == pytest.approx(240.0 - L - cfg.front_margin_m - cfg.front_headway_s * 20)
    assert ch.lower_m == pytest.approx(200.0 + L + cfg.rear_margin_m + cfg.rear_headway_s * 20)


# -- the speed-up of issue 14 chooses what the old code chose (tests/control/gaps_oracle.py) --
def _same_choice(new: GapChoice, old: GapChoice) -> None:
    for f in dataclasses.fields(GapChoice):
        a, b = getattr(new, f.name), getattr(old, f.name)
        if isinstance(a, np.ndarray):
            assert a.dtype == b.dtype and np.array_equal(a, b), f.name
        else:
            assert (a == b) or (a != a and b != b), f.name  # NaN == NaN here


@pytest.mark.parametrize("seed", range(6))
def test_gap_choice_is_the_old_code_on_random_sequences(seed):
    from gaps_oracle import OracleGapChooser, old_gap_set

    rng = np.random.default_rng(seed)
    new, old = GapChooser(), OracleGapChooser()
    for _scene in range(4):  # a new set of cars every 10 steps; the choice keeps its hysteresis
        m = int(rng.integers(0, 12))
        s0 = rng.uniform(-80.0, 80.0, m)
        v0 = rng.choice([0.0, 5.0, 15.0, 22.0], m) + rng.uniform(0, 2, m)
        ids = rng.permutation(50)[:m]
        for _ in range(10):
            s0 = s0 + v0 / 15.0
            rho = np.where(rng.random(m) < 0.1, np.nan, rng.uniform(-1.5, 1.5, m))
            cars = GapSet.build(s0, v0, rho, ids)
            ref = old_gap_set(s0, v0, rho, ids)
            for f in ("s", "v", "rho", "ids"):
                assert np.array_equal(getattr(cars, f), getattr(ref, f)), f
            ego_s, ego_v = float(rng.uniform(-40, 40)), float(rng.uniform(0, 25))
            zone = (float(rng.uniform(-50, 0)), float(rng.uniform(0, 60)))
            got = new.choose(ego_s, ego_v, cars, zone)
            _same_choice(got, old.choose(ego_s, ego_v, ref, zone))
            assert new.chosen_ids == old.chosen_ids
