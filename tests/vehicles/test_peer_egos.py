"""Rules between several tactical egos on highway-env's intersection (vehicles/peer_egos.py)."""

import math

import gymnasium as gym
import pytest

import trustcbf_highway  # noqa: F401  (registers the envs)
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST


def _egos(seed=1):
    config = {"controller": "tactical", "vehicles_count": 0, "duration": 2.0,
              "controlled_vehicles": 4}  # fmt: skip
    env = gym.make("trustcbf/intersection-v0", config=config)
    env.reset(seed=seed)
    return env, list(env.unwrapped.controlled_vehicles)


def _pair(a, b):
    path, s, offset = a._ego_path()
    return a._peer_conflicts(b, path, s, offset)


def test_standing_since_is_set_on_the_first_standing_step_and_cleared_when_moving():
    env, egos = _egos()
    ego = egos[0]
    assert math.isnan(ego.standing_since)
    ego.speed = 0.0
    t0 = float(ego.time)
    ego.act()
    assert ego.standing_since == pytest.approx(t0)
    ego.speed = 3.0
    ego.act()
    assert math.isnan(ego.standing_since)
    env.close()


def test_standing_egos_that_wait_only_for_each_other_follow_one_key():
    """Four egos standing, none held: the one that began standing first goes first against
    every peer it meets, and every pair's two decisions stay opposite."""
    env, egos = _egos()
    for k, e in enumerate(egos):
        e.speed = 0.0
        e.held = False
        e.time = 5.0
        e.standing_since = [3.0, 1.0, 2.0, 2.5][k]  # ego 1 began first, then 2, 3, 0
    order = sorted(egos, key=lambda e: (e.standing_since, int(e.vid)))
    met = 0
    for a in egos:
        for b in egos:
            if a is b:
                continue
            _, decision = _pair(a, b)
            if decision == 0:
                continue  # no conflict between their routes
            met += 1
            first = order.index(a) < order.index(b)
            assert decision == (EGO_FIRST if first else OTHER_FIRST)
            assert a._peer_turn[int(b.vid)] == decision  # kept until the pair is through
    assert met >= 6
    # held by traffic: the pairwise rule decides again, and the kept turn is dropped
    a, b = egos[1], egos[0]
    a.held = True
    _, decision = _pair(a, b)
    assert decision == OTHER_FIRST and int(b.vid) not in a._peer_turn
    env.close()
