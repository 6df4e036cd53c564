"""Typed ``info["trustcbf"]``: the records of one env step, its egos and their neighbours.

The env returns a :class:`StepInfo` under ``info["trustcbf"]`` (docs/contracts.md). The records
are frozen dataclasses that also read like the plain dicts of the contract
(``info["trustcbf"]["egos"][0]["neighbours"][0]["h"]``: they are read-only
:class:`~collections.abc.Mapping` s of their fields), and :meth:`StepInfo.to_dict` gives plain
nested dicts and lists (JSON-ready; NaN stays a float NaN).

Equality is the one gymnasium's determinism check and tests need: two records are equal when all
their fields are, where a NaN field equals a NaN field (a value that was not evaluated is the same
in two identical runs) and ``solve_time_us`` (a wall-clock measurement of the machine, not part of
the simulated state) is not compared. No float subclass is involved: every value is a plain
``float`` / ``int`` / ``bool`` / ``str`` / ``None``.

:func:`check_step_info` checks a step's info — a :class:`StepInfo` or its dict form — against the
contract and names the first bad field; the runner and the tests call it.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from functools import cache
from typing import Any, Union, get_args, get_origin

from trustcbf_highway.errors import ScenarioError

__all__ = ["NeighbourInfo", "EgoInfo", "CollisionInfo", "StepInfo", "check_step_info"]


def _same(a: Any, b: Any) -> bool:
    """Equality with NaN == NaN, through records and sequences."""
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    if isinstance(a, tuple) and isinstance(b, tuple):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return bool(a == b)


class _Record(Mapping[str, Any]):
    """Base of the step-info records: read-only mapping of the fields, NaN-aware equality."""

    def __getitem__(self, key: str) -> Any:
        if key in _field_set(type(self)):
            return getattr(self, key)
        raise KeyError(key)

    def get(self, key: str, default: Any = None) -> Any:
        return getattr(self, key) if key in _field_set(type(self)) else default

    def __contains__(self, key: object) -> bool:
        return key in _field_set(type(self))

    def __iter__(self) -> Iterator[str]:
        return iter(_field_names(type(self)))

    def __len__(self) -> int:
        return len(_field_names(type(self)))

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        return all(_same(getattr(self, f), getattr(other, f)) for f in _compared(type(self)))

    __hash__ = None  # type: ignore[assignment]  # equal records need not have equal timings

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dicts and lists of the record (all fields, timings included)."""
        return {name: _plain(getattr(self, name)) for name in _field_names(type(self))}


def _plain(value: Any) -> Any:
    if isinstance(value, _Record):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(v) for v in value]
    return value


@cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


@cache
def _field_set(cls: type) -> frozenset[str]:
    return frozenset(_field_names(cls))


@cache
def _compared(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls) if f.compare)


@dataclass(frozen=True, eq=False)
class NeighbourInfo(_Record):
    """One observed car of an ego (trust fields NaN where not evaluated; docs/contracts.md).

    ``h`` is the barrier value (high order, h = ḣ0 + κ h0), ``h0`` the position barrier of the
    ego's safety ellipse (< 0: the car's centre is inside it), ``alpha`` [1/s] the pair's rate, ``rho`` the trust (Eq. (trust)
    of the paper) with its distance and angle terms ``rho_d``, ``rho_theta``, ``d`` the estimated
    distance of the neighbour's action from the constraint boundary; ``gap_m`` the rectangle gap
    [m], ``ttc_s`` the time to collision [s] (``inf`` when not closing). ``label``, ``acting``,
    ``attacking`` and ``behavior`` are ground truth for scoring only; ``order`` is the tactical
    layer's crossing order (None for the other controllers).
    """

    id: int
    label: str
    h: float
    alpha: float
    rho: float
    rho_d: float
    rho_theta: float
    d: float
    gap_m: float
    ttc_s: float
    acting: bool
    relevant: bool
    h0: float = math.nan
    attacking: bool = False
    behavior: str | None = None
    order: int | None = None


@dataclass(frozen=True, eq=False)
class EgoInfo(_Record):
    """One controlled ego at the end of an env step (docs/contracts.md)."""

    ego: int
    controller: str
    x_m: float
    y_m: float
    heading_rad: float
    speed_mps: float
    u: tuple[float, ...]
    u_ref: tuple[float, ...]
    qp_status: str
    solve_time_us: float = field(compare=False)
    fallback: bool
    slack: float
    nonfinite_inputs: int
    goal_reached: bool
    stalls: int | None
    path_fallbacks: int | None
    crashed: bool
    collision_with: int | None
    collision_label: str | None
    ego_at_fault: bool | None
    failure: str | None
    blocked_by: str | None
    neighbours: tuple[NeighbourInfo, ...]


@dataclass(frozen=True, eq=False)
class CollisionInfo(_Record):
    """A new contact of the step between objects ``a`` and ``b`` (vid; -1 for obstacles)."""

    a: int
    b: int
    label_a: str
    label_b: str


@dataclass(frozen=True, eq=False)
class StepInfo(_Record):
    """``info["trustcbf"]`` of one env step: the time [s] at its end, the egos, the step's new
    contacts and the traffic–traffic crashes so far."""

    time_s: float
    egos: tuple[EgoInfo, ...]
    collisions: tuple[CollisionInfo, ...]
    traffic_collisions: int


# -- checking ------------------------------------------------------------------------------------
@cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _type_name(tp: Any) -> str:
    return getattr(tp, "__name__", None) or str(tp).replace("typing.", "")


_PLAIN = (float, int, bool, str)


@cache
def _checker(tp: Any) -> Any:
    """A function ``(value, where) -> None`` that checks ``value`` against the type hint ``tp``
    (built once per hint: the runner checks every step of every episode)."""
    origin = get_origin(tp)
    if origin is Union or origin is types.UnionType:
        args = get_args(tp)
        (inner,) = [a for a in args if a is not type(None)]
        check_inner = _checker(inner)
        optional = type(None) in args

        def check_union(value: Any, where: str) -> None:
            if value is None and optional:
                return
            check_inner(value, where)

        return check_union
    if origin is tuple:
        check_item = _checker(get_args(tp)[0])

        def check_tuple(value: Any, where: str) -> None:
            if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
                raise ScenarioError(f"{where}: expected a list, got {type(value).__name__}")
            for i, v in enumerate(value):
                check_item(v, f"{where}[{i}]")

        return check_tuple
    if isinstance(tp, type) and issubclass(tp, _Record):
        return lambda value, where: _check_record(value, tp, where)
    if tp not in _PLAIN:
        raise TypeError(f"no step-info check for the type hint {tp!r}")

    def check_plain(value: Any, where: str) -> None:
        if type(value) is not tp:
            raise ScenarioError(
                f"{where}: expected a plain {_type_name(tp)}, got {type(value).__name__} {value!r}"
            )

    return check_plain


def _check_value(value: Any, tp: Any, where: str) -> None:
    _checker(tp)(value, where)


@cache
def _field_checkers(cls: type) -> tuple[tuple[str, Any], ...]:
    hints = _hints(cls)
    return tuple((name, _checker(hints[name])) for name in _field_names(cls))


def _check_record(value: Any, cls: type, where: str) -> None:
    prefix = f"{where}." if where else ""
    if isinstance(value, cls):  # a record has every field: read them as attributes
        for name, check in _field_checkers(cls):
            check(getattr(value, name), prefix + name)
        return
    if isinstance(value, Mapping) and not isinstance(value, _Record):
        missing = [f for f in _field_names(cls) if f not in value and not _has_default(cls, f)]
        if missing:
            raise ScenarioError(f"{where}: missing {', '.join(map(repr, missing))}")
        unknown = [k for k in value if k not in _field_names(cls)]
        if unknown:
            raise ScenarioError(
                f"{where}: unknown key(s) {', '.join(map(repr, unknown))} (docs/contracts.md)"
            )
        for name, check in _field_checkers(cls):
            if name in value:
                check(value[name], prefix + name)
        return
    raise ScenarioError(f"{where}: expected a {cls.__name__} or a dict, got {value!r}")


@cache
def _has_default(cls: type, name: str) -> bool:
    f = {f.name: f for f in dataclasses.fields(cls)}[name]
    return f.default is not dataclasses.MISSING or f.default_factory is not dataclasses.MISSING


def check_step_info(info: Any) -> StepInfo | Mapping[str, Any]:
    """Check one step's ``info["trustcbf"]`` against the contract (docs/contracts.md).

    Parameters
    ----------
    info
        A :class:`StepInfo`, its :meth:`~StepInfo.to_dict` form, or a whole gymnasium ``info``
        dict holding one under ``"trustcbf"``.

    Returns
    -------
    The ``info["trustcbf"]`` record that was checked.

    Raises
    ------
    ScenarioError
        Naming the first field that is missing, unknown or of the wrong type
        (e.g. ``"egos[0].neighbours[2].h: expected a plain float, got str 'x'"``); a numpy
        scalar or a float subclass is the wrong type (the contract is plain python).
    """
    if isinstance(info, Mapping) and not isinstance(info, _Record) and "trustcbf" in info:
        info = info["trustcbf"]
    _check_record(info, StepInfo, "")
    egos = info["egos"]
    ids = [e["ego"] for e in egos]
    if ids != sorted(set(ids)):
        raise ScenarioError(f"egos: ego ids must be unique and in vid order, got {ids}")
    return info  # type: ignore[no-any-return]
