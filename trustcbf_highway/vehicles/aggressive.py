"""Aggressive traffic: the car that attacks the ego, one :mod:`~trustcbf_highway.vehicles.attacks` class per attack."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from trustcbf_highway.vehicles.attacks import ATTACK_CLASSES, Attack
from trustcbf_highway.vehicles.traffic_base import TrafficVehicle
from trustcbf_highway.vehicles.traffic_shared import (
    ACT_EPS_MPS2,
    ATTACKS,
    CUT_IN_ACC_MPS2,
    CUT_IN_RANGE_M,
    MERGE_LANE,
    MERGE_LANE_END_X,
    MERGE_TARGET_LANE,
    MERGE_YIELD_START_X,
    TIMED_SPEED_RANGE_MPS,
    _MergeView,
)


class AggressiveVehicle(TrafficVehicle):
    """Attacks the ego with one ``behavior`` per instance (module docstring, docs/design.md §3, §9)."""

    label: ClassVar[str] = "aggressive"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = ATTACKS
    BEHAVIOR_PARAMS: ClassVar[frozenset[str]] = frozenset({"arrival_speed"})
    arrival_speed: float = float(np.mean(TIMED_SPEED_RANGE_MPS))

    def _init_behavior(self) -> None:
        self.attack_phase = "armed"
        self._merging = False
        self.attack: Attack = ATTACK_CLASSES[self.behavior](self)

    def _behave(self, a_idm: float) -> bool:
        return bool(self.attack.act(a_idm))

    def _decisive(self) -> bool:
        return self.attack.decisive()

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
