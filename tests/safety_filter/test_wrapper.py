"""TrustCBFSafetyFilter: random policies with/without the filter, action validation, info, IDs."""

from __future__ import annotations

import types
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

import trustcbf_highway
from trustcbf_highway.errors import ConfigError, TrustCBFError
from trustcbf_highway.safety_filter import (
    RL_ENV_IDS,
    ActionError,
    TrustCBFSafetyFilter,
    register_rl_envs,
)

trustcbf_highway.register_envs()

COOP_INDIFF = {"cooperative": 0.5, "indifferent": 0.5, "aggressive": 0.0}
SEEDS = range(20)
SHORT = {"traffic_mix": COOP_INDIFF, "duration": 15.0, "vehicles_count": 6}


def _episode(env: gym.Env, seed: int) -> tuple[dict, list[dict]]:
    """One episode of a uniformly random policy (seeded action space); last ego info + filter infos."""
    env.action_space.seed(seed)
    env.reset(seed=seed)
    done, infos = False, []
    while not done:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        done = terminated or truncated
        infos.append(info["safety_filter"])
    return info["trustcbf"]["egos"][0], infos


def _crash_report(env: gym.Env, seed: int, ego: dict, infos: list[dict]) -> str:
    last = infos[-1]["frames"][-3:]
    return (
        f"seed {seed}: hit {ego['collision_label']} (vid {ego['collision_with']}), "
        f"ego at fault {ego['ego_at_fault']}, at x={ego['x_m']:.1f} y={ego['y_m']:.1f} "
        f"v={ego['speed_mps']:.1f}; last frames {last}"
    )


@pytest.mark.parametrize("filtered", [True, False], ids=["filter", "no-filter"])
def test_random_policy_merge(filtered: bool) -> None:
    """20 seeds, cooperative + indifferent traffic: no collision and no road departure with the
    filter; without it, a collision or a road departure (which now ends the episode)."""
    if filtered:
        env = gym.make("trustcbf/merge-rl-v0", config=SHORT)
    else:
        env = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0", config=SHORT), filter=False)
    crashes, failures = [], []
    for seed in SEEDS:
        ego, infos = _episode(env, seed)
        assert infos[-1]["controller"] == ("trust" if filtered else "none")
        if ego["crashed"]:
            crashes.append(_crash_report(env, seed, ego, infos))
        if ego.get("failure"):  # off road / wrong way for > 1 s ends the episode (issue 18)
            failures.append(f"seed {seed}: {ego['failure']}")
        if not filtered and (crashes or failures):
            break  # one unsafe episode is all the unfiltered run must show
    env.close()
    if filtered:
        assert not crashes, "filtered runs collided:\n" + "\n".join(crashes)
        assert not failures, "filtered runs left the road:\n" + "\n".join(failures)
    else:
        assert crashes or failures, (
            "the random policy never collided nor left the road without the filter: the test is "
            "vacuous"
        )


@pytest.fixture(scope="module")
def rl_env():
    env = gym.make("trustcbf/merge-rl-v0", config={"duration": 2.0, "vehicles_count": 6})
    yield env
    env.close()


@settings(max_examples=8, deadline=None)
@given(
    seed=st.integers(0, 2**16),
    actions=st.lists(
        arrays(np.float32, (2,), elements=st.floats(-1.0, 1.0, width=32)), min_size=1, max_size=6
    ),
)
def test_filter_never_raises_in_action_space(rl_env, seed: int, actions: list) -> None:
    rl_env.reset(seed=seed)
    for action in actions:
        assert rl_env.action_space.contains(action)
        _, _, terminated, truncated, info = rl_env.step(action)
        sf = info["safety_filter"]
        assert np.all(np.isfinite(sf["filtered_action"]))
        assert sf["intervention_max"] >= sf["intervention_mean"] >= 0.0
        if terminated or truncated:
            break


def test_extreme_finite_actions_accepted(rl_env) -> None:
    rl_env.reset(seed=3)
    for action in ([1.0, 1.0], [-1.0, -1.0], [1e30, -1e30], np.array([-7.0, 3.0], np.float64)):
        _, _, _, _, info = rl_env.step(action)
        assert np.all(np.abs(info["safety_filter"]["reference"]) <= 1.0)


@pytest.mark.parametrize(
    "action, match",
    [
        ([np.nan, 0.0], r"acceleration\[0\]=nan"),
        ([0.0, np.inf], r"steering\[1\]=inf"),
        (np.array([-np.inf, np.nan], np.float32), r"acceleration\[0\]=-inf.*steering\[1\]=nan"),
        ([0.1, 0.2, 0.3], r"shape \(3,\)"),
        (["a", "b"], "not numeric"),
    ],
)
def test_bad_actions_rejected(rl_env, action, match: str) -> None:
    rl_env.reset(seed=0)
    with pytest.raises(ActionError, match=match) as err:
        rl_env.step(action)
    assert isinstance(err.value, TrustCBFError) and isinstance(err.value, ValueError)


def test_nan_meta_action_rejected() -> None:
    env = TrustCBFSafetyFilter(
        gym.make("trustcbf/merge-v0", config={"action": {"type": "DiscreteMetaAction"}})
    )
    env.reset(seed=0)
    with pytest.raises(ActionError, match="nan"):
        env.step(float("nan"))
    with pytest.raises(ActionError, match="out of range"):
        env.step(7)


def _keys(info: dict) -> tuple:
    sf = info["safety_filter"]
    return (
        sorted(sf),
        sorted(sf["frames"][0]),
        sorted(sf["neighbours"][0]) if sf["neighbours"] else None,
    )


def test_filter_false_reports_same_fields() -> None:
    config = {"traffic_mix": COOP_INDIFF, "duration": 5.0}
    on = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0", config=config))
    off = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0", config=config), filter=False)
    action = np.array([0.5, 0.3], np.float32)
    infos = []
    for env in (on, off):
        env.reset(seed=4)
        for _ in range(3):
            info = env.step(action.copy())[4]
        infos.append(info)
    i_on, i_off = infos
    assert _keys(i_on) == _keys(i_off)
    assert i_on["safety_filter"]["neighbours"], "no neighbours observed: the comparison is vacuous"
    off_sf = i_off["safety_filter"]
    assert off_sf["filter"] is False and off_sf["controller"] == "none"
    assert i_off["trustcbf"]["egos"][0]["controller"] == "none"
    assert off_sf["cbf_intervention_max"] == 0.0
    assert all(np.isnan(n["alpha"]) and np.isnan(n["trust"]) for n in off_sf["neighbours"])
    assert np.isfinite([n["alpha"] for n in i_on["safety_filter"]["neighbours"]]).all()
    # the policy's action is the reference of both, and only the actuator box changes it off
    np.testing.assert_allclose(off_sf["reference"], action, atol=1e-6)
    np.testing.assert_allclose(i_on["safety_filter"]["reference"], action, atol=1e-6)
    a_off = off_sf["filtered_action"][0]
    assert a_off == pytest.approx(0.5, abs=1e-6)  # 2.5 m/s² lies inside the box [-6, 4]
    # filtered action round trip: the physical u of the last frame, normalised
    frame = off_sf["frames"][-1]
    assert frame["u"][0] == pytest.approx(2.5, abs=1e-5)


def test_filter_sets_controller_and_alpha() -> None:
    env = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), controller="fixed", alpha=2.5)
    env.reset(seed=1)
    ego = env.unwrapped.vehicle
    assert ego.controller.config.mode == "fixed" and ego.controller.config.alpha == 2.5
    assert env.unwrapped.config["action_mode"] == "reference"
    info = env.step(np.zeros(2, np.float32))[4]
    assert {n["alpha"] for n in info["safety_filter"]["neighbours"]} <= {2.5}
    # a reset with a new config keeps the filter's keys
    env.reset(seed=1, options={"config": {"controller": "none", "vehicles_count": 3}})
    assert env.unwrapped.vehicle.controller.config.mode == "fixed"


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"controller": "none"}, "filter=False"),
        ({"controller": "trsut"}, "did you mean 'trust'"),
        ({"controller": "tactical"}, "tactical layer drives its own route"),
        ({"controller": "idm"}, "IDM driver ignores the policy"),
        ({"controller": "fixed:3", "alpha": 2.0}, "sets alpha=3.0, but alpha=2.0"),
        ({"controller": "fixed:-1"}, "positive number"),
        ({"alpha": float("nan")}, "alpha"),
        ({"alpha": -1.0}, "alpha"),
        ({"meta_acceleration_mps2": 0.0}, "meta_acceleration_mps2"),
    ],
)
def test_bad_wrapper_settings(kwargs: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), **kwargs)


def test_meta_actions_map_to_reference() -> None:
    env = TrustCBFSafetyFilter(
        gym.make(
            "trustcbf/merge-main-v0",
            config={"action": {"type": "DiscreteMetaAction"}, "vehicles_count": 0},
        ),
        meta_acceleration_mps2=2.0,
    )
    env.reset(seed=0)
    names = {v: k for k, v in env.unwrapped.action_type.actions.items()}
    ego = env.unwrapped.vehicle
    assert ego.lane_index == ("a", "b", 1)
    sf = env.step(names["FASTER"])[4]["safety_filter"]
    assert sf["reference"][0] == pytest.approx(2.0 / 5.0)  # +2 m/s² on the ±5 m/s² scale
    sf = env.step(names["SLOWER"])[4]["safety_filter"]
    assert sf["reference"][0] == pytest.approx(-2.0 / 5.0)
    sf = env.step(names["IDLE"])[4]["safety_filter"]
    assert sf["reference"][0] == 0.0
    env.step(names["LANE_LEFT"])
    assert ego.target_lane_index == ("a", "b", 0)
    for _ in range(15):
        sf = env.step(names["IDLE"])[4]["safety_filter"]
    assert ego.lane_index == ("a", "b", 0)  # the lane change completed on an empty road
    assert len(sf["frames"]) == 3 and sf["reference"].shape == (2,)


def test_rl_ids_registered_idempotently() -> None:
    from gymnasium.envs.registration import registry

    before = {i: registry[i] for i in RL_ENV_IDS}
    register_rl_envs()
    assert all(registry[i] is before[i] for i in RL_ENV_IDS)
    env = gym.make("trustcbf/intersection-rl-v0")
    assert isinstance(env, TrustCBFSafetyFilter)
    assert env.unwrapped.config["action_mode"] == "reference"
    again = gym.make(env.spec)  # the spec rebuilds the same stack (wrapper once)
    assert isinstance(again, TrustCBFSafetyFilter)
    assert not isinstance(again.env, TrustCBFSafetyFilter)


@pytest.mark.parametrize(
    "env_id",
    [
        "trustcbf/merge-rl-v0",
        "trustcbf/merge-main-rl-v0",
        "trustcbf/intersection-rl-v0",
    ],
)
@pytest.mark.parametrize("layer", ["unwrapped", "wrapped"])
def test_check_env_rl_ids(env_id: str, layer: str) -> None:
    env = gym.make(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ±inf observation bounds, "wrapped env" note
        check_env(env.unwrapped if layer == "unwrapped" else env)
    env.close()


def test_highway_env_with_swapped_ego() -> None:
    """The class docstring's recipe for highway-env's own envs."""
    from trustcbf_highway.vehicles.ego import make_ego_vehicle

    class SwapEgo(gym.Wrapper):
        def reset(self, **kwargs):
            obs, info = self.env.reset(**kwargs)
            u = self.env.unwrapped
            old = u.vehicle
            ego = make_ego_vehicle(
                u.road, old.lane_index, old.lane.local_coordinates(old.position)[0],
                old.speed, route=None, scenario="highway",
                config=types.SimpleNamespace(controller="trust", alpha=1.0,
                                             simulation_frequency=u.config["simulation_frequency"]),
            )  # fmt: skip
            u.road.vehicles[u.road.vehicles.index(old)] = ego
            u.controlled_vehicles[0] = ego
            for vid, v in enumerate(u.road.vehicles):
                v.vid = vid
            return u.observation_type.observe(), info

    env = gym.make("highway-v0", config={"action": {"type": "ContinuousAction"}, "duration": 2})
    env = TrustCBFSafetyFilter(SwapEgo(env), controller="fixed", alpha=1.5)
    env.reset(seed=0)
    ego = env.unwrapped.vehicle
    assert ego.controller.config.mode == "fixed" and ego.controller.config.alpha == 1.5
    info = env.step(np.array([1.0, 0.0], np.float32))[4]
    sf = info["safety_filter"]
    assert (
        len(sf["frames"])
        == env.unwrapped.config["simulation_frequency"] // env.unwrapped.config["policy_frequency"]
    )
    assert sf["neighbours"] and all(n["alpha"] == 1.5 for n in sf["neighbours"])
    assert ego.time == pytest.approx(len(sf["frames"]) * ego.sim_dt)  # ego.act once per frame
    env.close()
    # the "highway" profile has no merge-road edges: an ego in the top lane keeps it under a
    # zero action (the merge-main profile's y <= 6 edge pulled it two lanes down in 3 s)
    env = gym.make("highway-v0", config={"action": {"type": "ContinuousAction"}, "duration": 5,
                                         "initial_lane_id": 3, "vehicles_count": 5})  # fmt: skip
    env = TrustCBFSafetyFilter(SwapEgo(env), controller="fixed", alpha=1.5)
    env.reset(seed=0)
    ego = env.unwrapped.vehicle
    y0 = float(ego.position[1])
    assert y0 > 10.0, "the ego must start in the top lane for this check"
    for _ in range(3):
        env.step(np.zeros(2, np.float32))
    assert abs(float(env.unwrapped.vehicle.position[1]) - y0) < 1.0
    env.close()


def test_route_steering_follows_the_profile_not_the_scenario_name() -> None:
    """A profile that lets the route steer gets the projection whatever its name."""
    import dataclasses

    from trustcbf_highway.vehicles.profiles import EGO_PROFILES

    env = TrustCBFSafetyFilter(gym.make("trustcbf/intersection-v0", config={**SHORT}))
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    crossing = dataclasses.replace(EGO_PROFILES["intersection"], name="crossing")
    for profile, steers in ((crossing, True), (EGO_PROFILES["merge"], False),
                            (dataclasses.replace(crossing, route_steers=False), False)):  # fmt: skip
        ego.profile = profile
        env._install()
        assert env._hook.route_steering is steers, profile.name
    env.close()


def test_package_export() -> None:
    assert "TrustCBFSafetyFilter" in trustcbf_highway.__all__
    assert trustcbf_highway.TrustCBFSafetyFilter is TrustCBFSafetyFilter
    assert trustcbf_highway.ActionError is ActionError


# -- the filter owns the steering at the intersection (route projection) -------------------------
def _towards_oncoming_lane(env) -> np.ndarray:
    """Full throttle, steering at a point 10 m ahead on the oncoming exit lane beside the start."""
    u = env.unwrapped
    ego = u.controlled_vehicles[0]
    lane = u.road.network.get_lane(("il0", "o0", 0))
    s, _ = lane.local_coordinates(ego.position)
    d = lane.position(max(s - 10.0, 0.0), 0.0) - ego.position
    err = (np.arctan2(d[1], d[0]) - ego.heading + np.pi) % (2 * np.pi) - np.pi
    return np.array([1.0, float(np.clip(3.0 * err, -1.0, 1.0))])


INTERSECTION_POLICIES = {
    "random": lambda env, rng: rng.uniform(-1.0, 1.0, 2),
    "full_left": lambda env, rng: np.array([1.0, -1.0]),
    "full_right": lambda env, rng: np.array([1.0, 1.0]),
    "toward_oncoming": lambda env, rng: _towards_oncoming_lane(env),
}


@pytest.mark.parametrize("policy", sorted(INTERSECTION_POLICIES))
def test_no_policy_leaves_its_route_or_reaches_another_exit(policy: str) -> None:
    from trustcbf_highway.scenarios.goals import own_exit_reached

    for seed, cars, duration in ((0, 0, 10.0), (1, 4, 5.0)):  # empty road: to the exit
        env = gym.make("trustcbf/intersection-rl-v0",
                       config={"vehicles_count": cars, "duration": duration})  # fmt: skip
        env.reset(seed=seed)
        u = env.unwrapped
        net = u.road.network
        route = u.controlled_vehicles[0].trustcbf_route
        others = [(f"il{k}", f"o{k}", 0) for k in range(4) if (f"il{k}", f"o{k}", 0) != route[-1]]
        rng, done, info = np.random.default_rng(seed), False, {}
        while not done:
            _, _, terminated, truncated, info = env.step(INTERSECTION_POLICIES[policy](env, rng))
            done = terminated or truncated
            ego = u.controlled_vehicles[0]
            off = min(abs(net.get_lane(li).local_coordinates(ego.position)[1]) for li in route)
            assert off < 1.0, (policy, seed, ego.position)  # on its route, near the centre line
            for li in others:
                assert not own_exit_reached(net, ego, [li]), (policy, seed, li)
            assert info["safety_filter"]["route_steering"]
        entry = info["trustcbf"]["egos"][0]
        assert entry["failure"] is None
        assert entry["goal_reached"] == own_exit_reached(net, u.controlled_vehicles[0], route)
        if cars == 0 and policy != "random":  # full throttle on an empty road: at its exit
            assert entry["goal_reached"] and terminated
        env.close()


def test_route_steering_replaces_only_the_steering() -> None:
    env = gym.make("trustcbf/intersection-rl-v0", config={"vehicles_count": 0, "duration": 2.0})
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([0.2, -1.0]))
    sf = info["safety_filter"]
    np.testing.assert_allclose(sf["reference"], [0.2, -1.0], atol=1e-6)  # the policy's, reported
    assert abs(sf["filtered_action"][1]) < 0.1  # the route's (straight approach), not -1
    assert sf["filtered_action"][0] == pytest.approx(0.2, abs=1e-6)  # its acceleration passes
    assert sf["intervention_max"] > 0.9 and sf["cbf_intervention_max"] < 1e-6
    env.close()
    # the policy keeps its steering on the merge roads and without the filter
    merge = gym.make("trustcbf/merge-rl-v0", config={"vehicles_count": 0, "duration": 2.0})
    merge.reset(seed=0)
    assert not merge.step(np.zeros(2))[4]["safety_filter"]["route_steering"]
    merge.close()
    raw = TrustCBFSafetyFilter(gym.make("trustcbf/intersection-v0"), filter=False)
    raw.reset(seed=0)
    assert not raw.step(np.zeros(2))[4]["safety_filter"]["route_steering"]
    raw.close()


@pytest.mark.parametrize(
    "controller, alpha, mode, trust_model, rate",
    [
        ("trust-road", None, "trust", "road", None),
        ("trust", None, "trust", "paper", 1.0),
        ("trust:2", None, "trust", "paper", 2.0),
        ("fixed:3", None, "fixed", "paper", 3.0),
        ("fixed", 2.0, "fixed", "paper", 2.0),
    ],
)
def test_filter_takes_the_controller_vocabulary(controller, alpha, mode, trust_model, rate):
    env = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), controller=controller, alpha=alpha)
    env.reset(seed=0)
    cfg = env.unwrapped.vehicle.controller.config
    assert (cfg.mode, cfg.trust_model) == (mode, trust_model)
    if rate is not None:
        assert cfg.alpha == rate
    assert env.step(np.zeros(2, np.float32))[4]["safety_filter"]["controller"] == mode


def test_rl_ids_filter_with_the_recommended_controller():
    env = gym.make("trustcbf/merge-rl-v0")
    env.reset(seed=0)
    cfg = env.unwrapped.vehicle.controller.config
    assert (cfg.mode, cfg.trust_model) == ("trust", "road")


@pytest.mark.parametrize("env_id", list(RL_ENV_IDS))
@pytest.mark.parametrize("filtered", [False, True])
def test_a_second_filter_is_refused(env_id, filtered):
    with pytest.raises(ConfigError, match="already wrapped in TrustCBFSafetyFilter"):
        TrustCBFSafetyFilter(gym.make(env_id), filter=filtered)
