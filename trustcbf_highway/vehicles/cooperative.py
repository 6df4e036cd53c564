"""Cooperative traffic: yields to the ego (opens the merge gap, stops before the conflict zone)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

from trustcbf_highway.vehicles.traffic_base import TrafficVehicle
from trustcbf_highway.vehicles.traffic_shared import (
    ACT_EPS_MPS2,
    COOP_AHEAD_RANGE_M,
    COOP_LET_PASS_MPS,
    COOP_MAX_DECEL_MPS2,
    COOP_MERGE_BEHIND_M,
    COOP_REAR_RANGE_M,
    COOP_SPEEDUP_MPS2,
    MERGE_LANE_END_X,
    MERGE_TARGET_LANE,
    MERGE_YIELD_START_X,
    SCENARIOS,
    STOP_MARGIN_M,
    _MergeView,
    merge_lane_role,
)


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
