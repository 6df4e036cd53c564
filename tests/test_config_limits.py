"""Config files that used to hang or crash the CLI: bounded YAML, range-checked counts and seeds,
clear errors for non-UTF-8 files, non-finite durations and names with a newline."""

import time

import pytest
import yaml

from trustcbf_highway.analysis.runner import MAX_EPISODES, MAX_TASKS, BenchmarkSpec
from trustcbf_highway.config import MAX_YAML_NODES, load_mapping, load_yaml
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.config import ScenarioConfig


def _bomb(levels, width=10):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x, x]"]
    for k in range(1, levels):
        refs = ", ".join([f"*a{k - 1}"] * width)
        lines.append(f"a{k}: &a{k} [{refs}]")
    return "\n".join(lines) + "\n"


@pytest.mark.parametrize("levels", [6, 9])  # 10**6 and 10**9 leaves
def test_an_alias_bomb_is_refused_quickly(tmp_path, levels):
    path = tmp_path / "bomb.yaml"
    path.write_text("scenarios: [x]\n" + _bomb(levels))
    start = time.perf_counter()
    with pytest.raises(ConfigError, match=rf"bomb.yaml.*more than {MAX_YAML_NODES} YAML nodes"):
        load_mapping(path)
    assert time.perf_counter() - start < 5.0


def test_aliases_of_a_reasonable_size_still_work():
    data = load_yaml("base: &b {a: 1, b: [1, 2]}\nuse: *b\nmore: [*b, *b]\n")
    assert data["use"] == data["more"][1] == {"a": 1, "b": [1, 2]}
    assert load_yaml("") is None


def test_yaml_tags_never_run_code(tmp_path):
    path = tmp_path / "evil.yaml"
    path.write_text("x: !!python/object/apply:os.system ['echo hacked']\n")
    with pytest.raises(ConfigError, match="could not parse config file"):
        load_mapping(path)


def test_a_non_utf8_file_is_a_config_error(tmp_path):
    path = tmp_path / "latin1.yaml"
    path.write_bytes("scenarios: [caf\xe9]\n".encode("latin-1"))
    with pytest.raises(ConfigError, match=r"latin1.yaml' is not UTF-8 text \(byte 15"):
        load_mapping(path)


def _spec(**kw):
    return BenchmarkSpec(**{"scenarios": ("toy-v0",), "controllers": ("none",), **kw})


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"episodes": 10**9}, rf"episodes must be in \[1, {MAX_EPISODES}\], got 1000000000"),
        ({"seeds": (1, 2**63)}, r"seeds\[1\] must be in \[0, 9223372036854775807\]"),
        ({"seeds": (-1,)}, r"seeds\[0\] must be in \[0, "),
        ({"vehicles_count": 1_000_000}, r"vehicles_count must be in \[1, 200\]"),
        ({"duration_s": float("inf")}, r"duration_s must be in \(0.0, 86400.0\], got inf"),
        ({"duration_s": float("nan")}, r"duration_s must be float \| None, got nan"),
        ({"mixes": {"mixed\n": "mixed"}}, r"mix name 'mixed\\n' must be letters"),
        (
            {
                "episodes": 1000,
                "controllers": tuple(f"fixed:{k + 1}" for k in range(22)),
                "mixes": {f"m{k}": "mixed" for k in range(50)},
            },
            rf"1100000 episodes.*at most MAX_TASKS = {MAX_TASKS}",
        ),
    ],
)
def test_counts_seeds_durations_and_names_are_range_checked(kw, match):
    with pytest.raises(ConfigError, match=match):
        _spec(**kw)


def test_the_largest_allowed_seed_is_accepted_and_round_trips(tmp_path):
    spec = _spec(seeds=(2**63 - 1,))
    path = tmp_path / "spec.yaml"
    path.write_text(yaml.safe_dump(spec.to_dict()))
    assert BenchmarkSpec.from_file(path) == spec


@pytest.mark.parametrize(
    "key, value, match",
    [
        ("vehicles_count", 1_000_000, r"vehicles_count must be in \[0, 200\]"),
        ("duration", float("inf"), r"duration must be in \(0.0, 86400.0\]"),
    ],
)
def test_scenario_config_limits(key, value, match):
    with pytest.raises(ConfigError, match=match):
        ScenarioConfig.from_dict({key: value})
