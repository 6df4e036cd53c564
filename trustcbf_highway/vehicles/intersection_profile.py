"""The ego profile of the four-way intersection: crossing traffic, the route follower steers (docs/design.md §2, §8, §9)."""

from __future__ import annotations

from types import MappingProxyType

from trustcbf_highway.vehicles.ego_profile import EgoProfile
from trustcbf_highway.vehicles.nominal import INTERSECTION_IDM

__all__ = ["INTERSECTION_PROFILE"]

#: ``trustcbf/intersection-v0``: an ellipse of 5.5 m × 3.8 m aligned with each other car's
#: heading, 9 m/s, a 0.5 m/s² ball, 1.5 rad/s; the route follower steers and the QP filters the
#: acceleration (drivers avoid crossing traffic by braking), so a and ω weigh the same; no
#: static barriers. Road trust: α stays fixed (k_α = 0) and trust sets the uncertainty radius
#: instead, b_j += 3·max(−ρ_j, 0) m/s², so that a wrong (deceived) trust can only shrink a ball,
#: never weaken the barrier (docs/design.md §9). Since trust relaxes nothing there, evidence is
#: weighed from farther away (relevance h_w = 60 instead of 4: a yield 40 m before the conflict
#: counts) with a wider dead zone (0.3 m/s²) against the false alarms that brings.
INTERSECTION_PROFILE = EgoProfile(
    name="intersection",
    target_speed_mps=9.0,
    semi_long_m=5.5,
    semi_lat_m=3.8,
    c_abs_mps2=0.5,
    omega_max_radps=1.5,
    idm=INTERSECTION_IDM,
    barrier_frame="car",
    route_steers=True,
    scores_lane_changes=False,
    input_weight=(1.0, 1.0),
    road_trust=MappingProxyType({
        "rates": {"k_alpha": 0.0},
        "road": {
            "radius_gain_mps2": 3.0,
            "radius_for": "distrusted",
            "relevance_h0": 60.0,
            "dead_zone_mps2": 0.3,
        },
    }),
)  # fmt: skip
