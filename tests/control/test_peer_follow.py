"""Following another ego through a merge (control/peer_follow.py) on hand-built conflicts."""

import math

import numpy as np
import pytest

from trustcbf_highway.control.peer_follow import merge_follow_gap
from trustcbf_highway.control.tactical_config import EGO_FIRST, OTHER_FIRST

# a left turn and a straight route that run into one exit lane: the merge node is 14 m ahead of
# the ego and 6 m ahead of the other ego; their one (widened) conflict ends 3.5 / 3 m past it
_MERGE = {"ego_to_merge": 14.0, "other_to_merge": 6.0}
_OUT = {"ego_out": np.array([17.5]), "other_out": np.array([9.0])}


def test_the_second_ego_follows_the_first_once_it_is_inside():
    gap = merge_follow_gap(other_in=np.array([-1.0]), decision=OTHER_FIRST, **_OUT, **_MERGE)
    assert gap == pytest.approx(8.0)  # 14 − 6 m, centre to centre along the merged route


def test_no_follow_for_the_first_ego_before_entry_or_from_behind():
    inside = np.array([-1.0])
    assert math.isnan(merge_follow_gap(other_in=inside, decision=EGO_FIRST, **_OUT, **_MERGE))
    # the other has not reached the merge conflict: the stopping row (stop line) is freer
    assert math.isnan(merge_follow_gap(other_in=np.array([2.0]), decision=OTHER_FIRST,
                                       **_OUT, **_MERGE))  # fmt: skip
    # the other is behind the ego on the merged route
    assert math.isnan(merge_follow_gap(_OUT["ego_out"], inside, _OUT["other_out"], 6.0, 14.0,
                                       OTHER_FIRST))  # fmt: skip


def test_no_follow_where_the_routes_cross_before_they_merge():
    # a second conflict that ends 8 m before the merge node on the ego's route: a crossing
    ego_out = np.array([6.0, 17.5])
    other_out = np.array([4.0, 9.0])
    assert math.isnan(merge_follow_gap(ego_out, np.array([-1.0, -1.0]), other_out, 14.0, 6.0,
                                       OTHER_FIRST))  # fmt: skip
    # routes that share no lane
    assert math.isnan(merge_follow_gap(other_in=np.array([-1.0]), decision=OTHER_FIRST,
                                       ego_to_merge=math.inf, other_to_merge=6.0,
                                       **_OUT))  # fmt: skip
    # no conflict left
    assert math.isnan(merge_follow_gap(np.zeros(0), np.zeros(0), np.zeros(0), 14.0, 6.0,
                                       OTHER_FIRST))  # fmt: skip


def test_bad_shapes_name_the_arrays():
    with pytest.raises(ValueError, match="ego_out .*other_in .*one entry per conflict"):
        merge_follow_gap(np.zeros(2), np.zeros(1), np.zeros(2), 14.0, 6.0, OTHER_FIRST)
