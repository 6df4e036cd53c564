"""One class per attack: every attack name has its class, and the car delegates to it."""

from __future__ import annotations

import types

import numpy as np
import pytest
from highway_env.envs.intersection_env import IntersectionEnv
from highway_env.envs.merge_env import MergeEnv

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.base import (
    ContactRecordingRegulatedRoad,
    ContactRecordingRoad,
    _rehost_road,
)
from trustcbf_highway.vehicles.aggressive import AggressiveVehicle
from trustcbf_highway.vehicles.attacks import ATTACK_CLASSES, Attack
from trustcbf_highway.vehicles.traffic_shared import ATTACKS


def test_every_attack_of_every_scenario_has_its_class() -> None:
    names = {b for per_scenario in ATTACKS.values() for b in per_scenario}
    assert set(ATTACK_CLASSES) == names
    for name, cls in ATTACK_CLASSES.items():
        assert issubclass(cls, Attack) and cls is not Attack and cls.name == name
        assert cls.act is not Attack.act, f"{cls.__name__} does not define act"


class _Car:
    attack_phase = "armed"
    _merging = False
    KP_LATERAL = 0.0


@pytest.mark.parametrize(
    ("name", "state", "decisive"),
    [
        ("gap_close", {}, True),
        ("brake_check", {"attack_phase": "roll"}, False),
        ("brake_check", {"attack_phase": "attack"}, True),
        ("fake_yield", {"attack_phase": "roll"}, False),
        ("fake_yield", {"attack_phase": "attack"}, True),
        ("cut_in", {"_merging": False}, False),
        ("cut_in", {"_merging": True}, True),
    ],
)
def test_decisive_phase_of_each_attack(name: str, state: dict, decisive: bool) -> None:
    car = _Car()
    attack = ATTACK_CLASSES[name](car)  # type: ignore[arg-type]
    for key, value in state.items():
        setattr(car, key, value)
    assert attack.decisive() is decisive


def test_timed_is_decisive_only_while_rushing() -> None:
    attack = ATTACK_CLASSES["timed"](_Car())  # type: ignore[arg-type]
    assert not attack.decisive()
    attack.rushing = True
    assert attack.decisive()


def test_compatible_attacks_names_an_unknown_scenario() -> None:
    from trustcbf_highway.vehicles.traffic_shared import compatible_attacks

    with pytest.raises(ConfigError, match="scenario must be one of 'merge'.*got 'highway'"):
        compatible_attacks("highway", None)


def _road(scenario: str):
    """highway-env's merge or intersection road, re-hosted on our contact-recording road."""
    env_cls, road_cls = (
        (IntersectionEnv, ContactRecordingRegulatedRoad)
        if scenario == "intersection"
        else (MergeEnv, ContactRecordingRoad)
    )
    stub = types.SimpleNamespace(
        config={"show_trajectories": False, "neighbour_vehicles_connected_lanes": False},
        np_random=np.random.default_rng(0),
    )
    env_cls._make_road(stub)
    return _rehost_road(stub.road, road_cls)


def _aggressive_car(scenario: str, name: str) -> AggressiveVehicle:
    road = _road(scenario)
    lane_index = ("o1", "ir1", 0) if scenario == "intersection" else ("a", "b", 1)
    lane = road.network.get_lane(lane_index)
    car = AggressiveVehicle(road, lane.position(30.0, 0.0), lane.heading_at(30.0), 10.0,
                            vid=3, behavior=name, scenario=scenario)  # fmt: skip
    road.vehicles.append(car)
    return car


SCENARIO_ATTACKS = [(s, name) for s, names in ATTACKS.items() for name in names]


@pytest.mark.parametrize(("scenario", "name"), SCENARIO_ATTACKS)
@pytest.mark.parametrize("decisive", [True, False])
def test_the_car_delegates_act_and_decisive_to_its_attack(
    monkeypatch, scenario: str, name: str, decisive: bool
) -> None:
    """AggressiveVehicle.act runs IDM, then its attack's ``act`` with the IDM acceleration; the
    attack's command is applied, its ``True`` sets ``acting`` and its ``decisive`` ``attacking``."""
    cls = ATTACK_CLASSES[name]
    calls: list[tuple] = []

    def act(self, a_idm: float) -> bool:
        calls.append((self, self.car, a_idm))
        self.car._command(-2.5)
        return True

    monkeypatch.setattr(cls, "act", act)
    monkeypatch.setattr(cls, "decisive", lambda self: decisive)
    car = _aggressive_car(scenario, name)
    assert type(car.attack) is cls and car.attack.car is car
    car.act()
    assert len(calls) == 1
    attack, attack_car, a_idm = calls[0]
    assert attack is car.attack and attack_car is car
    assert isinstance(a_idm, float) and abs(a_idm) <= car.ACC_MAX
    assert car.action["acceleration"] == -2.5  # the attack's command, not IDM's
    assert car.acting is True and car.attacking is decisive
    assert car.acted_time_s is not None


@pytest.mark.parametrize(("scenario", "name"), SCENARIO_ATTACKS[:1] + SCENARIO_ATTACKS[-1:])
def test_an_attack_that_did_not_act_is_neither_acting_nor_decisive(
    monkeypatch, scenario: str, name: str
) -> None:
    cls = ATTACK_CLASSES[name]
    monkeypatch.setattr(cls, "act", lambda self, a_idm: False)
    monkeypatch.setattr(cls, "decisive", lambda self: True)
    car = _aggressive_car(scenario, name)
    car.act()
    assert (car.acting, car.attacking, car.acted_time_s) == (False, False, None)


def test_an_unknown_attack_name_is_refused_with_the_allowed_ones() -> None:
    with pytest.raises(ConfigError, match=r"behavior in scenario 'merge' must be one of .*'block'"):
        _aggressive_car("merge", "blok")
