"""Exception hierarchy of trustcbf-highway.

Every user-facing error raised by the package derives from :class:`TrustCBFError`, so callers can
catch one type. User errors are exceptions with a message that names the bad key or value and
what is allowed; the package never uses ``assert`` for them.
"""

from __future__ import annotations

__all__ = [
    "TrustCBFError",
    "ConfigError",
    "SolverError",
    "SolverNotFoundError",
    "InfeasibleProblemError",
    "ScenarioError",
    "BenchmarkError",
]


class TrustCBFError(Exception):
    """Base class of every error raised by trustcbf-highway."""


class ConfigError(TrustCBFError, ValueError):
    """A configuration key, type or value is invalid (the message names it and what is allowed)."""


class SolverError(TrustCBFError, RuntimeError):
    """A QP/LP backend failed in a way the caller must know about."""


class SolverNotFoundError(SolverError, KeyError):
    """The requested solver backend is unknown or its package is not installed."""

    def __str__(self) -> str:  # KeyError quotes its message; keep it readable
        return str(self.args[0]) if self.args else ""


class InfeasibleProblemError(SolverError):
    """A problem has no feasible point (raised by low-level solve calls only, never by a controller)."""


class ScenarioError(TrustCBFError):
    """A scenario or environment could not be built or stepped as configured."""


class BenchmarkError(TrustCBFError):
    """A benchmark grid, output folder or report request is invalid."""
