"""EgoProfile hashes consistently with its value equality: equal profiles hash equal."""

import dataclasses
import pickle

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.vehicles.merge_profile import MERGE_PROFILE
from trustcbf_highway.vehicles.profiles import EGO_PROFILES

numbers = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False) | st.integers(-100, 100)
settings = st.dictionaries(st.text("abcdefgh_", min_size=1, max_size=8), numbers, max_size=5)
road_trusts = st.dictionaries(st.sampled_from(["rates", "road"]), settings)
lanes = st.tuples(st.sampled_from("abcdjk"), st.sampled_from("abcdjk"), st.integers(0, 3))
lane_maps = st.dictionaries(lanes, lanes, max_size=4)


def _reordered(mapping: dict) -> dict:
    """The same items inserted in reverse order, nested mappings as fresh dicts."""
    return {k: _reordered(v) if isinstance(v, dict) else v for k, v in reversed(mapping.items())}


@given(road_trust=road_trusts, aimed=lane_maps, forced=lane_maps,
       speed=st.floats(min_value=1.0, max_value=40.0), weight=st.tuples(numbers, numbers))  # fmt: skip
def test_equal_profiles_hash_equal(road_trust, aimed, forced, speed, weight):
    weight = tuple(abs(w) + 1.0 for w in weight)
    one = dataclasses.replace(MERGE_PROFILE, road_trust=road_trust, aimed_lanes=aimed,
                              forced_lanes=forced, target_speed_mps=speed, input_weight=weight)  # fmt: skip
    two = dataclasses.replace(MERGE_PROFILE, road_trust=_reordered(road_trust),
                              aimed_lanes=_reordered(aimed), forced_lanes=_reordered(forced),
                              target_speed_mps=speed, input_weight=tuple(weight))  # fmt: skip
    assert one is not two and one == two
    assert hash(one) == hash(two)
    assert hash(pickle.loads(pickle.dumps(one))) == hash(one)
    assert {one: "x"}[two] == "x"


def test_registered_profiles_key_a_dict_and_a_set():
    by_profile = {profile: name for name, profile in EGO_PROFILES.items()}
    assert len(by_profile) == len(EGO_PROFILES)
    for name, profile in EGO_PROFILES.items():
        assert by_profile[dataclasses.replace(profile)] == name  # an equal copy finds it
    slower = dataclasses.replace(MERGE_PROFILE, target_speed_mps=15.0)
    assert len({MERGE_PROFILE, dataclasses.replace(MERGE_PROFILE), slower}) == 2


def test_a_profile_holding_an_array_names_the_field():
    odd = dataclasses.replace(MERGE_PROFILE, road_trust={"rates": {"w": np.array([1.0, 2.0])}})
    with pytest.raises(TypeError, match=r"EgoProfile 'merge' is unhashable: field 'road_trust'"):
        hash(odd)


def test_profiles_that_differ_in_one_field_hash_differently():
    """Not a constant hash: the registered profiles and one-field variants are told apart."""
    variants = {
        MERGE_PROFILE,
        dataclasses.replace(MERGE_PROFILE, target_speed_mps=MERGE_PROFILE.target_speed_mps + 1),
        dataclasses.replace(MERGE_PROFILE, road_trust={"rates": {"alpha_max": 9.0}}),
        dataclasses.replace(MERGE_PROFILE, aimed_lanes={("a", "b", 0): ("b", "c", 1)}),
        *EGO_PROFILES.values(),
    }
    hashes = {hash(p) for p in variants}
    assert len(hashes) == len(variants) >= 6
