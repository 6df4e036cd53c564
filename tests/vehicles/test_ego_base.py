"""The ego's perception: the vectorised sensing-range and relevance tests give what the per-car
definitions give (docs/design.md §2), including cars on the range's boundary."""

import math
from types import SimpleNamespace

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from stand_ins import StandIn

from trustcbf_highway.vehicles.ego_base import EgoBase, _in_range, _motion

coord = st.floats(-150.0, 150.0, allow_nan=False)
heading = st.floats(-math.pi, math.pi, allow_nan=False)
car = st.tuples(coord, coord, heading)


def _scene(ego_xyh, cars, rng=80.0, ignore_following=True):
    ego = SimpleNamespace(
        position=np.array(ego_xyh[:2], float), heading=ego_xyh[2],
        ego_config=SimpleNamespace(sensing_range_m=rng, ignore_following=ignore_following),
    )  # fmt: skip
    others = [SimpleNamespace(position=np.array([x, y], float), heading=h, vid=k + 1)
              for k, (x, y, h) in enumerate(cars)]  # fmt: skip
    ego.road = SimpleNamespace(vehicles=[ego, *others])
    return ego, others


def _observed_per_car(ego, others):
    rng = ego.ego_config.sensing_range_m
    return [v for v in others if np.linalg.norm(v.position - ego.position) <= rng]


def _relevant_per_car(ego, others):
    c, s = np.cos(ego.heading), np.sin(ego.heading)
    keep = []
    for k, v in enumerate(others):
        r = v.position - ego.position
        along, across = r[0] * c + r[1] * s, -r[0] * s + r[1] * c
        if along < 0 and abs(across) < 2.0 and np.cos(v.heading - ego.heading) > 0.7:
            continue
        keep.append(k)
    return keep


@settings(max_examples=200, deadline=None)
@given(car, st.lists(car, max_size=12), st.floats(1.0, 120.0))
def test_sensing_range_matches_the_per_car_norm(ego_xyh, cars, rng):
    ego, others = _scene(ego_xyh, cars, rng)
    assert EgoBase._observed(ego) == _observed_per_car(ego, others)


@settings(max_examples=200, deadline=None)
@given(car, st.lists(st.floats(0.0, 2 * math.pi), min_size=1, max_size=12), st.floats(1.0, 120.0))
def test_cars_on_the_range_boundary_are_decided_by_the_per_car_norm(ego_xyh, angles, rng):
    cars = [(ego_xyh[0] + rng * math.cos(a), ego_xyh[1] + rng * math.sin(a), 0.0) for a in angles]
    ego, others = _scene(ego_xyh, cars, rng)
    assert EgoBase._observed(ego) == _observed_per_car(ego, others)


@settings(max_examples=200, deadline=None)
@given(car, st.lists(car, max_size=12))
def test_relevance_matches_the_per_car_test(ego_xyh, cars):
    ego, others = _scene(ego_xyh, cars)
    # cars placed right behind the ego in its lane, same heading: the case the test drops
    c, s = math.cos(ego_xyh[2]), math.sin(ego_xyh[2])
    for k in range(min(3, len(others))):
        others[k].position = ego.position - (5.0 + 3.0 * k) * np.array([c, s])
        others[k].heading = ego_xyh[2] + 0.1 * k
    assert EgoBase._relevant_index(ego, others) == _relevant_per_car(ego, others)
    ego.ego_config.ignore_following = False
    assert EgoBase._relevant_index(ego, others) == list(range(len(others)))


@settings(max_examples=200, deadline=None)
@given(car, st.lists(car, max_size=12), st.floats(1.0, 120.0))
def test_positions_in_range_are_the_observed_cars_positions(ego_xyh, cars, rng):
    ego, others = _scene(ego_xyh, cars, rng)
    seen, P = _in_range(ego)
    assert seen == _observed_per_car(ego, others)
    assert P.shape == (len(seen), 2)
    assert all((P[k] == v.position).all() for k, v in enumerate(seen))


@settings(max_examples=200, deadline=None)
@given(st.lists(st.tuples(st.floats(-50.0, 50.0), st.floats(-40.0, 60.0)), max_size=12))
def test_batched_motion_is_the_per_car_properties_bit_for_bit(cars):
    moving = [StandIn(heading=h, speed=v) for h, v in cars]
    V, D = _motion(moving)
    assert V.shape == D.shape == (len(moving), 2)
    for k, m in enumerate(moving):
        assert V[k].tolist() == m.velocity.tolist()
        assert D[k].tolist() == m.direction.tolist()
