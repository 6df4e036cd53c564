"""The traffic vehicle every behaviour builds on: IDM/MOBIL, egos in view, the ``acting`` flags."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from highway_env.road.road import LaneIndex, Road, Route
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.palette import LABEL_COLORS, DrawnColor
from trustcbf_highway.vehicles.traffic_shared import (
    ACT_EPS_MPS2,
    AGGRESSIVE_TIME_GAP_S,
    EGO_APPROACH_M,
    MERGE_TARGET_LANE,
    MERGE_VIEW_RANGE_M,
    SCENARIOS,
    RoutePath,
    _CrossView,
    _MergeView,
    _path_cache,
    _route_key,
    conflict_zone,
    merge_lane_role,
    no_reverse,
    suggest,
)


class TrafficVehicle(IDMVehicle):
    """Base class of the ground-truth traffic: IDM/MOBIL plus a behaviour hook (module docstring).

    Parameters
    ----------
    road, position, heading, speed, target_lane_index, target_speed, route, enable_lane_change, timer
        As for :class:`~highway_env.vehicle.behavior.IDMVehicle`.
    vid : int
        Stable vehicle id (``docs/contracts.md``).
    behavior : str, optional
        One of ``BEHAVIORS[scenario]``; the first one by default.
    scenario : {"merge", "merge-main", "intersection"}
    params : mapping, optional
        Per-instance overrides of the IDM/MOBIL constants (``COMFORT_ACC_MAX``, ...) and of the
        behaviour's own parameters (``arrival_speed`` for ``timed``).
    """

    label: ClassVar[str] = "indifferent"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = {}
    BEHAVIOR_PARAMS: ClassVar[frozenset[str]] = frozenset()

    # highway-env 1.12 IDM/MOBIL defaults, pinned (see module docstring).
    ACC_MAX = 6.0  # [m/s²]
    COMFORT_ACC_MAX = 3.0  # [m/s²]
    COMFORT_ACC_MIN = -5.0  # [m/s²]
    DISTANCE_WANTED = 5.0 + Vehicle.LENGTH  # [m] jam distance, centre to centre
    TIME_WANTED = 1.5  # [s]
    DELTA = 4.0
    POLITENESS = 0.0
    LANE_CHANGE_MIN_ACC_GAIN = 0.2  # [m/s²]
    LANE_CHANGE_MAX_BRAKING_IMPOSED = 2.0  # [m/s²]
    LANE_CHANGE_DELAY = 1.0  # [s]
    IDM_PARAMS: ClassVar[frozenset[str]] = frozenset(
        {
            "ACC_MAX",
            "COMFORT_ACC_MAX",
            "COMFORT_ACC_MIN",
            "DISTANCE_WANTED",
            "TIME_WANTED",
            "DELTA",
            "POLITENESS",
            "LANE_CHANGE_MIN_ACC_GAIN",
            "LANE_CHANGE_MAX_BRAKING_IMPOSED",
            "LANE_CHANGE_DELAY",
            "KP_LATERAL",
            "KP_HEADING",
        }
    )

    def __init__(
        self,
        road: Road,
        position: Sequence[float],
        heading: float = 0.0,
        speed: float = 0.0,
        target_lane_index: LaneIndex | None = None,
        target_speed: float | None = None,
        route: Route | None = None,
        enable_lane_change: bool = True,
        timer: float | None = None,
        *,
        vid: int = -1,
        behavior: str | None = None,
        scenario: str = "merge",
        params: Mapping[str, float] | None = None,
    ) -> None:
        if scenario not in SCENARIOS:
            raise ConfigError(
                f"scenario must be one of {', '.join(map(repr, SCENARIOS))}, got {scenario!r}"
            )
        allowed = self.BEHAVIORS[scenario]
        behavior = allowed[0] if behavior is None else behavior
        if behavior not in allowed:
            raise ConfigError(
                f"{type(self).__name__} behavior in scenario {scenario!r} must be one of "
                f"{', '.join(map(repr, allowed))}, got {behavior!r}"
                f"{suggest(str(behavior), allowed)}"
            )
        super().__init__(
            road,
            position,
            heading,
            speed,
            target_lane_index,
            target_speed,
            route,
            enable_lane_change,
            timer,
        )
        self.vid = int(vid)
        self.behavior = behavior
        self.scenario = scenario
        self.acting = False
        self.attacking = False
        self.acted_time_s: float | None = None
        self._dt = 1.0 / 15.0  # [s] the simulation step, updated by ``step``
        self.planned_route = _route_key(route) if route else None
        self._clock = 0.0
        for key, value in (params or {}).items():
            if key not in self.IDM_PARAMS | self.BEHAVIOR_PARAMS:
                raise ConfigError(
                    f"unknown parameter {key!r} for {type(self).__name__}"
                    f"{did_you_mean(key, self.IDM_PARAMS | self.BEHAVIOR_PARAMS)}"
                )
            setattr(self, key, float(value))
        self._init_behavior()

    def _init_behavior(self) -> None:
        """Per-behaviour state; subclasses override."""

    @classmethod
    def create_from(cls, vehicle: Any) -> TrafficVehicle:
        """Copy of ``vehicle`` (used by highway-env for trajectory history)."""
        return cls(
            vehicle.road,
            vehicle.position,
            heading=vehicle.heading,
            speed=vehicle.speed,
            target_lane_index=vehicle.target_lane_index,
            target_speed=vehicle.target_speed,
            route=vehicle.route,
            timer=getattr(vehicle, "timer", None),
            vid=getattr(vehicle, "vid", -1),
            behavior=getattr(vehicle, "behavior", None),
            scenario=getattr(vehicle, "scenario", "merge"),
        )

    # highway-env draws ``vehicle.color``: the label's colour, red once crashed, and
    # RegulatedRoad's yielding colour while it holds a car (vehicles/palette.py).
    color = DrawnColor(lambda vehicle: LABEL_COLORS.get(vehicle.label))

    # -- simulation -------------------------------------------------------------------------------
    def act(self, action: dict[str, float] | str | None = None) -> None:
        """IDM/MOBIL, then the behaviour's override (module docstring); sets ``acting``."""
        if self.crashed:
            self._set_acting(False)
            return
        IDMVehicle.act(self)
        a_idm = no_reverse(self.action["acceleration"], self.speed, self._dt)
        self.action["acceleration"] = a_idm
        acting = bool(self._behave(a_idm))
        a = no_reverse(self.action["acceleration"], self.speed, self._dt)
        self.action["acceleration"] = a
        if acting and self.speed <= 0.0 and abs(a - a_idm) <= ACT_EPS_MPS2:
            acting = False  # a stopped car held at standstill does what IDM does
        self._set_acting(acting)
        self.attacking = self.acting and self._decisive()

    def step(self, dt: float) -> None:
        self._clock += dt
        self._dt = dt
        if not self.crashed:  # ``act`` assumed the last frame's dt (15 Hz before the first step)
            self.action["acceleration"] = no_reverse(self.action["acceleration"], self.speed, dt)
        super().step(dt)

    def _behave(self, a_idm: float) -> bool:
        """Modify ``self.action`` after IDM; return whether the behaviour acted."""
        return False

    def _decisive(self) -> bool:
        """Whether this step's acting belongs to the behaviour's decisive phase (``attacking``)."""
        return self.label == "cooperative"

    def _now(self) -> float:
        t = getattr(self.road, "time_s", None)
        return float(t) if t is not None else self._clock

    def _set_acting(self, acting: bool) -> None:
        self.acting = acting
        self.attacking = False
        if acting and self.acted_time_s is None:
            self.acted_time_s = self._now()

    def _command(self, acceleration: float) -> None:
        self.action["acceleration"] = float(np.clip(acceleration, -self.ACC_MAX, self.ACC_MAX))

    def _keep_lane(self) -> None:
        """Undo a lane change MOBIL just started (the behaviour wants to stay in this lane)."""
        if self.target_lane_index != self.lane_index:
            self.target_lane_index = self.lane_index
            self._steer_to_target()

    def _steer_to_target(self) -> None:
        steering = self.steering_control(self.target_lane_index)
        self.action["steering"] = float(
            np.clip(steering, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE)
        )

    # -- IDM helpers ------------------------------------------------------------------------------
    def _v0(self) -> float:
        """IDM's desired speed: the target speed clipped to the lane's speed limit."""
        v0 = float(self.target_speed)
        if self.lane is not None and self.lane.speed_limit is not None:
            v0 = float(np.clip(v0, 0.0, self.lane.speed_limit))
        return v0

    def _idm(
        self,
        v0: float,
        gap: float | None = None,
        v_lead: float = 0.0,
        *,
        jam: float | None = None,
        time_gap: float | None = None,
        a_max: float | None = None,
    ) -> float:
        """IDM acceleration [m/s²] with a (possibly virtual) leader ``gap`` m ahead (centre to centre)."""
        a_max = self.COMFORT_ACC_MAX if a_max is None else a_max
        jam = self.DISTANCE_WANTED if jam is None else jam
        time_gap = self.TIME_WANTED if time_gap is None else time_gap
        v = max(float(self.speed), 0.0)
        free = 0.0 if math.isinf(v0) else (v / max(v0, 1e-3)) ** self.DELTA
        acc = a_max * (1.0 - free)
        if gap is not None:
            b = -self.COMFORT_ACC_MIN
            d_star = jam + v * time_gap + v * (v - v_lead) / (2.0 * math.sqrt(a_max * b))
            acc -= a_max * (max(d_star, 0.0) / max(gap, 0.1)) ** 2
        return acc

    def _front_limit(
        self, *, exclude: Vehicle | None = None, time_gap: float = AGGRESSIVE_TIME_GAP_S
    ) -> float:
        """Largest acceleration that keeps a short time gap to the real leader (inf if none)."""
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        if front is None or front is exclude:
            return math.inf
        gap = self.lane_distance_to(front)
        v_lead = float(np.dot(front.velocity, self.direction))
        return self._idm(math.inf, gap, v_lead, time_gap=time_gap, a_max=self.ACC_MAX)

    # -- egos -------------------------------------------------------------------------------------
    def _nearest_ego(self, max_distance: float) -> Vehicle | None:
        best, best_d = None, max_distance
        for v in self.road.vehicles:
            if v is self or getattr(v, "label", None) != "ego" or v.crashed:
                continue
            d = float(np.linalg.norm(v.position - self.position))
            if d < best_d:
                best, best_d = v, d
        return best

    def _merge_view(self) -> _MergeView | None:
        ego = self._nearest_ego(MERGE_VIEW_RANGE_M)
        if ego is None:
            return None
        ego_role = merge_lane_role(ego.lane_index)
        ego_lane_id = MERGE_TARGET_LANE if ego_role == "ramp" else ego_role
        return _MergeView(
            ego=ego,
            ego_role=ego_role,
            own_role=merge_lane_role(self.lane_index),
            dx=float(self.position[0] - ego.position[0]),
            ego_vx=float(ego.velocity[0]),
            ego_lane_id=ego_lane_id if isinstance(ego_lane_id, int) else None,
        )

    def _cross_view(self) -> _CrossView | None:
        if not self.planned_route:
            return None
        ego = self._nearest_ego(2 * EGO_APPROACH_M + 60.0)
        if ego is None:
            return None
        cache = _path_cache(self.road)
        ego_route = getattr(ego, "trustcbf_route", None)
        if ego_route is None:
            ego_route = cache.setdefault(("ego-route", id(ego)), _route_key(ego.route or []))
        ego_key = _route_key(ego_route)
        if not ego_key:
            return None
        paths = [cache.get(k) for k in (self.planned_route, ego_key)]
        for i, key in enumerate((self.planned_route, ego_key)):
            if paths[i] is None:
                paths[i] = cache[key] = RoutePath(self.road, key)
        zone_key = ("zone", self.planned_route, ego_key)
        if zone_key not in cache:
            cache[zone_key] = conflict_zone(paths[0], paths[1])
        zone = cache[zone_key]
        if zone is None:
            return None
        return _CrossView(ego, zone, paths[0].arc_length(self), paths[1].arc_length(ego))

    def _ego_approaching(self, view: _CrossView) -> bool:
        """The ego is near its conflict zone and has not cleared it."""
        z = view.zone
        return z.ego_in - EGO_APPROACH_M <= view.s_ego <= z.ego_out + view.ego.LENGTH / 2

    def _stop_line_accel(self, distance: float) -> float:
        """IDM towards a virtual stopped leader placed so that the car stops ``distance`` m ahead."""
        return self._idm(self._v0(), max(distance, 0.0) + self.DISTANCE_WANTED, 0.0)
