"""The tactical ego's steps: the base ego's perception and road evidence, the profile's steering."""

import copy
import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.vehicles.ego import TrustCBFVehicle
from trustcbf_highway.vehicles.tactical_ego import TacticalEgoVehicle


def _env(steps: int, seed: int = 2, **cfg):
    config = {"controller": "tactical", "trust_model": "road", "vehicles_count": 8,
              "duration": 10.0, **cfg}  # fmt: skip
    env = gym.make("trustcbf/intersection-v0", config=config)
    env.reset(seed=seed)
    for _ in range(steps):
        env.step(None)
    return env, env.unwrapped.controlled_vehicles[0]


def _spy(ego) -> list:
    """The (neighbours, lb, ub) of every ``controller.decide`` call of ``ego``."""
    calls, decide = [], ego.controller.decide

    def spy(x, u_ref, nb, scene, dt, static=None, lb=None, ub=None):
        calls.append((nb, np.array(lb), np.array(ub)))
        return decide(x, u_ref, nb, scene, dt, static=static, lb=lb, ub=ub)

    ego.controller.decide = spy
    return calls


def test_the_tactical_ego_sees_the_neighbours_the_base_ego_sees_on_a_recorded_frame():
    """On a frame after 12 policy steps of traffic, the neighbours the tactical ego gives its
    controller are those the base ego's perception and road evidence give for a twin of it
    (the same tracker and nominal history): ids, motion estimate, measured and nominal
    accelerations along the cars' directions, radii and lateral features."""
    env, ego = _env(steps=12)
    twin = copy.deepcopy(ego)
    calls = _spy(ego)
    ego.act()
    nb = calls[0][0]
    seen = TrustCBFVehicle._perceive(twin)
    base = TrustCBFVehicle._neighbours(twin, seen, twin.state_vector())
    assert len(nb.ids) >= 2 and np.abs(nb.accel).max() > 0.1  # a frame with moving evidence
    for name in ("ids", "y", "y_hat", "accel", "accel_nominal", "radius", "uncertain"):
        assert np.array_equal(getattr(nb, name), getattr(base, name)), name
    assert np.array_equal(nb.extras["lateral_mps2"], base.extras["lateral_mps2"])
    # the records name every observed car; the relevant ones carry the layer's order
    records = ego.last_info["neighbours"]
    assert [r["id"] for r in records] == [int(v.vid) for v in seen.cars]
    assert [r["id"] for r in records if "order" in r] == nb.ids.tolist()
    env.close()


@pytest.mark.parametrize("route_steers", [True, False])
def test_the_profile_not_the_scenario_name_decides_who_steers(route_steers):
    """The intersection's profile lets the route follower steer (ω pinned to the reference's);
    the same ego with a profile whose ``route_steers`` is off leaves ω to the QP."""
    env, ego = _env(steps=1)
    assert isinstance(ego, TacticalEgoVehicle) and ego.scenario == "intersection"
    ego.profile = dataclasses.replace(ego.profile, route_steers=route_steers)
    calls = _spy(ego)
    ego.act()
    _, lb, ub = calls[0]
    if route_steers:
        assert lb[1] == ub[1]
    else:
        assert lb[1] == ego.dynamics.u_min[1] < ub[1] == ego.dynamics.u_max[1]
    env.close()
