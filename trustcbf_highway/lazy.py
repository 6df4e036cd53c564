"""Lazy package attributes (:pep:`562`): public names imported from their module on first use."""

from __future__ import annotations

import importlib
from collections.abc import Callable, Mapping
from typing import Any

__all__ = ["lazy_exports"]


def lazy_exports(
    package: str, modules: Mapping[str, str], namespace: Mapping[str, Any]
) -> tuple[Callable[[str], Any], Callable[[], list[str]]]:
    """``(__getattr__, __dir__)`` for ``package`` whose names ``modules`` maps to their modules.

    Parameters
    ----------
    package
        The package's ``__name__`` (for the error message).
    modules
        Public name → module that defines it, imported on first access of the name.
    namespace
        The package's ``globals()`` (listed by ``__dir__`` with the lazy names).

    Example
    -------
    >>> __getattr__, __dir__ = lazy_exports(__name__, {"ScenarioConfig": "..config"}, globals())
    ... # doctest: +SKIP
    """

    def __getattr__(name: str) -> Any:
        if name in modules:
            return getattr(importlib.import_module(modules[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    def __dir__() -> list[str]:
        return sorted({*namespace, *modules})

    return __getattr__, __dir__
