"""The ego profiles of the merge road: its static barriers (road edges, ramp edges, the lane end) and settings (docs/design.md §2, §7).

highway-env's merge road (``scenarios/merge.py``): main lanes 0 (y = 0) and 1 (y = 4), the
on-ramp ``j→k``, ``k→b`` joining lane 1 on the merge lane ``("b", "c", 2)`` (y = 8), which ends
at an obstacle at x = 310 m.
"""

from __future__ import annotations

import math
from functools import lru_cache
from types import MappingProxyType

import numpy as np

from trustcbf_highway.control.barriers import (
    HalfPlaneBarrier,
    StoppingDistanceBarrier,
    kinematics,
)
from trustcbf_highway.vehicles.ego_profile import EgoProfile
from trustcbf_highway.vehicles.nominal import HIGHWAY_IDM
from trustcbf_highway.vehicles.traffic_shared import (
    MERGE_LANE,
    MERGE_LANE_END_X,
    MERGE_TARGET_LANE,
    RAMP_ROADS,
)

__all__ = [
    "MERGE_PROFILE",
    "MERGE_MAIN_PROFILE",
    "RAMP_LANES",
    "MERGE_END_X",
    "merge_road_barriers",
]

#: Lanes of highway-env's merge road from which the ego still has to reach the main road.
RAMP_LANES = frozenset({*(road + (0,) for road in RAMP_ROADS), MERGE_LANE})
MERGE_END_X = MERGE_LANE_END_X  # [m] x of the Obstacle closing the merge lane
RAMP_EDGE_OFFSET_M = 1.0  # [m] the ego's centre stays this close to the ramp's lane centre
MAIN_ROAD_EDGE_Y = 6.0  # [m] main-road egos keep their centre at y <= 6 (lane 1 is at y = 4)
#: The main lane the ramp joins, on the merge stretch.
MAIN_TARGET = (MERGE_LANE[0], MERGE_LANE[1], MERGE_TARGET_LANE)


def merge_road_barriers(ego, x: np.ndarray, kappa: float) -> list:
    """Static barriers of an ego on the merge road, evaluated at ``x``: the left road edge
    (y ≥ −1); on the main road the right edge of lane 1 (y ≤ 6: stay out of the merge lane,
    which ends at an obstacle); on the ramp its edges (:func:`_ramp_edges`) and the lane end as a
    stopping-distance barrier (``ego_config.lane_end_brake_mps2``, ``lane_end_margin_m``). The
    ego's kinematics at ``x`` are computed once for all of them."""
    dyn = ego.dynamics
    kin = kinematics(dyn, x)
    left, right = _road_edges(kappa)
    out = [left.evaluate(dyn, x, kin)]
    if ego.lane_index not in RAMP_LANES:
        out.append(right.evaluate(dyn, x, kin))
        return out
    out += [e.evaluate(dyn, x, kin) for e in _ramp_edges(ego, kappa)]
    cfg = ego.ego_config
    out.append(_lane_end(cfg.lane_end_brake_mps2, cfg.lane_end_margin_m).evaluate(dyn, x, kin))
    return out


@lru_cache(maxsize=16)
def _road_edges(kappa: float) -> tuple[HalfPlaneBarrier, HalfPlaneBarrier]:
    """The main road's left edge (y ≥ −1) and the right edge of lane 1 (y ≤ 6), per κ."""
    return (
        HalfPlaneBarrier((0.0, 1.0), -1.0, kappa=kappa),
        HalfPlaneBarrier((0.0, -1.0), -MAIN_ROAD_EDGE_Y, kappa=kappa),
    )


@lru_cache(maxsize=16)
def _lane_end(b_max: float, margin: float) -> StoppingDistanceBarrier:
    """The end of the merge lane as a stopping-distance barrier."""
    return StoppingDistanceBarrier((1.0, 0.0), s_end=MERGE_END_X - 5.0, b_max=b_max, margin=margin)


def _ramp_edges(ego, kappa: float) -> list[HalfPlaneBarrier]:
    """Edges of the ramp in its lane frame: the centre stays within 1 m of the lane centre.

    Each edge is the half-plane through the point 1 m beside the lane centre at the ego's arc
    length s, with the lane's normal n(s) (r = n(s)·(p − c(s)) is the lateral offset): outer
    r ≤ 1 m on every ramp lane, inner r ≥ −1 m where grass lies inside (the straight ramp j→k
    and the sine lane k→b; the merge lane b→c is open towards the main road). The half-planes
    turn with the lane, so following the sine lane down is allowed; the error of the tangent line
    against the curved edge is κ_lane·Δs²/2 (< 1 cm over one step here).
    """
    lane, s_lane, phi = ego._lane_frame()
    c = lane.position(s_lane, 0.0)
    n = (-math.sin(phi), math.cos(phi))  # highway-env's lateral direction (+r)
    r_c = n[0] * float(c[0]) + n[1] * float(c[1])
    edges = [HalfPlaneBarrier((-n[0], -n[1]), -(r_c + RAMP_EDGE_OFFSET_M), kappa=kappa)]
    if ego.lane_index[:2] in RAMP_ROADS:
        edges.append(HalfPlaneBarrier(n, r_c - RAMP_EDGE_OFFSET_M, kappa=kappa))
    return edges


#: Settings common to both merge scenarios (measured on the first prototype, docs/design.md §7):
#: a road-frame ellipse of 10 m × 3 m, 22 m/s, a 0.2 m/s² ball, 0.3 rad/s, ω 100× dearer than a.
_MERGE_ROAD = dict(
    target_speed_mps=22.0, semi_long_m=10.0, semi_lat_m=3.0, c_abs_mps2=0.2,
    omega_max_radps=0.3, idm=HIGHWAY_IDM, barrier_frame="road", route_steers=False,
    scores_lane_changes=True, input_weight=(1.0, 100.0), static_barriers=merge_road_barriers,
)  # fmt: skip

#: ``trustcbf/merge-v0``: the ego merges from the ramp (its tactical ego chooses the gap,
#: ``tactical_role="ramp"``). Road-trust defaults (tuning seeds 0–39,
#: docs/findings.md "Trust that tells intent"): trust only *relaxes* α above a well-chosen fixed
#: α = 8 (lowering α for identified aggressors froze the ego; once traffic no longer reversed
#: into stopped egos no fixed α ≥ 1 had an ego-at-fault crash and success grew with α up to 8);
#: relevance h_w = 20 (instead of 4) lets a gentle yield 30 m behind the ego count within 2 s
#: (onset score 0.90 → 0.93 on tuning seeds 0–79, false alarms 1 → 2–5 %).
MERGE_PROFILE = EgoProfile(
    name="merge",
    road_trust=MappingProxyType({
        "rates": {"alpha_min": 8.0, "alpha_max": 15.0},
        "road": {"radius_gain_mps2": 0.0, "relevance_h0": 20.0},
    }),
    aimed_lanes=MappingProxyType(dict.fromkeys(RAMP_LANES, MAIN_TARGET)),
    forced_lanes=MappingProxyType({MERGE_LANE: MAIN_TARGET}),
    tactical_role="ramp",
    **_MERGE_ROAD,
)  # fmt: skip

#: ``trustcbf/merge-main-v0``: the ego drives in main lane 1 (its tactical ego lets distrusted
#: mergers in, ``tactical_role="main-road"``); α_min stays 3 (re-measured on seeds
#: 0–39: trust-road = fixed α = 3 = fixed α = 8, 0.775 attack-heavy / 0.950 mixed).
MERGE_MAIN_PROFILE = EgoProfile(
    name="merge-main",
    road_trust=MappingProxyType({
        "rates": {"alpha_min": 3.0, "alpha_max": 15.0},
        "road": {"radius_gain_mps2": 0.0},
    }),
    tactical_role="main-road",
    **_MERGE_ROAD,
)  # fmt: skip

#: highway-env's own multi-lane roads (``highway-v0`` …), for the safety filter's recipe that swaps
#: their ego: the main road's settings with no static barriers — merge-v0's road edges (y ≥ −1,
#: y ≤ 6 off the ramp) would pull an ego in lane 2 or 3 of a four-lane highway across the lanes;
#: a tactical ego there has the layer's own defaults (``tactical_role="lanes"``).
HIGHWAY_PROFILE = EgoProfile(
    name="highway",
    road_trust=MERGE_MAIN_PROFILE.road_trust,
    tactical_role="lanes",
    **{**_MERGE_ROAD, "static_barriers": None},
)  # fmt: skip
