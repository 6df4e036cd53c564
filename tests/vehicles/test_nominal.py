"""The indifferent-driver counterfactual: exact for IDM traffic, the road's rules replicated."""

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import trustcbf_highway  # noqa: F401
from trustcbf_highway.vehicles.nominal import (
    HIGHWAY_IDM,
    INTERSECTION_IDM,
    idm_acceleration,
    idm_desired_speed,
)


def test_idm_free_road_and_leader_by_hand():
    assert idm_acceleration(10.0, 20.0, np.inf, 0.0) == pytest.approx(3.0 * (1 - 0.5**4))
    # s* = 10 + 1.5·10 + 0 = 25 at equal speeds; gap 50 -> −3·(1/2)²
    a = idm_acceleration(10.0, 10.0, 50.0, 0.0)
    assert a == pytest.approx(-3.0 * 0.25)
    assert idm_acceleration(30.0, 1.0, 1.0, 30.0) == -6.0  # clipped like highway-env
    assert idm_acceleration(0.0, 20.0, 5.0, 0.0) < 0.0  # raw IDM brakes at standstill (see below)


@given(
    st.floats(2.0, 30.0), st.floats(0.5, 2.0), st.sampled_from([np.inf, 40.0, 80.0]),
    st.floats(-3.0, 3.0), st.sampled_from([HIGHWAY_IDM, INTERSECTION_IDM]),
)  # fmt: skip
def test_desired_speed_inverts_idm(speed, ratio, gap, closing, p):
    v0 = speed * ratio
    a = idm_acceleration(speed, v0, gap, closing, p)
    est = idm_desired_speed(speed, a, gap, closing, p)
    if est is not None and -5.9 < a < 5.9:
        assert est == pytest.approx(v0, rel=1e-6)


def _deviations(env_id, seed, steps):
    env = gym.make(
        env_id,
        config={"trust_model": "road", "duration": 30.0, "vehicles_count": 8,
                "traffic_mix": {"cooperative": 0.0, "aggressive": 0.0, "indifferent": 1.0}},
    )  # fmt: skip
    env.reset(seed=seed)
    ego = env.unwrapped.controlled_vehicles[0]
    model = ego.nominal_model
    original = model.update
    out = []

    def spy(e, cars, *motion):
        est = original(e, cars, *motion)
        out.extend(abs(est.accel - est.nominal).tolist())
        return est

    model.update = spy
    for _ in range(steps):
        _, _, term, trunc, _ = env.step(env.action_space.sample())
        if term or trunc:
            break
    return np.array(out)


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/intersection-v0"])
def test_indifferent_traffic_gives_no_evidence(env_id):
    """For IDM/MOBIL traffic the counterfactual matches what the cars do (docs/design.md §9's key
    ingredient: the nominal). Measured on these seeds: median |a − a_n| 0.03 m/s² (merge) and
    0 (intersection); 98 % of frames below 0.5 m/s² (MOBIL lane changes, crashes between
    traffic cars and the first frames of a car are the rest)."""
    dev = np.concatenate([_deviations(env_id, seed, 60) for seed in (0, 1)])
    assert len(dev) > 200
    assert np.median(dev) < 0.05
    assert np.mean(dev < 0.5) > 0.97, np.sort(dev)[-10:]


def test_cut_in_towards_the_lane_a_ramp_ego_aims_for_is_lateral_evidence():
    """A ramp ego aims for main lane 1: a car moving from lane 0 into lane 1 just ahead of it
    imposes braking beyond MOBIL's limit — negative evidence — though the ego's own lane is the
    ramp; the same car drifting away from lane 1 gives none."""
    from types import SimpleNamespace

    from highway_env.vehicle.kinematics import Vehicle

    from trustcbf_highway.vehicles.nominal import IndifferentDriverModel

    env = gym.make("trustcbf/merge-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    ramp = road.network.get_lane(("k", "b", 0))
    s_e = ramp.local_coordinates(np.array([200.0, 0.0]))[0]
    ego_pos = ramp.position(s_e, 0.0)
    ego = SimpleNamespace(
        road=road, position=ego_pos, speed=20.0, velocity=np.array([20.0, 0.0]),
        direction=np.array([1.0, 0.0]), lane_index=("k", "b", 0),
        target_lane_index=("k", "b", 0), aimed_lane_index=("b", "c", 1),
    )  # fmt: skip
    lane0 = road.network.get_lane(("a", "b", 0))
    evidence = {}
    for name, heading in (("towards", 0.15), ("away", -0.15)):
        car = Vehicle(road, lane0.position(float(ego_pos[0]) + 9.0, 1.5), heading, 20.0)
        evidence[name] = IndifferentDriverModel._lane_change_evidence(ego, car)
    assert evidence["towards"] < -1.0
    assert evidence["away"] == 0.0
    ego.aimed_lane_index = None  # scored against the ramp lane it is in: no cut-in seen
    car = Vehicle(road, lane0.position(float(ego_pos[0]) + 9.0, 1.5), 0.15, 20.0)
    assert IndifferentDriverModel._lane_change_evidence(ego, car) == 0.0
    env.close()


def _ramp_scene(ego_speed=20.0):
    from types import SimpleNamespace

    env = gym.make("trustcbf/merge-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    road.vehicles = []  # an empty road: the model sees only the cars of the test
    ego = SimpleNamespace(
        road=road, position=np.array([200.0, 8.0]), speed=ego_speed,
        velocity=np.array([ego_speed, 0.0]), direction=np.array([1.0, 0.0]),
        lane_index=("k", "b", 0), target_lane_index=("k", "b", 0),
        aimed_lane_index=("b", "c", 1), crashed=False,
    )  # fmt: skip
    return env, road, ego


@pytest.mark.parametrize(
    ("lane", "speed", "accel", "parallel", "pacing"),
    [
        (0, 16.0, 2.0, True, "negative"),  # lane 0, slower than the ego, speeding up to it
        (0, 24.0, 2.0, True, "zero"),  # lane 0, faster, speeding away from the ego's speed
        (0, 24.0, -2.0, True, "negative"),  # lane 0, faster, braking towards the ego's speed
        (0, 19.5, 2.0, True, "negative"),  # within the 1 m/s band: half the departure counts
        (1, 16.0, 2.0, False, "zero"),  # lane 1 is the lane the ramp ego aims for
        ("ramp", 16.0, 2.0, False, "zero"),  # the ramp ego's own lane
    ],
)
def test_parallel_lane_and_pacing_evidence(lane, speed, accel, parallel, pacing):
    """A car in main lane 0 does not meet a ramp ego's path; departing from its nominal towards
    the ego's speed is pacing evidence (≤ 0), departing away from it is none."""
    from highway_env.vehicle.kinematics import Vehicle

    from trustcbf_highway.vehicles.nominal import IndifferentDriverModel

    env, road, ego = _ramp_scene()
    dt = 0.1
    model = IndifferentDriverModel(dt=dt)
    index = ("k", "b", 0) if lane == "ramp" else ("a", "b", lane)
    lane_obj = road.network.get_lane(index)
    s0 = lane_obj.local_coordinates(np.array([160.0, 0.0]))[0] if lane == "ramp" else 230.0
    car = Vehicle(road, lane_obj.position(s0, 0.0), lane_obj.heading_at(s0), speed)
    car.vid = 7
    # the car is seen long enough for its norms to be learnt, at constant speed
    for _ in range(15):
        model.update(ego, [car])
    nominal = model._nominal[7]
    car.speed = speed + (nominal + accel) * dt  # it departs from its nominal by `accel`
    est = model.update(ego, [car])
    assert est.accel[0] - est.nominal[0] == pytest.approx(accel, abs=1e-9)
    assert bool(est.parallel[0]) is parallel
    if pacing == "negative":
        v_after = speed + (nominal + accel) * dt
        factor = min(abs(20.0 - v_after), 1.0)  # c = clip((v_ego − v)/1 m/s, −1, 1)
        assert est.pacing[0] == pytest.approx(-abs(accel) * factor)
    else:
        assert est.pacing[0] == 0.0
    env.close()


def test_no_parallel_lanes_at_the_intersection():
    env = gym.make("trustcbf/intersection-v0", config={"trust_model": "road"})
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    cars = [v for v in env.unwrapped.road.vehicles if v is not ego]
    est = ego.nominal_model.update(ego, cars)
    assert not est.parallel.any() and not est.pacing.any()
    env.close()


def test_a_car_stopping_behind_an_obstacle_gives_no_evidence():
    """Road traffic does not reverse (``behaviors.no_reverse``) and the nominal does not predict
    it: on the frame a car comes to rest behind an obstacle, IDM alone would ask for braking the
    car cannot apply; the measured and the nominal acceleration agree on every frame."""
    from highway_env.vehicle.objects import Obstacle

    env = gym.make(
        "trustcbf/merge-main-v0",
        config={"trust_model": "road", "vehicles_count": 0, "duration": 8.0,
                "traffic_mix": {"indifferent": 1.0}, "indifferent_behaviors": ["idm"]},
    )  # fmt: skip
    env.reset(seed=0)
    base = env.unwrapped
    x = float(base.vehicle.position[0])
    lane = base.road.network.get_lane(("a", "b", 0))
    base.road.objects.append(Obstacle(base.road, lane.position(x + 60.0, 0.0)))
    car = base._add_traffic(("a", "b", 0), x + 40.0, 8.0)
    model = base.vehicle.nominal_model
    original = model.update
    frames = []

    def spy(e, cars, *motion):
        est = original(e, cars, *motion)
        for k, v in enumerate(cars):
            if v is car:
                frames.append((v.speed, est.accel[k], est.nominal[k]))
        return est

    model.update = spy
    for _ in range(int(6.0 * 15)):
        _, _, term, trunc, _ = env.step(np.zeros(2))
        if term or trunc:
            break
    speed, acc, nominal = map(np.array, zip(*frames))
    assert speed.min() >= 0.0 and np.any(speed == 0.0)  # it stopped, and did not reverse
    after_learning = slice(16, None)
    assert np.max(np.abs(acc - nominal)[after_learning]) < 0.3, np.abs(acc - nominal).max()
    env.close()


def test_conflict_test_on_predicted_paths_is_highway_envs():
    """conflict_possible on once-per-frame trajectories = RegulatedRoad.is_conflict_possible, for
    every pair of vehicles at every frame of intersection episodes (conflicts included)."""
    import itertools

    from highway_env.road.regulation import RegulatedRoad

    from trustcbf_highway.vehicles.nominal import conflict_possible

    env = gym.make("trustcbf/intersection-v0", config={"trust_model": "road", "vehicles_count": 8})
    times = np.arange(0.25, 3, 0.25)
    pairs = conflicts = 0
    for seed in (0, 1):
        env.reset(seed=seed)
        for _ in range(25):
            vehicles = list(env.unwrapped.road.vehicles)
            paths = [v.predict_trajectory_constant_speed(times) for v in vehicles]
            for (a, va), (b, vb) in itertools.combinations(enumerate(vehicles), 2):
                want = bool(RegulatedRoad.is_conflict_possible(va, vb))
                assert conflict_possible(va, vb, paths[a], paths[b]) == want
                pairs += 1
                conflicts += want
            env.step(np.zeros(env.action_space.shape))
    env.close()
    assert pairs > 1000 and conflicts > 10


@given(
    st.lists(
        st.tuples(
            st.floats(-50, 50), st.floats(-50, 50), st.floats(0, 2 * np.pi),
            st.sampled_from([0.0, 1e-12, -1e-12, 0.5, -3.0]), st.floats(-np.pi, np.pi),
        ),  # fmt: skip
        min_size=11, max_size=11,
    )
)
def test_conflict_test_at_the_pre_check_boundary_is_highway_envs(rows):
    """Cars exactly (or within an ulp of) one car length apart: the pre-check decides as
    highway-env's per-time norm does."""
    from types import SimpleNamespace

    from highway_env.road.regulation import RegulatedRoad

    from trustcbf_highway.vehicles.nominal import conflict_possible

    L, W = 5.0, 2.0
    p1 = [np.array([x, y]) for x, y, *_ in rows]
    p2 = [p + (L + e) * np.array([np.cos(a), np.sin(a)]) for p, (_, _, a, e, _) in zip(p1, rows)]
    h1 = tuple(float(h) for *_, h in rows)
    h2 = tuple(float(a) for _, _, a, _, _ in rows)
    v1 = SimpleNamespace(LENGTH=L, WIDTH=W, predict_trajectory_constant_speed=lambda t: (p1, h1))
    v2 = SimpleNamespace(LENGTH=L, WIDTH=W, predict_trajectory_constant_speed=lambda t: (p2, h2))
    want = bool(RegulatedRoad.is_conflict_possible(v1, v2))
    assert conflict_possible(v1, v2, (p1, h1), (p2, h2)) == want


@pytest.mark.parametrize("seed", [4, 5])
def test_the_replicated_priority_rule_holds_the_cars_the_road_holds(seed):
    """At the intersection the nominal replicates ``RegulatedRoad``: after every regulation step
    the cars the replica holds are the cars highway-env holds (among those the ego observes).
    The ego acts before the traffic; a car past its lane's end drops its route's first step in
    its own ``act``, before the road applies the rule — the replica must predict it along the
    route the road will use (without that, on tuning seed 4 a car was held by the replica only,
    and its ordinary braking read as −0.8 of trust)."""
    env = gym.make(
        "trustcbf/intersection-v0",
        config={"controller": "tactical", "duration": 20.0, "vehicles_count": 6,
                "traffic_mix": {"indifferent": 1.0}},
    )  # fmt: skip
    env.reset(seed=seed)
    base = env.unwrapped
    ego = base.controlled_vehicles[0]
    checked = 0
    for _ in range(100):
        _, _, term, trunc, _ = env.step(base.action_space.sample())
        if term or trunc:
            break
        seen = {int(v.vid) for v in ego._observed()}
        real = {int(v.vid) for v in base.road.vehicles
                if v is not ego and getattr(v, "is_yielding", False)} & seen  # fmt: skip
        assert ego.nominal_model._yielders & seen == real
        checked += bool(real)
    assert checked > 5  # the rule held someone on several steps
    env.close()


@pytest.mark.parametrize("to_ego_evidence", [False, True])
def test_a_held_car_braking_is_no_hostility_and_held_for_the_ego_it_is_cooperative(
    to_ego_evidence,
):
    """A car the replicated rule holds brakes by −2 m/s², less than the yield's −6: its nominal
    is the measured value (no evidence). With ``yield_to_ego_is_evidence`` and the car held for
    the ego, the nominal is its free IDM: braking below it is cooperative evidence (> 0)."""
    from trustcbf_highway.vehicles.nominal import IndifferentDriverModel

    env = gym.make("trustcbf/intersection-v0", config={"trust_model": "road"})
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    car = next(v for v in env.unwrapped.road.vehicles if v is not ego)
    dt = 1.0 / 15.0
    model = IndifferentDriverModel(dt=dt, idm=INTERSECTION_IDM, lane_changes=False,
                                   yield_to_ego_is_evidence=to_ego_evidence)  # fmt: skip
    model._regulation_due = lambda road: False  # the test sets who is held
    car.speed = 8.0
    for _ in range(20):  # seen long enough for its norms to be learnt
        model.update(ego, [car])
    model._yielders = {int(car.vid)}
    model._yield_to_ego = {int(car.vid)}
    model.update(ego, [car])  # the nominal of the held car for the next frame
    free = model._nominal_free.get(int(car.vid), model._nominal[int(car.vid)])
    car.speed -= 2.0 * dt
    est = model.update(ego, [car])
    assert est.accel[0] == pytest.approx(-2.0)
    if to_ego_evidence:
        assert est.nominal[0] == pytest.approx(free) and est.nominal[0] > est.accel[0] + 1.0
    else:
        assert est.nominal[0] == pytest.approx(est.accel[0])  # inside the band: no evidence
    env.close()
