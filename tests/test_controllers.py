"""One controller vocabulary for gym.make, the runner, the CLI and YAML."""

import gymnasium as gym
import pytest

import trustcbf_highway  # noqa: F401  (registers the IDs)
from trustcbf_highway.analysis.runner import BenchmarkSpec
from trustcbf_highway.controllers import (
    CONTROLLER_KINDS,
    DEFAULT_CONTROLLER,
    controller_env_keys,
    parse_controller,
)
from trustcbf_highway.errors import ConfigError

NAMES = ("trust", "trust-road", "fixed:5", "tactical", "tactical-optimistic",
         "tactical-pessimistic", "tactical-oracle", "tactical-fixed:2", "none", "idm")  # fmt: skip


def test_every_kind_has_a_name_here():
    assert {n.partition(":")[0] for n in NAMES} == set(CONTROLLER_KINDS)


@pytest.mark.parametrize("name", NAMES)
def test_gym_make_takes_the_runner_names(name):
    env = gym.make("trustcbf/merge-v0", config={"controller": name})
    cfg = env.unwrapped.config
    want = parse_controller(name).env_config()
    for key, value in want.items():
        assert cfg[key] == value
    # the runner builds the same env config from the same name
    spec = BenchmarkSpec(scenarios=("trustcbf/merge-v0",), controllers=(name,), seeds=(0,))
    task_cfg = spec.tasks()[0].make_config()
    assert controller_env_keys(task_cfg) == {
        k: cfg[k] for k in controller_env_keys(task_cfg)
    }
    env.close()


def test_default_is_the_recommended_controller():
    cfg = gym.make("trustcbf/intersection-v0").unwrapped.config
    want = parse_controller(DEFAULT_CONTROLLER).env_config()
    assert DEFAULT_CONTROLLER == "trust-road"
    assert (cfg["controller"], cfg["trust_model"]) == (want["controller"], want["trust_model"])


def test_modes_keep_working():
    assert controller_env_keys({"controller": "fixed", "alpha": 3}) == {
        "controller": "fixed", "trust_model": "paper", "alpha": 3}  # fmt: skip
    assert controller_env_keys({"controller": "trust", "trust_model": "road"})["trust_model"] == (
        "road"
    )
    assert controller_env_keys({"controller": "tactical", "trust_model": "oracle"}) == {
        "controller": "tactical", "trust_model": "oracle"}  # fmt: skip


@pytest.mark.parametrize(
    "config, match",
    [
        ({"controller": "trust-road", "trust_model": "paper"}, "sets trust_model='road'"),
        ({"controller": "fixed:5", "alpha": 2}, "sets alpha=5.0, but the config also gives alpha=2"),
        ({"controller": "trsut-road"}, "did you mean 'trust-road'"),
        ({"controller": "fixed:0"}, "must be a positive number"),
    ],
)
def test_bad_names_and_contradictions(config, match):
    with pytest.raises(ConfigError, match=match):
        controller_env_keys(config)
    with pytest.raises(ConfigError, match=match):
        gym.make("trustcbf/merge-v0", config=config)


def test_a_later_configure_without_controller_keeps_it():
    env = gym.make("trustcbf/merge-v0", config={"controller": "fixed:5"})
    env.unwrapped.configure({"duration": 5.0})
    assert env.unwrapped.config["controller"] == "fixed"
    assert env.unwrapped.config["alpha"] == 5.0
