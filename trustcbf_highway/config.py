"""Frozen, validated configuration dataclasses.

Every configuration object of the package derives from :class:`ConfigBase`. A config is built from
keyword arguments, from a mapping (:meth:`ConfigBase.from_dict`) or from a YAML/JSON file
(:meth:`ConfigBase.from_file`), and it

* rejects unknown keys with a message naming the key, the class and the closest valid key
  (``unknown key 'alpah' in ControllerConfig; did you mean 'alpha'?``),
* checks types (``int`` is accepted for ``float``; lists become tuples; nested mappings become
  nested configs) and ranges declared with :func:`param`,
* is immutable (``dataclasses.replace`` or :meth:`ConfigBase.replace` derive a modified copy).

Example
-------
>>> from dataclasses import dataclass
>>> @dataclass(frozen=True)
... class Gains(ConfigBase):
...     k: float = param(1.0, gt=0.0, doc="gain [1/s]")
>>> Gains.from_dict({"k": 2}).k
2.0
"""

from __future__ import annotations

import dataclasses
import difflib
import json
import math
import types
import typing
from collections.abc import Mapping
from pathlib import Path
from typing import Any, ClassVar, TypeVar, Union, get_args, get_origin

from trustcbf_highway.errors import ConfigError

__all__ = [
    "ConfigBase",
    "param",
    "did_you_mean",
    "check_keys",
    "load_mapping",
    "load_yaml",
    "MAX_CONFIG_BYTES",
    "MAX_YAML_NODES",
]

#: Largest config file read [bytes] (a benchmark spec is a few hundred bytes).
MAX_CONFIG_BYTES = 4 * 1024 * 1024
#: Most YAML nodes a document may expand to, aliases counted as often as they are used (a
#: guard against "billion laughs" alias bombs, whose expanded size grows exponentially).
MAX_YAML_NODES = 100_000

C = TypeVar("C", bound="ConfigBase")

_MISSING = dataclasses.MISSING


def param(
    default: Any = _MISSING,
    *,
    default_factory: Any = _MISSING,
    ge: float | None = None,
    gt: float | None = None,
    le: float | None = None,
    lt: float | None = None,
    choices: tuple[Any, ...] | None = None,
    doc: str = "",
) -> Any:
    """Declare a config field with an optional range or set of allowed values.

    Parameters
    ----------
    default, default_factory
        As for :func:`dataclasses.field`.
    ge, gt, le, lt
        Inclusive/exclusive lower and upper bounds for numeric fields (each element of a tuple
        field is checked).
    choices
        Allowed values (for strings and other enumerations).
    doc
        One line with the meaning and unit, shown by ``trustcbf-highway envs``.
    """
    metadata = {"ge": ge, "gt": gt, "le": le, "lt": lt, "choices": choices, "doc": doc}
    if default_factory is not _MISSING:
        return dataclasses.field(default_factory=default_factory, metadata=metadata)
    return dataclasses.field(default=default, metadata=metadata)


def did_you_mean(name: str, valid: typing.Iterable[str]) -> str:
    """Return ``"; did you mean 'x'?"`` for the closest valid name, or a list of valid names."""
    valid = sorted(valid)
    close = difflib.get_close_matches(name, valid, n=1, cutoff=0.6)
    if close:
        return f"; did you mean {close[0]!r}?"
    return f"; valid keys are: {', '.join(valid)}"


def check_keys(given: typing.Iterable[str], valid: typing.Iterable[str], where: str) -> None:
    """Raise :class:`ConfigError` for the first key of ``given`` that is not in ``valid``."""
    valid = set(valid)
    for key in given:
        if key not in valid:
            raise ConfigError(f"unknown key {key!r} in {where}{did_you_mean(key, valid)}")


def _type_name(tp: Any) -> str:
    if isinstance(tp, type):
        return tp.__name__
    return str(tp).replace("typing.", "")


def _is_union(tp: Any) -> bool:
    origin = get_origin(tp)
    return origin is Union or origin is types.UnionType


@dataclasses.dataclass(frozen=True)
class ConfigBase:
    """Base class of frozen configuration dataclasses with validation (see module docstring)."""

    _type_hints_cache: ClassVar[dict[type, dict[str, Any]]] = {}

    # -- construction -------------------------------------------------------------------------
    @classmethod
    def from_dict(cls: type[C], data: Mapping[str, Any] | None = None, **overrides: Any) -> C:
        """Build the config from a mapping; unknown keys raise :class:`ConfigError`."""
        if data is None:
            data = {}
        if isinstance(data, cls):
            data = data.to_dict()
        if not isinstance(data, Mapping):
            raise ConfigError(
                f"{cls.__name__} expects a mapping of keys to values, got {type(data).__name__}"
            )
        merged = {**dict(data), **overrides}
        names = {f.name for f in dataclasses.fields(cls) if f.init}
        for key in merged:
            if not isinstance(key, str):
                raise ConfigError(f"config keys must be strings, got {key!r} in {cls.__name__}")
        check_keys(merged, names, cls.__name__)
        return cls(**merged)

    @classmethod
    def from_file(cls: type[C], path: str | Path) -> C:
        """Build the config from a ``.yaml``/``.yml`` or ``.json`` file."""
        return cls.from_dict(load_mapping(path))

    def to_dict(self) -> dict[str, Any]:
        """Plain-python (YAML/JSON-serialisable) representation; inverse of :meth:`from_dict`."""
        out: dict[str, Any] = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, ConfigBase):
                value = value.to_dict()
            elif isinstance(value, tuple):
                value = list(value)
            elif isinstance(value, Mapping):
                value = dict(value)
            out[f.name] = value
        return out

    def replace(self: C, **changes: Any) -> C:
        """Return a copy with ``changes`` applied (validated like the constructor)."""
        check_keys(changes, {f.name for f in dataclasses.fields(self)}, type(self).__name__)
        return dataclasses.replace(self, **changes)

    # -- validation ---------------------------------------------------------------------------
    @classmethod
    def _hints(cls) -> dict[str, Any]:
        hints = ConfigBase._type_hints_cache.get(cls)
        if hints is None:
            hints = typing.get_type_hints(cls)
            ConfigBase._type_hints_cache[cls] = hints
        return hints

    def __post_init__(self) -> None:
        hints = self._hints()
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            where = f"{type(self).__name__}.{f.name}"
            coerced = _coerce(value, hints.get(f.name, Any), where)
            _check_range(coerced, f.metadata, where)
            if coerced is not value:
                object.__setattr__(self, f.name, coerced)
        self.validate()

    def validate(self) -> None:
        """Cross-field checks; subclasses override and raise :class:`ConfigError`."""

    @classmethod
    def describe(cls) -> list[tuple[str, str, str]]:
        """``(name, default, doc)`` for every field, for ``trustcbf-highway envs`` and docs."""
        rows = []
        for f in dataclasses.fields(cls):
            if f.default is not _MISSING:
                default = repr(f.default)
            elif f.default_factory is not _MISSING:
                default = repr(f.default_factory())
            else:
                default = "(required)"
            rows.append((f.name, default, f.metadata.get("doc", "")))
        return rows


def _coerce(value: Any, tp: Any, where: str) -> Any:
    """Check ``value`` against the annotation ``tp`` and return it (possibly converted)."""
    if tp is Any:
        return value
    if _is_union(tp):
        args = get_args(tp)
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _coerce(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError(f"{where} must be {_type_name(tp)}, got {value!r}")
    origin = get_origin(tp)
    if origin is typing.Literal:
        allowed = get_args(tp)
        if value not in allowed:
            raise ConfigError(
                f"{where} must be one of {', '.join(map(repr, allowed))}, got {value!r}"
            )
        return value
    if origin is tuple:
        if not isinstance(value, (tuple, list)):
            raise ConfigError(f"{where} must be a sequence ({_type_name(tp)}), got {value!r}")
        args = get_args(tp)
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_coerce(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if args and len(args) != len(value):
            raise ConfigError(f"{where} must have {len(args)} elements, got {len(value)}")
        if not args:
            return tuple(value)
        return tuple(_coerce(v, a, f"{where}[{i}]") for i, (v, a) in enumerate(zip(value, args)))
    if origin in (dict, Mapping) or tp in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where} must be a mapping, got {value!r}")
        args = get_args(tp)
        if len(args) == 2:
            return {
                _coerce(k, args[0], f"{where} key"): _coerce(v, args[1], f"{where}[{k!r}]")
                for k, v in value.items()
            }
        return dict(value)
    if isinstance(tp, type) and issubclass(tp, ConfigBase):
        if isinstance(value, tp):
            return value
        if isinstance(value, Mapping):
            return tp.from_dict(value)
        raise ConfigError(f"{where} must be a mapping for {tp.__name__}, got {value!r}")
    if tp is float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where} must be a number, got {value!r}")
        value = float(value)
        if math.isnan(value):
            raise ConfigError(f"{where} must be a number, got nan")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{where} must be an integer, got {value!r}")
        return value
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where} must be true or false, got {value!r}")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where} must be a string, got {value!r}")
        return value
    if isinstance(tp, type) and not isinstance(value, tp):
        raise ConfigError(f"{where} must be {tp.__name__}, got {value!r}")
    return value


def _check_range(value: Any, meta: Mapping[str, Any], where: str) -> None:
    if value is None or not meta:
        return
    if isinstance(value, tuple):
        for i, v in enumerate(value):
            _check_range(v, meta, f"{where}[{i}]")
        return
    choices = meta.get("choices")
    if choices is not None and value not in choices:
        raise ConfigError(
            f"{where} must be one of {', '.join(map(repr, choices))}, got {value!r}"
            f"{did_you_mean(str(value), map(str, choices)) if isinstance(value, str) else ''}"
        )
    if not isinstance(value, (int, float)) or isinstance(value, bool):
        return
    ge, gt, le, lt = meta.get("ge"), meta.get("gt"), meta.get("le"), meta.get("lt")
    ok = (
        (ge is None or value >= ge)
        and (gt is None or value > gt)
        and (le is None or value <= le)
        and (lt is None or value < lt)
    )
    if not ok:
        lo = f"[{ge}" if ge is not None else (f"({gt}" if gt is not None else "(-inf")
        hi = f"{le}]" if le is not None else (f"{lt})" if lt is not None else "inf)")
        raise ConfigError(f"{where} must be in {lo}, {hi}, got {value!r}")


def _expanded_size(node: Any, limit: int, where: str) -> int:
    """Nodes of a composed YAML document with every alias expanded, memoised per node (so an
    alias bomb is measured in time linear in its text); ConfigError above ``limit``."""
    import yaml

    sizes: dict[int, int] = {}
    stack: list[tuple[Any, bool]] = [(node, False)]
    while stack:
        current, children_done = stack.pop()
        key = id(current)
        if key in sizes:
            continue
        if isinstance(current, yaml.SequenceNode):
            children = list(current.value)
        elif isinstance(current, yaml.MappingNode):
            children = [n for pair in current.value for n in pair]
        else:
            children = []
        if not children_done:
            stack.append((current, True))
            stack.extend((c, False) for c in children if id(c) not in sizes)
            continue
        total = 1 + sum(sizes.get(id(c), 1) for c in children)
        if total > limit:
            raise ConfigError(
                f"{where} expands to more than {limit} YAML nodes (aliases counted each time "
                "they are used); refusing it (an alias bomb?)"
            )
        sizes[key] = total
    return sizes.get(id(node), 1)


def load_yaml(text: str, where: str = "YAML text", max_nodes: int = MAX_YAML_NODES) -> Any:
    """``yaml.safe_load(text)`` with the expanded document size bounded by ``max_nodes``.

    Only the safe loader's plain data types are built (no Python objects from tags); an alias
    bomb is refused before anything is constructed. Errors are :class:`ConfigError` naming
    ``where``.
    """
    import yaml

    loader = yaml.SafeLoader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _expanded_size(node, max_nodes, where)
        return loader.construct_document(node)
    finally:
        loader.dispose()


def load_mapping(path: str | Path) -> dict[str, Any]:
    """Read a YAML or JSON file holding one mapping; errors name the file.

    The file must be UTF-8 and at most :data:`MAX_CONFIG_BYTES` long; YAML documents may
    expand to at most :data:`MAX_YAML_NODES` nodes (:func:`load_yaml`).
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError(f"config file {str(path)!r} does not exist")
    size = path.stat().st_size
    if size > MAX_CONFIG_BYTES:
        raise ConfigError(
            f"config file {str(path)!r} is {size} bytes; at most {MAX_CONFIG_BYTES} are read"
        )
    raw = path.read_bytes()
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(
            f"config file {str(path)!r} is not UTF-8 text (byte {exc.start}: "
            f"{raw[exc.start : exc.start + 1]!r})"
        ) from None
    suffix = path.suffix.lower()
    try:
        if suffix in (".yaml", ".yml"):
            data = load_yaml(text, f"config file {str(path)!r}")
        elif suffix == ".json":
            data = json.loads(text)
        else:
            raise ConfigError(
                f"config file {str(path)!r} must end in .yaml, .yml or .json, got {suffix!r}"
            )
    except ConfigError:
        raise
    except Exception as exc:  # parse errors from yaml/json
        raise ConfigError(f"could not parse config file {str(path)!r}: {exc}") from exc
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise ConfigError(
            f"config file {str(path)!r} must hold a mapping, got {type(data).__name__}"
        )
    return dict(data)
