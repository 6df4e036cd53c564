"""What a scenario tells its ego: barrier shape, ball, speeds, static barriers, steering, trust defaults (docs/design.md §2).

An :class:`EgoProfile` is the only scenario knowledge the egos of :mod:`~.ego` use: they read its
fields and never branch on a scenario's name. The profiles of our scenarios are
:data:`~.merge_profile.MERGE_PROFILE`, :data:`~.merge_profile.MERGE_MAIN_PROFILE` and
:data:`~.intersection_profile.INTERSECTION_PROFILE`, looked up by the env's ``SCENARIO`` name in
:data:`~.profiles.EGO_PROFILES`. They live in ``vehicles/`` (not in the scenario modules) because
data flow one way, scenarios → vehicles (docs/design.md §4): a vehicle never imports an env.
A new scenario adds its profile there, or passes an :class:`EgoProfile` as ``scenario`` to
:func:`~.ego.make_ego_vehicle`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.nominal import IDMParams

__all__ = ["EgoProfile", "StaticBarriers", "LaneIndex"]

LaneIndex = tuple[str, str, int]
#: ``static_barriers(ego, x, kappa)`` → the static rows (``StaticEval`` list) at state ``x``.
StaticBarriers = Callable[[Any, Any, float], list]

BARRIER_FRAMES = ("road", "car")
#: The ego's part in traffic for the tactical layer (``EgoProfile.tactical_role``).
TACTICAL_ROLES = ("junction", "lanes", "ramp", "main-road")
_EMPTY: Mapping[LaneIndex, LaneIndex] = MappingProxyType({})


@dataclass(frozen=True)
class EgoProfile:
    """One scenario's settings for its ego (module docstring); the ego's config overrides the
    numbers (``EgoConfig``'s ``None`` means "the profile's").

    Attributes
    ----------
    name : str
        The scenario's name (``SCENARIO`` of its env); ``ego.scenario`` reads it.
    target_speed_mps : float
        Desired speed of the reference [m/s].
    semi_long_m, semi_lat_m : float
        Semi-axes of the pairwise barrier ellipse, along and across [m].
    c_abs_mps2 : float
        Absolute part of the uncertainty ball b_j = c_rel |â_j| + c_abs [m/s²].
    omega_max_radps : float
        Turn-rate bound of the ego's bicycle [rad/s].
    idm : IDMParams
        The road's IDM norms, for the indifferent-driver nominal (``vehicles/nominal.py``).
    barrier_frame : {"road", "car"}
        ``"road"``: the ellipse lies in the ego's lane frame (side by side in adjacent lanes is
        safe) and road trust gets the along-road direction; ``"car"``: aligned with each other
        car's heading (crossing traffic).
    route_steers : bool
        The route follower owns the steering; the QP filters the acceleration only.
    scores_lane_changes : bool
        The nominal scores cut-ins by MOBIL's safety rule (multi-lane roads).
    input_weight : (float, float)
        QP cost weights on (a, ω), under the user's ``controller_config``.
    road_trust : mapping
        Defaults of ``trust_model="road"`` (``{"rates": {...}, "road": {...}}``), under the
        user's ``controller_config``.
    static_barriers : callable, optional
        ``static_barriers(ego, x, kappa)`` → road edges, lane ends (fixed α, no trust).
    aimed_lanes : mapping
        Lane → the lane the ego aims for while in it (cut-ins into it are scored).
    forced_lanes : mapping
        Lane → the target lane the ego must change into while in it (a lane that ends).
    tactical_role : {"junction", "lanes", "ramp", "main-road"}
        The ego of the tactical controllers (``make_tactical_ego``): ``"junction"`` (default)
        the layer's path-conflict ego with the junction's tuned layer defaults; ``"lanes"`` the
        same ego with the layer's own defaults; ``"ramp"`` the merge ego that chooses a gap to
        merge into; ``"main-road"`` the merge ego that lets distrusted mergers in
        (``vehicles/merge_gaps.py``).
    """

    name: str
    target_speed_mps: float
    semi_long_m: float
    semi_lat_m: float
    c_abs_mps2: float
    omega_max_radps: float
    idm: IDMParams
    barrier_frame: Literal["road", "car"]
    route_steers: bool
    scores_lane_changes: bool
    input_weight: tuple[float, float]
    road_trust: Mapping[str, Mapping[str, Any]]
    static_barriers: StaticBarriers | None = None
    aimed_lanes: Mapping[LaneIndex, LaneIndex] = field(default_factory=lambda: _EMPTY)
    forced_lanes: Mapping[LaneIndex, LaneIndex] = field(default_factory=lambda: _EMPTY)
    tactical_role: Literal["junction", "lanes", "ramp", "main-road"] = "junction"

    def __post_init__(self) -> None:
        # deep-frozen: a profile is shared by every ego of its scenario, so a caller that edits
        # a copy of its defaults must not edit the profile (no global state)
        object.__setattr__(self, "road_trust", MappingProxyType(
            {k: MappingProxyType(dict(v)) for k, v in dict(self.road_trust).items()}
        ))  # fmt: skip
        for key in ("aimed_lanes", "forced_lanes"):
            object.__setattr__(self, key, MappingProxyType(dict(getattr(self, key))))
        if self.barrier_frame not in BARRIER_FRAMES:
            raise ConfigError(
                f"EgoProfile {self.name!r}: barrier_frame must be one of {BARRIER_FRAMES}, "
                f"got {self.barrier_frame!r}"
            )
        if self.tactical_role not in TACTICAL_ROLES:
            raise ConfigError(
                f"EgoProfile {self.name!r}: tactical_role must be one of {TACTICAL_ROLES}, "
                f"got {self.tactical_role!r}"
            )
        for key in ("target_speed_mps", "semi_long_m", "semi_lat_m", "omega_max_radps"):
            value = getattr(self, key)
            if not (isinstance(value, (int, float)) and 0.0 < value < math.inf):
                raise ConfigError(
                    f"EgoProfile {self.name!r}: {key} must be a positive finite number, got "
                    f"{value!r}"
                )
        if not 0.0 <= self.c_abs_mps2 < math.inf:
            raise ConfigError(
                f"EgoProfile {self.name!r}: c_abs_mps2 must be >= 0, got {self.c_abs_mps2!r}"
            )
        if len(self.input_weight) != 2 or min(self.input_weight) <= 0.0:
            raise ConfigError(
                f"EgoProfile {self.name!r}: input_weight must be two positive weights, got "
                f"{self.input_weight!r}"
            )
        unknown = set(self.road_trust) - {"rates", "road"}
        if unknown:
            raise ConfigError(
                f"EgoProfile {self.name!r}: road_trust keys must be 'rates' and/or 'road', got "
                f"{sorted(unknown)}"
            )

    def __hash__(self) -> int:
        """Hash of the compared fields, each mapping as the frozenset of its items: equal profiles
        (``==`` compares the read-only mappings by value) hash equal, so profiles can key a dict.

        A :class:`TypeError` names the field when one holds a value with no hash (an array, say).
        """
        values = []
        for f in dataclasses.fields(self):
            if not f.compare:
                continue
            try:
                value = _hashable(getattr(self, f.name))
                hash(value)
            except TypeError as err:
                raise TypeError(
                    f"EgoProfile {self.name!r} is unhashable: field {f.name!r} holds a value with "
                    f"no hash ({err}); use numbers, strings, tuples and mappings of them"
                ) from None
            values.append(value)
        return hash(tuple(values))

    def __deepcopy__(self, memo: dict) -> EgoProfile:
        """A profile is an immutable value: deep copies of an env or a vehicle share it
        (its read-only mappings could not be copied)."""
        return self

    def __reduce__(self) -> tuple:
        """Pickles with plain dicts in place of the read-only mappings (rebuilt on load)."""
        fields = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        for key in ("road_trust", "aimed_lanes", "forced_lanes"):
            fields[key] = {k: dict(v) if isinstance(v, Mapping) else v
                           for k, v in fields[key].items()}  # fmt: skip
        return (_profile_from_fields, (fields,))

    def aimed_lane(self, lane: LaneIndex, target: LaneIndex) -> LaneIndex:
        """The lane the ego aims for from ``lane`` (its target lane unless the profile says)."""
        return self.aimed_lanes.get(lane, target)

    def target_lane(self, lane: LaneIndex, target: LaneIndex) -> LaneIndex:
        """The ego's target lane: the forced change out of ``lane``, else ``target``."""
        return self.forced_lanes.get(lane, target)

    def static_rows(self, ego: Any, x: Any, kappa: float) -> list:
        """The static barriers at state ``x`` (none without ``static_barriers``)."""
        return [] if self.static_barriers is None else self.static_barriers(ego, x, kappa)


def _hashable(value: Any) -> Any:
    """``value`` with every mapping a frozenset of its items and every list/set a tuple/frozenset,
    recursively; equal values map to equal (hence equally hashed) results."""
    if isinstance(value, Mapping):
        return frozenset((k, _hashable(v)) for k, v in value.items())
    if isinstance(value, (list, tuple)):
        return tuple(_hashable(v) for v in value)
    if isinstance(value, (set, frozenset)):
        return frozenset(_hashable(v) for v in value)
    return value


def _profile_from_fields(fields: dict[str, Any]) -> EgoProfile:
    """Inverse of :meth:`EgoProfile.__reduce__`."""
    return EgoProfile(**fields)  # __post_init__ freezes the mappings again
