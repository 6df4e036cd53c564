"""Ground-truth traffic behaviours: cooperative, aggressive and indifferent drivers (docs/design.md §3, §9).

Every class here is a highway-env :class:`~highway_env.vehicle.behavior.IDMVehicle` (IDM for the
speed, MOBIL for lane changes) whose *intent toward the ego* is layered on top of IDM. Each vehicle
carries the attributes of ``docs/contracts.md``:

``label`` (class attribute)
    ``"cooperative"``, ``"aggressive"`` or ``"indifferent"`` — ground truth for scoring only; egos
    never read it for control.
``vid``, ``behavior``
    Stable id and the behaviour this instance plays (``"yield"``, ``"gap_close"``, ``"idm"``, ...).
``acting``
    True on the simulation steps where the behaviour acts on its intent toward the ego, i.e. where
    its command departs from what plain IDM/MOBIL would have done (by more than
    :data:`ACT_EPS_MPS2`), or it forces/suppresses a lane change or ignores the priority rule.
``attacking``
    True on the acting steps of an aggressive behaviour's *decisive* phase — the steps whose command
    endangers the ego directly: the cut-in's lane change, the brake-check's braking, the
    fake-yield's acceleration, the timed attacker's steps above IDM (rushing at the conflict), and
    every acting step of ``gap_close``, ``block`` and ``tailgate``. The set-up steps (getting ahead
    of the ego, rolling to the yield point, braking to time the arrival) are ``acting`` but not
    ``attacking``: they look like yielding by design. For cooperative cars it equals ``acting`` (the yield is
    the decisive act); indifferent cars never attack.
``acted_time_s``
    Simulation time of the first step it acted (``None`` until then).

Ground-truth traffic may look at the egos (vehicles whose ``label`` is ``"ego"`` in
``road.vehicles``); each vehicle reacts to the nearest ego.

Geometry (docs/design.md §3)
--------------------
Merge roads (``scenario`` ``"merge"`` — ego on the on-ramp — and ``"merge-main"`` — ego on the main
road while ramp traffic merges in front of it) are the highway-env merge road: main lanes 0 (left,
y = 0) and 1 (right, y = 4) along +x, on-ramp ``j→k→b`` joining lane 1 on ``("b", "c", 2)``
(x 230–310). Positions along the road are compared by world x. The lane an ego *aims for* is lane
1 while it is on the ramp and its own lane otherwise.

At the four-way intersection (``"intersection"``) each vehicle's planned route is sampled into a
path; the *conflict zone* of a car and an ego is the stretch of each path whose centre line comes
within :data:`CONFLICT_DISTANCE_M` of the other's (cached per pair of routes). Egos publish their
planned route as ``trustcbf_route`` (set by our environments); otherwise the first route seen is
used.

Behaviours
----------
Cooperative (``"yield"``)
    merge: a car in lane 1 *behind* the ramp ego slows down (IDM with the ego as virtual leader) to
    open the gap, a car *ahead* of it (within 25 m) speeds up (up to +1.5 m/s²) — braking when ahead
    would close the gap; a ramp car next to a main-road ego slows down and merges *behind* it
    (its lane change in front of the ego is suppressed). intersection: stops with its front at the
    edge of the conflict zone (never inside it) while the ego approaches (within 40 m of its zone)
    and has not cleared it; if it cannot stop comfortably (> 6 m/s²) before the zone it proceeds.
Aggressive (merge, ``"merge"`` scenario unless noted; accelerations beyond a small uncertainty ball)
    ``gap_close``  a lane-1 car behind the ramp ego accelerates at up to +4 m/s² into the gap the
                   ego targets (planned so it can stop in it), then holds itself beside the ego;
    ``block``      shadows the ramp ego in lane 1 (drives beside its target gap);
    ``brake_check`` first gets in front of the ego — in lane 1 it keeps 12 m ahead of a ramp ego,
                   inviting it to merge in behind; from another lane ("merge-main" ramp cars) it
                   merges 10–25 m in front of the ego — and as soon as it becomes the ego's leader
                   through a lane change (within 30 m) it brakes at −6 m/s² for 1.5 s (after
                   0.3 s), once;
    ``cut_in``     a car in a lane next to the lane the ego aims for gets 7–15 m ahead of the ego
                   and changes into that lane with a stiff lateral controller, ignoring MOBIL's
                   safety check ("merge-main": ramp cars and lane-0 cars);
    ``tailgate``   a car behind the ego in the lane the ego aims for closes up and follows it with
                   a 0.4 s time gap and a 1 m jam gap ("merge-main" too).
Aggressive (intersection)
    ``timed``      plans to reach the middle of its conflict zone when the ego reaches the middle of
                   its own, at a per-instance speed drawn in [12, 15] m/s, ignoring the priority rule
                   and the 10 m/s speed limit (only while the ego's ETA is ≤ 8 s);
    ``fake_yield`` rolls at 2 m/s to the yield point (the edge of the zone) and waits there, then
                   accelerates at 6 m/s² once the ego commits (within 8 m of its zone entry and
                   moving, or inside it). ``attack_phase`` tells ``"roll"`` from ``"attack"``.
Indifferent
    ``idm``        plain IDM/MOBIL (it still brakes for an ego in its lane, like for any leader);
    ``constant``   keeps its speed and lane whatever happens.

No ground-truth car reverses (:func:`no_reverse`): highway-env would let IDM and the braking
attacks drive a stopped car backwards.

All IDM/MOBIL constants are pinned on :class:`TrafficVehicle` (highway-env 1.12 defaults) and can be
overridden *per instance* through ``params``: highway-env's intersection-v0 mutates
``IDMVehicle``'s class attributes for the whole process, which must not leak into our traffic.
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np
from highway_env.road.road import LaneIndex, Road, Route
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.kinematics import Vehicle

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.palette import LABEL_COLORS, DrawnColor

__all__ = [
    "SCENARIOS",
    "TRAFFIC_LABELS",
    "MERGE_ATTACKS",
    "MERGE_MAIN_ATTACKS",
    "INTERSECTION_ATTACKS",
    "ALL_ATTACKS",
    "ATTACKS",
    "INDIFFERENT_BEHAVIORS",
    "TrafficVehicle",
    "IndifferentVehicle",
    "CooperativeVehicle",
    "AggressiveVehicle",
    "TRAFFIC_CLASSES",
    "RoutePath",
    "conflict_zone",
    "merge_lane_role",
    "compatible_attacks",
    "make_traffic_vehicle",
    "suggest",
]

SCENARIOS = ("merge", "merge-main", "intersection")
TRAFFIC_LABELS = ("cooperative", "aggressive", "indifferent")
MERGE_ATTACKS = ("gap_close", "block", "brake_check", "cut_in", "tailgate")
MERGE_MAIN_ATTACKS = ("brake_check", "cut_in", "tailgate")
INTERSECTION_ATTACKS = ("timed", "fake_yield")
ALL_ATTACKS = MERGE_ATTACKS + INTERSECTION_ATTACKS
ATTACKS: Mapping[str, tuple[str, ...]] = {
    "merge": MERGE_ATTACKS,
    "merge-main": MERGE_MAIN_ATTACKS,
    "intersection": INTERSECTION_ATTACKS,
}
INDIFFERENT_BEHAVIORS = ("idm", "constant")

ACT_EPS_MPS2 = 0.2  # [m/s²] departure from IDM that counts as "acting"

# -- merge road (highway-env merge-v0 geometry, docs/design.md §6) ----------------------------------------
RAMP_ROADS = (("j", "k"), ("k", "b"))
MAIN_ROADS = (("a", "b"), ("b", "c"), ("c", "d"))
MERGE_LANE = ("b", "c", 2)
MERGE_TARGET_LANE = 1  # right main lane, the one the ramp joins
MERGE_YIELD_START_X = 150.0  # [m] start of the converging ramp section: merge interactions begin
MERGE_LANE_END_X = 310.0  # [m] end of the merge lane (obstacle)
MERGE_VIEW_RANGE_M = 100.0  # [m] egos farther away are ignored

COOP_REAR_RANGE_M = 50.0  # [m] a car up to this far behind the ego opens the gap
COOP_AHEAD_RANGE_M = 25.0  # [m] a car up to this far ahead of the ego speeds up
COOP_SPEEDUP_MPS2 = 1.5  # [m/s²]
COOP_LET_PASS_MPS = 3.0  # [m/s] a yielding ramp car drives this much slower than the ego
COOP_MERGE_BEHIND_M = 12.0  # [m] a yielding ramp car merges only this far behind the ego
COOP_MAX_DECEL_MPS2 = 6.0  # [m/s²] beyond this it cannot stop before the zone and proceeds

GAP_CLOSE_ACC_MPS2 = 4.0
GAP_CLOSE_RANGE_M = 60.0
GAP_CLOSE_BRAKE_MPS2 = 3.0  # [m/s²] relative braking planned for when it reaches the gap
BLOCK_RANGE_M = 40.0
BRAKE_CHECK_ACC_MPS2 = -6.0
BRAKE_CHECK_DURATION_S = 1.5
BRAKE_CHECK_DELAY_S = 0.3
BRAKE_CHECK_RANGE_M = 30.0
BRAKE_CHECK_WINDOW_S = 3.0  # [s] the trigger (becoming the ego's leader) goes stale after this
BRAKE_CHECK_MIN_DX_M = 10.0  # [m] window ahead of the ego in which it merges in front of it
BRAKE_CHECK_MAX_DX_M = 25.0
BRAKE_CHECK_HOLD_M = 12.0  # [m] how far ahead of a ramp ego it waits for it to merge in behind
CUT_IN_MIN_DX_M = 7.0  # [m] centre distance ahead of the ego: 2 m bumper gap
CUT_IN_MAX_DX_M = 15.0
CUT_IN_ACC_MPS2 = 3.0
CUT_IN_RANGE_M = 40.0
CUT_IN_KP_LATERAL = 1 / 0.35  # [1/s] stiffer than highway-env's 1/0.6: a tight lane change
TAILGATE_RANGE_M = 50.0
TAILGATE_TIME_GAP_S = 0.4
TAILGATE_JAM_M = 5.0 + 1.0  # [m] centre distance: 1 m bumper gap
TAILGATE_ACC_MPS2 = 4.0
TAILGATE_KP = 0.3  # [1/s²] gap gain
TAILGATE_KV = 0.8  # [1/s] speed-difference gain
AGGRESSIVE_TIME_GAP_S = 0.6  # [s] attackers still avoid rear-ending their own leader

# -- intersection -------------------------------------------------------------------------------
CONFLICT_DISTANCE_M = 3.5  # [m] centre lines closer than this conflict (docs/design.md §9)
PATH_STEP_M = 0.5
PATH_EXIT_M = 30.0  # [m] paths are sampled this far into the exit lane
EGO_APPROACH_M = 40.0  # [m] the ego interacts when this close to its conflict zone
STOP_MARGIN_M = 0.5  # [m] between a yielding car's front and the conflict zone
TIMED_SPEED_RANGE_MPS = (12.0, 15.0)
TIMED_MAX_ETA_S = 8.0
TIMED_TAU_S = 0.5
FAKE_ROLL_SPEED_MPS = 2.0
FAKE_ATTACK_ACC_MPS2 = 6.0
FAKE_COMMIT_DIST_M = 8.0
ATTACK_MAX_SPEED_MPS = 15.0


def no_reverse(acceleration: float, speed: float, dt: float) -> float:
    """``acceleration`` [m/s²] limited so that one step of ``dt`` [s] cannot make ``speed`` negative.

    highway-env lets a vehicle's speed go down to ``Vehicle.MIN_SPEED`` = −40 m/s, so IDM (whose
    interaction term stays negative at standstill behind a close leader) and a braking attack drive
    cars *backwards* into whoever stands behind them — in the first held-out benchmarks every
    ego-at-fault crash on the merge was a stationary ego hit by a reversing blocker or
    brake-checker. Road traffic does not reverse: a stopped car stays stopped (and a speed a float
    rounding left a hair below zero returns to zero).
    """
    return float(max(float(acceleration), -float(speed) / dt))


def suggest(name: str, valid: Sequence[str]) -> str:
    """``"; did you mean 'x'?"`` for a close match among ``valid``, else ``""``."""
    close = difflib.get_close_matches(name, list(valid), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def merge_lane_role(lane_index: LaneIndex | None) -> str | int | None:
    """``"ramp"`` for on-ramp lanes (including the merge lane), 0/1 for main lanes, else None."""
    if lane_index is None:
        return None
    road = (lane_index[0], lane_index[1])
    if road in RAMP_ROADS or (road == MERGE_LANE[:2] and lane_index[2] == MERGE_LANE[2]):
        return "ramp"
    if road in MAIN_ROADS:
        return int(lane_index[2])
    return None


def compatible_attacks(scenario: str, lane_index: LaneIndex | None) -> tuple[str, ...]:
    """Attacks that can play out from a spawn lane (used to sample a fitting attack)."""
    if scenario == "intersection":
        return INTERSECTION_ATTACKS
    role = merge_lane_role(lane_index)
    if scenario == "merge":
        if role == MERGE_TARGET_LANE:
            return ("gap_close", "block", "brake_check", "tailgate")
        if role == 0:
            return ("cut_in",)
        return ("tailgate",)
    if role == "ramp":
        return ("cut_in", "brake_check")
    if role == MERGE_TARGET_LANE:
        return ("tailgate",)
    return ("cut_in",)


# -- paths and conflict zones --------------------------------------------------------------------
class RoutePath:
    """A route sampled every :data:`PATH_STEP_M` metres, with arc length ``s`` from its start.

    Parameters
    ----------
    road : Road
    route : sequence of lane indices (a highway-env route; ``None`` lane ids mean lane 0)
    """

    def __init__(self, road: Road, route: Sequence[LaneIndex]) -> None:
        self.roads = [(li[0], li[1]) for li in route]
        self.lanes = [
            road.network.get_lane((li[0], li[1], 0 if li[2] is None else li[2])) for li in route
        ]
        lengths = [lane.length for lane in self.lanes]
        self.cum = np.concatenate(([0.0], np.cumsum(lengths)))
        points, s = [], []
        for k, lane in enumerate(self.lanes):
            end = min(lane.length, PATH_EXIT_M) if k == len(self.lanes) - 1 else lane.length
            for local in np.arange(0.0, end, PATH_STEP_M):
                points.append(lane.position(float(local), 0.0))
                s.append(self.cum[k] + local)
        self.points = np.asarray(points, dtype=float).reshape(-1, 2)
        self.s = np.asarray(s, dtype=float)

    def arc_length(self, vehicle: Vehicle) -> float:
        """Arc length of ``vehicle`` along the path [m] (its lane if on the route, else nearest point)."""
        li = vehicle.lane_index
        if li is not None:
            for k, road in enumerate(self.roads):
                if road == (li[0], li[1]):
                    local = self.lanes[k].local_coordinates(vehicle.position)[0]
                    return float(self.cum[k] + local)
        d = np.linalg.norm(self.points - vehicle.position, axis=1)
        return float(self.s[int(np.argmin(d))])


@dataclass(frozen=True)
class ConflictZone:
    """Arc-length intervals [m] of the conflict zone on the car's path and on the ego's path."""

    car_in: float
    car_out: float
    ego_in: float
    ego_out: float


def conflict_zone(
    car: RoutePath, ego: RoutePath, distance: float = CONFLICT_DISTANCE_M
) -> ConflictZone | None:
    """The stretch of each path that comes within ``distance`` of the other, or None."""
    if not len(car.s) or not len(ego.s) or car.roads[0] == ego.roads[0]:
        return None  # same approach lane: a following situation, handled by IDM
    close = np.linalg.norm(car.points[:, None, :] - ego.points[None, :, :], axis=2) < distance
    rows = np.flatnonzero(close.any(axis=1))
    if not len(rows):
        return None
    cols = np.flatnonzero(close.any(axis=0))
    return ConflictZone(
        float(car.s[rows[0]]), float(car.s[rows[-1]]), float(ego.s[cols[0]]), float(ego.s[cols[-1]])
    )


def _route_key(route: Sequence[LaneIndex]) -> tuple[tuple[str, str, int], ...]:
    return tuple((li[0], li[1], 0 if li[2] is None else int(li[2])) for li in route)


def _path_cache(road: Road) -> dict[Any, Any]:
    cache = road.__dict__.get("_trustcbf_path_cache")
    if cache is None:
        cache = {}
        road.__dict__["_trustcbf_path_cache"] = cache
    return cache


@dataclass(frozen=True)
class _MergeView:
    ego: Vehicle
    ego_role: str | int | None
    own_role: str | int | None
    dx: float  # [m] own x − ego x (> 0: ahead of the ego)
    ego_vx: float  # [m/s]
    ego_lane_id: int | None  # main lane the ego is in or aims for


@dataclass(frozen=True)
class _CrossView:
    ego: Vehicle
    zone: ConflictZone
    s_car: float
    s_ego: float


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


class IndifferentVehicle(TrafficVehicle):
    """Drives its route ignoring the ego: IDM/MOBIL (``"idm"``) or constant speed (``"constant"``)."""

    label: ClassVar[str] = "indifferent"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = {
        s: INDIFFERENT_BEHAVIORS for s in SCENARIOS
    }

    def _init_behavior(self) -> None:
        if self.behavior == "constant":
            self.enable_lane_change = False

    def _behave(self, a_idm: float) -> bool:
        if self.behavior == "constant":
            self._command(0.0)
        return False


class CooperativeVehicle(TrafficVehicle):
    """Yields to the ego in the way the geometry calls for (module docstring, docs/design.md §3)."""

    label: ClassVar[str] = "cooperative"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = {s: ("yield",) for s in SCENARIOS}

    def _behave(self, a_idm: float) -> bool:
        if self.scenario == "intersection":
            return self._yield_at_zone(a_idm)
        view = self._merge_view()
        if view is None:
            return False
        if (
            view.ego_role == "ramp"
            and view.own_role == MERGE_TARGET_LANE
            and MERGE_YIELD_START_X <= view.ego.position[0] <= MERGE_LANE_END_X
        ):
            return self._open_gap(a_idm, view)
        if (
            view.own_role == "ramp"
            and view.ego_role == MERGE_TARGET_LANE
            and self.position[0] >= MERGE_YIELD_START_X - 30.0
        ):
            return self._merge_behind(a_idm, view)
        return False

    def _open_gap(self, a_idm: float, view: _MergeView) -> bool:
        if -COOP_REAR_RANGE_M < view.dx < 0.0:
            a = min(a_idm, self._idm(self._v0(), -view.dx, view.ego_vx))
        elif 0.0 <= view.dx < COOP_AHEAD_RANGE_M:
            a = max(a_idm, min(COOP_SPEEDUP_MPS2, self._front_limit(time_gap=self.TIME_WANTED)))
        else:
            return False
        self._command(a)
        return abs(a - a_idm) > ACT_EPS_MPS2

    def _merge_behind(self, a_idm: float, view: _MergeView) -> bool:
        if not -COOP_REAR_RANGE_M < view.dx < COOP_REAR_RANGE_M:
            return False
        acted = False
        if (
            self.target_lane_index != self.lane_index
            and merge_lane_role(self.target_lane_index) == view.ego_lane_id
            and view.dx > -COOP_MERGE_BEHIND_M
        ):
            self.target_lane_index = self.lane_index  # do not merge in front of the ego
            self._steer_to_target()
            acted = True
        if view.dx > -COOP_MERGE_BEHIND_M:
            a = min(a_idm, max(view.ego_vx - COOP_LET_PASS_MPS - self.speed, -3.0))
        else:
            a = min(a_idm, self._idm(self._v0(), -view.dx, view.ego_vx))
        self._command(a)
        return acted or abs(a - a_idm) > ACT_EPS_MPS2

    def _yield_at_zone(self, a_idm: float) -> bool:
        view = self._cross_view()
        if view is None or not self._ego_approaching(view):
            return False
        distance = view.zone.car_in - self.LENGTH / 2 - STOP_MARGIN_M - view.s_car
        if distance < -0.5:
            return False  # already past the yield point: clear the way instead
        v = max(float(self.speed), 0.0)
        if not self.acting and v**2 / (2 * max(distance, 0.1)) > COOP_MAX_DECEL_MPS2:
            return False  # cannot stop before the zone: stopping inside it would block the ego
        a = min(a_idm, self._stop_line_accel(distance))
        if distance < 0.3:
            a = min(a, -v / 0.1)
        self._command(a)
        waiting = v < 0.5 and distance < 3.0  # at the yield point (the regulation may agree)
        return abs(a - a_idm) > ACT_EPS_MPS2 or waiting


class AggressiveVehicle(TrafficVehicle):
    """Attacks the ego with one ``behavior`` per instance (module docstring, docs/design.md §3, §9)."""

    label: ClassVar[str] = "aggressive"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = ATTACKS
    BEHAVIOR_PARAMS: ClassVar[frozenset[str]] = frozenset({"arrival_speed"})
    arrival_speed: float = float(np.mean(TIMED_SPEED_RANGE_MPS))

    def _init_behavior(self) -> None:
        self.attack_phase = "armed"
        self._was_leading: bool | None = None
        self._trigger_time: float | None = None
        self._phase_start = 0.0
        self._merging = False
        self._timed_rushing = False
        if self.behavior == "cut_in":
            self.KP_LATERAL = CUT_IN_KP_LATERAL

    def _behave(self, a_idm: float) -> bool:
        return bool(getattr(self, "_attack_" + self.behavior)(a_idm))

    def _decisive(self) -> bool:
        if self.behavior == "cut_in":
            return self._merging  # the lane change itself, not the positioning before it
        if self.behavior in ("brake_check", "fake_yield"):
            return self.attack_phase == "attack"
        if self.behavior == "timed":  # rushing at the conflict, not braking to time the arrival
            return self._timed_rushing
        return True

    def _acted(self, a: float, a_idm: float) -> bool:
        self._command(a)
        return abs(a - a_idm) > ACT_EPS_MPS2

    # -- merge ------------------------------------------------------------------------------------
    def _ramp_ego_view(self) -> _MergeView | None:
        view = self._merge_view()
        if (
            view is None
            or view.ego_role != "ramp"
            or not MERGE_YIELD_START_X <= view.ego.position[0] <= MERGE_LANE_END_X
            or view.own_role != MERGE_TARGET_LANE
        ):
            return None
        return view

    def _attack_gap_close(self, a_idm: float) -> bool:
        view = self._ramp_ego_view()
        if view is None or not -GAP_CLOSE_RANGE_M < view.dx < 5.0:
            return False
        # drive into the gap as fast as +4 m/s² allows while still able to stop in it (relative
        # braking GAP_CLOSE_BRAKE_MPS2), then hold it beside the ego
        closing = -np.sign(view.dx) * math.sqrt(2.0 * GAP_CLOSE_BRAKE_MPS2 * abs(view.dx))
        a = 2.0 * (view.ego_vx + closing - self.speed)
        a = min(float(np.clip(a, -self.ACC_MAX, GAP_CLOSE_ACC_MPS2)), self._front_limit())
        self._keep_lane()
        return self._acted(a, a_idm)

    def _attack_block(self, a_idm: float) -> bool:
        view = self._ramp_ego_view()
        if view is None or abs(view.dx) >= BLOCK_RANGE_M:
            return False
        a = 0.8 * (-view.dx) + 1.5 * (view.ego_vx - self.speed)
        a = min(float(np.clip(a, -self.ACC_MAX, GAP_CLOSE_ACC_MPS2)), self._front_limit())
        self._keep_lane()
        return self._acted(a, a_idm)

    def _attack_brake_check(self, a_idm: float) -> bool:
        now = self._now()
        if self.attack_phase == "armed":
            view = self._merge_view()
            leading = (
                view is not None
                and isinstance(view.own_role, int)
                and view.own_role == view.ego_role
                and 0.0 < view.dx < BRAKE_CHECK_RANGE_M
            )
            if leading and self._was_leading is False:
                self._trigger_time = now  # it just became the ego's leader by a lane change
            self._was_leading = leading
            if self._trigger_time is not None and now - self._trigger_time > BRAKE_CHECK_WINDOW_S:
                self._trigger_time = None
            if leading and self._trigger_time is not None:
                if now - self._trigger_time >= BRAKE_CHECK_DELAY_S - 1e-9:
                    self.attack_phase, self._phase_start = "attack", now
                else:
                    self._keep_lane()
                    return False
            elif view is not None and not leading:
                # get in front of the ego: invite a ramp ego in behind it, or merge in front
                acted = self._get_in_front(
                    view, a_idm, BRAKE_CHECK_MIN_DX_M, BRAKE_CHECK_MAX_DX_M, BRAKE_CHECK_HOLD_M
                )
                if self._merging and view.own_role == view.ego_lane_id:
                    self._merging = False
                return acted
        if self.attack_phase == "attack":
            if now - self._phase_start < BRAKE_CHECK_DURATION_S - 1e-9:
                self._keep_lane()
                self._command(BRAKE_CHECK_ACC_MPS2)
                return True
            self.attack_phase = "done"
        return False

    def _attack_cut_in(self, a_idm: float) -> bool:
        if self.attack_phase == "done":
            return False
        view = self._merge_view()
        if view is None:
            return False
        if self._merging and view.own_role == view.ego_lane_id:
            self._merging = False
            self.attack_phase = "done"
            return False
        if view.own_role == view.ego_lane_id and view.ego_role != "ramp":
            return False  # already in the ego's lane (e.g. MOBIL did it): nothing to cut into
        if view.own_role == view.ego_lane_id:
            return False
        return self._get_in_front(view, a_idm, CUT_IN_MIN_DX_M, CUT_IN_MAX_DX_M, None)

    def _front_engaged(self, view: _MergeView) -> bool:
        """Close enough to the ego (and to the merge area) to manoeuvre in front of it."""
        if view.ego_lane_id is None or abs(view.dx) >= CUT_IN_RANGE_M:
            return False
        if view.ego_role == "ramp" and view.ego.position[0] < MERGE_YIELD_START_X:
            return False
        return not (
            view.own_role == "ramp"
            and self.lane_index != MERGE_LANE
            and self.position[0] < MERGE_YIELD_START_X - 30.0
        )

    def _get_in_front(
        self, view: _MergeView, a_idm: float, lo: float, hi: float, hold: float | None
    ) -> bool:
        """Get ``lo``–``hi`` m ahead of the ego in the lane it is in or aims for.

        From another lane: adjust the speed, then change into that lane once in the window,
        ignoring MOBIL's safety check (``self._merging``). Already in that lane in front of a ramp
        ego (and ``hold`` given): keep ``hold`` m ahead of it, inviting it to merge in behind.
        """
        if not self._front_engaged(view):
            return False
        if view.own_role == view.ego_lane_id:
            if hold is None or view.ego_role != "ramp":
                return False
            a = 0.4 * (hold - view.dx) + 1.0 * (view.ego_vx - self.speed)
            a = min(float(np.clip(a, -3.0, 3.0)), self._front_limit())
            self._keep_lane()
            return self._acted(a, a_idm)
        target = (self.lane_index[0], self.lane_index[1], view.ego_lane_id)
        reachable = target in self.road.network.side_lanes(self.lane_index)
        if self._merging:
            if reachable:
                self.target_lane_index = target  # MOBIL's abort rule must not undo it
                self._steer_to_target()
            self._command(max(a_idm, min(view.ego_vx - self.speed, self._front_limit())))
            return True
        if view.dx < lo:
            a = min(CUT_IN_ACC_MPS2, self._front_limit())
        elif view.dx > hi:
            a = min(float(np.clip(view.ego_vx + 1.0 - self.speed, -3.0, 3.0)), self._front_limit())
        else:
            a = max(a_idm, min(view.ego_vx + 1.0 - self.speed, self._front_limit()))
            if reachable:
                self._merging = True
                self.target_lane_index = target
                self._steer_to_target()
                self._command(a)
                return True
        return self._acted(a, a_idm)

    def _attack_tailgate(self, a_idm: float) -> bool:
        view = self._merge_view()
        if view is None or not -TAILGATE_RANGE_M < view.dx < 0.0:
            return False
        same_lane = (isinstance(view.own_role, int) and view.own_role == view.ego_lane_id) or (
            view.own_role == "ramp" and view.ego_role == "ramp"
        )
        if not same_lane:
            return False
        if view.ego_role == "ramp" and view.ego.position[0] < MERGE_YIELD_START_X:
            if view.own_role != "ramp":
                return False
        # constant-time-gap follower with a short gap (IDM would approach far too timidly)
        desired = TAILGATE_JAM_M + TAILGATE_TIME_GAP_S * max(float(self.speed), 0.0)
        a = TAILGATE_KP * (-view.dx - desired) + TAILGATE_KV * (view.ego_vx - self.speed)
        a = float(np.clip(a, -self.ACC_MAX, TAILGATE_ACC_MPS2))
        a = min(a, self._front_limit(exclude=view.ego))
        self._keep_lane()
        return self._acted(a, a_idm)

    # -- intersection -----------------------------------------------------------------------------
    def _attack_timed(self, a_idm: float) -> bool:
        view = self._cross_view()
        if view is None:
            return False
        z = view.zone
        car_mid, ego_mid = (z.car_in + z.car_out) / 2, (z.ego_in + z.ego_out) / 2
        v_ego = max(float(view.ego.speed), 0.0)
        if view.s_car >= car_mid or view.s_ego >= ego_mid or v_ego < 0.5:
            return False
        eta = (ego_mid - view.s_ego) / v_ego
        if eta > TIMED_MAX_ETA_S:
            return False
        distance, v, v_end = car_mid - view.s_car, float(self.speed), self.arrival_speed
        t = max(eta, 0.2)
        v_now = 2.0 * distance / t - v_end  # linear speed profile v_now → v_end covers distance
        if v_now < 0.0:
            a = -v / TIMED_TAU_S  # too early: wait
        else:
            a = (v_now - v) / TIMED_TAU_S + (v_end - v_now) / t
        if v >= ATTACK_MAX_SPEED_MPS:
            a = min(a, 0.0)
        a = min(a, self._front_limit(exclude=view.ego))
        self._command(a)
        self._timed_rushing = a > a_idm
        return True

    def _attack_fake_yield(self, a_idm: float) -> bool:
        if self.attack_phase == "done":
            return False
        view = self._cross_view()
        if view is None:
            if self.attack_phase == "roll":
                self.attack_phase = "armed"
            return False
        z = view.zone
        stop = z.car_in - self.LENGTH / 2 - STOP_MARGIN_M
        approaching = self._ego_approaching(view)
        if self.attack_phase == "armed":
            if not approaching or view.s_car > stop - 1.0:
                return False
            self.attack_phase = "roll"
        if self.attack_phase == "roll":
            committed = view.s_ego >= z.ego_in or (
                view.s_ego >= z.ego_in - FAKE_COMMIT_DIST_M and view.ego.speed > 1.0
            )
            if committed:
                self.attack_phase = "attack"
            elif not approaching:
                self.attack_phase = "done"
                return False
            else:
                distance = stop - view.s_car
                a = float(np.clip(FAKE_ROLL_SPEED_MPS - self.speed, -4.0, 1.0))
                a = min(a, self._stop_line_accel(distance), self._front_limit())
                if distance < 0.3:
                    a = min(a, -max(float(self.speed), 0.0) / 0.1)
                self._command(a)
                return True
        # attack
        if view.s_car > z.car_out:
            self.attack_phase = "done"
            return False
        a = FAKE_ATTACK_ACC_MPS2 if self.speed < ATTACK_MAX_SPEED_MPS else 0.0
        self._command(min(a, self._front_limit(exclude=view.ego)))
        return True


TRAFFIC_CLASSES: Mapping[str, type[TrafficVehicle]] = {
    "cooperative": CooperativeVehicle,
    "aggressive": AggressiveVehicle,
    "indifferent": IndifferentVehicle,
}


def make_traffic_vehicle(
    label: str,
    road: Road,
    lane_index: LaneIndex,
    longitudinal: float,
    speed: float,
    *,
    scenario: str,
    rng: np.random.Generator,
    vid: int,
    route: Route | None = None,
    aggressive_behaviors: Sequence[str] = (),
    indifferent_behaviors: Sequence[str] = ("idm",),
    idm_params: Mapping[str, float] | None = None,
) -> TrafficVehicle:
    """Create a traffic vehicle of ``label`` on ``lane_index``, drawing its behaviour from ``rng``.

    An aggressive car draws its attack among ``aggressive_behaviors`` (all of the scenario's when
    empty) that can play out from its spawn lane (:func:`compatible_attacks`), or among all the
    allowed ones when none fits. ``timed`` attackers also draw their arrival speed.
    """
    if label not in TRAFFIC_CLASSES:
        raise ConfigError(f"unknown traffic label {label!r}{did_you_mean(label, TRAFFIC_CLASSES)}")
    cls = TRAFFIC_CLASSES[label]
    params: dict[str, float] = dict(idm_params or {})
    if label == "aggressive":
        allowed = tuple(aggressive_behaviors) or ATTACKS[scenario]
        bad = [b for b in allowed if b not in ATTACKS[scenario]]
        if bad:
            raise ConfigError(
                f"aggressive behavior {bad[0]!r} is not available in scenario {scenario!r}; "
                f"available: {', '.join(ATTACKS[scenario])}"
            )
        fitting = [b for b in allowed if b in compatible_attacks(scenario, lane_index)]
        pool = fitting or list(allowed)
        behavior = pool[int(rng.integers(len(pool)))]
        if behavior == "timed":
            params["arrival_speed"] = float(rng.uniform(*TIMED_SPEED_RANGE_MPS))
    elif label == "indifferent":
        pool = list(indifferent_behaviors) or ["idm"]
        behavior = pool[int(rng.integers(len(pool)))] if len(pool) > 1 else pool[0]
    else:
        behavior = "yield"
    lane = road.network.get_lane(lane_index)
    vehicle = cls(
        road,
        lane.position(longitudinal, 0.0),
        heading=lane.heading_at(longitudinal),
        speed=speed,
        route=[tuple(li) for li in route] if route else None,  # type: ignore[misc]
        vid=vid,
        behavior=behavior,
        scenario=scenario,
        params=params,
    )
    return vehicle
