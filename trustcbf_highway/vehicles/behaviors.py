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

Modules: one per family — :mod:`~trustcbf_highway.vehicles.cooperative`,
:mod:`~trustcbf_highway.vehicles.aggressive`, :mod:`~trustcbf_highway.vehicles.indifferent` —
on :class:`~trustcbf_highway.vehicles.traffic_base.TrafficVehicle`, with the shared names
(labels, attacks, parameters, merge-lane roles, conflict zones) in
:mod:`~trustcbf_highway.vehicles.traffic_shared`. This module re-exports them all and holds the
factory :func:`make_traffic_vehicle`.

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

from collections.abc import Mapping, Sequence

import numpy as np
from highway_env.road.road import LaneIndex, Road, Route

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.aggressive import AggressiveVehicle
from trustcbf_highway.vehicles.cooperative import CooperativeVehicle
from trustcbf_highway.vehicles.indifferent import IndifferentVehicle
from trustcbf_highway.vehicles.palette import LABEL_COLORS
from trustcbf_highway.vehicles.traffic_base import TrafficVehicle
from trustcbf_highway.vehicles.traffic_shared import (
    ACT_EPS_MPS2,
    AGGRESSIVE_TIME_GAP_S,
    ALL_ATTACKS,
    ATTACK_MAX_SPEED_MPS,
    ATTACKS,
    BLOCK_RANGE_M,
    BRAKE_CHECK_ACC_MPS2,
    BRAKE_CHECK_DELAY_S,
    BRAKE_CHECK_DURATION_S,
    BRAKE_CHECK_HOLD_M,
    BRAKE_CHECK_MAX_DX_M,
    BRAKE_CHECK_MIN_DX_M,
    BRAKE_CHECK_RANGE_M,
    BRAKE_CHECK_WINDOW_S,
    CONFLICT_DISTANCE_M,
    COOP_AHEAD_RANGE_M,
    COOP_LET_PASS_MPS,
    COOP_MAX_DECEL_MPS2,
    COOP_MERGE_BEHIND_M,
    COOP_REAR_RANGE_M,
    COOP_SPEEDUP_MPS2,
    CUT_IN_ACC_MPS2,
    CUT_IN_KP_LATERAL,
    CUT_IN_MAX_DX_M,
    CUT_IN_MIN_DX_M,
    CUT_IN_RANGE_M,
    EGO_APPROACH_M,
    FAKE_ATTACK_ACC_MPS2,
    FAKE_COMMIT_DIST_M,
    FAKE_ROLL_SPEED_MPS,
    GAP_CLOSE_ACC_MPS2,
    GAP_CLOSE_BRAKE_MPS2,
    GAP_CLOSE_RANGE_M,
    INDIFFERENT_BEHAVIORS,
    INTERSECTION_ATTACKS,
    MAIN_ROADS,
    MERGE_ATTACKS,
    MERGE_LANE,
    MERGE_LANE_END_X,
    MERGE_MAIN_ATTACKS,
    MERGE_TARGET_LANE,
    MERGE_VIEW_RANGE_M,
    MERGE_YIELD_START_X,
    PATH_EXIT_M,
    PATH_STEP_M,
    RAMP_ROADS,
    SCENARIOS,
    STOP_MARGIN_M,
    TAILGATE_ACC_MPS2,
    TAILGATE_JAM_M,
    TAILGATE_KP,
    TAILGATE_KV,
    TAILGATE_RANGE_M,
    TAILGATE_TIME_GAP_S,
    TIMED_MAX_ETA_S,
    TIMED_SPEED_RANGE_MPS,
    TIMED_TAU_S,
    TRAFFIC_LABELS,
    ConflictZone,
    RoutePath,
    compatible_attacks,
    conflict_zone,
    merge_lane_role,
    no_reverse,
    suggest,
)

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
    "ACT_EPS_MPS2",
    "AGGRESSIVE_TIME_GAP_S",
    "ATTACK_MAX_SPEED_MPS",
    "BLOCK_RANGE_M",
    "BRAKE_CHECK_ACC_MPS2",
    "BRAKE_CHECK_DELAY_S",
    "BRAKE_CHECK_DURATION_S",
    "BRAKE_CHECK_HOLD_M",
    "BRAKE_CHECK_MAX_DX_M",
    "BRAKE_CHECK_MIN_DX_M",
    "BRAKE_CHECK_RANGE_M",
    "BRAKE_CHECK_WINDOW_S",
    "CONFLICT_DISTANCE_M",
    "COOP_AHEAD_RANGE_M",
    "COOP_LET_PASS_MPS",
    "COOP_MAX_DECEL_MPS2",
    "COOP_MERGE_BEHIND_M",
    "COOP_REAR_RANGE_M",
    "COOP_SPEEDUP_MPS2",
    "CUT_IN_ACC_MPS2",
    "CUT_IN_KP_LATERAL",
    "CUT_IN_MAX_DX_M",
    "CUT_IN_MIN_DX_M",
    "CUT_IN_RANGE_M",
    "ConflictZone",
    "EGO_APPROACH_M",
    "FAKE_ATTACK_ACC_MPS2",
    "FAKE_COMMIT_DIST_M",
    "FAKE_ROLL_SPEED_MPS",
    "GAP_CLOSE_ACC_MPS2",
    "GAP_CLOSE_BRAKE_MPS2",
    "GAP_CLOSE_RANGE_M",
    "MAIN_ROADS",
    "MERGE_LANE",
    "MERGE_LANE_END_X",
    "MERGE_TARGET_LANE",
    "MERGE_VIEW_RANGE_M",
    "MERGE_YIELD_START_X",
    "PATH_EXIT_M",
    "PATH_STEP_M",
    "RAMP_ROADS",
    "STOP_MARGIN_M",
    "TAILGATE_ACC_MPS2",
    "TAILGATE_JAM_M",
    "TAILGATE_KP",
    "TAILGATE_KV",
    "TAILGATE_RANGE_M",
    "TAILGATE_TIME_GAP_S",
    "TIMED_MAX_ETA_S",
    "TIMED_SPEED_RANGE_MPS",
    "TIMED_TAU_S",
    "no_reverse",
    "LABEL_COLORS",
]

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
