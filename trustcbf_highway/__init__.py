"""trustcbf-highway: trust-based rate-tunable control barrier functions for highway-env.

Implements Parwana, Mustafa & Panagou, "Trust-based Rate-Tunable Control Barrier Functions for
Non-Cooperative Multi-Agent Systems" (CDC 2022) and brings it to highway-env merge and
intersection scenarios.

Importing the package is cheap and loads neither gymnasium nor highway-env: the public names
below are imported on first access (:pep:`562`), so ``import trustcbf_highway.control`` pulls in
numpy and the control core only (docs/design.md §4). The gymnasium IDs (``trustcbf/merge-v0``
…, :data:`ENV_IDS` and the ``-rl-v0`` safety-filter IDs) are registered by
:func:`register_envs`, which is idempotent and which

* ``import trustcbf_highway`` calls at once when gymnasium is already imported, and otherwise
  right after gymnasium's own import completes (a one-shot import hook that removes itself), so
  ``import trustcbf_highway; gym.make("trustcbf/merge-v0")`` works in either import order;
* the runner, the CLI and the env modules call explicitly.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.util
import sys
from importlib.metadata import PackageNotFoundError, version
from typing import Any

from trustcbf_highway.errors import (
    BenchmarkError,
    ConfigError,
    ScenarioError,
    SolverError,
    SolverNotFoundError,
    TrustCBFError,
)
from trustcbf_highway.lazy import lazy_exports

try:
    __version__ = version("trustcbf-highway")
except PackageNotFoundError:  # running from a source tree that was not installed
    __version__ = "0.0.0+unknown"

__all__ = [
    "__version__",
    "ENV_IDS",
    "register_envs",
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

#: public name -> module that defines it (imported on first attribute access)
_LAZY = {
    "ENV_IDS": "trustcbf_highway.scenarios.registry",
    "TrustCBFController": "trustcbf_highway.control.controller",
    "ControllerConfig": "trustcbf_highway.control.controller",
    "Neighbours": "trustcbf_highway.control.controller",
    "TrustCBFSafetyFilter": "trustcbf_highway.safety_filter.wrapper",
    "ActionError": "trustcbf_highway.safety_filter.wrapper",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


def register_envs() -> None:
    """Register every gymnasium ID of the package (idempotent: registered IDs are skipped).

    The scenario IDs ``trustcbf/merge-v0``, ``trustcbf/merge-main-v0``,
    ``trustcbf/intersection-v0`` and their safety-filter variants ``trustcbf/*-rl-v0``.
    Registering imports gymnasium, but neither highway-env nor the env modules (gymnasium loads
    them on ``make``).
    """
    from trustcbf_highway.safety_filter.registration import register_rl_envs
    from trustcbf_highway.scenarios.registry import register_envs as register_scenario_envs

    register_scenario_envs()
    register_rl_envs()


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """One-shot import hook: when ``gymnasium`` is imported, call :func:`register_envs` right
    after its module has run. It removes itself from ``sys.meta_path`` on first use."""

    def find_spec(self, fullname: str, path: Any = None, target: Any = None) -> Any:
        if fullname != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(fullname)
        if spec is not None and spec.loader is not None:
            spec.loader = _ThenRegister(spec.loader)
        return spec


class _ThenRegister(importlib.abc.Loader):
    """Loader that runs ``loader`` and then :func:`register_envs`."""

    def __init__(self, loader: Any) -> None:
        self._loader = loader

    def create_module(self, spec: Any) -> Any:
        return self._loader.create_module(spec)

    def exec_module(self, module: Any) -> None:
        # gymnasium itself sees its own loader (importlib.resources and friends ask it)
        module.__loader__ = self._loader
        if module.__spec__ is not None:
            module.__spec__.loader = self._loader
        self._loader.exec_module(module)
        try:
            register_envs()
        except Exception as exc:  # never break the user's `import gymnasium`
            import warnings

            warnings.warn(
                f"trustcbf_highway could not register its env IDs ({type(exc).__name__}: {exc});"
                " call trustcbf_highway.register_envs() to see the error",
                RuntimeWarning,
                stacklevel=2,
            )


if "gymnasium" in sys.modules:
    register_envs()
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())
