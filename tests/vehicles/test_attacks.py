"""One class per attack: every attack name has its class, and the car delegates to it."""

from __future__ import annotations

import pytest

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
    from trustcbf_highway.errors import ConfigError
    from trustcbf_highway.vehicles.traffic_shared import compatible_attacks

    with pytest.raises(ConfigError, match="scenario must be one of 'merge'.*got 'highway'"):
        compatible_attacks("highway", None)
