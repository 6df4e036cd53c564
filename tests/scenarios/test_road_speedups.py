"""The per-frame shortcuts of our road and egos change no result.

* leader/follower search memoised during ``road.act`` (lane tables) == highway-env's search;
* the vectorised collision pre-check keeps every pair highway-env's own pre-check lets through,
  in highway-env's order;
* egos that build their info only on the last frame of a policy step report the same info.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from highway_env.road.road import Road

from trustcbf_highway.vehicles.ego import IDMEgoVehicle, TrustCBFVehicle


def _env(env_id: str, **config):
    env = gym.make(env_id, config={"vehicles_count": 12, "duration": 3.0, **config})
    env.reset(seed=5)
    return env


def _lane_indices(road):
    return [
        (a, b, k)
        for a, to in road.network.graph.items()
        for b, lanes in to.items()
        for k in range(len(lanes))
    ]


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/intersection-v0"])
def test_memoised_neighbour_search_is_highway_envs(env_id):
    env = _env(env_id)
    for _ in range(4):
        env.step(np.zeros(2))
        road = env.unwrapped.road
        road._neighbour_memo, road._lane_tables = {}, {}  # as inside road.act
        try:
            for v in road.vehicles:
                for lane in [None, *_lane_indices(road)]:
                    want = Road.neighbour_vehicles(road, v, lane)
                    got = road.neighbour_vehicles(v, lane)
                    assert got[0] is want[0] and got[1] is want[1]
                    assert road.neighbour_vehicles(v, lane) == got  # memo hit
        finally:
            road._neighbour_memo, road._lane_tables = None, {}
    env.close()


def _precheck_passes(a, b, dt) -> bool:
    """highway-env's spherical pre-check (RoadObject._is_colliding)."""
    bound = (a.diagonal + b.diagonal) / 2 + a.speed * dt
    return not np.linalg.norm(b.position - a.position) > bound


def _highway_pairs(road):
    vs = road.vehicles
    out = []
    for i, a in enumerate(vs):
        out += [(a, b) for b in vs[i + 1 :]]
        out += [(a, b) for b in road.objects]
    return out


@pytest.mark.parametrize("env_id", ["trustcbf/merge-v0", "trustcbf/intersection-v0"])
def test_collision_pairs_keep_every_pair_highway_env_checks(env_id):
    env = _env(env_id, vehicles_count=16)
    dt = env.unwrapped.dt
    rng = np.random.default_rng(0)
    for step in range(6):
        road = env.unwrapped.road
        if step >= 3:  # pile some cars together: many pairs near the bound
            for v in road.vehicles[1:6]:
                v.position = road.vehicles[0].position + rng.uniform(-6, 6, size=2)
        full = _highway_pairs(road)
        kept = road._pairs_in_reach(dt)
        index = {(id(a), id(b)): k for k, (a, b) in enumerate(full)}
        order = [index[(id(a), id(b))] for a, b in kept]
        assert order == sorted(order)  # a subsequence of highway-env's order
        needed = {(id(a), id(b)) for a, b in full if _precheck_passes(a, b, dt)}
        assert needed <= {(id(a), id(b)) for a, b in kept}
        if step >= 3:
            assert needed
        env.step(np.zeros(2))
    env.close()


def _infos(env_id: str, controller: str, **config) -> list:
    env = gym.make(
        env_id, config={"vehicles_count": 6, "duration": 2.0, "controller": controller, **config}
    )
    env.reset(seed=2)
    out = []
    for _ in range(10):
        *_, info = env.step(np.zeros(2))
        out.append(info["trustcbf"])  # StepInfo equality leaves solve_time_us out
    env.close()
    return out


@pytest.mark.parametrize(
    ("env_id", "controller"),
    [("trustcbf/merge-v0", "trust"), ("trustcbf/intersection-v0", "idm")],
)
def test_info_built_on_the_last_frame_only_is_the_same(monkeypatch, env_id, controller):
    fast = _infos(env_id, controller, trust_model="road")
    always = property(lambda self: True, lambda self, value: None)  # every frame records
    monkeypatch.setattr(TrustCBFVehicle, "record_info", always, raising=False)
    monkeypatch.setattr(IDMEgoVehicle, "record_info", always, raising=False)
    slow = _infos(env_id, controller, trust_model="road")
    assert fast == slow
    assert any(ego["neighbours"] for info in fast for ego in info["egos"])
