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
    env.unwrapped.road.time_s = 5.0  # the frame every ego acts in
    for k, e in enumerate(egos):
        e.speed = 0.0
        # published for the previous frame (the rule reads that frame's values)
        e._peer_hist = [(e._frame_time() - 0.1, False, [3.0, 1.0, 2.0, 2.5][k])]
    # ego 1 began first, then 2, 3, 0
    for e in egos:
        e.standing_since = e._peer_hist[0][2]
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
    t, _, since = a._peer_hist[0]
    a._peer_hist = [(t, True, since)]
    _, decision = _pair(a, b)
    assert decision == OTHER_FIRST and int(b.vid) not in a._peer_turn
    env.close()


def test_values_of_this_frame_are_not_read_until_the_next():
    """An ego that acts later in a frame must not see an earlier ego's new ``held``: both read
    the previous frame's (so the pair's two answers use the same inputs)."""
    env, egos = _egos()
    a, b = egos[0], egos[1]
    now = a._frame_time()
    b._peer_hist = [(now - 0.1, False, math.nan), (now, True, 1.0)]  # b already acted this frame
    assert a._shared(b) == (False, pytest.approx(math.nan, nan_ok=True))
    assert a._shared(a) == (False, pytest.approx(math.nan, nan_ok=True))  # nothing published yet
    b._peer_hist = [(now - 0.1, True, 2.0)]
    assert a._shared(b) == (True, 2.0)
    env.close()


def test_the_two_answers_of_every_pair_stay_opposite_in_closed_loop():
    import itertools

    config = {"controller": "tactical", "vehicles_count": 6, "duration": 12.0,
              "controlled_vehicles": 4}  # fmt: skip
    env = gym.make("trustcbf/intersection-v0", config=config)
    env.reset(seed=2)
    egos = list(env.unwrapped.controlled_vehicles)
    pairs = 0
    for _ in range(60):
        _, _, term, trunc, _ = env.step(None)
        for a, b in itertools.combinations(egos, 2):
            da, db = a._peer_last.get(int(b.vid)), b._peer_last.get(int(a.vid))
            if da and db:
                pairs += 1
                assert da == -db, (int(a.vid), int(b.vid), da, db)
        if term or trunc:
            break
    env.close()
    assert pairs > 20
