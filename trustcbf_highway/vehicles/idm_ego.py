"""highway-env's IDM/MOBIL driver as an ego (controller ``"idm"``), with its own constants and the trust egos' diagnostics."""

from __future__ import annotations

import time

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle

from trustcbf_highway.control.barriers import pairwise_barrier
from trustcbf_highway.control.dynamics import KinematicBicycle, omega_from_steering
from trustcbf_highway.vehicles.behaviors import no_reverse
from trustcbf_highway.vehicles.ego_base import EgoBase, _or
from trustcbf_highway.vehicles.ego_config import EgoConfig, Scenario

__all__ = ["IDMEgoVehicle", "IDM_PARAMETERS"]


#: The ego's own IDM/MOBIL parameters: highway-env 1.12's class defaults as literals, never read
#: from ``IDMVehicle`` (highway-env's intersection-v0 rewrites its class attributes for the whole
#: process, which must not change our egos).
IDM_PARAMETERS: dict[str, float] = {
    "ACC_MAX": 6.0,  # [m/s²]
    "COMFORT_ACC_MAX": 3.0,  # [m/s²]
    "COMFORT_ACC_MIN": -5.0,  # [m/s²]
    "DISTANCE_WANTED": 10.0,  # [m] jam distance (5 m + vehicle length), centre to centre
    "TIME_WANTED": 1.5,  # [s]
    "DELTA": 4.0,
    "POLITENESS": 0.0,
    "LANE_CHANGE_MIN_ACC_GAIN": 0.2,  # [m/s²]
    "LANE_CHANGE_MAX_BRAKING_IMPOSED": 2.0,  # [m/s²]
    "LANE_CHANGE_DELAY": 1.0,  # [s]
}


class _IDMReference:
    """IDM parameters used for the ego's reference (:data:`IDM_PARAMETERS`, fixed δ = 4)."""

    desired_gap = IDMVehicle.desired_gap


for _name, _value in IDM_PARAMETERS.items():
    setattr(_IDMReference, _name, _value)
_IDM_REFERENCE = _IDMReference()


class IDMEgoVehicle(EgoBase, IDMVehicle):
    """highway-env's IDM/MOBIL driver as an ego (controller ``"idm"``), with the same diagnostics.

    Like our traffic it never reverses (:func:`~trustcbf_highway.vehicles.behaviors.no_reverse`).
    Its IDM/MOBIL constants are its own (:data:`IDM_PARAMETERS`, set on the class below), not
    ``IDMVehicle``'s.
    """

    def __init__(self, road, position, heading=0.0, speed=0.0, target_lane_index=None,
                 target_speed=None, route=None, *, scenario: Scenario = "merge",
                 ego_config: EgoConfig | None = None, dt: float = 1.0 / 15.0):  # fmt: skip
        super().__init__(road, position, heading, speed, target_lane_index, target_speed, route)
        ego_config = ego_config or EgoConfig()
        self._setup(scenario, ego_config, dt)
        self.target_speed = _or(ego_config.target_speed_mps, self.profile.target_speed_mps)
        self.DELTA = 4.0
        self.dynamics = KinematicBicycle(length=self.LENGTH)
        self.controller_mode = "idm"

    def randomize_behavior(self):  # deterministic ego
        pass

    def act(self, action: dict | str | None = None) -> None:
        t0 = time.perf_counter()
        self.target_lane_index = self.profile.target_lane(self.lane_index, self.target_lane_index)
        IDMVehicle.act(self)
        self.action["acceleration"] = no_reverse(
            self.action["acceleration"], self.speed, self.sim_dt
        )
        if self.record_info:
            others = self._observed()
            h = np.zeros(0)
            if others:
                y = np.array([[*v.position, *v.velocity] for v in others])
                h = pairwise_barrier(self._shape(others), self.dynamics, self.state_vector(), y).h
            a = float(self.action.get("acceleration", 0.0))
            omega = float(
                omega_from_steering(self.action.get("steering", 0.0), self.speed, self.LENGTH)
            )
            self.last_info = {
                "u": [a, omega], "u_ref": [a, omega], "qp_status": "none",
                "solve_time_us": float((time.perf_counter() - t0) * 1e6), "fallback": False,
                "slack": 0.0, "neighbours": self._neighbour_records(others, h),
            }  # fmt: skip
        self.time += self.sim_dt


for _name, _value in IDM_PARAMETERS.items():  # shadow IDMVehicle's process-global attributes
    setattr(IDMEgoVehicle, _name, _value)
