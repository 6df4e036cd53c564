"""Aggressive traffic: the merge attacks (gap close, block, brake check, cut in, tailgate) and the intersection ones (timed, fake yield)."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import ClassVar

import numpy as np

from trustcbf_highway.vehicles.traffic_base import TrafficVehicle
from trustcbf_highway.vehicles.traffic_shared import (
    ACT_EPS_MPS2,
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
    CUT_IN_ACC_MPS2,
    CUT_IN_KP_LATERAL,
    CUT_IN_MAX_DX_M,
    CUT_IN_MIN_DX_M,
    CUT_IN_RANGE_M,
    FAKE_ATTACK_ACC_MPS2,
    FAKE_COMMIT_DIST_M,
    FAKE_ROLL_SPEED_MPS,
    GAP_CLOSE_ACC_MPS2,
    GAP_CLOSE_BRAKE_MPS2,
    GAP_CLOSE_RANGE_M,
    MERGE_LANE,
    MERGE_LANE_END_X,
    MERGE_TARGET_LANE,
    MERGE_YIELD_START_X,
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
