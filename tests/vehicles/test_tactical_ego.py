"""The tactical ego on highway-env's intersection: wiring, yielding ownership, bad input."""

import gymnasium as gym
import numpy as np
import pytest

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.analysis.runner import parse_controller
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.tactical_ego import TacticalEgoVehicle


def _env(**cfg):
    config = {"controller": "tactical", "vehicles_count": 3, "duration": 2.0, **cfg}
    env = gym.make("trustcbf/intersection-v0", config=config)
    env.reset(seed=1)
    return env, env.unwrapped, env.unwrapped.controlled_vehicles[0]


def test_tactical_ego_runs_and_reports_stalls():
    env, u, ego = _env()
    assert isinstance(ego, TacticalEgoVehicle)
    _, _, _, _, info = env.step(None)
    e = info["trustcbf"]["egos"][0]
    assert e["stalls"] == 0 and e["path_fallbacks"] == 0
    assert e["qp_status"] in ("optimal", "relaxed")
    assert all("order" in n for n in e["neighbours"] if n["relevant"])
    env.close()


def test_regulated_road_no_longer_sets_the_ego_target_speed():
    env, u, ego = _env()
    before = ego.target_speed
    ego.target_speed = 0.0  # what RegulatedRoad.enforce_road_rules does to a yielding car
    assert ego.target_speed == before > 0
    u.road.enforce_road_rules()
    assert ego.target_speed == before
    env.close()


def test_a_car_without_a_lane_never_raises_and_is_counted():
    env, u, ego = _env()
    car = next(v for v in u.road.vehicles if v is not ego)
    car.lane_index = ("nowhere", "at-all", 0)
    car.position = ego.position + np.array([3.0, 12.0])
    ego.act()
    assert ego.path_fallbacks >= 1
    assert ego.last_info["path_fallbacks"] >= 1
    env.close()


@pytest.mark.parametrize("model", ["optimistic", "pessimistic", "oracle"])
def test_ablations_build(model):
    env, u, ego = _env(trust_model=model)
    assert ego.controller.trust_model == model
    env.step(None)
    env.close()


def test_bad_settings_name_the_key():
    with pytest.raises(ConfigError, match="unknown key 'stop_brake'.*stop_brake_mps2"):
        _env(controller_config={"tactical": {"stop_brake": 4.0}})
    with pytest.raises(ConfigError, match="trust_model 'oracle' needs a tactical controller"):
        gym.make("trustcbf/intersection-v0", config={"controller": "fixed", "trust_model": "oracle"})


def test_controller_names():
    assert parse_controller("tactical").env_config() == {"controller": "tactical",
                                                         "trust_model": "road"}  # fmt: skip
    assert parse_controller("tactical-oracle").env_config()["trust_model"] == "oracle"
    assert parse_controller("tactical-fixed:2").env_config() == {
        "controller": "tactical-fixed", "trust_model": "road", "alpha": 2.0}  # fmt: skip
    with pytest.raises(ConfigError, match="needs its rate"):
        parse_controller("tactical-fixed")
    with pytest.raises(ConfigError, match="did you mean 'tactical'"):
        parse_controller("tactcal")


def test_four_egos_decide_every_pair_oppositely_on_their_true_routes():
    env, u, _ = _env(controlled_vehicles=4, vehicles_count=0, duration=4.0)
    egos = u.controlled_vehicles
    seen = 0
    for _ in range(30):
        env.step(None)
        for a in egos:
            for b in egos:
                if a is b or int(b.vid) not in a._peer_last or int(a.vid) not in b._peer_last:
                    continue  # (one ego may already have left the widened zone the other sees)
                seen += 1
                # the two egos' decisions on their pair are always opposite (peer rule)
                assert a._peer_last[int(b.vid)] == -b._peer_last[int(a.vid)]
    assert seen > 0
    # an exit lane's end does not lead back into the approach beside it
    assert egos[0].table.next_lanes(("il0", "o0", 0)) == []
    env.close()


def test_the_intersection_ego_clears_at_the_acceleration_its_order_assumes():
    """The order's t_clear assumes ``ego_accel_mps2`` (4 m/s² at the intersection, the bicycle's
    a_max); while the last decision took every conflict first, the reference accelerates at
    nearly that much up to the desired speed — otherwise at the IDM's 3 m/s² with δ = 4."""
    from types import SimpleNamespace

    from trustcbf_highway.vehicles.tactical_ego import INTERSECTION_TACTICAL_DEFAULTS

    env, u, ego = _env()
    assert ego.tactical_config.ego_accel_mps2 == INTERSECTION_TACTICAL_DEFAULTS["ego_accel_mps2"]
    assert ego.tactical_config.ego_accel_mps2 <= ego.dynamics.a_max
    ego.speed = 0.7 * ego.target_speed
    ego._path_leader = (np.inf, 0.0)
    ego.last_decision = SimpleNamespace(car_order=np.array([1, 0, 1]))
    clearing = ego.reference_input()[0]
    ego.last_decision = SimpleNamespace(car_order=np.array([1, -1, 1]))
    waiting = ego.reference_input()[0]
    assert clearing > 0.9 * ego.tactical_config.ego_accel_mps2
    assert waiting == pytest.approx(3.0 * (1 - 0.7**4), rel=1e-3)
    env.close()
    env, u, ego = _env(controller_config={"tactical": {"ego_accel_mps2": 2.5}})
    assert ego.tactical_config.ego_accel_mps2 == 2.5  # the user's value wins
    assert ego.tactical_config.backstop_kappa == INTERSECTION_TACTICAL_DEFAULTS["backstop_kappa"]
    assert ego.nominal_model.yield_to_ego_is_evidence  # a car held for this ego gives way
    env.close()


def test_a_slow_car_whose_lane_leader_is_the_ego_is_passed_first():
    """A car crawling up behind the ego on its own lane cannot reach a conflict before the ego
    has left that lane: the ego goes first through its conflicts (forced, like a peer's
    order); a car that moves on at speed, or whose leader is another car, is not forced."""
    env, u, ego = _env()
    car = next(v for v in u.road.vehicles if v is not ego)
    lane = u.road.network.get_lane(car.lane_index)
    s, _ = lane.local_coordinates(car.position)
    ego.position = lane.position(s + 9.0, 0.0)  # 9 m ahead of the car, on its lane
    car.speed = 1.0
    assert ego._waits_behind_ego(car)
    car.speed = 6.0
    assert not ego._waits_behind_ego(car)
    car.speed = 1.0
    ego.position = lane.position(s - 30.0, 0.0)  # behind it: not its leader
    assert not ego._waits_behind_ego(car)
    env.close()


def _route_point(ego, ahead_m):
    """Position and heading of the ego's route ``ahead_m`` metres ahead of it."""
    path, s, offset = ego._ego_path()
    rs = ego._samples()
    k = int(np.searchsorted(rs.s, offset + s + ahead_m))
    return rs.xy[k], rs.heading[k]


def test_a_slow_car_whose_body_is_on_the_ego_route_is_an_obstacle_and_one_beside_it_is_not():
    env, u, ego = _env(vehicles_count=2)
    assert ego.tactical_config.obstacle_speed_mps == 1.0  # INTERSECTION_TACTICAL_DEFAULTS
    car = next(v for v in u.road.vehicles if v is not ego)
    p, psi = _route_point(ego, 12.0)
    normal = np.array([-np.sin(psi), np.cos(psi)])
    car.speed = 0.0
    car.heading = psi + np.pi / 2  # across the route
    car.position = p.copy()
    scene, _ = ego._scene([car])
    # the ego's front (+2.5 m, margin 0.3 m) meets the crossing car's side (1 m) ~3.8 m early
    assert scene.obstacle_m[0] == pytest.approx(12.0 - 3.8, abs=0.6)
    car.position = p + 4.0 * normal  # 4 m beside the route: 1.3 + 2.5 < 4
    assert np.isinf(ego._scene([car])[0].obstacle_m[0])
    car.position = p.copy()
    car.speed = 3.0  # a moving car is the order's business
    assert np.isinf(ego._scene([car])[0].obstacle_m[0])
    env.close()


def test_obstacles_are_off_unless_configured():
    env, u, ego = _env(vehicles_count=2, controller_config={"tactical": {"obstacle_speed_mps": None}})
    car = next(v for v in u.road.vehicles if v is not ego)
    car.speed, car.position = 0.0, _route_point(ego, 12.0)[0].copy()
    assert ego._scene([car])[0].obstacle_m is None
    env.close()


def test_a_users_backstop_kappa_below_the_default_reach_kappa_is_accepted():
    env, u, ego = _env(controller_config={"tactical": {"backstop_kappa": 1.5}})
    assert ego.tactical_config.backstop_kappa == 1.5
    assert ego.tactical_config.backstop_kappa_reach == 1.5
    env.close()


@pytest.mark.parametrize(
    ("env_id", "scenario", "merge_ego", "junction_defaults"),
    [
        ("trustcbf/merge-v0", "merge", True, False),
        ("trustcbf/merge-main-v0", "merge-main", True, False),
        ("trustcbf/merge-main-v0", "highway", False, False),
        ("trustcbf/intersection-v0", "intersection", False, True),
    ],
)
def test_make_tactical_ego_follows_the_profiles_tactical_role(
    env_id, scenario, merge_ego, junction_defaults
):
    """The profile's ``tactical_role`` picks the ego: the merge ego for ``"ramp"`` and
    ``"main-road"``, this ego with the junction's layer defaults for ``"junction"`` and with the
    layer's own for ``"lanes"``."""
    from types import SimpleNamespace

    from trustcbf_highway.control.tactical import TacticalConfig
    from trustcbf_highway.vehicles.merge_gaps import MergeTacticalEgoVehicle
    from trustcbf_highway.vehicles.tactical_ego import (
        INTERSECTION_TACTICAL_DEFAULTS,
        make_tactical_ego,
    )

    env = gym.make(env_id)
    env.reset(seed=0)
    road, old = env.unwrapped.road, env.unwrapped.controlled_vehicles[0]
    config = SimpleNamespace(controller="tactical", alpha=1.0, trust_model="road",
                             controller_config={}, solver=None)  # fmt: skip
    ego = make_tactical_ego(road, old.position, old.heading, old.speed, old.lane_index, None,
                            scenario=scenario, config=config, dt=1 / 15)  # fmt: skip
    assert ego.scenario == scenario
    assert isinstance(ego, MergeTacticalEgoVehicle) is merge_ego
    own = TacticalConfig().ego_accel_mps2
    junction = INTERSECTION_TACTICAL_DEFAULTS["ego_accel_mps2"]
    assert own != junction  # the check below tells the two apart
    assert ego.tactical_config.ego_accel_mps2 == (junction if junction_defaults else own)
    env.close()
