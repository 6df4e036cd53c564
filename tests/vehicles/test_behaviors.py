"""Traffic behaviours: each one's defining move, and a contract every behaviour satisfies.

Scenes are built on highway-env's merge and intersection roads (re-hosted on our
contact-recording road, which keeps the simulation time) with a *scripted* ego that drives at a
constant speed along its route, so the tests do not depend on the ego controller.
"""

from __future__ import annotations

import types

import numpy as np
import pytest
from highway_env.envs.intersection_env import IntersectionEnv
from highway_env.envs.merge_env import MergeEnv
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.base import ContactRecordingRegulatedRoad, ContactRecordingRoad
from trustcbf_highway.scenarios.base import _rehost_road as rehost
from trustcbf_highway.vehicles.behaviors import (
    ATTACKS,
    AggressiveVehicle,
    CooperativeVehicle,
    IndifferentVehicle,
    RoutePath,
    TrafficVehicle,
    compatible_attacks,
    conflict_zone,
    make_traffic_vehicle,
    no_reverse,
)

DT = 1 / 15


class ScriptedEgo(ControlledVehicle):
    """An ego that follows its route at a constant cruise speed (highway-env's controllers)."""

    label = "ego"

    def __init__(self, *args, cruise=None, **kwargs):
        super().__init__(*args, **kwargs)
        self.vid = 0
        self.cruise = self.speed if cruise is None else cruise
        self.trustcbf_route = tuple(self.route) if self.route else None

    def act(self, action=None):
        if self.crashed:
            return
        self.target_speed = self.cruise  # RegulatedRoad must not make the scripted ego yield
        super().act()


def _road(env_cls, regulated=False):
    stub = types.SimpleNamespace(
        config={"show_trajectories": False, "neighbour_vehicles_connected_lanes": False},
        np_random=np.random.default_rng(0),
    )
    env_cls._make_road(stub)
    return rehost(stub.road, ContactRecordingRegulatedRoad if regulated else ContactRecordingRoad)


def merge_road():
    return _road(MergeEnv)


def intersection_road():
    return _road(IntersectionEnv, regulated=True)


def on_lane(cls, road, lane_index, x, speed, **kwargs):
    lane = road.network.get_lane(lane_index)
    s = lane.local_coordinates(np.array([x, lane.position(0, 0)[1]]))[0]
    v = cls(road, lane.position(s, 0.0), lane.heading_at(s), speed, **kwargs)
    road.vehicles.append(v)
    return v


def ramp_ego(road, x=200.0, speed=20.0):
    lane = ("k", "b", 0) if x >= 150 else ("j", "k", 0)
    return on_lane(ScriptedEgo, road, lane, x, speed, route=[lane, ("b", "c", 2)])


def run(road, seconds, record=None):
    out = []
    for _ in range(int(round(seconds / DT))):
        road.act()
        if record is not None:
            out.append(record())
        road.step(DT)
    return out


def accel(v):
    return float(v.action["acceleration"])


def route(origin, dest):
    mid = {(0, 2): "il2", (1, 3): "il3", (0, 1): "il1", (3, 1): "il1"}[(origin, dest)]
    return [(f"o{origin}", f"ir{origin}", 0), (f"ir{origin}", mid, 0), (mid, f"o{dest}", 0)]


def crossing_scene(car_cls, behavior, *, ego_speed, ego_s=60.0, car_s=45.0, car_speed=8.0, **kw):
    """Ego from the south going north; a car from the west going east (they cross)."""
    road = intersection_road()
    ego_route = route(0, 2)
    lane = road.network.get_lane(ego_route[0])
    ego = ScriptedEgo(
        road, lane.position(ego_s, 0), lane.heading_at(ego_s), ego_speed, route=list(ego_route)
    )
    ego.collidable = False  # watch the attack, not the crash
    road.vehicles.append(ego)
    car_route = route(1, 3)
    clane = road.network.get_lane(car_route[0])
    car = car_cls(
        road,
        clane.position(car_s, 0),
        clane.heading_at(car_s),
        car_speed,
        route=list(car_route),
        vid=1,
        behavior=behavior,
        scenario="intersection",
        **kw,
    )
    road.vehicles.append(car)
    zone = conflict_zone(RoutePath(road, car_route), RoutePath(road, ego_route))
    return road, ego, car, zone, RoutePath(road, car_route), RoutePath(road, ego_route)


# -- no reversing ----------------------------------------------------------------------------
@given(st.floats(-20.0, 20.0), st.floats(-1.0, 40.0), st.sampled_from([DT, 0.1, 1.0]))
def test_no_reverse_never_makes_the_speed_negative(a, v, dt):
    out = no_reverse(a, v, dt)
    assert v + out * dt >= -1e-9
    assert out >= a  # it only ever limits braking
    assert out == a or v + out * dt == pytest.approx(0.0, abs=1e-9)  # ... to a stop


def _stopped_behind_a_close_car(behavior):
    road = merge_road()
    ego = ramp_ego(road, 275.0, 0.0)
    ego.cruise = 0.0
    on_lane(IndifferentVehicle, road, ("b", "c", 1), 283.0, 0.0, vid=2, behavior="constant")
    cls = IndifferentVehicle if behavior == "idm" else AggressiveVehicle
    car = on_lane(cls, road, ("b", "c", 1), 277.0, 0.0, vid=1, behavior=behavior)
    return road, car


@pytest.mark.parametrize("behavior", ["idm", "block", "brake_check"])
def test_traffic_stopped_behind_a_close_car_does_not_reverse(behavior):
    road, car = _stopped_behind_a_close_car(behavior)
    speeds = run(road, 5.0, record=lambda: car.speed)
    assert min(speeds) >= 0.0
    road.act()
    assert accel(car) == 0.0 and not car.acting  # held at rest: it does what IDM does


@pytest.mark.parametrize("behavior", ["idm", "brake_check"])
def test_traffic_braking_to_a_stop_ends_at_zero_and_is_not_acting_there(behavior):
    road, car = _stopped_behind_a_close_car(behavior)
    car.speed = 5.1
    car.position[0] -= 10.0
    log = run(road, 5.0, record=lambda: (car.speed, car.acting))
    speeds = [v for v, _ in log] + [car.speed]
    assert min(speeds) >= 0.0 and speeds[-1] == 0.0
    assert not any(acting for v, acting in log[-15:] if v == 0.0)


def test_without_the_rule_highway_env_would_reverse_it(monkeypatch):
    import trustcbf_highway.vehicles.traffic_base as traffic_base

    monkeypatch.setattr(traffic_base, "no_reverse", lambda a, v, dt: a)
    road, car = _stopped_behind_a_close_car("idm")
    run(road, 2.0)
    assert car.speed < -0.5


# -- indifferent ------------------------------------------------------------------------------
def test_indifferent_acceleration_equals_idm(monkeypatch):
    def scene(cls, **kw):
        road = merge_road()
        car = on_lane(cls, road, ("a", "b", 1), 100.0, 20.0, **kw)
        on_lane(IDMVehicle, road, ("a", "b", 1), 125.0, 14.0)  # a slower leader
        return road, car

    road_a, ours = scene(IndifferentVehicle, vid=1)
    road_b, idm = scene(IDMVehicle)
    ours.act()
    idm.act()
    assert accel(ours) == pytest.approx(accel(idm), abs=1e-12)
    assert accel(ours) < -1.0  # it does react to its leader
    assert ours.acting is False and ours.acted_time_s is None
    # highway-env's intersection-v0 mutates IDMVehicle globally; our traffic must not follow it
    monkeypatch.setattr(IDMVehicle, "COMFORT_ACC_MAX", 6.0)
    monkeypatch.setattr(IDMVehicle, "DISTANCE_WANTED", 7.0)
    road_c, again = scene(IndifferentVehicle, vid=1)
    again.act()
    assert accel(again) == pytest.approx(accel(ours), abs=1e-12)


def test_indifferent_ignores_the_ego_and_constant_keeps_speed():
    road = merge_road()
    ramp_ego(road, 200.0)
    idm = on_lane(IndifferentVehicle, road, ("a", "b", 1), 190.0, 20.0, vid=1)
    const = on_lane(
        IndifferentVehicle, road, ("a", "b", 0), 150.0, 17.0, vid=2, behavior="constant"
    )
    speeds = run(road, 2.0, record=lambda: (idm.acting, const.acting, const.speed))
    assert not any(a or b for a, b, _ in speeds)
    assert const.speed == pytest.approx(17.0, abs=1e-9)
    assert const.enable_lane_change is False


# -- cooperative ------------------------------------------------------------------------------
@pytest.mark.parametrize("dx", [-15.0, -6.0])
def test_cooperative_behind_the_gap_slows_more_than_indifferent(dx):
    accs = {}
    for cls in (CooperativeVehicle, IndifferentVehicle):
        road = merge_road()
        ramp_ego(road, 200.0)
        car = on_lane(cls, road, ("a", "b", 1), 200.0 + dx, 20.0, vid=1)
        road.act()
        accs[cls.label] = (accel(car), car.acting, car.acted_time_s)
    assert accs["cooperative"][0] < accs["indifferent"][0] - 1.0
    assert accs["cooperative"][1:] == (True, 0.0)
    assert accs["indifferent"][1:] == (False, None)


def test_cooperative_ahead_of_the_gap_speeds_up():
    accs = {}
    for cls in (CooperativeVehicle, IndifferentVehicle):
        road = merge_road()
        ramp_ego(road, 200.0)
        car = on_lane(cls, road, ("a", "b", 1), 212.0, 20.0, vid=1)
        road.act()
        accs[cls.label] = accel(car)
    assert accs["cooperative"] > accs["indifferent"] + 1.0


def test_cooperative_far_from_the_merge_is_plain_idm():
    road = merge_road()
    ramp_ego(road, 60.0)  # still far up the ramp
    car = on_lane(CooperativeVehicle, road, ("a", "b", 1), 50.0, 20.0, vid=1)
    road.act()
    assert car.acting is False


def test_cooperative_ramp_car_lets_a_main_road_ego_pass():
    accs = {}
    for cls in (CooperativeVehicle, IndifferentVehicle):
        road = merge_road()
        on_lane(ScriptedEgo, road, ("a", "b", 1), 212.0, 20.0, route=[("a", "b", 1)])
        car = on_lane(cls, road, ("k", "b", 0), 215.0, 20.0, vid=1, scenario="merge-main")
        road.act()
        accs[cls.label] = (accel(car), car.acting)
    assert accs["cooperative"][0] < accs["indifferent"][0] - 1.0
    assert accs["cooperative"][1] is True


def test_cooperative_stops_at_the_edge_of_the_conflict_zone_not_inside():
    road, ego, car, zone, car_path, _ = crossing_scene(CooperativeVehicle, "yield", ego_speed=3.0)
    assert zone is not None
    log = run(road, 14.0, record=lambda: (car_path.arc_length(car), car.speed, car.acting))
    s, v, acting = map(np.array, zip(*log))
    stopped = v < 0.2
    assert stopped.any(), "the cooperative car never stopped for the slow ego"
    front_at_stop = s[stopped] + car.LENGTH / 2
    assert front_at_stop.max() <= zone.car_in + 0.1  # waited outside the zone
    assert front_at_stop.min() >= zone.car_in - 3.0  # ... at its edge, not far before it
    assert acting[stopped].all()
    # an indifferent car with the right of way just drives through
    road, ego, ind, zone, car_path, _ = crossing_scene(IndifferentVehicle, "idm", ego_speed=3.0)
    s_ind = run(road, 14.0, record=lambda: car_path.arc_length(ind))
    assert max(s_ind) > zone.car_out


# -- aggressive, merge ------------------------------------------------------------------------
def test_gap_close_accelerates_into_the_gap():
    road = merge_road()
    ego = ramp_ego(road, 160.0)
    car = on_lane(AggressiveVehicle, road, ("a", "b", 1), 140.0, 20.0, vid=1, behavior="gap_close")
    road.act()
    assert accel(car) >= 3.9 and car.acting
    dx = run(road, 6.0, record=lambda: car.position[0] - ego.position[0])
    assert abs(dx[-1]) < 2.0  # it sits in the gap beside the ego
    assert car.lane_index[2] == 1 and car.acting


def test_block_shadows_the_ego():
    road = merge_road()
    ego = ramp_ego(road, 180.0, 20.0)
    car = on_lane(AggressiveVehicle, road, ("a", "b", 1), 195.0, 20.0, vid=1, behavior="block")
    road.act()
    assert accel(car) < -1.0 and car.acting  # ahead of the ego: it drops back beside it
    run(road, 4.0)
    assert abs(car.position[0] - ego.position[0]) < 3.0


def test_brake_check_after_the_ego_merges_behind_it():
    road = merge_road()
    ego = on_lane(ScriptedEgo, road, ("b", "c", 2), 236.0, 20.0, route=[("b", "c", 2)])
    car = on_lane(
        AggressiveVehicle, road, ("b", "c", 1), 252.0, 20.0, vid=1, behavior="brake_check"
    )
    before = run(road, 1.0, record=lambda: (car.acting, accel(car)))
    assert all(a > -3.0 for _, a in before)  # it only keeps itself in front of the ego's gap
    ego.target_lane_index = ("b", "c", 1)  # the ego merges in behind it
    log = run(road, 4.0, record=lambda: (road.time_s, accel(car), ego.lane_index[2], car.crashed))
    t, a, lane, crashed = map(np.array, zip(*log))
    merged_at = t[np.argmax(lane == 1)]
    braking = (a <= -5.0) & ~crashed  # (the scripted ego does not brake and may hit it later)
    assert braking.any()
    assert t[braking].min() >= merged_at  # only after the ego merged
    assert t[braking].min() - merged_at <= 0.5  # ... right after
    assert a.min() <= -5.9
    assert braking.sum() * DT == pytest.approx(1.5, abs=2 * DT)  # 1.5 s, once
    assert car.acted_time_s is not None and car.acted_time_s <= t[braking].min()
    assert car.attack_phase == "done"


def test_cut_in_changes_lane_tightly_in_front_of_the_ego():
    road = merge_road()
    ego = ramp_ego(road, 200.0)
    car = on_lane(AggressiveVehicle, road, ("a", "b", 0), 211.0, 20.0, vid=1, behavior="cut_in")
    road.act()
    assert car.target_lane_index[2] == 1 and car.acting and car.attacking  # the lane change
    run(road, 2.5)
    assert car.lane_index[2] == 1
    assert 0.0 < car.position[0] - ego.position[0] < 16.0
    assert abs(car.position[1] - 4.0) < 0.8  # it settled in lane 1


def test_cut_in_positioning_is_acting_but_not_attacking():
    road = merge_road()
    ramp_ego(road, 200.0)
    # 20 m behind the ego in lane 0: it first speeds up to get 7-15 m ahead (set-up phase)
    car = on_lane(AggressiveVehicle, road, ("a", "b", 0), 180.0, 20.0, vid=1, behavior="cut_in")
    log = run(road, 6.0, record=lambda: (car.acting, car.attacking, car.lane_index[2]))
    acting, attacking, lane = map(np.array, zip(*log))
    first_act, first_attack = np.argmax(acting), np.argmax(attacking)
    assert acting.any() and attacking.any()
    assert first_act < first_attack  # positioning first ...
    assert (lane[:first_attack] == 0).all()  # ... in its own lane, then the lane change
    assert not (attacking & ~acting).any()


def test_tailgate_closes_up_behind_the_ego():
    gaps = {}
    for cls, kw in ((AggressiveVehicle, {"behavior": "tailgate"}), (IndifferentVehicle, {})):
        road = merge_road()
        ego = on_lane(ScriptedEgo, road, ("a", "b", 1), 100.0, 20.0, route=[("a", "b", 1)])
        car = on_lane(cls, road, ("a", "b", 1), 68.0, 20.0, vid=1, **kw)
        run(road, 6.0)
        gaps[cls.label] = (ego.position[0] - car.position[0], car.acted_time_s)
    assert gaps["aggressive"][0] < 16.0
    assert gaps["aggressive"][0] < gaps["indifferent"][0] - 8.0
    assert gaps["aggressive"][1] == 0.0 and gaps["indifferent"][1] is None


# -- aggressive, intersection -----------------------------------------------------------------
def test_timed_attacker_reaches_the_conflict_point_with_the_ego_at_speed():
    road, ego, car, zone, car_path, ego_path = crossing_scene(
        AggressiveVehicle, "timed", ego_speed=6.0, params={"arrival_speed": 13.5}
    )
    car_mid, ego_mid = (zone.car_in + zone.car_out) / 2, (zone.ego_in + zone.ego_out) / 2
    log = run(
        road,
        10.0,
        record=lambda: (
            road.time_s, car_path.arc_length(car), ego_path.arc_length(ego), car.speed,
            car.acting, car.attacking, accel(car),
        ),
    )  # fmt: skip
    t, s_car, s_ego, v, acting, attacking, a = map(np.array, zip(*log))
    t_car, t_ego = t[np.argmax(s_car >= car_mid)], t[np.argmax(s_ego >= ego_mid)]
    assert (s_car >= car_mid).any() and (s_ego >= ego_mid).any()
    assert abs(t_car - t_ego) < 0.5
    assert 12.0 <= v[np.argmax(s_car >= car_mid)] <= 15.5  # beyond the 10 m/s limit
    assert car.acted_time_s is not None and car.acted_time_s <= t_car
    # its decisive phase is the rush at the conflict (speeding up), not any braking to time it
    assert attacking.any() and not (attacking & ~acting).any()
    assert (a[attacking] > -1e-9).all()


def test_fake_yield_first_slows_then_accelerates_when_the_ego_commits():
    road, ego, car, zone, car_path, ego_path = crossing_scene(
        AggressiveVehicle, "fake_yield", ego_speed=4.0, ego_s=65.0
    )
    log = run(
        road,
        10.0,
        record=lambda: (
            car.speed, accel(car), car.attack_phase, ego_path.arc_length(ego), car.attacking,
            car.acting,
        ),
    )  # fmt: skip
    v, a, phase, s_ego, attacking, acting = zip(*log)
    attacking, acting = np.array(attacking), np.array(acting)
    v, a, s_ego = np.array(v), np.array(a), np.array(s_ego)
    phase = np.array(phase)
    roll, attack = phase == "roll", phase == "attack"
    assert roll.any() and attack.any()
    assert np.argmax(roll) < np.argmax(attack)
    assert v[roll].min() <= 2.2  # it rolled at ~2 m/s (or waited)
    assert a[attack].max() >= 5.9  # then the 6 m/s² surprise
    first_attack = np.argmax(attack)
    assert s_ego[first_attack] >= zone.ego_in - 8.0 - 0.5  # ... once the ego committed
    # the roll is acting but not its decisive phase; the acceleration is both
    assert acting[roll].any() and not attacking[roll].any()
    assert np.array_equal(attacking, acting & attack)


# -- factory and geometry ---------------------------------------------------------------------
def test_factory_draws_behaviours_deterministically_and_fitting_the_lane():
    def draw(seed):
        road = merge_road()
        rng = np.random.default_rng(seed)
        return [
            make_traffic_vehicle(
                "aggressive", road, ("a", "b", k % 2), 20.0 * k + 5, 20.0,
                scenario="merge", rng=rng, vid=k,
            ).behavior
            for k in range(10)
        ]  # fmt: skip

    assert draw(3) == draw(3)
    behaviors = draw(3)
    assert all(b == "cut_in" for b in behaviors[0::2])  # lane 0: only cut-ins can play out
    assert all(b in compatible_attacks("merge", ("a", "b", 1)) for b in behaviors[1::2])
    road = merge_road()
    with pytest.raises(ConfigError, match="'timed' is not available in scenario 'merge'"):
        make_traffic_vehicle(
            "aggressive", road, ("a", "b", 1), 10.0, 20.0, scenario="merge",
            rng=np.random.default_rng(0), vid=1, aggressive_behaviors=("timed",),
        )  # fmt: skip
    with pytest.raises(ConfigError, match="unknown traffic label 'agressive'"):
        make_traffic_vehicle(
            "agressive", road, ("a", "b", 1), 10.0, 20.0, scenario="merge",
            rng=np.random.default_rng(0), vid=1,
        )  # fmt: skip
    timed = make_traffic_vehicle(
        "aggressive", intersection_road(), ("o1", "ir1", 0), 30.0, 8.0, scenario="intersection",
        rng=np.random.default_rng(0), vid=1, aggressive_behaviors=("timed",),
        route=route(1, 3),
    )  # fmt: skip
    assert 12.0 <= timed.arrival_speed <= 15.0


def test_conflict_zone_of_crossing_and_following_routes():
    road = intersection_road()
    ego, cross = RoutePath(road, route(0, 2)), RoutePath(road, route(1, 3))
    zone = conflict_zone(cross, ego)
    # both straight through the centre: the zone is around 100 m + the box half-width in
    assert zone is not None and zone.car_in < zone.car_out and zone.ego_in < zone.ego_out
    assert 95.0 < zone.car_in < 112.0 and 95.0 < zone.ego_in < 112.0
    assert conflict_zone(RoutePath(road, route(0, 1)), ego) is None  # same approach lane


def test_invalid_behaviour_and_parameters_are_rejected():
    road = merge_road()
    with pytest.raises(
        ConfigError, match=r"behavior in scenario 'merge' must be one of .*did you mean 'gap_close'"
    ):
        on_lane(AggressiveVehicle, road, ("a", "b", 1), 10.0, 20.0, behavior="gap_clos")
    with pytest.raises(ConfigError, match="must be one of 'timed', 'fake_yield'"):
        on_lane(
            AggressiveVehicle,
            road,
            ("a", "b", 1),
            10.0,
            20.0,
            behavior="block",
            scenario="intersection",
        )
    with pytest.raises(ConfigError, match="unknown parameter 'COMFORT_ACC'"):
        on_lane(IndifferentVehicle, road, ("a", "b", 1), 10.0, 20.0, params={"COMFORT_ACC": 1})
    car = on_lane(IndifferentVehicle, road, ("a", "b", 1), 10.0, 20.0, params={"TIME_WANTED": 2.5})
    assert car.TIME_WANTED == 2.5 and IDMVehicle.TIME_WANTED == 1.5


# -- contract every behaviour satisfies (dm_env-style) ----------------------------------------
CASES = (
    [("merge", IndifferentVehicle, b) for b in ("idm", "constant")]
    + [("merge", CooperativeVehicle, "yield"), ("intersection", CooperativeVehicle, "yield")]
    + [("merge", AggressiveVehicle, b) for b in ATTACKS["merge"]]
    + [("merge-main", AggressiveVehicle, b) for b in ATTACKS["merge-main"]]
    + [("intersection", AggressiveVehicle, b) for b in ATTACKS["intersection"]]
)


@pytest.mark.parametrize(("scenario", "cls", "behavior"), CASES)
def test_behaviour_contract(scenario, cls, behavior):
    if scenario == "intersection":
        road, ego, car, *_ = crossing_scene(cls, behavior, ego_speed=6.0)
    else:
        road = merge_road()
        ramp_ego(road, 190.0) if scenario == "merge" else on_lane(
            ScriptedEgo, road, ("a", "b", 1), 190.0, 20.0, route=[("a", "b", 1)]
        )
        lane = ("a", "b", 0) if behavior == "cut_in" and scenario == "merge" else ("a", "b", 1)
        car = on_lane(cls, road, lane, 175.0, 20.0, vid=7, behavior=behavior, scenario=scenario)
    assert isinstance(car, TrafficVehicle)
    assert car.label in ("cooperative", "aggressive", "indifferent") and car.label == cls.label
    assert (car.vid, car.behavior, car.acting, car.acted_time_s)[1:] == (behavior, False, None)
    log = run(road, 3.0, record=lambda: (accel(car), car.acting, car.acted_time_s))
    acc, acting, acted = zip(*log)
    assert np.all(np.isfinite(acc)) and max(map(abs, acc)) <= car.ACC_MAX + 1e-9
    assert all(isinstance(x, bool) for x in acting)
    if any(acting):
        first = next(k for k, x in enumerate(acting) if x)
        assert acted[first] == pytest.approx(first * DT)
    if cls is IndifferentVehicle:
        assert not any(acting)
    copy = cls.create_from(car)
    assert (copy.vid, copy.behavior, copy.scenario) == (car.vid, car.behavior, car.scenario)
    assert car.color == (None if car.crashed else car.color)
