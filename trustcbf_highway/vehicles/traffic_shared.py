"""What every traffic behaviour shares: labels, attacks, parameters, merge-lane roles, conflict zones."""

from __future__ import annotations

import difflib
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.kinematics import Vehicle

from trustcbf_highway.errors import ConfigError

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


#: Attacks that can play out from a spawn lane, per scenario and the lane's merge role
#: (:func:`merge_lane_role`; ``"other"``: any other lane). merge-v0: the ego comes from the ramp
#: into lane 1, so lane-1 cars can close, block, brake-check or tailgate it, lane-0 cars cut in,
#: ramp cars tailgate; merge-main-v0: the ego drives in lane 1, which ramp cars cut into or merge
#: in front of to brake-check, lane-1 cars tailgate, lane-0 cars cut in.
FITTING_ATTACKS: Mapping[str, Mapping[str | int, tuple[str, ...]]] = {
    "merge": {
        MERGE_TARGET_LANE: ("gap_close", "block", "brake_check", "tailgate"),
        0: ("cut_in",),
        "other": ("tailgate",),
    },
    "merge-main": {
        "ramp": ("cut_in", "brake_check"),
        MERGE_TARGET_LANE: ("tailgate",),
        "other": ("cut_in",),
    },
    "intersection": {"other": INTERSECTION_ATTACKS},
}


def compatible_attacks(scenario: str, lane_index: LaneIndex | None) -> tuple[str, ...]:
    """Attacks that can play out from a spawn lane (used to sample a fitting attack;
    :data:`FITTING_ATTACKS`)."""
    if scenario not in FITTING_ATTACKS:
        raise ConfigError(
            f"compatible_attacks: scenario must be one of {', '.join(map(repr, FITTING_ATTACKS))}, "
            f"got {scenario!r}"
        )
    by_role = FITTING_ATTACKS[scenario]
    return by_role.get(merge_lane_role(lane_index), by_role["other"])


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
