"""Seed sets: one parser for the CLI, YAML specs and Python."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from trustcbf_highway.analysis.runner import BenchmarkSpec
from trustcbf_highway.analysis.seeds import MAX_SEED, format_seeds, parse_seeds
from trustcbf_highway.errors import ConfigError


@pytest.mark.parametrize(
    "text, expected",
    [
        ("100-103", (100, 101, 102, 103)),
        ("0,5,9", (0, 5, 9)),
        ("0-2,10,20-21", (0, 1, 2, 10, 20, 21)),
        (" 7 ", (7,)),
        ("3 - 4", (3, 4)),
        (5, (5,)),
        ([0, "10-11"], (0, 10, 11)),
        ("9,1", (9, 1)),
    ],
)
def test_parse_seeds(text, expected):
    assert parse_seeds(text) == expected


@pytest.mark.parametrize(
    "text, match",
    [
        ("100,...,139", r"cannot read seeds '\.\.\.'"),
        ("-3", r"cannot read seeds '-3'"),
        ("5-1", "runs backwards; write it as '1-5'"),
        ("1,2,1", "seed 1 is given twice"),
        ("", "no seeds given"),
        ([-1], "seeds must be integers >= 0"),
        ([1.5], "seeds must be integers or ranges"),
        (True, "seeds must be integers or ranges"),
        (str(MAX_SEED + 1), "too large"),
        ("0-10000000000", "at most 1000000 allowed"),
    ],
)
def test_parse_seeds_errors(text, match):
    with pytest.raises(ConfigError, match=match):
        parse_seeds(text)


@given(st.lists(st.integers(0, 10_000), unique=True, min_size=1, max_size=50))
def test_format_round_trips(seeds):
    assert parse_seeds(format_seeds(seeds)) == tuple(seeds)


def test_spec_takes_a_seed_set():
    spec = BenchmarkSpec.from_dict({"scenarios": ["trustcbf/merge-v0"], "seeds": "100-102,7"})
    assert spec.seeds == (100, 101, 102, 7)
    with pytest.raises(ConfigError, match="runs backwards"):
        BenchmarkSpec.from_dict({"scenarios": ["trustcbf/merge-v0"], "seeds": "9-3"})
