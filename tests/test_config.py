import json
from dataclasses import dataclass, field
from typing import Literal

import pytest

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.errors import ConfigError, TrustCBFError


@dataclass(frozen=True)
class Inner(ConfigBase):
    beta: float = param(1.0, gt=0.0, doc="scale")


@dataclass(frozen=True)
class ControllerConfig(ConfigBase):
    alpha: float = param(0.8, gt=0.0, doc="initial rate [1/s]")
    mode: Literal["trust", "fixed", "none"] = "trust"
    steps: int = param(10, ge=1)
    bounds: tuple[float, ...] = (1.0, 2.0)
    solver: str = param("daqp", choices=("daqp", "cvxpy"))
    inner: Inner = field(default_factory=Inner)

    def validate(self) -> None:
        if self.bounds and self.bounds[0] > self.bounds[-1]:
            raise ConfigError("ControllerConfig.bounds must be increasing")


def test_misspelled_key_names_the_closest_valid_one():
    with pytest.raises(
        ConfigError, match=r"unknown key 'alpah' in ControllerConfig; did you mean 'alpha'\?"
    ):
        ControllerConfig.from_dict({"alpah": 1.0})


def test_unknown_key_without_close_match_lists_valid_keys():
    with pytest.raises(ConfigError, match=r"unknown key 'zzz'.*valid keys are: alpha"):
        ControllerConfig.from_dict({"zzz": 1})


def test_range_error_shows_allowed_range():
    with pytest.raises(
        ConfigError, match=r"ControllerConfig.alpha must be in \(0.0, inf\), got -1"
    ):
        ControllerConfig(alpha=-1)
    with pytest.raises(ConfigError, match=r"steps must be in \[1, inf\), got 0"):
        ControllerConfig(steps=0)


def test_type_errors():
    with pytest.raises(ConfigError, match=r"alpha must be a number, got 'x'"):
        ControllerConfig(alpha="x")
    with pytest.raises(
        ConfigError, match=r"mode must be one of 'trust', 'fixed', 'none', got 'fast'"
    ):
        ControllerConfig(mode="fast")
    with pytest.raises(ConfigError, match=r"solver must be one of 'daqp', 'cvxpy', got 'daqq'"):
        ControllerConfig(solver="daqq")
    with pytest.raises(ConfigError, match=r"steps must be an integer"):
        ControllerConfig(steps=1.5)
    with pytest.raises(ConfigError, match="true or false"):

        @dataclass(frozen=True)
        class B(ConfigBase):
            flag: bool = False

        B(flag="yes")


def test_coercion_and_nested():
    cfg = ControllerConfig.from_dict({"alpha": 2, "bounds": [1, 3], "inner": {"beta": 3}})
    assert cfg.alpha == 2.0 and isinstance(cfg.alpha, float)
    assert cfg.bounds == (1.0, 3.0)
    assert cfg.inner == Inner(beta=3.0)
    with pytest.raises(ConfigError, match=r"unknown key 'btea' in Inner; did you mean 'beta'\?"):
        ControllerConfig.from_dict({"inner": {"btea": 1}})
    with pytest.raises(ConfigError, match="must be increasing"):
        ControllerConfig(bounds=(3.0, 1.0))


def test_frozen_round_trip_and_replace():
    cfg = ControllerConfig(alpha=3.0)
    with pytest.raises(AttributeError):
        cfg.alpha = 1.0  # type: ignore[misc]
    assert ControllerConfig.from_dict(cfg.to_dict()) == cfg
    assert cfg.replace(alpha=4.0).alpha == 4.0
    with pytest.raises(ConfigError, match="did you mean 'alpha'"):
        cfg.replace(alphaa=1.0)


def test_from_file_yaml_and_json(tmp_path):
    y = tmp_path / "c.yaml"
    y.write_text("alpha: 5\nmode: fixed\n")
    assert ControllerConfig.from_file(y).mode == "fixed"
    j = tmp_path / "c.json"
    j.write_text(json.dumps({"alpah": 1}))
    with pytest.raises(ConfigError, match="did you mean 'alpha'"):
        ControllerConfig.from_file(j)
    with pytest.raises(ConfigError, match="does not exist"):
        ControllerConfig.from_file(tmp_path / "missing.yaml")
    bad = tmp_path / "c.txt"
    bad.write_text("alpha: 1")
    with pytest.raises(ConfigError, match=r"must end in .yaml, .yml or .json"):
        ControllerConfig.from_file(bad)
    lst = tmp_path / "l.yaml"
    lst.write_text("- 1\n- 2\n")
    with pytest.raises(ConfigError, match="must hold a mapping"):
        ControllerConfig.from_file(lst)


def test_errors_share_a_base():
    assert issubclass(ConfigError, TrustCBFError)
    with pytest.raises(TrustCBFError):
        ControllerConfig(alpha=0.0)


def test_describe_lists_fields_with_docs():
    rows = {name: doc for name, _, doc in ControllerConfig.describe()}
    assert rows["alpha"] == "initial rate [1/s]"


def test_version():
    import trustcbf_highway

    assert trustcbf_highway.__version__.count(".") >= 2


def test_fixed_length_tuple_fields():
    @dataclass(frozen=True)
    class T(ConfigBase):
        pair: tuple[float, int] = (1.0, 2)

    assert T(pair=[3, 4]).pair == (3.0, 4)
    with pytest.raises(ConfigError, match=r"T.pair must have 2 elements, got 3"):
        T(pair=(1, 2, 3))
    with pytest.raises(ConfigError, match=r"T.pair\[1\] must be an integer"):
        T(pair=(1.0, "x"))
