"""Registry of QP/LP solver backends (soft imports, in the style of qpsolvers).

A backend is a plain function solving

.. math::

    \\min_u \\tfrac12 u^\\top H u + f^\\top u \\quad \\text{s.t.} \\quad A u \\ge b,\\;
    lb \\le u \\le ub

with the signature ``fn(H, f, A, b, lb, ub) -> (u, status, iterations, objective, message)``:

``H`` : ndarray (n, n) or None
    Symmetric positive (semi-)definite cost matrix; ``None`` means a linear program (H = 0).
``f`` : ndarray (n,)
    Linear cost.
``A``, ``b`` : ndarray (m, n), ndarray (m,)
    One-sided rows ``A u >= b`` (the CBF convention); ``m`` may be 0. ``b`` may hold ``-inf``
    (row inactive).
``lb``, ``ub`` : ndarray (n,)
    Simple bounds, ``+-inf`` for "no bound".

All arrays are C-contiguous ``float64`` and are never modified (they may be read-only). They may
contain NaN or inf: a backend then returns status ``"error"`` instead of a wrong answer. The
result is a plain tuple (cheap in a hot loop): ``u`` ndarray (n,), ``status`` one of
``"optimal"``, ``"infeasible"``, ``"unbounded"``, ``"error"``, ``iterations`` int, ``objective``
the value of ``0.5 u'Hu + f'u`` at ``u`` (float, NaN unless optimal) and ``message`` (str, empty
unless something went wrong). Backends do not raise for infeasible or unbounded problems.

Built-in backends are imported only when first requested, so a missing optional package costs
nothing until it is used:

``"daqp"``
    Dual active-set solver DAQP, the fast default (a few microseconds per controller QP).
``"cvxpy"``
    Reference implementation through cvxpy with CLARABEL (tight tolerances), falling back to
    OSQP; slow (milliseconds) but independent, used to cross-check ``"daqp"`` in the tests.

Example
-------
>>> from trustcbf_highway.control.solvers import available_solvers, get_solver
>>> "daqp" in available_solvers()
True
>>> solve = get_solver("daqp")
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from collections.abc import Callable

import numpy as np

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import ConfigError, SolverNotFoundError

__all__ = [
    "lp_batch_backend",
    "BackendFn",
    "BackendResult",
    "available_solvers",
    "get_solver",
    "register_solver",
    "unregister_solver",
]

#: ``(u, status, iterations, objective, message)`` returned by every backend.
BackendResult = tuple[np.ndarray, str, int, float, str]
#: ``fn(H, f, A, b, lb, ub) -> BackendResult`` (see the module docstring).
BackendFn = Callable[..., BackendResult]

# Built-in backends: name -> (module, function, required packages, pip command).
_BUILTIN: dict[str, tuple[str, str, tuple[str, ...], str]] = {
    "daqp": (
        "trustcbf_highway.control.solvers.daqp_backend",
        "solve",
        ("daqp",),
        "pip install daqp",
    ),
    "cvxpy": (
        "trustcbf_highway.control.solvers.cvxpy_backend",
        "solve",
        ("cvxpy",),
        "pip install cvxpy clarabel",
    ),
}

# Loaded backend functions by name (a cache filled by get_solver and register_solver).
_LOADED: dict[str, BackendFn] = {}
# Backends added with register_solver, in registration order.
_CUSTOM: dict[str, BackendFn] = {}


def lp_batch_backend(fn: BackendFn) -> types.ModuleType | None:
    """The backend module of ``fn`` when it solves batches of LPs itself, else ``None``.

    :func:`~trustcbf_highway.control.qp.solve_lp_max_many` hands a whole batch (and the vertex
    enumeration of ``method="auto"``) to a backend with this capability. A backend module
    declares it with ``LP_BATCH = True`` next to its ``solve`` (DAQP does: its batch path calls
    ``daqp`` directly); custom backends registered with :func:`register_solver` are solved one
    LP at a time.
    """
    module = sys.modules.get(getattr(fn, "__module__", None) or "")
    if getattr(module, "LP_BATCH", False) and getattr(module, "solve", None) is fn:
        return module
    return None


def _registered() -> list[str]:
    return [*_BUILTIN, *(name for name in _CUSTOM if name not in _BUILTIN)]


def available_solvers() -> tuple[str, ...]:
    """Names of the registered backends whose packages are installed.

    Returns
    -------
    tuple of str
        Built-in backends first (``"daqp"``, ``"cvxpy"`` when installed), then the ones added
        with :func:`register_solver`, in registration order. Checking does not import the
        packages.
    """
    names = []
    for name in _registered():
        if name in _CUSTOM or name in _LOADED:
            names.append(name)
            continue
        packages = _BUILTIN[name][2]
        if all(importlib.util.find_spec(pkg) is not None for pkg in packages):
            names.append(name)
    return tuple(names)


def get_solver(name: str) -> BackendFn:
    """Return the backend function registered as ``name`` (importing it on first use).

    Parameters
    ----------
    name : str
        Backend name, e.g. ``"daqp"`` or ``"cvxpy"`` (case-insensitive).

    Returns
    -------
    callable
        ``fn(H, f, A, b, lb, ub) -> (u, status, iterations, objective, message)``.

    Raises
    ------
    SolverNotFoundError
        If ``name`` is not registered (the message lists the registered names and the closest
        one) or the package the backend needs is not installed (the message says what to
        ``pip install``).
    """
    try:
        fn = _LOADED.get(name)
    except TypeError:  # unhashable name
        fn = None
    if fn is not None:
        return fn
    if not isinstance(name, str):
        raise SolverNotFoundError(
            f"solver name must be a string, got {name!r}; registered solvers are: "
            f"{', '.join(_registered())}"
        )
    key = name.strip().lower()
    fn = _LOADED.get(key)
    if fn is not None:
        return fn
    if key in _CUSTOM:
        fn = _CUSTOM[key]
    elif key in _BUILTIN:
        fn = _load_builtin(key)
    else:
        names = _registered()
        hint = did_you_mean(key, names)
        msg = f"unknown solver {name!r}; registered solvers are: {', '.join(names)}"
        if hint.startswith("; did you mean"):
            msg += hint
        raise SolverNotFoundError(msg)
    _LOADED[key] = fn
    return fn


def _load_builtin(name: str) -> BackendFn:
    module_name, attr, packages, pip = _BUILTIN[name]
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        missing = [pkg for pkg in packages if importlib.util.find_spec(pkg) is None]
        what = ", ".join(missing) if missing else f"a dependency ({exc})"
        raise SolverNotFoundError(
            f"solver {name!r} needs {what}, which could not be imported; install it with `{pip}`"
        ) from exc
    return getattr(module, attr)


def register_solver(name: str, fn: BackendFn, *, replace: bool = False) -> None:
    """Register a backend function under ``name``.

    Parameters
    ----------
    name : str
        Non-empty name (stored lower-case); built-in names can only be replaced with
        ``replace=True``.
    fn : callable
        ``fn(H, f, A, b, lb, ub) -> (u, status, iterations, objective, message)`` following the
        contract in the module docstring.
    replace : bool, optional
        Allow overwriting an existing registration (default False).

    Raises
    ------
    ConfigError
        If ``name`` is not a non-empty string, ``fn`` is not callable or ``name`` is taken and
        ``replace`` is False.
    """
    if not isinstance(name, str) or not name.strip():
        raise ConfigError(f"solver name must be a non-empty string, got {name!r}")
    if not callable(fn):
        raise ConfigError(f"solver {name!r} must be callable, got {type(fn).__name__}")
    key = name.strip().lower()
    if not replace and (key in _CUSTOM or key in _BUILTIN):
        raise ConfigError(
            f"solver {key!r} is already registered; pass replace=True to overwrite it"
        )
    _CUSTOM[key] = fn
    _LOADED[key] = fn


def unregister_solver(name: str) -> None:
    """Remove a backend added with :func:`register_solver` (built-ins go back to default).

    Raises
    ------
    SolverNotFoundError
        If ``name`` was not added with :func:`register_solver`.
    """
    key = name.strip().lower() if isinstance(name, str) else name
    if key not in _CUSTOM:
        raise SolverNotFoundError(
            f"solver {name!r} was not added with register_solver; custom solvers are: "
            f"{', '.join(_CUSTOM) or '(none)'}"
        )
    del _CUSTOM[key]
    _LOADED.pop(key, None)
