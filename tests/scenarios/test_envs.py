"""Environment behaviour: gymnasium contract, info contract, determinism, goals, collisions."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from highway_env.road.lane import StraightLane
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from trustcbf_highway.scenarios import ENV_IDS, describe_env, register_envs
from trustcbf_highway.scenarios.base import ego_at_fault
from trustcbf_highway.scenarios.config import SCENARIO_KEYS
from trustcbf_highway.scenarios.step_info import check_step_info

EGO_KEYS = {
    "ego", "controller", "x_m", "y_m", "heading_rad", "speed_mps", "u", "u_ref", "qp_status",
    "solve_time_us", "fallback", "slack", "nonfinite_inputs", "goal_reached", "crashed", "collision_with",
    "collision_label", "ego_at_fault", "failure", "blocked_by", "stalls", "path_fallbacks",
    "neighbours",
}  # fmt: skip
NEIGHBOUR_KEYS = {
    "id", "label", "h", "alpha", "rho", "rho_d", "rho_theta", "d", "gap_m", "ttc_s", "acting",
}  # fmt: skip

# Runs in this process and in a fresh interpreter: a digest of every step's info and positions.
DIGEST = textwrap.dedent(
    """
    import hashlib, json
    import gymnasium as gym
    import numpy as np

    def episode_digest(env_id, seed, config):
        env = gym.make("trustcbf_highway:" + env_id, config=config)
        _, info = env.reset(seed=seed)
        records = [info["trustcbf"].to_dict()]  # reset info, then [info, positions] per step
        done = False
        while not done:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            road = env.unwrapped.road
            positions = [[v.vid, v.label, *np.round(v.position, 9).tolist()] for v in road.vehicles]
            records.append([info["trustcbf"].to_dict(), positions])
            done = terminated or truncated
        env.close()
        for rec in records:  # wall-clock timings differ between runs; nothing else may
            for ego in (rec[0] if isinstance(rec, list) else rec)["egos"]:
                ego.pop("solve_time_us")
        text = json.dumps(records, sort_keys=True, default=float)
        return hashlib.sha256(text.encode()).hexdigest()
    """
)
DIGEST_CONFIG = {"vehicles_count": 5, "duration": 2.0}


def _digest_fn():
    namespace: dict = {}
    exec(DIGEST, namespace)
    return namespace["episode_digest"]


# -- gymnasium contract -----------------------------------------------------------------------
def test_check_env_passes(env_id, make_env):
    env = make_env(env_id)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env.unwrapped)


def test_render_rgb_array_headless(make_env):
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    for env_id in ("trustcbf/merge-v0", "trustcbf/intersection-v0"):
        env = make_env(env_id, render_mode="rgb_array", vehicles_count=2)
        env.reset(seed=0)
        env.step(env.action_space.sample())
        frame = env.render()
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
        assert frame.shape[0] > 0 and frame.shape[1] > 0 and frame.std() > 0


def test_registration_is_idempotent():
    before = {k: v for k, v in gym.envs.registry.items() if k in ENV_IDS}
    register_envs()
    register_envs()
    assert set(before) == set(ENV_IDS)
    assert all(gym.envs.registry[k] is before[k] for k in ENV_IDS)


# -- info contract ----------------------------------------------------------------------------
def test_info_follows_the_contract(env_id, make_env):
    env = make_env(env_id, vehicles_count=5)
    _, info = env.reset(seed=3)
    assert info["trustcbf"]["time_s"] == 0.0
    _, _, _, _, info = env.step(env.action_space.sample())
    for key in ("speed", "crashed", "action", "rewards"):  # highway-env's own keys stay
        assert key in info
    tc = info["trustcbf"]
    assert set(tc) == {"time_s", "egos", "collisions", "traffic_collisions"}
    assert tc["time_s"] == pytest.approx(1 / env.unwrapped.config["policy_frequency"])
    (ego,) = tc["egos"]
    assert set(ego) == EGO_KEYS
    assert ego["ego"] == 0 and ego["controller"] == "trust"
    assert len(ego["u"]) == len(ego["u_ref"]) == 2
    assert isinstance(ego["goal_reached"], bool) and isinstance(ego["crashed"], bool)
    assert ego["x_m"] == pytest.approx(env.unwrapped.vehicle.position[0])
    road = env.unwrapped.road
    vids = [v.vid for v in road.vehicles]
    assert vids[0] == 0 and road.vehicles[0].label == "ego"
    assert sorted(vids) == list(range(len(vids)))  # unique, egos first
    labels = {v.vid: v.label for v in road.vehicles}
    assert set(labels.values()) <= {"ego", "cooperative", "aggressive", "indifferent"}
    for v in road.vehicles[1:]:
        assert isinstance(v.behavior, str) and isinstance(v.acting, bool)
    for n in ego["neighbours"]:
        assert set(n) >= NEIGHBOUR_KEYS
        assert n["label"] == labels[n["id"]]
    check_step_info(tc)
    check_step_info(tc.to_dict())
    json.dumps(tc.to_dict())  # plain python


def test_info_of_identical_runs_compares_equal_despite_nan_and_timings(make_env):
    infos = []
    for _ in range(2):
        env = make_env("trustcbf/merge-main-v0", controller="none", vehicles_count=6)
        env.reset(seed=5)
        infos.append([env.step(env.action_space.sample())[4]["trustcbf"] for _ in range(2)])
    neighbours = infos[0][-1]["egos"][0]["neighbours"]
    assert neighbours and np.isnan(neighbours[0]["rho"])  # trust fields do not apply
    assert infos[0] == infos[1]
    for indent in (None, 1):  # C and pure-python encoders both write NaN
        text = json.dumps([i.to_dict() for i in infos[0]], indent=indent)
        assert "NaN" in text and "nan" not in text.replace("NaN", "")
        assert np.isnan(json.loads(text)[-1]["egos"][0]["neighbours"][0]["rho"])


def test_several_egos_get_the_first_vids(make_env):
    env = make_env("trustcbf/merge-main-v0", controlled_vehicles=2)
    env.reset(seed=0)
    _, _, _, _, info = env.step(env.action_space.sample())
    assert [e["ego"] for e in info["trustcbf"]["egos"]] == [0, 1]
    road = env.unwrapped.road
    assert [v.label for v in road.vehicles[:2]] == ["ego", "ego"]
    assert all(v.label != "ego" and v.vid >= 2 for v in road.vehicles[2:])


# -- determinism ------------------------------------------------------------------------------
def test_same_seed_same_info_in_process_and_in_a_fresh_interpreter():
    digest = _digest_fn()
    here = {eid: digest(eid, 7, DIGEST_CONFIG) for eid in ENV_IDS}
    assert here == {eid: digest(eid, 7, DIGEST_CONFIG) for eid in ENV_IDS}
    assert digest("trustcbf/merge-v0", 8, DIGEST_CONFIG) != here["trustcbf/merge-v0"]
    # a fresh interpreter: gymnasium imports trustcbf_highway for the "module:id" form
    code = (
        DIGEST
        + f"\nimport json\nprint(json.dumps({{e: episode_digest(e, 7, {DIGEST_CONFIG!r}) for e in {list(ENV_IDS)!r}}}))"
    )
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "PYTHONHASHSEED": "123"}
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, timeout=120
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert json.loads(out.stdout.strip().splitlines()[-1]) == here


def test_autonomous_egos_ignore_the_action(make_env):
    infos = []
    for action in (np.array([1.0, 1.0]), np.array([-1.0, -1.0])):
        env = make_env("trustcbf/merge-v0")
        env.reset(seed=2)
        infos.append(env.step(action.astype(np.float32))[4]["trustcbf"])
    assert infos[0] == infos[1]  # StepInfo equality leaves the timings out; the rest must match
    assert infos[0]["egos"][0]["solve_time_us"] >= 0.0


def test_reference_mode_hands_the_action_to_the_ego(make_env):
    env = make_env("trustcbf/merge-v0", action_mode="reference")
    env.reset(seed=0)
    env.step(np.array([1.0, 0.0], dtype=np.float32))
    ref = env.unwrapped.vehicle.reference_action
    assert ref == {"acceleration": pytest.approx(5.0), "steering": pytest.approx(0.0)}


@pytest.mark.parametrize("diagnose", [True, False])
def test_fixed_alpha_with_diagnose_fixed_reports_road_trust_without_using_it(make_env, diagnose):
    env = make_env(
        "trustcbf/merge-v0", controller="fixed", alpha=5.0, trust_model="road",
        controller_config={"diagnose_fixed": diagnose},
    )  # fmt: skip
    env.reset(seed=0)
    rhos, alphas = [], set()
    for _ in range(15):
        info = env.step(np.zeros(2, dtype=np.float32))[4]
        for nb in info["trustcbf"]["egos"][0]["neighbours"]:
            rhos.append(nb["rho"])
            alphas.add(nb["alpha"])
    assert rhos and alphas == {5.0}
    assert np.isfinite(rhos).all() if diagnose else np.isnan(rhos).all()


# -- episodes ---------------------------------------------------------------------------------
def _run(env, seed=0):
    env.reset(seed=seed)
    return _run_from_here(env)


def test_envs_truncate_at_duration(make_env):
    # merge-v0 of highway-env never truncates; ours must (here: a stuck ego on a blocked ramp)
    env = make_env("trustcbf/merge-v0", duration=1.0, policy_frequency=5)
    steps, terminated, truncated, info = _run(env)
    assert (steps, terminated, truncated) == (5, False, True)
    assert info["trustcbf"]["time_s"] == pytest.approx(1.0)


def test_all_cooperative_merge_ends_merged_without_collision(make_env):
    env = make_env(
        "trustcbf/merge-v0",
        traffic_mix={"cooperative": 1.0},
        vehicles_count=6,
        duration=20.0,
    )
    env.reset(seed=0)
    merged_at = None
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        (ego,) = info["trustcbf"]["egos"]
        if ego["goal_reached"] and merged_at is None:
            merged_at = info["trustcbf"]["time_s"]
        if terminated or truncated:
            break
    assert terminated and not truncated
    # the episode goes on for settle_time (3 s) after the merge
    assert info["trustcbf"]["time_s"] == pytest.approx(merged_at + 3.0)
    assert ego["goal_reached"] and not ego["crashed"]
    assert ego["collision_with"] is None
    assert env.unwrapped.vehicle.lane_index[:2] in (("b", "c"), ("c", "d"))
    assert all(v.label == "cooperative" for v in env.unwrapped.road.vehicles[1:])


def test_settle_time_zero_ends_the_episode_at_the_goal(make_env):
    env = make_env("trustcbf/merge-v0", traffic_mix={"cooperative": 1.0}, vehicles_count=2,
                   duration=20.0, settle_time=0.0)  # fmt: skip
    steps, terminated, truncated, info = _run(env, seed=0)
    assert terminated and info["trustcbf"]["egos"][0]["goal_reached"]
    assert info["trustcbf"]["time_s"] < 15.0


def test_traffic_mix_and_behaviours_are_drawn_from_the_config(make_env):
    env = make_env(
        "trustcbf/merge-v0",
        traffic_mix={"aggressive": 1.0},
        aggressive_behaviors=["brake_check", "cut_in"],
        vehicles_count=8,
    )
    env.reset(seed=1)
    traffic = env.unwrapped.road.vehicles[1:]
    assert traffic and all(v.label == "aggressive" for v in traffic)
    assert {v.behavior for v in traffic} <= {"brake_check", "cut_in"}
    env = make_env("trustcbf/intersection-v0", traffic_mix={"indifferent": 1.0},
                   indifferent_behaviors=["constant"])  # fmt: skip
    env.reset(seed=1)
    assert all(v.behavior == "constant" for v in env.unwrapped.road.vehicles[1:])


def test_intersection_spawns_labelled_traffic_with_fresh_vids(make_env):
    env = make_env("trustcbf/intersection-v0", spawn_probability=1.0, vehicles_count=2,
                   duration=3.0)  # fmt: skip
    env.reset(seed=0)
    seen = set()
    for _ in range(15):
        env.step(env.action_space.sample())
        seen |= {(v.vid, v.label) for v in env.unwrapped.road.vehicles}
    vids = [vid for vid, _ in seen]
    assert len(vids) == len(set(vids)) and max(vids) >= 4
    assert all(label in ("ego", "cooperative", "aggressive", "indifferent") for _, label in seen)


# -- collisions and fault ---------------------------------------------------------------------
def _crash(make_env, dx, speed, behaviour):
    env = make_env(
        "trustcbf/merge-main-v0", controller="idm", vehicles_count=0, duration=4.0,
        traffic_mix={"indifferent": 1.0}, indifferent_behaviors=[behaviour],
    )  # fmt: skip
    env.reset(seed=0)
    base = env.unwrapped
    ego = base.vehicle
    x = float(ego.position[0])
    other = base._add_traffic(("a", "b", 1), x + dx, speed)
    steps, terminated, truncated, info = _run_from_here(env)
    return ego, other, info


def _run_from_here(env):
    steps = 0
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        steps += 1
        if terminated or truncated:
            return steps, terminated, truncated, info


def test_rear_ending_a_stopped_car_is_the_egos_fault(make_env):
    ego, other, info = _crash(make_env, dx=9.0, speed=0.0, behaviour="constant")
    (rec,) = info["trustcbf"]["egos"]
    assert rec["crashed"] and rec["collision_with"] == other.vid == 1
    assert rec["collision_label"] == "indifferent" and rec["ego_at_fault"] is True
    assert not rec["goal_reached"]


def test_being_rear_ended_is_not_the_egos_fault(make_env):
    ego, other, info = _crash(make_env, dx=-9.0, speed=35.0, behaviour="constant")
    (rec,) = info["trustcbf"]["egos"]
    assert rec["crashed"] and rec["collision_with"] == other.vid
    assert rec["ego_at_fault"] is False


class _Body:
    LENGTH, WIDTH = 5.0, 2.0

    def __init__(self, x, y, heading, vx, vy):
        self.position = np.array([x, y], float)
        self.heading = heading
        self.velocity = np.array([vx, vy], float)
        self.lane = StraightLane([-100.0, 0.0], [100.0, 0.0])  # the road frame is x


def test_ego_at_fault_geometry():
    ego = _Body(0, 0, 0.0, 20, 0)
    assert ego_at_fault(ego, _Body(4.8, 0.5, 0.0, 10, 0))  # front hit
    assert not ego_at_fault(ego, _Body(-4.8, 0.2, 0.0, 25, 0))  # rear-ended
    assert not ego_at_fault(ego, _Body(1.0, 2.0, 0.0, 20, -1.5))  # the other swerved in
    assert ego_at_fault(_Body(0, 0, 0.05, 20, 1.0), _Body(1.0, 2.0, 0.0, 20, 0.0))  # ego swerved
    assert not ego_at_fault(ego, _Body(0.5, 3.5, -np.pi / 2, 0, -8))  # crossing car hits its side
    assert ego_at_fault(ego, _Body(3.5, 0.5, np.pi / 2, 0, 8))  # ego drives into its side


def test_a_car_driving_into_a_stopped_ego_is_not_the_egos_fault():
    stopped = _Body(0, 0, 0.0, 0, 0)
    assert not ego_at_fault(stopped, _Body(4.8, 0.3, 0.0, -2.8, 0))  # a car reversing into it
    assert not ego_at_fault(stopped, _Body(3.0, 1.5, -np.pi / 2, 0, -12))  # rams it, crossing
    creeping = _Body(0, 0, 0.0, 0.5, 0)
    assert not ego_at_fault(creeping, _Body(3.0, 1.5, -np.pi / 2, 2.0, -12))  # rammed at speed
    assert ego_at_fault(creeping, _Body(4.8, 0.0, 0.0, 0, 0))  # but it rear-ends a stopped car


def test_fault_uses_the_velocities_the_two_moved_into_contact_with():
    """An ego that creeps into a car and stops in the contact frame still closed on it."""
    stopped_now = _Body(0, 0, 0.0, 0, 0)
    car = _Body(4.9, 0.0, 0.0, 0, 0)
    assert not ego_at_fault(stopped_now, car)
    assert ego_at_fault(stopped_now, car, np.array([0.4, 0.0]), np.zeros(2))
    assert not ego_at_fault(stopped_now, car, np.zeros(2), np.array([-2.8, 0.0]))


@settings(max_examples=200, deadline=None)
@given(
    x=st.floats(-8, 8), y=st.floats(-4, 4), heading=st.floats(-np.pi, np.pi),
    vx=st.floats(-20, 20), vy=st.floats(-20, 20), ego_heading=st.floats(-np.pi, np.pi),
)  # fmt: skip
def test_a_stationary_ego_is_never_at_fault(x, y, heading, vx, vy, ego_heading):
    assume(np.hypot(x, y) > 0.5)
    assert not ego_at_fault(_Body(0, 0, ego_heading, 0, 0), _Body(x, y, heading, vx, vy))


def test_an_obstacle_collision_is_recorded_with_its_label():
    env = gym.make("trustcbf/merge-v0", config={"controller": "idm", "vehicles_count": 0})
    env.reset(seed=0)
    base = env.unwrapped
    ego = base.vehicle
    ego.position = np.array([306.0, 8.0])  # just before the lane-end obstacle
    ego.on_state_update()
    while True:
        _, _, terminated, truncated, info = env.step(env.action_space.sample())
        if terminated or truncated:
            break
    (rec,) = info["trustcbf"]["egos"]
    assert (rec["collision_with"], rec["collision_label"], rec["ego_at_fault"]) == (
        -1,
        "obstacle",
        True,
    )
    env.close()


# -- describe ---------------------------------------------------------------------------------
def test_describe_env_lists_our_and_highway_keys_with_defaults():
    rows = describe_env("trustcbf/intersection-v0")
    keys = [k for k, _, _ in rows]
    assert keys[: len(SCENARIO_KEYS)] == list(SCENARIO_KEYS)
    table = {k: (d, doc) for k, d, doc in rows}
    assert table["vehicles_count"][0] == 6 and table["controller"][0] == "trust"
    assert "simulation_frequency" in table and "initial_vehicle_count" not in table
    assert all(doc for _, doc in table.values())
    assert describe_env("trustcbf/merge-v0")[0][0] == "controller"
