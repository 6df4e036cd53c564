"""What every command shares: exit codes, the one-line usage errors, argument types, smoke runs."""

from __future__ import annotations

import argparse
import math
import os
import re
import sys
from typing import Any, NoReturn

from trustcbf_highway.errors import (
    ConfigError,
)

PROG = "trustcbf-highway"
EXIT_USAGE = 2
EXIT_RUNTIME = 1
EXIT_INTERRUPTED = 130
PAPER_RUNS = (("trust", 0.8), ("fixed", 0.8), ("fixed", 5.0))
PAPER_LAYOUTS = ("head_on", "behind")
DEFAULT_SEEDS = 3  # when neither a preset, a config file nor a flag gives seeds
_HEADLINE = (
    ("success", "success"),
    ("collided", "collision"),
    ("ego_at_fault", "at fault"),
    ("stuck", "stuck"),
    ("time_to_goal_s", "goal [s]"),
    ("trust_accuracy_acted", "trust acc."),
)


class _UsageError(Exception):
    """Raised instead of argparse's print-usage-and-exit, so that errors stay on one line."""


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _version() -> str:
    from trustcbf_highway import __version__

    return __version__


# -- parsing -------------------------------------------------------------------------------------
def _csv(text: str) -> list[str]:
    return [part.strip() for part in text.split(",") if part.strip()]


def _seed_list(text: str) -> list[int]:
    from trustcbf_highway.analysis.seeds import parse_seeds

    try:
        return list(parse_seeds(text))
    except ConfigError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _seeds(text: str) -> int | list[int]:
    """``--seeds``: a bare N means seeds 0..N-1; anything with ``-`` or ``,`` is a seed set."""
    if re.fullmatch(r"\s*\d+\s*", text):
        return _positive_int(text)
    return _seed_list(text)


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _nonzero_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value == 0:
        raise argparse.ArgumentTypeError("--jobs must not be 0 (-1 = all cores)")
    return value


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number of seconds, got {text!r}") from None
    if not (math.isfinite(value) and value > 0):
        raise argparse.ArgumentTypeError(f"expected a positive number of seconds, got {text!r}")
    return value


def _key_value(text: str) -> tuple[str, Any]:
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    import yaml

    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError:
        value = raw
    return key.strip(), value


SMOKE_ENV = "TRUSTCBF_HIGHWAY_SMOKE"
SMOKE_DURATION_S = 1.0


def _smoke_seeds() -> int | None:
    raw = os.environ.get(SMOKE_ENV, "").strip()
    if not raw:
        return None
    try:
        n = int(raw)
    except ValueError:
        raise ConfigError(f"{SMOKE_ENV} must be a positive number of seeds, got {raw!r}") from None
    if n < 1:
        raise ConfigError(f"{SMOKE_ENV} must be a positive number of seeds, got {raw!r}")
    return n


def _smoke(spec: Any) -> Any:
    n = _smoke_seeds()
    if n is None:
        return spec
    duration = min(spec.duration_s or SMOKE_DURATION_S, SMOKE_DURATION_S)
    print(f"{PROG}: {SMOKE_ENV}={n}: smoke run, first {n} seed(s), {duration:g} s episodes",
          file=sys.stderr)  # fmt: skip
    return spec.replace(seeds=spec.seeds[:n], episodes=None, duration_s=duration)


def _fail(message: str) -> None:
    text = " ".join(str(message).split())  # one line, whatever the message holds
    print(f"{PROG}: error: {text}", file=sys.stderr)
