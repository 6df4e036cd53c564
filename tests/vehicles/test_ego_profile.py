"""Scenario profiles of the ego: every env has one, they are checked, and the ego reads them
instead of branching on a scenario's name."""

import ast
import dataclasses
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.config import ScenarioConfig
from trustcbf_highway.scenarios.registry import ENV_IDS, env_class
from trustcbf_highway.vehicles import ego as ego_module
from trustcbf_highway.vehicles.ego import TrustCBFVehicle, ego_settings, make_ego_vehicle
from trustcbf_highway.vehicles.merge_profile import MERGE_PROFILE, RAMP_LANES
from trustcbf_highway.vehicles.profiles import EGO_PROFILES, ego_profile


@pytest.mark.parametrize("env_id", ENV_IDS)
def test_every_env_has_the_profile_of_its_scenario(env_id):
    name = env_class(env_id).SCENARIO
    assert ego_profile(name).name == name


def test_unknown_scenario_names_the_known_profiles():
    with pytest.raises(ConfigError, match="no ego profile for scenario 'roundabout'.*'merge'"):
        ego_profile("roundabout")
    assert ego_profile(MERGE_PROFILE) is MERGE_PROFILE


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"barrier_frame": "lane"}, "barrier_frame must be one of"),
        ({"semi_long_m": 0.0}, "semi_long_m must be a positive finite number"),
        ({"target_speed_mps": float("inf")}, "target_speed_mps must be a positive"),
        ({"c_abs_mps2": -0.1}, "c_abs_mps2 must be >= 0"),
        ({"input_weight": (1.0,)}, "input_weight must be two positive weights"),
        ({"road_trust": {"rate": {}}}, r"road_trust keys must be .*\['rate'\]"),
        ({"tactical_role": "merge"}, r"tactical_role must be one of \('junction'.*got 'merge'"),
    ],
)
def test_a_bad_profile_is_rejected_by_name(change, match):
    with pytest.raises(ConfigError, match=match):
        dataclasses.replace(MERGE_PROFILE, **change)


def test_merge_profile_lanes():
    assert RAMP_LANES == {("j", "k", 0), ("k", "b", 0), ("b", "c", 2)}
    for lane in RAMP_LANES:
        assert MERGE_PROFILE.aimed_lane(lane, lane) == ("b", "c", 1)
    assert MERGE_PROFILE.target_lane(("b", "c", 2), ("b", "c", 2)) == ("b", "c", 1)
    assert MERGE_PROFILE.target_lane(("k", "b", 0), ("k", "b", 0)) == ("k", "b", 0)
    main = EGO_PROFILES["merge-main"]
    assert main.aimed_lane(("b", "c", 2), ("c", "d", 1)) == ("c", "d", 1)


EGO_MODULES = ("ego.py", "ego_base.py", "ego_config.py", "ego_diagnostics.py", "idm_ego.py",
               "tactical_ego.py", "merge_gaps.py")  # fmt: skip
#: the scenario names, as literals an ego could compare ``ego.scenario`` or a parameter with
SCENARIO_NAMES = frozenset(EGO_PROFILES)


def _scenario_compares(source: str) -> list[int]:
    """Lines of ``source`` that compare a ``scenario`` name or attribute, or a scenario's name
    as a string literal, with anything (``==``, ``in``, ``is``, …)."""
    lines = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Compare):
            names = {n.attr if isinstance(n, ast.Attribute) else getattr(n, "id", None)
                     for n in ast.walk(node)}  # fmt: skip
            literals = {n.value for n in ast.walk(node) if isinstance(n, ast.Constant)}
            if "scenario" in names or literals & SCENARIO_NAMES:
                lines.append(node.lineno)
    return lines


@pytest.mark.parametrize(
    ("source", "hit"),
    [
        ("if self.scenario == 'merge': pass", True),
        ("if scenario in ('merge', 'merge-main'): pass", True),
        ("x = role == 'intersection'", True),
        ("if self.chooses_gap and lane in RAMP_LANES: pass", False),
        ("if role in ('ramp', 'main-road'): pass", False),
    ],
)
def test_the_scenario_branch_check_finds_the_branches(source, hit):
    assert bool(_scenario_compares(source)) is hit


def test_the_ego_modules_never_compare_a_scenario_name():
    root = Path(ego_module.__file__).parent
    bad = []
    for name in EGO_MODULES:
        for line in _scenario_compares((root / name).read_text(encoding="utf-8")):
            bad.append(f"{name}:{line}")
    assert not bad, f"scenario-name branches in {bad}"


def test_each_scenario_names_its_tactical_role():
    roles = {name: p.tactical_role for name, p in EGO_PROFILES.items()}
    assert roles == {"merge": "ramp", "merge-main": "main-road", "intersection": "junction",
                     "highway": "lanes"}  # fmt: skip


def test_a_profile_passed_directly_drives_the_ego():
    """A new scenario needs no code in the ego: its profile is enough (here: a slow merge ego
    whose route follower steers)."""
    env = gym.make("trustcbf/merge-main-v0", config={"vehicles_count": 0})
    env.reset(seed=0)
    road = env.unwrapped.road
    slow = dataclasses.replace(
        EGO_PROFILES["merge-main"], name="slow-main", target_speed_mps=12.0, route_steers=True,
        input_weight=(1.0, 2.0),
    )  # fmt: skip
    cfg = ScenarioConfig.from_dict({"controller": "trust", "trust_model": "road"})
    ego = make_ego_vehicle(road, ("a", "b", 1), 30.0, 15.0, scenario=slow, config=cfg)
    assert isinstance(ego, TrustCBFVehicle)
    assert ego.scenario == "slow-main" and ego.target_speed == 12.0
    assert tuple(ego.controller.config.input_weight) == (1.0, 2.0)
    lb, ub = ego._input_bounds(np.array([0.5, 0.05]))
    assert lb[1] == ub[1] == 0.05  # the route follower's ω, pinned
    ctrl, _ = ego_settings(slow, {}, {"mode": "trust", "alpha": 1.0, "trust_model": "road"})
    assert ctrl.rates.alpha_min == 3.0  # merge-main's road-trust defaults, from the profile
    env.close()


def test_profiles_are_deep_frozen_values_that_copy_and_pickle() -> None:
    import copy
    import json
    import pickle

    from trustcbf_highway.vehicles.ego_config import ROAD_TRUST_DEFAULTS
    from trustcbf_highway.vehicles.profiles import EGO_PROFILES

    merge = EGO_PROFILES["merge"]
    with pytest.raises(TypeError):
        merge.road_trust["rates"]["alpha_min"] = 1.0  # type: ignore[index]
    ROAD_TRUST_DEFAULTS["merge"]["rates"]["alpha_min"] = 1.0  # a copy: the profile keeps 8
    assert merge.road_trust["rates"]["alpha_min"] == 8.0
    ROAD_TRUST_DEFAULTS["merge"]["rates"]["alpha_min"] = 8.0
    json.dumps(ROAD_TRUST_DEFAULTS)
    assert copy.deepcopy(merge) is merge
    again = pickle.loads(pickle.dumps(merge))
    assert again == merge and again.static_barriers is merge.static_barriers


def test_an_env_with_our_ego_deep_copies_and_steps() -> None:
    """highway-env planners copy the env (``copy.deepcopy(env)``); the copy must step alone."""
    import copy

    import gymnasium as gym


    trustcbf_highway.register_envs()
    env = gym.make("trustcbf/merge-v0", config={"duration": 2.0})
    env.reset(seed=0)
    twin = copy.deepcopy(env.unwrapped)
    x0 = float(env.unwrapped.controlled_vehicles[0].position[0])
    twin.step(None)
    assert float(env.unwrapped.controlled_vehicles[0].position[0]) == x0  # the original stays
    assert float(twin.controlled_vehicles[0].position[0]) > x0
    env.close()


def test_a_custom_profile_with_the_tactical_controller_is_refused() -> None:
    from types import SimpleNamespace

    env = gym.make("trustcbf/merge-v0")
    env.reset(seed=0)
    road = env.unwrapped.road
    custom = dataclasses.replace(MERGE_PROFILE, target_speed_mps=15.0)  # still named "merge"
    config = SimpleNamespace(controller="tactical", alpha=1.0, trust_model="road",
                             controller_config={}, solver=None)  # fmt: skip
    with pytest.raises(ConfigError, match="takes a registered scenario name.*not a custom"):
        make_ego_vehicle(road, ("j", "k", 0), 30.0, 20.0, scenario=custom, config=config)
    env.close()
