"""The highway-env ego: lane-aware barriers, trust against a hand-built cut-in, settings."""

import gymnasium as gym
import numpy as np
import pytest
from highway_env.vehicle.controller import ControlledVehicle

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego import TrustCBFVehicle, ego_settings


def _main_road_env(controller_config=None, **cfg):
    env = gym.make(
        "trustcbf/merge-main-v0",
        config={
            "vehicles_count": 0,
            "duration": 10.0,
            "controller_config": controller_config or {},
            **cfg,
        },
    )
    env.reset(seed=0)
    u = env.unwrapped
    ego = u.controlled_vehicles[0]
    assert isinstance(ego, TrustCBFVehicle)
    return env, u, ego


def _add_car(u, lane_index, x, speed, vid=50, cls=ControlledVehicle, **kw):
    lane = u.road.network.get_lane(lane_index)
    car = cls(u.road, lane.position(x, 0.0), lane.heading_at(x), speed, target_lane_index=lane_index,
              target_speed=speed, **kw)  # fmt: skip
    car.vid = vid
    car.label = "indifferent"
    u.road.vehicles.append(car)
    return car


def _neighbour(info, vid):
    return next(n for n in info["trustcbf"]["egos"][0]["neighbours"] if n["id"] == vid)


def test_side_by_side_in_adjacent_lanes_is_safe():
    env, u, ego = _main_road_env(controller="fixed", alpha=1.0)
    ego_x = float(ego.position[0])
    _add_car(u, ("a", "b", 0), ego_x, float(ego.speed))
    hs = []
    for _ in range(10):
        _, _, _, _, info = env.step(env.action_space.sample())
        hs.append(_neighbour(info, 50)["h"])
    assert min(hs) > 0.0  # the ellipse is narrow across: 4 m apart laterally is outside it
    e = info["trustcbf"]["egos"][0]
    assert not e["crashed"] and e["qp_status"] == "optimal"
    assert abs(e["u"][0] - e["u_ref"][0]) < 0.5  # the neighbour does not make the ego brake


@pytest.mark.parametrize("trust_model", ["paper", "road"])
def test_aggressive_cut_in_lowers_trust_and_alpha(trust_model):
    """A car 12 m ahead in the next lane cuts into the ego's lane and brakes (hand-built)."""
    env, u, ego = _main_road_env(
        controller="trust", alpha=5.0, trust_model=trust_model,
        controller_config={"rates": {"alpha_min": 0.5, "alpha_max": 20.0, "k_alpha": 2.0}},
    )  # fmt: skip
    ego_x = float(ego.position[0])
    car = _add_car(u, ("a", "b", 0), ego_x + 12.0, float(ego.speed))
    car.target_lane_index = ("a", "b", 1)  # cut in...
    car.target_speed = 5.0  # ...and brake
    rho, alpha = [], []
    for _ in range(12):
        _, _, _, _, info = env.step(env.action_space.sample())
        nb = _neighbour(info, 50)
        rho.append(nb["rho"])
        alpha.append(nb["alpha"])
    assert min(rho) < 0.0
    assert alpha[-1] < 5.0


def test_road_trust_defaults_per_scenario():
    merge, _ = ego_settings("merge", {}, {"mode": "trust", "alpha": 1.0, "trust_model": "road"})
    assert merge.alpha == 8.0 and merge.rates.alpha_min == 8.0 and merge.rates.alpha_max == 15.0
    main, _ = ego_settings("merge-main", {}, {"mode": "trust", "alpha": 1.0, "trust_model": "road"})
    assert main.alpha == 3.0 and main.rates.alpha_min == 3.0
    inter, _ = ego_settings(
        "intersection", {}, {"mode": "trust", "alpha": 1.0, "trust_model": "road"}
    )
    assert inter.rates.k_alpha == 0.0 and inter.road.radius_gain_mps2 == 3.0
    assert inter.road.radius_for == "distrusted"
    assert inter.road.relevance_h0 == 60.0 and inter.road.dead_zone_mps2 == 0.3
    user, _ = ego_settings(
        "intersection",
        {"road": {"radius_gain_mps2": 1.0}},
        {"mode": "trust", "trust_model": "road"},
    )
    assert user.road.radius_gain_mps2 == 1.0 and user.road.radius_for == "distrusted"
    paper, _ = ego_settings("merge", {}, {"mode": "trust", "alpha": 1.0})
    assert paper.alpha == 1.0 and paper.rates.alpha_min == 0.05


def test_bad_controller_config_names_the_key():
    with pytest.raises(
        ConfigError, match=r"unknown key 'kapa' in controller_config; did you mean 'kappa'"
    ):
        ego_settings("merge", {"kapa": 1.0})
    with pytest.raises(
        ConfigError,
        match=r"unknown key 'target_speed' in EgoConfig; did you mean 'target_speed_mps'",
    ):
        ego_settings("merge", {"ego": {"target_speed": 20}})


def test_steering_and_acceleration_stay_within_highway_env_limits():
    env, u, ego = _main_road_env(controller="trust")
    for _ in range(5):
        env.step(env.action_space.sample())
        assert abs(ego.action["steering"]) <= ego.MAX_STEERING_ANGLE + 1e-9
        assert ego.dynamics.a_min - 1e-9 <= ego.action["acceleration"] <= ego.dynamics.a_max + 1e-9
    assert np.isfinite(ego.position).all()


def test_road_defaults_leave_fixed_alpha_alone():
    fixed, _ = ego_settings("merge", {}, {"mode": "fixed", "alpha": 0.8, "trust_model": "road"})
    assert fixed.mode == "fixed" and fixed.alpha == 0.8


def test_a_controller_config_key_the_env_overrides_is_refused_not_ignored():
    """The env's top-level ``alpha`` (default 1.0) wins over ``controller_config['alpha']``: a
    different value there would be silently ignored, so it is an error naming both keys."""
    with pytest.raises(
        ConfigError, match=r"controller_config\['alpha'\] = 2.0 would be overridden"
    ):
        gym.make("trustcbf/merge-v0", config={"controller_config": {"alpha": 2.0}}).reset(seed=0)
    env = gym.make("trustcbf/merge-v0", config={"alpha": 2.0, "controller": "fixed"})
    env.reset(seed=0)
    assert env.unwrapped.controlled_vehicles[0].controller.config.alpha == 2.0
    env.close()


@pytest.mark.parametrize(("env_id", "expected"), [("trustcbf/intersection-v0", 2.0),
                                                  ("trustcbf/merge-v0", 8.0)])  # fmt: skip
def test_trust_road_initial_alpha_is_clipped_into_its_scenario_range(env_id, expected):
    """``trust-road:2`` starts every α_ij at 2 [1/s]; on the merge its floor α_min = 8 wins."""
    from trustcbf_highway.analysis.runner import parse_controller

    config = parse_controller("trust-road:2").env_config()
    env = gym.make(env_id, config=config)
    env.reset(seed=0)
    assert env.unwrapped.controlled_vehicles[0].controller.config.alpha == expected
    env.close()


def test_the_idm_ego_does_not_reverse_and_reports_what_it_applies():
    """highway-env's IDM brakes at standstill behind a close car; the ``idm`` ego clips that."""
    from highway_env.vehicle.objects import Obstacle

    env = gym.make(
        "trustcbf/merge-main-v0",
        config={"controller": "idm", "vehicles_count": 0, "duration": 6.0},
    )
    env.reset(seed=0)
    base = env.unwrapped
    ego = base.vehicle
    lane = base.road.network.get_lane(ego.lane_index)
    s, _ = lane.local_coordinates(ego.position)
    base.road.objects.append(Obstacle(base.road, lane.position(s + 12.0, 0.0)))
    ego.speed = 3.0
    speeds, applied = [], []
    for _ in range(60):
        _, _, term, trunc, info = env.step(env.action_space.sample())
        speeds.append(ego.speed)
        applied.append(info["trustcbf"]["egos"][0]["u"][0])
        if term or trunc:
            break
    assert min(speeds) >= 0.0 and speeds[-1] == 0.0
    assert applied[-1] == 0.0  # stopped: what it applies is 0, not IDM's braking
    env.close()
