"""Seed sets written the way people type them: ``"100-139"``, ``"0,5,9"``, ``"0-4,10,20-22"``.

One parser for every place that takes seeds — the CLI (``--seeds``, ``--seed-list``), YAML and
Python benchmark specs (``seeds: "100-139"``) and the example scripts — so that a command that
works in one place works in all of them.

Ranges are inclusive at both ends (``"100-139"`` is 40 seeds), as in the README's tables. The
order given is kept (it is the order the runner lists episodes in); a seed given twice is an
error, since the same episode would run twice.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from trustcbf_highway.errors import ConfigError

__all__ = ["MAX_SEED", "MAX_SEEDS", "parse_seeds", "format_seeds"]

#: Largest seed accepted: numpy's and highway-env's seeding take unsigned 63-bit integers here,
#: and the episode tables store seeds as int64.
MAX_SEED = 2**63 - 1
#: Most seeds one spec may list (a typo such as ``0-10000000000`` must not build a huge list).
MAX_SEEDS = 1_000_000

_RANGE = re.compile(r"\A\s*(\d+)\s*-\s*(\d+)\s*\Z")
_SINGLE = re.compile(r"\A\s*(\d+)\s*\Z")


def _check(seed: int, text: str) -> int:
    if seed > MAX_SEED:
        raise ConfigError(f"seed {text!r} is too large: seeds must lie in 0..2**63-1")
    return seed


def _expand(part: str) -> list[int]:
    single = _SINGLE.match(part)
    if single:
        return [_check(int(single.group(1)), part.strip())]
    span = _RANGE.match(part)
    if span:
        lo, hi = _check(int(span.group(1)), part.strip()), _check(int(span.group(2)), part.strip())
        if hi < lo:
            raise ConfigError(
                f"seed range {part.strip()!r} runs backwards; write it as '{hi}-{lo}'"
            )
        if hi - lo + 1 > MAX_SEEDS:
            raise ConfigError(
                f"seed range {part.strip()!r} holds {hi - lo + 1} seeds; at most {MAX_SEEDS} allowed"
            )
        return list(range(lo, hi + 1))
    raise ConfigError(
        f"cannot read seeds {part.strip()!r}: give integers >= 0 and inclusive ranges, "
        "e.g. '100-139' or '0,5,10-12'"
    )


def parse_seeds(value: str | int | Iterable[str | int]) -> tuple[int, ...]:
    """Expand a seed specification into a tuple of seeds.

    Parameters
    ----------
    value : str, int or iterable of str/int
        ``"100-139"``, ``"0,5,10-12"``, a single integer (that one seed), or a list whose items
        are integers or such strings (``[0, "10-12"]``, as YAML gives them).

    Returns
    -------
    tuple of int
        The seeds in the order given.

    Raises
    ------
    ConfigError
        For negative, non-integer or too large seeds, backwards ranges, duplicates, more than
        :data:`MAX_SEEDS` seeds, or an empty specification.
    """
    parts: list[str | int]
    if isinstance(value, str):
        parts = [p for p in value.split(",") if p.strip()]
    elif isinstance(value, bool):
        raise ConfigError(f"seeds must be integers or ranges like '100-139', got {value!r}")
    elif isinstance(value, int):
        parts = [value]
    else:
        try:
            parts = list(value)
        except TypeError:
            raise ConfigError(
                f"seeds must be integers or ranges like '100-139', got {value!r}"
            ) from None
    seeds: list[int] = []
    for part in parts:
        if isinstance(part, bool) or not isinstance(part, (int, str)):
            raise ConfigError(f"seeds must be integers or ranges like '100-139', got {part!r}")
        if isinstance(part, int):
            if part < 0:
                raise ConfigError(f"seeds must be integers >= 0, got {part}")
            seeds.append(_check(part, str(part)))
        else:
            for sub in (p for p in part.split(",") if p.strip()):
                seeds.extend(_expand(sub))
        if len(seeds) > MAX_SEEDS:
            raise ConfigError(f"more than {MAX_SEEDS} seeds given")
    if not seeds:
        raise ConfigError("no seeds given; e.g. '0-9' or '100,101,102'")
    seen: set[int] = set()
    for seed in seeds:
        if seed in seen:
            raise ConfigError(f"seed {seed} is given twice")
        seen.add(seed)
    return tuple(seeds)


def format_seeds(seeds: Iterable[int]) -> str:
    """The shortest ``parse_seeds`` text for ``seeds`` (runs of consecutive seeds as ranges).

    >>> format_seeds([0, 1, 2, 3, 7, 9, 10])
    '0-3,7,9-10'
    """
    out: list[str] = []
    values = list(seeds)
    i = 0
    while i < len(values):
        j = i
        while j + 1 < len(values) and values[j + 1] == values[j] + 1:
            j += 1
        out.append(str(values[i]) if i == j else f"{values[i]}-{values[j]}")
        i = j + 1
    return ",".join(out)
