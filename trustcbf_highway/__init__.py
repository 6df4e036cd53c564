"""trustcbf-highway: trust-based rate-tunable control barrier functions for highway-env.

Implements Parwana, Mustafa & Panagou, "Trust-based Rate-Tunable Control Barrier Functions for
Non-Cooperative Multi-Agent Systems" (CDC 2022) and brings it to highway-env merge and
intersection scenarios. Importing the package registers its gymnasium environment IDs
(idempotently); nothing else happens at import time.
"""

from __future__ import annotations

from importlib.metadata import PackageNotFoundError, version

from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.errors import (
    BenchmarkError,
    ConfigError,
    ScenarioError,
    SolverError,
    SolverNotFoundError,
    TrustCBFError,
)
from trustcbf_highway.safety_filter import ActionError, TrustCBFSafetyFilter
from trustcbf_highway.safety_filter import register_rl_envs as _register_rl_envs
from trustcbf_highway.scenarios.registry import ENV_IDS
from trustcbf_highway.scenarios.registry import register_envs as _register_envs

_register_envs()  # idempotent: gymnasium IDs trustcbf/merge-v0, merge-main-v0, intersection-v0
_register_rl_envs()  # idempotent: trustcbf/merge-rl-v0, merge-main-rl-v0, intersection-rl-v0

try:
    __version__ = version("trustcbf-highway")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "ENV_IDS",
    "TrustCBFController",
    "ControllerConfig",
    "Neighbours",
    "TrustCBFSafetyFilter",
    "ActionError",
    "TrustCBFError",
    "ConfigError",
    "SolverError",
    "SolverNotFoundError",
    "ScenarioError",
    "BenchmarkError",
]
