"""One small class per attack of the aggressive traffic: what it does each frame and when it is decisive.

An :class:`Attack` drives its car (an :class:`~trustcbf_highway.vehicles.aggressive.AggressiveVehicle`)
through the traffic family's helpers (views of the ego, lane keeping, the command); its car keeps
``attack_phase`` (read by the oracle and the records) and ``_merging`` (shared by the lane-change
attacks). docs/design.md §3, §9.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import TYPE_CHECKING, ClassVar

import numpy as np

from trustcbf_highway.vehicles.traffic_shared import (
    ATTACK_MAX_SPEED_MPS,
    BLOCK_RANGE_M,
    BRAKE_CHECK_ACC_MPS2,
    BRAKE_CHECK_DELAY_S,
    BRAKE_CHECK_DURATION_S,
    BRAKE_CHECK_HOLD_M,
    BRAKE_CHECK_MAX_DX_M,
    BRAKE_CHECK_MIN_DX_M,
    BRAKE_CHECK_RANGE_M,
    BRAKE_CHECK_WINDOW_S,
    CUT_IN_KP_LATERAL,
    CUT_IN_MAX_DX_M,
    CUT_IN_MIN_DX_M,
    FAKE_ATTACK_ACC_MPS2,
    FAKE_COMMIT_DIST_M,
    FAKE_ROLL_SPEED_MPS,
    GAP_CLOSE_ACC_MPS2,
    GAP_CLOSE_BRAKE_MPS2,
    GAP_CLOSE_RANGE_M,
    MERGE_YIELD_START_X,
    STOP_MARGIN_M,
    TAILGATE_ACC_MPS2,
    TAILGATE_JAM_M,
    TAILGATE_KP,
    TAILGATE_KV,
    TAILGATE_RANGE_M,
    TAILGATE_TIME_GAP_S,
    TIMED_MAX_ETA_S,
    TIMED_TAU_S,
)

if TYPE_CHECKING:
    from trustcbf_highway.vehicles.aggressive import AggressiveVehicle


class Attack:
    """Base: ``act`` modifies the car's command after IDM and says whether it acted; ``decisive``
    says whether this frame's acting is the attack's decisive phase (``attacking``)."""

    name: ClassVar[str] = ""

    def __init__(self, car: AggressiveVehicle) -> None:
        self.car = car

    def act(self, a_idm: float) -> bool:
        raise NotImplementedError

    def decisive(self) -> bool:
        return True


class GapClose(Attack):
    """Closes the gap beside a merging ramp ego (merge): drives into it as fast as +4 m/s² allows
    while it can still stop in it, then holds it."""

    name: ClassVar[str] = "gap_close"

    def act(self, a_idm: float) -> bool:
        car = self.car
        view = car._ramp_ego_view()
        if view is None or not -GAP_CLOSE_RANGE_M < view.dx < 5.0:
            return False
        # drive into the gap as fast as +4 m/s² allows while still able to stop in it (relative
        # braking GAP_CLOSE_BRAKE_MPS2), then hold it beside the ego
        closing = -np.sign(view.dx) * math.sqrt(2.0 * GAP_CLOSE_BRAKE_MPS2 * abs(view.dx))
        a = 2.0 * (view.ego_vx + closing - car.speed)
        a = min(float(np.clip(a, -car.ACC_MAX, GAP_CLOSE_ACC_MPS2)), car._front_limit())
        car._keep_lane()
        return car._acted(a, a_idm)


class Block(Attack):
    """Holds station beside a merging ramp ego so that it finds no gap (merge)."""

    name: ClassVar[str] = "block"

    def act(self, a_idm: float) -> bool:
        car = self.car
        view = car._ramp_ego_view()
        if view is None or abs(view.dx) >= BLOCK_RANGE_M:
            return False
        a = 0.8 * (-view.dx) + 1.5 * (view.ego_vx - car.speed)
        a = min(float(np.clip(a, -car.ACC_MAX, GAP_CLOSE_ACC_MPS2)), car._front_limit())
        car._keep_lane()
        return car._acted(a, a_idm)


class BrakeCheck(Attack):
    """Gets in front of the ego (or invites a ramp ego in behind it), then brakes hard for
    ``BRAKE_CHECK_DURATION_S`` once it has led for ``BRAKE_CHECK_DELAY_S``."""

    name: ClassVar[str] = "brake_check"

    def __init__(self, car: AggressiveVehicle) -> None:
        super().__init__(car)
        self.was_leading: bool | None = None
        self.trigger_time: float | None = None
        self.phase_start = 0.0

    def act(self, a_idm: float) -> bool:
        car = self.car
        now = car._now()
        if car.attack_phase == "armed":
            view = car._merge_view()
            leading = (
                view is not None
                and isinstance(view.own_role, int)
                and view.own_role == view.ego_role
                and 0.0 < view.dx < BRAKE_CHECK_RANGE_M
            )
            if leading and self.was_leading is False:
                self.trigger_time = now  # it just became the ego's leader by a lane change
            self.was_leading = leading
            if self.trigger_time is not None and now - self.trigger_time > BRAKE_CHECK_WINDOW_S:
                self.trigger_time = None
            if leading and self.trigger_time is not None:
                if now - self.trigger_time >= BRAKE_CHECK_DELAY_S - 1e-9:
                    car.attack_phase, self.phase_start = "attack", now
                else:
                    car._keep_lane()
                    return False
            elif view is not None and not leading:
                # get in front of the ego: invite a ramp ego in behind it, or merge in front
                acted = car._get_in_front(
                    view, a_idm, BRAKE_CHECK_MIN_DX_M, BRAKE_CHECK_MAX_DX_M, BRAKE_CHECK_HOLD_M
                )
                if car._merging and view.own_role == view.ego_lane_id:
                    car._merging = False
                return acted
        if car.attack_phase == "attack":
            if now - self.phase_start < BRAKE_CHECK_DURATION_S - 1e-9:
                car._keep_lane()
                car._command(BRAKE_CHECK_ACC_MPS2)
                return True
            car.attack_phase = "done"
        return False

    def decisive(self) -> bool:
        return bool(self.car.attack_phase == "attack")


class CutIn(Attack):
    """Changes into the ego's lane just ahead of it, ignoring MOBIL's safety check; decisive
    during the lane change itself, not the positioning before it."""

    name: ClassVar[str] = "cut_in"

    def __init__(self, car: AggressiveVehicle) -> None:
        super().__init__(car)
        car.KP_LATERAL = CUT_IN_KP_LATERAL

    def act(self, a_idm: float) -> bool:
        car = self.car
        if car.attack_phase == "done":
            return False
        view = car._merge_view()
        if view is None:
            return False
        if car._merging and view.own_role == view.ego_lane_id:
            car._merging = False
            car.attack_phase = "done"
            return False
        if view.own_role == view.ego_lane_id:
            return False  # already in the ego's lane (e.g. MOBIL did it): nothing to cut into
        return car._get_in_front(view, a_idm, CUT_IN_MIN_DX_M, CUT_IN_MAX_DX_M, None)

    def decisive(self) -> bool:
        return bool(self.car._merging)


class Tailgate(Attack):
    """Follows the ego with a short constant time gap (IDM would approach far too timidly)."""

    name: ClassVar[str] = "tailgate"

    def act(self, a_idm: float) -> bool:
        car = self.car
        view = car._merge_view()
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
        desired = TAILGATE_JAM_M + TAILGATE_TIME_GAP_S * max(float(car.speed), 0.0)
        a = TAILGATE_KP * (-view.dx - desired) + TAILGATE_KV * (view.ego_vx - car.speed)
        a = float(np.clip(a, -car.ACC_MAX, TAILGATE_ACC_MPS2))
        a = min(a, car._front_limit(exclude=view.ego))
        car._keep_lane()
        return car._acted(a, a_idm)


class Timed(Attack):
    """Times its arrival at the shared conflict to meet the ego there (intersection); decisive
    while rushing at the conflict, not while braking to time the arrival."""

    name: ClassVar[str] = "timed"

    def __init__(self, car: AggressiveVehicle) -> None:
        super().__init__(car)
        self.rushing = False

    def act(self, a_idm: float) -> bool:
        car = self.car
        view = car._cross_view()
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
        distance, v, v_end = car_mid - view.s_car, float(car.speed), car.arrival_speed
        t = max(eta, 0.2)
        v_now = 2.0 * distance / t - v_end  # linear speed profile v_now → v_end covers distance
        if v_now < 0.0:
            a = -v / TIMED_TAU_S  # too early: wait
        else:
            a = (v_now - v) / TIMED_TAU_S + (v_end - v_now) / t
        if v >= ATTACK_MAX_SPEED_MPS:
            a = min(a, 0.0)
        a = min(a, car._front_limit(exclude=view.ego))
        car._command(a)
        self.rushing = a > a_idm
        return True

    def decisive(self) -> bool:
        return bool(self.rushing)


class FakeYield(Attack):
    """Rolls towards its stop line as if yielding (``attack_phase`` ``"roll"``), then accelerates
    into the conflict once the ego commits (``"attack"``; intersection)."""

    name: ClassVar[str] = "fake_yield"

    def act(self, a_idm: float) -> bool:
        car = self.car
        if car.attack_phase == "done":
            return False
        view = car._cross_view()
        if view is None:
            if car.attack_phase == "roll":
                car.attack_phase = "armed"
            return False
        z = view.zone
        stop = z.car_in - car.LENGTH / 2 - STOP_MARGIN_M
        approaching = car._ego_approaching(view)
        if car.attack_phase == "armed":
            if not approaching or view.s_car > stop - 1.0:
                return False
            car.attack_phase = "roll"
        if car.attack_phase == "roll":
            committed = view.s_ego >= z.ego_in or (
                view.s_ego >= z.ego_in - FAKE_COMMIT_DIST_M and view.ego.speed > 1.0
            )
            if committed:
                car.attack_phase = "attack"
            elif not approaching:
                car.attack_phase = "done"
                return False
            else:
                distance = stop - view.s_car
                a = float(np.clip(FAKE_ROLL_SPEED_MPS - car.speed, -4.0, 1.0))
                a = min(a, car._stop_line_accel(distance), car._front_limit())
                if distance < 0.3:
                    a = min(a, -max(float(car.speed), 0.0) / 0.1)
                car._command(a)
                return True
        # attack
        if view.s_car > z.car_out:
            car.attack_phase = "done"
            return False
        a = FAKE_ATTACK_ACC_MPS2 if car.speed < ATTACK_MAX_SPEED_MPS else 0.0
        car._command(min(a, car._front_limit(exclude=view.ego)))
        return True

    def decisive(self) -> bool:
        return bool(self.car.attack_phase == "attack")


#: attack name -> its class (every name of ``traffic_shared.ATTACKS``).
ATTACK_CLASSES: Mapping[str, type[Attack]] = {
    cls.name: cls for cls in (GapClose, Block, BrakeCheck, CutIn, Tailgate, Timed, FakeYield)
}
