"""Slow cars whose bodies reach into the ego's route (vehicles/route_obstacles.py): the branches
of ``route_obstacles`` on a straight route, with plain stand-in cars."""

import types
import warnings

import numpy as np
import pytest

from trustcbf_highway.control.tactical_config import TacticalConfig
from trustcbf_highway.vehicles.route_obstacles import RouteSamples, route_obstacles
from trustcbf_highway.vehicles.tactical_ego import TacticalEgoVehicle

CFG = TacticalConfig(obstacle_speed_mps=1.0)
EGO = (2.5, 1.0)


def _route():
    s = np.arange(0.0, 60.0, 0.25)
    return RouteSamples(np.c_[s, np.zeros_like(s)], np.zeros_like(s), s)


def _car(x, y, heading=np.pi / 2):
    return types.SimpleNamespace(position=np.array([x, y], float), heading=heading)


def _run(cars, speed=None, exclude=None, ego_x=10.0):
    m = len(cars)
    speed = np.zeros(m) if speed is None else np.asarray(speed, float)
    exclude = np.zeros(m, bool) if exclude is None else np.asarray(exclude, bool)
    return route_obstacles(_route(), np.array([ego_x, 0.0]), ego_x, EGO, cars, speed, exclude, CFG)


def test_a_car_across_the_route_ahead_is_an_obstacle_at_the_contact_point():
    out = _run([_car(20.0, 0.0)])
    # ego front (x + 2.5 + 0.3) meets the crossing car's side (20 − 1) at x = 16.2
    assert out[0] == pytest.approx(16.2 - 10.0, abs=0.25)


def test_a_car_touching_the_ego_in_front_is_an_obstacle_at_zero_and_one_beside_it_none():
    front = _car(10.0 + 2.5 + 1.0 + 0.2, 0.0)  # its side 0.2 m ahead of the ego's bumper
    beside = _car(10.0, 1.0 + 1.0 + 0.2, heading=0.0)  # 0.2 m beside, level with the ego
    behind = _car(10.0 - 2.5 - 1.0 - 0.2, 0.0)
    out = _run([front, beside, behind])
    assert out[0] == 0.0
    assert np.isinf(out[1]) and np.isinf(out[2])


def test_fast_excluded_and_far_cars_are_not_obstacles():
    cars = [_car(20.0, 0.0), _car(20.0, 0.0), _car(60.0, 0.0), _car(20.0, 4.5, heading=0.0)]
    out = _run(cars, speed=[3.0, 0.0, 0.0, 0.0], exclude=[False, True, False, False])
    assert np.isinf(out).all()  # moving; the path leader; beyond the look-ahead; a lane away


def test_a_car_at_the_lookahead_edge_that_touches_is_found():
    # contact at the last window sample (ego centre 25 m ahead): the car's centre is
    # 25 + 2.5 + 0.3 + 2.5 = 30.3 m ahead along the route, beyond lookahead + its length
    out = _run([_car(10.0 + 30.2, 0.0, heading=0.0)])
    assert out[0] == pytest.approx(24.95, abs=0.3)


def test_a_bad_reading_gives_no_obstacle_and_no_warning():
    cars = [_car(np.nan, 0.0), _car(20.0, 0.0, heading=np.nan), _car(20.0, 0.0, heading=np.inf)]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        out = _run(cars)
    assert np.isinf(out).all()


def test_off_or_no_route_left():
    assert np.isinf(route_obstacles(_route(), np.zeros(2), 0.0, EGO, [_car(8.0, 0.0)], np.zeros(1),
                                    np.zeros(1, bool), TacticalConfig())).all()  # fmt: skip
    assert np.isinf(_run([_car(70.0, 0.0)], ego_x=59.9)).all()


def test_an_ego_stopping_for_an_obstacle_is_not_clearing():
    dec = types.SimpleNamespace(car_order=np.array([1, 0]), h_stop=np.array([np.nan, 0.4]))
    assert not TacticalEgoVehicle._clearing(types.SimpleNamespace(last_decision=dec))
    dec = types.SimpleNamespace(car_order=np.array([1, 0]), h_stop=np.array([np.nan, np.nan]))
    assert TacticalEgoVehicle._clearing(types.SimpleNamespace(last_decision=dec))
