"""Merge glue of the tactical layer: the gap choice as the layer's order, and the merge egos."""

import gymnasium as gym
import numpy as np
import pytest

from trustcbf_highway.control.gaps import GapConfig
from trustcbf_highway.control.tactical import EGO_FIRST, OTHER_FIRST, ConflictSet, TacticalConfig
from trustcbf_highway.control.tactical_controller import TacticalScene
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.registry import register_envs
from trustcbf_highway.vehicles.merge_gaps import GapOrder, MergeTacticalEgoVehicle


def _conflicts(cars, other_in):
    n = len(cars)
    return ConflictSet.build(car=cars, ego_in=np.full(n, 30.0), ego_out=np.full(n, 37.0),
                             other_in=other_in, other_out=np.asarray(other_in) + 7.0)  # fmt: skip


def test_gap_order_sets_the_order_of_target_lane_cars_from_the_chosen_gap():
    go = GapOrder(TacticalConfig(), GapConfig())
    # neighbours 0..2: 0 and 2 in the target lane (lead 20 m ahead, lag 15 m behind), 1 elsewhere
    go.prepare(210.0, [0, 2], [230.0, 195.0], [20.0, 20.0], [10, 11], (230.0, 300.0))
    c = _conflicts([0, 1, 2], [5.0, 40.0, 40.0])
    trusted = go.decide(c, 20.0, np.full(3, 20.0), np.array([0.0, 0.0, 0.9]))
    assert go.last_choice.lead_id == 10 and go.last_choice.lag_id == 11
    assert trusted.order[0] == OTHER_FIRST and trusted.order[2] == EGO_FIRST
    # the car outside the target lane keeps the layer's own order
    plain = GapOrder(TacticalConfig()).crossing.decide(c, 20.0, np.full(3, 20.0),
                                                       np.array([0.0, 0.0, 0.9]))  # fmt: skip
    assert trusted.order[1] == plain.order[1]
    # a distrusted gap-closer as lag: the ego goes behind it
    go.reset()
    go.prepare(210.0, [0, 2], [230.0, 195.0], [20.0, 20.0], [10, 11], (230.0, 300.0))
    distrusted = go.decide(c, 20.0, np.full(3, 20.0), np.array([0.0, 0.0, -0.9]))
    assert distrusted.order[2] == OTHER_FIRST
    assert go.last_choice.lead_id == 11


def test_gap_order_without_preparation_is_the_layers_order():
    go = GapOrder(TacticalConfig())
    c = _conflicts([0], [5.0])
    res = go.decide(c, 10.0, np.array([10.0]), np.array([0.0]))
    ref = GapOrder(TacticalConfig()).crossing.decide(c, 10.0, np.array([10.0]), np.array([0.0]))
    assert res.order.tolist() == ref.order.tolist()
    assert go.last_choice is None


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/merge-main-v0"])
def test_merge_envs_build_the_merge_ego_and_report_stalls(env_id):
    register_envs()
    env = gym.make(env_id, config={"controller": "tactical", "duration": 1.0,
                                   "controller_config": {"gaps": {"hysteresis": 2.0}}})  # fmt: skip
    env.reset(seed=0)
    ego = env.unwrapped.controlled_vehicles[0]
    assert isinstance(ego, MergeTacticalEgoVehicle)
    assert ego.gap_config.hysteresis == 2.0
    _, _, _, _, info = env.step(None)
    assert "stalls" in ego.last_info
    if env_id == "trustcbf/merge-v0":
        assert isinstance(ego.controller.order, GapOrder)
        assert "gap" in ego.last_info
    env.close()


def test_bad_gap_key_is_named():
    register_envs()
    cfg = {"controller": "tactical", "duration": 1.0,
           "controller_config": {"gaps": {"hystersis": 1}}}  # fmt: skip
    with pytest.raises(ConfigError, match="unknown key 'hystersis' in GapConfig"):
        gym.make("trustcbf/merge-v0", config=cfg).reset(seed=0)


@pytest.mark.parametrize("bad", [5, "far", [("hysteresis", 2.0)]])
def test_gaps_that_are_not_a_mapping_are_named(bad):
    from trustcbf_highway.vehicles.merge_gaps import _gap_config

    with pytest.raises(ConfigError, match=r"controller_config\['gaps'\] must be a mapping"):
        _gap_config(bad)


def test_gaps_defaults_sit_under_the_users_and_a_gap_config_is_taken_as_given():
    from trustcbf_highway.vehicles.merge_gaps import MERGE_GAP_DEFAULTS, _gap_config

    assert _gap_config(None).follow_from_x_m == MERGE_GAP_DEFAULTS["follow_from_x_m"]
    assert _gap_config({"hysteresis": 2.0}).follow_from_x_m == MERGE_GAP_DEFAULTS["follow_from_x_m"]
    assert _gap_config({"follow_from_x_m": None}).follow_from_x_m is None
    mine = GapConfig(hysteresis=2.0)
    assert _gap_config(mine) is mine


def test_braking_ahead_of_the_gap_is_not_giving_way():
    from trustcbf_highway.control.controller import Neighbours
    from trustcbf_highway.control.dynamics import KinematicBicycle
    from trustcbf_highway.vehicles.merge_gaps import MergeTacticalController

    ctrl = MergeTacticalController(KinematicBicycle(), {"mode": "trust"}, TacticalConfig())
    # car 5 is the chosen gap's lead, car 6 its lag; both drive along +x and brake at 2 m/s²
    y = np.array([[240.0, 4.0, 20.0, 0.0], [200.0, 4.0, 20.0, 0.0]])
    nb = Neighbours(ids=np.array([5, 6]), y=y, y_hat=np.zeros((2, 4)), radius=np.zeros(2),
                    uncertain=True, accel=np.array([[-2.0, 0.0], [-2.0, 0.0]]),
                    accel_nominal=np.zeros((2, 2)), extras={})  # fmt: skip
    scene = TacticalScene(ConflictSet.empty(), np.array([20.0, 20.0]))
    heading = np.array([[1.0, 0.0], [1.0, 0.0]])
    assert ctrl.give_way_direction(nb, heading).tolist() == [[-1.0, 0.0], [-1.0, 0.0]]
    ctrl.speed_up_ids = frozenset({5})
    assert ctrl.give_way_direction(nb, heading).tolist() == [[1.0, 0.0], [-1.0, 0.0]]
    rho = None
    for _ in range(30):  # 2 s of the same braking
        rho = ctrl._trust(nb, scene, 1.0 / 15.0)
    assert rho[0] < 0.0 < rho[1]  # the lead's braking is distrusted, the lag's trusted
    ctrl.reset()
    assert ctrl.speed_up_ids == frozenset()


def test_main_road_ego_lets_distrusted_mergers_go_first_and_trusted_ones_not():
    register_envs()
    seen = {}
    for model in ("pessimistic", "optimistic"):
        env = gym.make("trustcbf/merge-main-v0", config={
            "controller": "tactical", "trust_model": model, "duration": 1.0})  # fmt: skip
        env.reset(seed=0)
        ego = env.unwrapped.controlled_vehicles[0]
        counts, leaders = [], []
        for _ in range(5):
            env.step(None)
            counts.append(ego.last_info["mergers_first"])
            leaders.append(ego._virtual_leader)  # the nearest merger first: (gap, speed)
        seen[model] = (max(counts), any(vl is not None for vl in leaders))
        env.close()
    assert seen["pessimistic"][0] >= 1 and seen["pessimistic"][1]
    assert seen["optimistic"] == (0, False)


@pytest.mark.parametrize(
    ("role", "chooses_gap", "watches_mergers"),
    [("ramp", True, False), ("main-road", False, True), ("junction", False, False)],
)
def test_the_profile_role_not_its_name_decides_what_the_merge_ego_does(
    role, chooses_gap, watches_mergers
):
    import dataclasses

    from trustcbf_highway.vehicles.merge_profile import MERGE_PROFILE

    register_envs()
    env = gym.make("trustcbf/merge-v0", config={"duration": 1.0})
    env.reset(seed=0)
    road = env.unwrapped.road
    profile = dataclasses.replace(MERGE_PROFILE, name="another-ramp", tactical_role=role)
    lane_index = ("j", "k", 0)
    lane = road.network.get_lane(lane_index)
    ego = MergeTacticalEgoVehicle(road, lane.position(30.0, 0.0), lane.heading_at(30.0), 20.0,
                                  lane_index, scenario=profile)  # fmt: skip
    assert ego.scenario == "another-ramp"
    assert (ego.chooses_gap, ego.watches_mergers) == (chooses_gap, watches_mergers)
    assert isinstance(ego.controller.order, GapOrder) is chooses_gap
    ego.act(None)
    assert ("gap" in ego.last_info) is chooses_gap
    assert ("mergers_first" in ego.last_info) is watches_mergers
    env.close()


def test_the_gap_reference_starts_at_follow_from_x(monkeypatch):
    """Before ``follow_from_x_m`` the ramp ego keeps its own reference (IDM); from it on, the
    chosen gap's reference decides (here a stub gap reference that brakes at 2 m/s²)."""
    import trustcbf_highway.vehicles.merge_gaps as mg

    register_envs()
    monkeypatch.setattr(mg, "gap_reference", lambda *a, **k: (-2.0, 0.0, 0.0))

    def reference(follow_from):
        config = {"controller": "tactical", "duration": 5.0,
                  "controller_config": {"gaps": {"follow_from_x_m": follow_from}}}  # fmt: skip
        env = gym.make("trustcbf/merge-v0", config=config)
        env.reset(seed=0)
        ego = env.unwrapped.controlled_vehicles[0]
        for _ in range(3):
            env.step(None)
        go = ego._gap_order()
        assert go is not None and go.last_choice is not None and ego._merging()
        x = float(ego.position[0])
        u = ego.reference_input()
        base = super(mg.MergeTacticalEgoVehicle, ego).reference_input()
        env.close()
        return x, u, base

    x, u, base = reference(None)
    assert u[0] == pytest.approx(-2.0)  # the gap reference from the ramp's start
    _, u, base = reference(x + 50.0)
    assert u[0] == pytest.approx(base[0]) and base[0] > -2.0  # not yet: the ego's own
    _, u, _ = reference(x - 50.0)
    assert u[0] == pytest.approx(-2.0)  # past the start: the gap's
    with pytest.raises(ConfigError, match="follow_from_x"):
        GapConfig(follow_from_x_m="far")
