"""The typed records of info["trustcbf"] (docs/contracts.md): equality, dict form, checking."""

import dataclasses
import json
import math

import gymnasium as gym
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import trustcbf_highway
from trustcbf_highway.errors import ScenarioError
from trustcbf_highway.scenarios.step_info import (
    CollisionInfo,
    EgoInfo,
    NeighbourInfo,
    StepInfo,
    check_step_info,
)

trustcbf_highway.register_envs()
NAN = float("nan")


def neighbour(**overrides) -> NeighbourInfo:
    values = dict(
        id=3, label="aggressive", h=1.5, alpha=NAN, rho=NAN, rho_d=NAN, rho_theta=NAN, d=NAN,
        gap_m=4.0, ttc_s=math.inf, acting=False, relevant=True,
    )  # fmt: skip
    return NeighbourInfo(**{**values, **overrides})


def ego(**overrides) -> EgoInfo:
    values = dict(
        ego=0, controller="trust", x_m=1.0, y_m=2.0, heading_rad=0.0, speed_mps=20.0,
        u=(0.0, 0.0), u_ref=(0.5, 0.0), qp_status="optimal", solve_time_us=120.0,
        fallback=False, slack=0.0, nonfinite_inputs=0, goal_reached=False, stalls=None,
        path_fallbacks=None, crashed=False, collision_with=None, collision_label=None,
        ego_at_fault=None, failure=None, blocked_by=None, neighbours=(neighbour(),),
    )  # fmt: skip
    return EgoInfo(**{**values, **overrides})


def step(**overrides) -> StepInfo:
    values = dict(time_s=0.2, egos=(ego(),), collisions=(), traffic_collisions=0)
    return StepInfo(**{**values, **overrides})


# -- equality ------------------------------------------------------------------------------------
def test_nan_fields_compare_equal_and_timings_are_not_compared():
    assert step() == step(egos=(ego(solve_time_us=999.0),))
    assert neighbour(rho=float("nan")) == neighbour(rho=float("nan"))  # distinct NaN objects


@given(st.floats(allow_nan=False, allow_infinity=True))
def test_any_other_difference_makes_records_unequal(h):
    same = neighbour(h=h) == neighbour(h=1.5)
    assert same == (h == 1.5)
    assert (step(egos=(ego(neighbours=(neighbour(h=h),)),)) == step()) == same


def test_a_nan_is_not_equal_to_a_number_and_no_float_subclass_is_used():
    assert neighbour(rho=0.5) != neighbour()
    assert neighbour() != neighbour(rho=0.5)
    values = [v for f in dataclasses.fields(NeighbourInfo) for v in [neighbour()[f.name]]]
    assert all(type(v) in (int, float, bool, str, type(None)) for v in values)


def test_records_are_frozen_and_unhashable():
    with pytest.raises(dataclasses.FrozenInstanceError):
        step().time_s = 1.0  # type: ignore[misc]
    with pytest.raises(TypeError, match="unhashable"):
        hash(step())


# -- read access and dict form -------------------------------------------------------------------
def test_records_read_like_the_contract_dicts():
    info = step()
    assert info["egos"][0]["neighbours"][0]["h"] == 1.5
    assert info["egos"][0].get("stalls") is None and "egos" in info and "nope" not in info
    assert set(info) == {"time_s", "egos", "collisions", "traffic_collisions"}
    with pytest.raises(KeyError, match="nope"):
        info["nope"]


def test_to_dict_is_plain_json_and_checks_like_the_record():
    info = step(collisions=(CollisionInfo(a=0, b=3, label_a="ego", label_b="aggressive"),))
    plain = info.to_dict()
    assert type(plain["egos"]) is list and type(plain["egos"][0]["neighbours"][0]) is dict
    assert plain["egos"][0]["solve_time_us"] == 120.0 and plain["egos"][0]["u"] == [0.0, 0.0]
    back = json.loads(json.dumps(plain))
    assert math.isnan(back["egos"][0]["neighbours"][0]["rho"])
    assert check_step_info(plain) is plain
    assert check_step_info({"trustcbf": info}) is info


# -- check_step_info -----------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("info", "message"),
    [
        (step(time_s=1), r"time_s: expected a plain float, got int 1"),
        (step(egos=(ego(neighbours=(neighbour(h="x"),)),)), r"egos\[0\]\.neighbours\[0\]\.h"),
        (step(egos=(ego(speed_mps=np.float64(1.0)),)), r"egos\[0\]\.speed_mps: .*float64"),
        (step(egos=(ego(stalls=True),)), r"egos\[0\]\.stalls: expected a plain int"),
        (step(egos=(ego(), ego())), r"ego ids must be unique"),
        (step(egos=(ego(neighbours=[1]),)), r"neighbours\[0\]: expected a NeighbourInfo"),
    ],
)
def test_check_step_info_names_the_bad_field(info, message):
    with pytest.raises(ScenarioError, match=message):
        check_step_info(info)


def test_check_step_info_on_dicts_names_missing_and_unknown_keys():
    plain = step().to_dict()
    del plain["egos"][0]["crashed"]
    with pytest.raises(ScenarioError, match=r"egos\[0\]: missing 'crashed'"):
        check_step_info(plain)
    plain = step().to_dict()
    plain["egos"][0]["neighbours"][0]["speed"] = 1.0
    with pytest.raises(ScenarioError, match=r"neighbours\[0\]: unknown key\(s\) 'speed'"):
        check_step_info(plain)
    with pytest.raises(ScenarioError, match="expected a StepInfo or a dict"):
        check_step_info([1, 2])


@pytest.mark.parametrize("controller", ["trust", "tactical", "idm"])
def test_every_step_of_our_envs_passes_the_check(controller):
    for env_id in ("trustcbf/merge-v0", "trustcbf/intersection-v0"):
        env = gym.make(env_id, config={"controller": controller, "duration": 1.0})
        _, info = env.reset(seed=1)
        check_step_info(info)
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            assert isinstance(check_step_info(info), StepInfo)
            done = terminated or truncated
        env.close()
