"""The controller vocabulary: one set of names for ``gym.make``, the runner, the CLI and YAML.

=====================================  ==================================================
name                                   what drives the ego
=====================================  ==================================================
``trust-road[:<α0>]`` (env default)    the paper's rate-tunable CBF-QP with the road-aware
                                       trust estimator (docs/design.md §9)
``trust[:<α0>]``                       the same with the paper's trust metric (Eq. (trust))
``fixed:<α>``                          the standard CBF-QP with constant α [1/s]
``tactical[:<α0>]``                    the tactical layer (docs/tactical.md): path conflicts,
                                       a crossing order / merge gap that trust decides,
                                       trust-tuned α on every row
``tactical-optimistic``, ``-pessimistic``  the layer with every car trusted / distrusted
``tactical-oracle``                    the layer with ground-truth labels (an upper bound,
                                       not deployable)
``tactical-fixed:<α>``                 the layer with constant α on its rows
``none``                               the reference input, unfiltered
``idm``                                highway-env's IDM/MOBIL driver
=====================================  ==================================================

A name maps to the env config keys ``controller`` (the ego's mode: ``trust``, ``fixed``, ``none``,
``idm``, ``tactical``, ``tactical-fixed``), ``trust_model`` and, with ``:<α>``, ``alpha``
(:meth:`ControllerChoice.env_config`). The mode names themselves are accepted too
(``controller="fixed", alpha=5`` is ``fixed:5``), so configs written before this vocabulary keep
working. This module depends on nothing but the package's errors: the control core, the scenarios
and the analysis all read it.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from trustcbf_highway.errors import ConfigError

__all__ = [
    "CONTROLLER_KINDS",
    "DEFAULT_CONTROLLER",
    "ControllerChoice",
    "parse_controller",
    "controller_env_keys",
    "MODES",
]

CONTROLLER_KINDS = (
    "trust", "trust-road", "fixed", "none", "idm",
    "tactical", "tactical-optimistic", "tactical-pessimistic", "tactical-oracle", "tactical-fixed",
)  # fmt: skip
#: tactical-layer controller names -> env config (docs/tactical.md)
_TACTICAL_KINDS = {
    "tactical": {"controller": "tactical", "trust_model": "road"},
    "tactical-optimistic": {"controller": "tactical", "trust_model": "optimistic"},
    "tactical-pessimistic": {"controller": "tactical", "trust_model": "pessimistic"},
    "tactical-oracle": {"controller": "tactical", "trust_model": "oracle"},
    "tactical-fixed": {"controller": "tactical-fixed", "trust_model": "road"},
}


@dataclass(frozen=True)
class ControllerChoice:
    """A parsed controller name: ``"trust[:<alpha0>]"``, ``"trust-road[:<alpha0>]"``,
    ``"fixed:<alpha>"``, ``"none"`` or ``"idm"`` (``alpha``: the fixed rate, or the initial rate
    of a trust controller)."""

    name: str
    kind: str
    alpha: float | None = None

    def env_config(self) -> dict[str, Any]:
        """The env config keys for this controller (``controller`` and, if fixed, ``alpha``)."""
        if self.kind == "trust-road":
            out: dict[str, Any] = {"controller": "trust", "trust_model": "road"}
        elif self.kind in _TACTICAL_KINDS:
            out = dict(_TACTICAL_KINDS[self.kind])
        else:
            out = {"controller": self.kind}
        if self.alpha is not None:
            out["alpha"] = self.alpha
        return out


def parse_controller(name: str) -> ControllerChoice:
    """Parse a controller name; :class:`ConfigError` names what is wrong.

    ``"trust"`` (trust-tuned rates with the paper's trust metric), ``"trust-road"`` (the road-aware
    trust estimator with its per-scenario defaults, ``vehicles/ego.py:ROAD_TRUST_DEFAULTS``),
    ``"fixed:<alpha>"`` (fixed CBF rate α > 0 [1/s], e.g.
    ``"fixed:0.5"``), ``"none"`` (reference input, no filter) and ``"idm"`` (highway-env's IDM).
    ``"trust:<alpha0>"`` and ``"trust-road:<alpha0>"`` set the initial rate α_ij(0) [1/s] of the
    trust controllers (default: the env's ``alpha``, 1.0; trust-road clips it into its per-scenario
    [α_min, α_max]).

    The tactical layer (docs/tactical.md): ``"tactical"`` (crossing order decided by road-aware
    trust, trust-tuned α on every row), its ablations ``"tactical-optimistic"`` (every car
    trusted), ``"tactical-pessimistic"`` (every car distrusted) and ``"tactical-oracle"``
    (ground-truth labels: an upper bound, not deployable), and ``"tactical-fixed:<alpha>"`` (the
    layer with fixed α on its rows). The first four take an optional ``:<alpha0>`` too.
    """
    if not isinstance(name, str):
        raise ConfigError(f"a controller must be a string like 'trust' or 'fixed:5', got {name!r}")
    kind, sep, arg = name.partition(":")
    if kind not in CONTROLLER_KINDS:
        close = difflib.get_close_matches(kind, CONTROLLER_KINDS, n=1, cutoff=0.6)
        hint = (
            f"; did you mean {(close[0] + ':' + arg) if sep else close[0]!r}?"
            if close
            else "; valid controllers are 'trust', 'trust-road', 'fixed:<alpha>', 'none', 'idm', "
            "'tactical', 'tactical-optimistic', 'tactical-pessimistic', 'tactical-oracle', "
            "'tactical-fixed:<alpha>'"
        )
        raise ConfigError(f"unknown controller {name!r}{hint}")
    if kind in ("none", "idm"):
        if sep:
            raise ConfigError(f"controller {name!r}: {kind!r} takes no ':' parameter")
        return ControllerChoice(name, kind)
    if kind not in ("fixed", "tactical-fixed") and not sep:
        return ControllerChoice(name, kind)
    if not sep:
        raise ConfigError(f"controller {name!r} needs its rate, e.g. '{kind}:5' (alpha in 1/s)")
    try:
        alpha = float(arg)
    except ValueError:
        alpha = math.nan
    if not (math.isfinite(alpha) and alpha > 0):
        raise ConfigError(
            f"controller {name!r}: the rate after '{kind}:' must be a positive number, "
            f"e.g. '{kind}:5', got {arg!r}"
        )
    return ControllerChoice(name, kind, alpha)


#: The controller of an env configured without one (the README's recommendation).
DEFAULT_CONTROLLER = "trust-road"
#: The ego modes (the env's internal ``controller`` values) and the trust model each used by
#: default before the vocabulary existed; with a mode name an explicit ``trust_model`` wins.
MODES: dict[str, str] = {
    "trust": "paper", "fixed": "paper", "none": "paper", "idm": "paper",
    "tactical": "road", "tactical-fixed": "road",
}  # fmt: skip


def controller_env_keys(config: Mapping[str, Any]) -> dict[str, Any]:
    """The ``controller``, ``trust_model`` and ``alpha`` keys an env config means.

    ``config`` is what the user passed to ``gym.make`` (before defaults). Its ``controller`` may be
    a mode (``"fixed"`` with ``alpha``; any ``trust_model``) or any name of the vocabulary
    (``"trust-road"``, ``"fixed:5"``, ``"tactical-oracle"``); without one,
    :data:`DEFAULT_CONTROLLER` applies. A ``trust_model`` or ``alpha`` given beside a name that
    sets it differently raises :class:`ConfigError` rather than being silently overridden.
    """
    given = config.get("controller", DEFAULT_CONTROLLER)
    if isinstance(given, str) and given in MODES:
        keys: dict[str, Any] = {
            "controller": given, "trust_model": config.get("trust_model", MODES[given])
        }  # fmt: skip
        if "alpha" in config:
            keys["alpha"] = config["alpha"]
        return keys
    keys = parse_controller(given).env_config()
    for key in ("trust_model", "alpha"):
        if key in config and key in keys and config[key] != keys[key]:
            raise ConfigError(
                f"controller {given!r} sets {key}={keys[key]!r}, but the config also gives "
                f"{key}={config[key]!r}; drop one of them"
            )
        if key in config:
            keys[key] = config[key]
    keys.setdefault("trust_model", MODES[keys["controller"]])
    return keys
