"""The group liveness rule between egos (control/peer_liveness.py) on hand-built inputs."""

import itertools
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.control.crossing_order import peer_order
from trustcbf_highway.control.peer_liveness import (
    PeerLivenessConfig,
    stall_turn,
    standing_since,
)
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST, TacticalConfig
from trustcbf_highway.errors import ConfigError

_CFG = PeerLivenessConfig()
_TAC = TacticalConfig()


def test_standing_since_starts_keeps_and_resets():
    assert math.isnan(standing_since(math.nan, 3.0, 2.0, _CFG))  # moving
    assert standing_since(math.nan, 3.0, 0.1, _CFG) == 3.0  # first standing step
    assert standing_since(3.0, 5.0, 0.0, _CFG) == 3.0  # kept while standing
    assert math.isnan(standing_since(3.0, 5.0, 0.6, _CFG))  # moves again
    assert math.isnan(standing_since(3.0, 5.0, math.nan, _CFG))  # no reading: not standing


def test_the_ego_that_stood_longer_goes_first_then_the_lower_id():
    assert stall_turn(1.0, 2.0, 4.0, 7, 3, _CFG) == EGO_FIRST
    assert stall_turn(2.0, 1.0, 4.0, 3, 7, _CFG) == OTHER_FIRST
    # began standing on the same step: the lower id
    assert stall_turn(2.0, 2.0, 4.0, 3, 7, _CFG) == EGO_FIRST
    assert stall_turn(2.0, 2.0, 4.0, 7, 3, _CFG) == OTHER_FIRST


def test_the_rule_stays_out_of_moving_fresh_and_held_pairs():
    assert stall_turn(math.nan, 1.0, 4.0, 1, 2, _CFG) == 0  # the ego moves
    assert stall_turn(1.0, math.nan, 4.0, 1, 2, _CFG) == 0  # the other moves
    assert stall_turn(3.5, 3.6, 4.0, 1, 2, _CFG) == 0  # neither has stood 1 s yet
    assert stall_turn(3.0, 3.6, 4.0, 1, 2, _CFG) == EGO_FIRST  # one has
    # an ego held by traffic cannot go: the pairwise rule (it goes second there) decides
    assert stall_turn(1.0, 2.0, 4.0, 1, 2, _CFG, held_ego=True) == 0
    assert stall_turn(1.0, 2.0, 4.0, 1, 2, _CFG, held_other=True) == 0


_since = st.one_of(st.just(math.nan), st.sampled_from([0.0, 0.5, 1.0, 1.5]), st.floats(0, 5))


@given(_since, _since, st.floats(0, 6), st.booleans(), st.booleans())
def test_the_rule_is_antisymmetric(s1, s2, now, h1, h2):
    a = stall_turn(s1, s2, now, 1, 2, _CFG, held_ego=h1, held_other=h2)
    b = stall_turn(s2, s1, now, 2, 1, _CFG, held_ego=h2, held_other=h1)
    assert a == -b


@given(st.lists(st.tuples(_since, st.booleans()), min_size=3, max_size=4), st.floats(0, 6))
def test_a_group_never_waits_in_a_cycle(egos, now):
    """Where the rule applies its pairwise answers come from one key per ego: no cycle
    A → B → C → A, and the ego with the smallest key goes first against every peer it meets."""
    n = len(egos)
    first = {(i, j) for i, j in itertools.permutations(range(n), 2)
             if stall_turn(egos[i][0], egos[j][0], now, i, j, _CFG, held_ego=egos[i][1],
                           held_other=egos[j][1]) == EGO_FIRST}  # fmt: skip
    for cycle in itertools.permutations(range(n), 3):
        a, b, c = cycle
        assert not {(a, b), (b, c), (c, a)} <= first
    if len(egos) == 4:
        for cycle in itertools.permutations(range(4)):
            a, b, c, d = cycle
            assert not {(a, b), (b, c), (c, d), (d, a)} <= first


def test_a_tie_window_would_not_be_transitive():
    """Why there is no tie window: "within 0.2 s, then the lower id" orders three egos that
    began standing 0.15 s apart in a cycle; the key (start time, id) cannot."""

    def windowed(s_e, s_o, i, j, tie=0.2):
        if abs(s_e - s_o) <= tie:
            return EGO_FIRST if i < j else OTHER_FIRST
        return EGO_FIRST if s_e < s_o else OTHER_FIRST

    since = {3: 0.0, 2: 0.15, 1: 0.3}
    beats = {(i, j) for i, j in itertools.permutations(since, 2)
             if windowed(since[i], since[j], i, j) == EGO_FIRST}  # fmt: skip
    assert {(2, 3), (1, 2), (3, 1)} <= beats  # 2 before 3, 1 before 2, 3 before 1: a cycle
    ours = {(i, j) for i, j in itertools.permutations(since, 2)
            if stall_turn(since[i], since[j], 2.0, i, j, _CFG) == EGO_FIRST}  # fmt: skip
    assert ours == {(3, 2), (3, 1), (2, 1)}


def test_peer_order_takes_the_turn_after_commitment_and_held():
    # the arrival rule alone: the nearer ego goes first
    assert peer_order(4.0, 12.0, 0.0, 0.0, 0, 1, 2, _TAC) == EGO_FIRST
    # the group rule's turn replaces it ...
    assert peer_order(4.0, 12.0, 0.0, 0.0, 0, 1, 2, _TAC, turn=OTHER_FIRST) == OTHER_FIRST
    assert peer_order(12.0, 4.0, 0.0, 0.0, 0, 2, 1, _TAC, turn=EGO_FIRST) == EGO_FIRST
    # ... but not an ego that can no longer stop, nor the held rule
    assert peer_order(0.5, 12.0, 3.0, 0.0, 0, 1, 2, _TAC, turn=OTHER_FIRST) == EGO_FIRST
    assert peer_order(4.0, 12.0, 0.0, 0.0, 0, 1, 2, _TAC, held_other=True,
                      turn=OTHER_FIRST) == EGO_FIRST  # fmt: skip


def test_bad_settings_name_the_key():
    with pytest.raises(ConfigError, match="min_stand_s"):
        PeerLivenessConfig(min_stand_s=-1.0)
    with pytest.raises(ConfigError, match="stand_speed_mps"):
        PeerLivenessConfig.from_dict({"stand_speed_mps": 0.0})
    with pytest.raises(ConfigError, match="unknown key 'min_stand'"):
        PeerLivenessConfig.from_dict({"min_stand": 1.0})
