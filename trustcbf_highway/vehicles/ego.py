"""Controlled ego vehicles for highway-env, driven by :class:`TrustCBFController` (docs/design.md §2).

:class:`TrustCBFVehicle` overrides ``act`` so that Algorithm 1 runs at **every simulation step**
(highway-env calls ``act()`` for every vehicle on every frame, before moving any of them, so all
vehicles see the same snapshot). What differs between scenarios — barrier shape and frame, ball,
target speed, static barriers, who steers, trust defaults — comes from the scenario's
:class:`~trustcbf_highway.vehicles.ego_profile.EgoProfile` (``vehicles/profiles.py``); the ego never
branches on a scenario's name. ``act`` is a short sequence of named steps:

1. :meth:`~TrustCBFVehicle.reference_input` — u_ref = (a, ω): IDM with the observed leader
   (the profile's target speed) and highway-env's lane/route-following steering converted to ω;
2. :meth:`~trustcbf_highway.vehicles.ego_base.EgoBase._perceive` — the other vehicles within ``sensing_range_m`` (positions and
   velocities only, never their labels or controllers), their accelerations by finite
   differences (:class:`~trustcbf_highway.control.estimation.MotionTracker`, uncertainty ball
   of radius ``c_rel |â| + c_abs``) and which of them the QP considers;
3. :meth:`~TrustCBFVehicle._neighbours` — the controller's input: the barrier shape (an ellipse
   in the road frame or aligned with each car's heading, high-order form h = ḣ0 + κ h0) and, for
   road-aware trust, the indifferent-driver nominal and its features;
4. :meth:`~TrustCBFVehicle._input_bounds` — a ≥ −v/dt (never reversing); the route follower's ω
   where the profile's route steers (the QP then filters the acceleration only);
5. ``controller.decide`` with the profile's static barriers (road edges, the merge-lane end as a
   stopping-distance barrier);
6. :meth:`~TrustCBFVehicle._command` — u to highway-env's action: acceleration a and front-wheel
   angle δ = atan(2 tan β), sin β = ωL/(2v), within highway-env's limits;
7. :meth:`~TrustCBFVehicle._record` — the ``step_info`` diagnostics (only when ``record_info``).

The action passed to ``env.step`` is ignored by autonomous egos. For RL, set
:attr:`TrustCBFVehicle.reference_action` (``{"acceleration": a, "steering": δ}``) and the ego uses it
as u_ref instead of its own reference (the safety filter builds on this).

:class:`IDMEgoVehicle` is highway-env's own IDM/MOBIL driver as an ego (controller ``"idm"``),
reporting the same barrier diagnostics (h, gap, TTC) so metrics compare like with like.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np
from highway_env import utils
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

from trustcbf_highway.control.barriers import EllipseBarrier
from trustcbf_highway.control.controller import (
    ControllerConfig,
    Decision,
    Neighbours,
    TrustCBFController,
)
from trustcbf_highway.control.dynamics import (
    KinematicBicycle,
    omega_from_steering,
)
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego_base import EgoBase, Perception, _or
from trustcbf_highway.vehicles.ego_config import (
    ROAD_TRUST_DEFAULTS,
    EgoConfig,
    Scenario,
    ego_settings,
)
from trustcbf_highway.vehicles.idm_ego import _IDM_REFERENCE, IDM_PARAMETERS, IDMEgoVehicle
from trustcbf_highway.vehicles.merge_profile import MERGE_END_X, RAMP_LANES
from trustcbf_highway.vehicles.profiles import ego_profile

#: Re-exported for the modules that import them from here (tactical_ego, merge_gaps, safety filter).
__all__ = [
    "EgoConfig", "TrustCBFVehicle", "IDMEgoVehicle", "make_ego_vehicle", "ego_settings",
    "ROAD_TRUST_DEFAULTS", "RAMP_LANES", "MERGE_END_X", "IDM_PARAMETERS", "_IDM_REFERENCE",
]  # fmt: skip


class TrustCBFVehicle(EgoBase, ControlledVehicle):
    """highway-env vehicle driven by the trust-based CBF-QP at every simulation step."""

    def __init__(
        self,
        road,
        position,
        heading: float = 0.0,
        speed: float = 0.0,
        target_lane_index=None,
        target_speed: float | None = None,
        route=None,
        *,
        scenario: Scenario = "merge",
        controller_config: ControllerConfig | None = None,
        ego_config: EgoConfig | None = None,
        dt: float = 1.0 / 15.0,
    ):
        super().__init__(road, position, heading, speed, target_lane_index, target_speed, route)
        ego_config = ego_config or EgoConfig()
        self._setup(scenario, ego_config, dt)
        self.target_speed = _or(ego_config.target_speed_mps, self.profile.target_speed_mps)
        self.dynamics = KinematicBicycle(
            a_min=ego_config.a_min_mps2, a_max=ego_config.a_max_mps2,
            omega_max=_or(ego_config.omega_max_radps, self.profile.omega_max_radps),
            length=self.LENGTH,
        )  # fmt: skip
        self.controller = TrustCBFController(
            self.dynamics, EllipseBarrier(self.semi_long, self.semi_lat), controller_config
        )
        self.reference_action: dict | None = None
        self.last_decision = None

    @property
    def controller_mode(self) -> str:
        return self.controller.config.mode

    # -- reference input ----------------------------------------------------------------------
    @property
    def aimed_lane_index(self) -> tuple:
        """The lane the ego aims for (the profile's, e.g. main lane 1 while on the on-ramp of a
        merge), else its target lane (used to score cut-ins into it)."""
        return self.profile.aimed_lane(self.lane_index, self.target_lane_index)

    def _target_lane(self) -> tuple:
        return self.profile.target_lane(self.lane_index, self.target_lane_index)

    def reference_input(self) -> np.ndarray:
        """u_ref = (a, ω): IDM with the observed leader + lane/route-following steering."""
        if self.reference_action is not None:
            a = float(self.reference_action.get("acceleration", 0.0))
            delta = float(self.reference_action.get("steering", 0.0))
            return np.array([a, float(omega_from_steering(delta, self.speed, self.LENGTH))])
        self.follow_road()
        self.target_lane_index = self._target_lane()
        delta = self.steering_control(self.target_lane_index)
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        a = IDMVehicle.acceleration(_IDM_REFERENCE, self, front_vehicle=front)
        if self.lane_index != self.target_lane_index:
            front_t, _ = self.road.neighbour_vehicles(self, self.target_lane_index)
            a = min(a, IDMVehicle.acceleration(_IDM_REFERENCE, self, front_vehicle=front_t))
        a = float(min(max(a, self.dynamics.a_min), self.dynamics.a_max))  # = np.clip, cheaper
        return np.array([a, float(omega_from_steering(delta, self.speed, self.LENGTH))])

    def steering_control(self, target_lane_index) -> float:
        """highway-env's ``ControlledVehicle.steering_control`` (lane-centre pursuit: lateral P
        control → heading reference → heading P control → steering angle), the same operations
        in the same order on plain floats: ``math``'s asin, atan and tan for numpy's (the same
        values, ``tests/vehicles/test_ego_steering.py``) and :func:`_clip` for ``np.clip`` —
        without numpy's per-call overhead on scalars (≈ 70 µs a call)."""
        lane = self.road.network.get_lane(target_lane_index)
        s, lateral = lane.local_coordinates(self.position)
        future_heading = lane.heading_at(s + self.speed * self.TAU_PURSUIT)
        lateral_speed_command = -self.KP_LATERAL * lateral
        heading_command = math.asin(
            _clip(lateral_speed_command / utils.not_zero(self.speed), -1, 1)
        )
        heading_ref = future_heading + _clip(heading_command, -math.pi / 4, math.pi / 4)
        heading_rate_command = self.KP_HEADING * utils.wrap_to_pi(heading_ref - self.heading)
        slip_angle = math.asin(
            _clip(self.LENGTH / 2 / utils.not_zero(self.speed) * heading_rate_command, -1, 1)
        )
        steering_angle = math.atan(2 * math.tan(slip_angle))
        return float(_clip(steering_angle, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))

    def _static_barriers(self, x: np.ndarray) -> list:
        """The profile's static barriers (road edges, lane ends) at ``x``."""
        return self.profile.static_rows(self, x, self.controller.config.kappa)

    # -- Algorithm 1 at every simulation step (module docstring) ------------------------------
    def act(self, action: dict | str | None = None) -> None:
        if self.crashed:
            self._idle()
            return
        t0 = time.perf_counter()
        u_ref = self.reference_input()
        seen = self._perceive()
        x = self.state_vector()
        nb = self._neighbours(seen, x)
        lb, ub = self._input_bounds(u_ref)
        static = self._static_barriers(x)
        dec = self.controller.decide(x, u_ref, nb, self.sim_dt, static=static, lb=lb, ub=ub)
        self._command(dec)
        if self.record_info:
            self._record(dec, seen, t0)
        self.time += self.sim_dt

    def _idle(self) -> None:
        """A crashed ego: no input, empty diagnostics."""
        self.action = {"steering": 0.0, "acceleration": 0.0}
        self.last_info = self._info_dict(None, [], np.zeros(0), {}, 0.0)

    def _neighbours(self, seen: Perception, x: np.ndarray) -> Neighbours:
        """The controller's view of the relevant cars: motion estimate, barrier shape and, for
        road-aware trust, the nominal's evidence (:meth:`_road_evidence`)."""
        est = seen.est
        shape = self._shape(seen.relevant)
        accel, nominal, extras, radius = est.accel, None, None, est.radius
        if getattr(self.controller.estimator, "name", "") == "road":
            accel, nominal, extras, radius = self._road_evidence(seen, x, shape)
        return Neighbours(
            ids=seen.ids, y=est.y, y_hat=est.y_hat, radius=radius, uncertain=est.uncertain,
            accel=accel, accel_nominal=nominal, shape=shape, extras=extras,
        )  # fmt: skip

    def _road_evidence(self, seen: Perception, x: np.ndarray, shape: EllipseBarrier):
        """Inputs of road-aware trust (docs/design.md §9): measured and nominal acceleration along
        each car's heading, the relevance h0, the lane-change and pacing features, the along-road
        direction (road-frame barriers), and the radius grown by the estimator's distrust.

        The nominal model observes *every* car: the road's priority rule involves cars the ego
        ignores too."""
        est = seen.est
        nom = self.nominal_model.update(self, seen.cars, seen.motion)
        if not seen.relevant:
            return est.accel, None, None, est.radius
        keep = seen.keep
        accel, nominal, radius = self._nominal_along(seen, nom)
        extras = {
            "h0": self._position_barrier(seen.relevant, shape),
            "lateral_mps2": nom.lateral[keep],
        }
        if nom.parallel is not None:
            extras["parallel"] = nom.parallel[keep]
            extras["pacing_mps2"] = nom.pacing[keep]
        if self.profile.barrier_frame == "road":
            phi = self._frame_heading()
            e = np.array([np.cos(phi), np.sin(phi)])
            ahead = np.sign(-(x[None, :2] - seen.P[keep]) @ e)  # +1: ahead along the road
            ahead[ahead == 0] = 1.0
            extras["direction"] = ahead[:, None] * e[None, :]
        return accel, nominal, extras, radius

    def _nominal_along(self, seen: Perception, nom) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The road-trust evidence of the relevant cars (docs/design.md §9), shared with the
        tactical ego: the measured and the nominal acceleration (``nom``, the nominal model's
        estimate of every observed car) along each car's direction of motion, and the motion
        estimate's radius grown by the estimator's distrust."""
        keep = seen.keep
        D = seen.D[keep]
        radius = seen.est.radius + self.controller.estimator.extra_radius(seen.ids)
        return nom.accel[keep, None] * D, nom.nominal[keep, None] * D, radius

    def _input_bounds(self, u_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The model's bounds with a ≥ −v/dt (never command reversing); where the profile's
        route follower steers, ω is pinned to the reference's."""
        lb = self.dynamics.u_min.copy()
        ub = self.dynamics.u_max.copy()
        lb[0] = max(lb[0], -self.speed / self.sim_dt)
        if self.profile.route_steers:
            lb[1] = ub[1] = float(np.clip(u_ref[1], lb[1], ub[1]))
        return lb, ub

    def _command(self, dec: Decision) -> None:
        """Apply the decision: highway-env's (acceleration, steering) from u = (a, ω)."""
        self.last_decision = dec
        # neighbour readings that were NaN/inf (those frames fell back), over the episode
        self.nonfinite_inputs = getattr(self, "nonfinite_inputs", 0) + dec.nonfinite_inputs
        a, omega = float(dec.u[0]), float(dec.u[1])
        delta = _steering_angle(omega, float(self.speed), float(self.LENGTH))
        delta = float(min(max(delta, -self.MAX_STEERING_ANGLE), self.MAX_STEERING_ANGLE))
        self.action = {"steering": delta, "acceleration": a}

    def _record(self, dec: Decision, seen: Perception, t0: float) -> None:
        """``last_info`` for every observed car: the decision's per-neighbour values for the cars
        in the QP, the same barrier's h for the ignored ones."""
        merged = self._kept_records(dec, seen)
        h_all = self._diagnostic_h(seen.cars, seen.keep, dec.h)
        elapsed = time.perf_counter() - t0
        self.last_info = self._info_dict(dec, seen.cars, h_all, merged, elapsed)

    @staticmethod
    def _kept_records(dec: Decision, seen: Perception) -> dict[int, dict]:
        """The decision's per-neighbour records by index in ``seen.cars`` (the cars in the QP),
        without the ``id`` and ``h0`` the info's own records carry."""
        merged = {}
        for k, rec in zip(seen.keep, dec.neighbour_records()):
            rec.pop("id", None)
            rec.pop("h0", None)
            merged[k] = rec
        return merged

    # keeps RegulatedRoad cheap (docs/design.md §6)
    def predict_trajectory_constant_speed(self, times):
        return ControlledVehicle.predict_trajectory_constant_speed(self, times)


def make_ego_vehicle(
    road,
    lane_index,
    longitudinal: float,
    speed: float,
    *,
    route=None,
    scenario: Scenario,
    config,
    rng=None,
    dt: float | None = None,
):
    """Create the ego for an env: :class:`IDMEgoVehicle` for controller ``"idm"``, else a
    :class:`TrustCBFVehicle` in mode ``config.controller``.

    Parameters
    ----------
    road : highway_env Road
    lane_index : tuple
        Start lane.
    longitudinal : float
        Start position along that lane [m].
    speed : float
        Initial speed [m/s].
    route : list of lane indices, optional
    scenario : str or EgoProfile
        A key of ``vehicles.profiles.EGO_PROFILES`` (``"merge"``, ``"merge-main"``,
        ``"intersection"``: the env's ``SCENARIO``) or a profile (not for the tactical
        controllers: they pick their ego by the registered profile's ``tactical_role``, and the
        merge roles hard-code the merge road's geometry).
    config : ScenarioConfig
        Reads ``controller``, ``alpha``, ``solver``, ``trust_model``, ``controller_config`` and,
        if present, ``simulation_frequency``.
    rng : numpy Generator, optional
        Unused by the ego (deterministic), accepted for symmetry with traffic factories.
    dt : float, optional
        Simulation step [s] (default 1/15 s, highway-env's 15 Hz).
    """
    del rng
    profile = ego_profile(scenario)
    if dt is None:
        freq = getattr(config, "simulation_frequency", None) or 15
        dt = 1.0 / float(freq)
    lane = road.network.get_lane(lane_index)
    position = lane.position(longitudinal, 0.0)
    heading = lane.heading_at(longitudinal)
    ctrl_map = dict(getattr(config, "controller_config", None) or {})
    controller = getattr(config, "controller", "trust")
    if controller in ("tactical", "tactical-fixed"):  # the tactical layer (docs/tactical.md)
        from trustcbf_highway.vehicles.profiles import EGO_PROFILES
        from trustcbf_highway.vehicles.tactical_ego import make_tactical_ego

        if EGO_PROFILES.get(profile.name) is not profile:  # it would be replaced silently
            raise ConfigError(
                f"controller {controller!r} takes a registered scenario name "
                f"({', '.join(map(repr, EGO_PROFILES))}), not a custom EgoProfile "
                f"({profile.name!r}): the tactical layer knows the roads by name"
            )

        return make_tactical_ego(road, position, heading, speed, lane_index, route,
                                 scenario=profile.name, config=config, dt=dt)  # fmt: skip
    overrides: dict[str, Any] = {}
    if controller != "idm":
        overrides["mode"] = controller
        for key in ("alpha", "solver", "trust_model"):
            if getattr(config, key, None) is not None:
                overrides[key] = getattr(config, key)
    ctrl, ego_cfg = ego_settings(profile, ctrl_map, overrides)
    if controller == "idm":
        return IDMEgoVehicle(road, position, heading, speed, lane_index, None, route,
                             scenario=profile, ego_config=ego_cfg, dt=dt)  # fmt: skip
    return TrustCBFVehicle(road, position, heading, speed, lane_index, None, route,
                           scenario=profile, controller_config=ctrl, ego_config=ego_cfg, dt=dt)  # fmt: skip


def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip(x, lo, hi)`` for a scalar with ``lo < hi`` (non-zero bounds): NaN stays NaN."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


def _steering_angle(omega: float, speed: float, length: float) -> float:
    """:func:`~trustcbf_highway.control.dynamics.steering_from_omega` for one ego, on plain
    floats: the same operations (|v| floored at 1e-3, sin β clipped to ±0.99, δ = atan(2 tan β))
    with ``math``'s asin/atan/tan for numpy's (the same values, ``tests/vehicles/
    test_ego_steering.py``)."""
    speed = abs(speed)
    if not speed > 1e-3 and speed == speed:  # np.maximum(|v|, 1e-3): NaN stays NaN
        speed = 1e-3
    beta = math.asin(_clip(omega * length / (2.0 * speed), -0.99, 0.99))
    return math.atan(2.0 * math.tan(beta))
