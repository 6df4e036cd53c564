"""Controlled ego vehicles for highway-env, driven by :class:`TrustCBFController` (docs/design.md §2).

:class:`TrustCBFVehicle` overrides ``act`` so that Algorithm 1 runs at **every simulation step**
(highway-env calls ``act()`` for every vehicle on every frame, before moving any of them, so all
vehicles see the same snapshot). Each step it

1. observes the other vehicles within ``sensing_range_m`` — positions and velocities only, never
   their labels or controllers — and estimates their accelerations by finite differences
   (:class:`~trustcbf_highway.control.estimation.MotionTracker`, uncertainty ball on the
   acceleration of radius ``c_rel |â| + c_abs``);
2. computes a reference input u_ref = (a, ω): IDM longitudinal control with the observed leader
   (target speed ``target_speed_mps``) and highway-env's lane/route-following steering law
   converted to ω;
3. asks the controller for u on the :class:`KinematicBicycle` abstraction with a lane-aware
   barrier — an ellipse in the road frame (merge: semi-axes 10 m along, 3 m across, so driving
   side by side in adjacent lanes is safe) or aligned with each other car's heading
   (intersection) — in high-order form h = ḣ0 + κ h0, plus static barriers (road edge; the end
   of the merge lane as a stopping-distance barrier);
4. maps u to highway-env's action: acceleration a and front-wheel angle
   δ = atan(2 tan β), sin β = ωL/(2v), within highway-env's limits.

At intersections the route follower owns the steering and the QP filters the acceleration only,
with a ≥ −v/dt (never reversing) — drivers avoid crossing traffic by braking (docs/design.md §2).

The action passed to ``env.step`` is ignored by autonomous egos. For RL, set
:attr:`TrustCBFVehicle.reference_action` (``{"acceleration": a, "steering": δ}``) and the ego uses it
as u_ref instead of its own reference (the safety filter builds on this).

:class:`IDMEgoVehicle` is highway-env's own IDM/MOBIL driver as an ego (controller ``"idm"``),
reporting the same barrier diagnostics (h, gap, TTC) so metrics compare like with like.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
from highway_env.vehicle.behavior import IDMVehicle
from highway_env.vehicle.controller import ControlledVehicle

from trustcbf_highway.config import ConfigBase, check_keys, param
from trustcbf_highway.control.barriers import (
    EllipseBarrier,
    HalfPlaneBarrier,
    StoppingDistanceBarrier,
    pairwise_barrier,
)
from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import (
    KinematicBicycle,
    omega_from_steering,
    steering_from_omega,
)
from trustcbf_highway.control.estimation import MotionEstimate, MotionTracker
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.behaviors import no_reverse
from trustcbf_highway.vehicles.nominal import (
    HIGHWAY_IDM,
    INTERSECTION_IDM,
    IndifferentDriverModel,
)
from trustcbf_highway.vehicles.palette import EGO_COLOR, DrawnColor

__all__ = ["EgoConfig", "TrustCBFVehicle", "IDMEgoVehicle", "make_ego_vehicle", "ego_settings"]

Scenario = Literal["merge", "merge-main", "intersection"]

#: Lanes of highway-env's merge road from which the ego still has to reach the main road.
RAMP_LANES = {("j", "k", 0), ("k", "b", 0), ("b", "c", 2)}
MERGE_END_X = 310.0  # [m] x of the Obstacle closing the merge lane
RAMP_EDGE_OFFSET_M = 1.0  # [m] the ego's centre stays this close to the ramp's lane centre
MAIN_ROAD_EDGE_Y = 6.0  # [m] main-road egos keep their centre at y <= 6 (lane 1 is at y = 4)


#: Defaults of ``trust_model="road"`` per scenario, under the user's ``controller_config``
#: (measured on training seeds 0–39; README "Trust that tells intent"): on merge-v0 trust only
#: *relaxes* α above a well-chosen fixed α = 8 (it never falls below it, since lowering α for
#: identified aggressors froze the ego). Once traffic no longer reversed into stopped egos
#: (``behaviors.no_reverse``) no fixed α ≥ 1 had an ego-at-fault crash on seeds 0–39 and success
#: grew with α up to 8 (attack-heavy 0.55 / 0.575 / 0.625 for α = 3 / 5 / 8–15; mixed 0.825 /
#: 0.875 / 0.875), so the floor moved from 3 to 8; merge-main-v0 keeps 3 (re-measured on seeds
#: 0–39: trust-road = fixed α = 3 = fixed α = 8, 0.775 attack-heavy / 0.950 mixed). At
#: the intersection α stays fixed and trust sets the uncertainty radius instead,
#: b_j += 3·max(−ρ_j, 0) m/s², so that a wrong (deceived) trust can only shrink a ball, never
#: weaken the barrier (docs/design.md §9). Since
#: trust relaxes nothing there, evidence is weighed from farther away (relevance h_w = 60 instead
#: of 4: a yield 40 m before the conflict counts) with a wider dead zone (0.3 m/s²) against the
#: false alarms that brings. On the merge h_w = 20 (instead of 4) lets a gentle yield 30 m behind
#: the ego count within 2 s (onset score 0.90 → 0.93 on tuning seeds 0–79, false alarms 1 → 2–5 %).
ROAD_TRUST_DEFAULTS: dict[str, dict[str, dict[str, Any]]] = {
    "merge": {
        "rates": {"alpha_min": 8.0, "alpha_max": 15.0},
        "road": {"radius_gain_mps2": 0.0, "relevance_h0": 20.0},
    },
    "merge-main": {
        "rates": {"alpha_min": 3.0, "alpha_max": 15.0},
        "road": {"radius_gain_mps2": 0.0},
    },
    "intersection": {
        "rates": {"k_alpha": 0.0},
        "road": {
            "radius_gain_mps2": 3.0,
            "radius_for": "distrusted",
            "relevance_h0": 60.0,
            "dead_zone_mps2": 0.3,
        },
    },
}


@dataclass(frozen=True)
class EgoConfig(ConfigBase):
    """Settings of an ego vehicle (the ``"ego"`` entry of the env's ``controller_config``).

    ``None`` means the scenario default (merge / intersection in brackets).
    """

    target_speed_mps: float | None = param(None, gt=0.0, doc="desired speed [m/s] (22 / 9)")
    sensing_range_m: float = param(80.0, gt=0.0, doc="neighbours within this distance [m]")
    semi_long_m: float | None = param(None, gt=0.0, doc="barrier ellipse along [m] (10 / 5.5)")
    semi_lat_m: float | None = param(None, gt=0.0, doc="barrier ellipse across [m] (3 / 3.8)")
    a_min_mps2: float = param(-6.0, lt=0.0, doc="acceleration lower bound [m/s²]")
    a_max_mps2: float = param(4.0, gt=0.0, doc="acceleration upper bound [m/s²]")
    omega_max_radps: float | None = param(None, gt=0.0, doc="turn-rate bound [rad/s] (0.3 / 1.5)")
    c_rel: float = param(0.1, ge=0.0, doc="uncertainty ball: relative part of |â| [-]")
    c_abs: float | None = param(
        None, ge=0.0, doc="uncertainty ball: absolute part [m/s²] (0.2/0.5)"
    )
    lane_end_margin_m: float = param(2.0, ge=0.0, doc="stop this far before the merge-lane end [m]")
    lane_end_brake_mps2: float = param(5.0, gt=0.0, doc="braking assumed by the lane-end barrier")
    ignore_following: bool = param(True, doc="no barrier rows for cars behind in the same lane")


def ego_settings(
    scenario: str, mapping: dict | None, overrides: dict | None = None
) -> tuple[ControllerConfig, EgoConfig]:
    """Split an env's ``controller_config`` mapping into controller and ego settings.

    ``overrides`` (the env's top-level ``controller``, ``alpha``, ``solver``, ``trust_model``) win
    over the same keys in the mapping and are validated together with it."""
    mapping = dict(mapping or {})
    overrides = dict(overrides or {})
    ego_map = mapping.pop("ego", {}) or {}
    ego = EgoConfig.from_dict(ego_map)
    defaults: dict[str, Any] = {"input_weight": (1.0, 100.0)}
    if scenario == "intersection":
        defaults["input_weight"] = (1.0, 1.0)
    check_keys(mapping, {f[0] for f in ControllerConfig.describe()} | {"ego"}, "controller_config")
    for key in ("alpha", "solver", "trust_model", "mode"):
        if key in mapping and key in overrides and mapping[key] != overrides[key]:
            top = "controller" if key == "mode" else key
            raise ConfigError(
                f"controller_config[{key!r}] = {mapping[key]!r} would be overridden by the env's "
                f"top-level {top!r} = {overrides[key]!r}; set the top-level key instead"
            )
    road = overrides.get("trust_model", mapping.get("trust_model")) == "road"
    if road:
        for key, value in ROAD_TRUST_DEFAULTS[scenario].items():
            user = mapping.get(key) or {}
            mapping[key] = {**value, **dict(user)}
        rates = mapping["rates"]
        mode = overrides.get("mode", mapping.get("mode", "trust"))
        if mode == "trust" and "alpha" in overrides and "alpha_min" in rates:  # start in range
            lo, hi = rates["alpha_min"], rates.get("alpha_max", overrides["alpha"])
            overrides["alpha"] = float(np.clip(overrides["alpha"], lo, hi))
    ctrl = ControllerConfig.from_dict({**defaults, **mapping, **overrides})
    return ctrl, ego


def _scenario_default(value, merge, intersection, scenario):
    if value is not None:
        return value
    return intersection if scenario == "intersection" else merge


class _EgoMixin:
    """Observation, barrier geometry and diagnostics shared by the trust and IDM egos."""

    label = "ego"
    #: Drawn in highway-env's ego green (red once crashed), whatever the controller.
    color = DrawnColor(lambda vehicle: EGO_COLOR)
    #: Build the ``step_info`` diagnostics in ``act`` (the env clears it on the frames of a policy
    #: step whose info nobody reads: all but the last; the decision is computed either way).
    record_info = True
    vid: int
    scenario: str
    ego_config: EgoConfig
    sim_dt: float

    def _setup(self, scenario: str, ego_config: EgoConfig, dt: float) -> None:
        self.scenario = scenario
        self.ego_config = ego_config
        self.sim_dt = float(dt)
        sc = scenario
        self.semi_long = _scenario_default(ego_config.semi_long_m, 10.0, 5.5, sc)
        self.semi_lat = _scenario_default(ego_config.semi_lat_m, 3.0, 3.8, sc)
        self.c_abs = _scenario_default(ego_config.c_abs, 0.2, 0.5, sc)
        self.tracker = MotionTracker(kind="double", c_rel=ego_config.c_rel, c_abs=self.c_abs)
        self.last_info: dict[str, Any] = {}
        self.goal_reached = False
        self.time = 0.0
        self.nominal_model = IndifferentDriverModel(
            dt=self.sim_dt,
            idm=INTERSECTION_IDM if scenario == "intersection" else HIGHWAY_IDM,
            lane_changes=scenario != "intersection",
        )

    # -- observation ------------------------------------------------------------------------
    def _observed(self) -> list:
        rng = self.ego_config.sensing_range_m
        out = []
        for v in self.road.vehicles:
            if v is self:
                continue
            if np.linalg.norm(v.position - self.position) <= rng:
                out.append(v)
        out.sort(key=lambda v: getattr(v, "vid", id(v)))
        return out

    def _frame_heading(self) -> float:
        lane = self.road.network.get_lane(self.lane_index)
        s, _ = lane.local_coordinates(self.position)
        return float(lane.heading_at(s))

    def _shape(self, others: list) -> EllipseBarrier:
        if self.scenario == "intersection":
            heading = np.array([v.heading for v in others]) if others else 0.0
        else:
            heading = self._frame_heading()
        return EllipseBarrier(self.semi_long, self.semi_lat, heading)

    def _relevant(self, others: list) -> list:
        """Drop cars directly behind in the same lane/direction (the ego cannot act on them)."""
        if not self.ego_config.ignore_following:
            return others
        keep = []
        c, s = np.cos(self.heading), np.sin(self.heading)
        for v in others:
            r = v.position - self.position
            along, across = r[0] * c + r[1] * s, -r[0] * s + r[1] * c
            same_dir = np.cos(v.heading - self.heading) > 0.7
            if along < 0 and abs(across) < 2.0 and same_dir:
                continue
            keep.append(v)
        return keep

    def state_vector(self) -> np.ndarray:
        return np.array([self.position[0], self.position[1], self.heading, self.speed], float)

    # -- diagnostics --------------------------------------------------------------------------
    def _pair_geometry(self, others: list) -> tuple[np.ndarray, np.ndarray]:
        """gap [m] (rectangle separation in the ego frame) and TTC [s] per neighbour."""
        if not others:
            return np.zeros(0), np.zeros(0)
        P = np.array([v.position for v in others])
        V = np.array([v.velocity for v in others])
        r = P - self.position
        c, s = np.cos(self.heading), np.sin(self.heading)
        along = np.abs(r[:, 0] * c + r[:, 1] * s)
        across = np.abs(-r[:, 0] * s + r[:, 1] * c)
        gap = np.maximum(along - self.LENGTH, across - self.WIDTH)
        dist = np.maximum(np.linalg.norm(r, axis=1), 1e-9)
        closing = -np.einsum("mi,mi->m", r, V - self.velocity) / dist
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # masked below
            ttc = np.where((closing > 1e-6) & (gap > 0), np.maximum(gap, 0.0) / closing, np.inf)
        ttc = np.where(gap <= 0, 0.0, ttc)
        return gap, ttc

    def _neighbour_records(self, others, h, extra=None) -> list[dict]:
        gap, ttc = self._pair_geometry(others)
        h0 = self._position_barrier(others)
        kept = self._relevant(others)
        relevant = [any(v is o for o in kept) for v in others]
        recs = []
        for k, v in enumerate(others):
            rec = {
                "id": int(getattr(v, "vid", -1)),
                "label": str(getattr(v, "label", "unknown")),
                "h": float(h[k]) if len(h) else float("nan"),
                "h0": float(h0[k]),
                "alpha": float("nan"),
                "rho": float("nan"),
                "rho_d": float("nan"),
                "rho_theta": float("nan"),
                "d": float("nan"),
                "gap_m": float(gap[k]),
                "ttc_s": float(ttc[k]),
                "acting": bool(getattr(v, "acting", False)),
                "relevant": bool(relevant[k]),
                "behavior": getattr(v, "behavior", None),  # ground truth, scoring only
            }
            if extra is not None and k in extra:
                rec.update(extra[k])
            recs.append(rec)
        return recs

    def _position_barrier(self, others: list, shape: EllipseBarrier | None = None) -> np.ndarray:
        """h0 = rᵀ M r − 1 of the ego's safety ellipse for each car (r: its centre relative to the
        ego's; docs/design.md §2): < 0 while the car's centre is inside the ellipse. The same
        ellipse for every controller (the tactical layer's rows too), so ``min_h0`` compares
        like with like; it is a margin, not contact (contact is the ``collided`` metric)."""
        if not others:
            return np.zeros(0)
        r = np.array([v.position for v in others], dtype=float) - np.asarray(self.position)[None]
        M, c = (shape or self._shape(others)).matrices(len(others))
        return np.einsum("mi,mij,mj->m", r, M, r) - c

    def step_info(self) -> dict:
        """Per-ego part of ``info["trustcbf"]`` (docs/contracts.md) for the last frame."""
        return dict(self.last_info)


class TrustCBFVehicle(_EgoMixin, ControlledVehicle):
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
        self.target_speed = _scenario_default(ego_config.target_speed_mps, 22.0, 9.0, scenario)
        omega_max = _scenario_default(ego_config.omega_max_radps, 0.3, 1.5, scenario)
        self.dynamics = KinematicBicycle(
            a_min=ego_config.a_min_mps2, a_max=ego_config.a_max_mps2, omega_max=omega_max,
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
        """The lane the ego aims for: main lane 1 while on the on-ramp of a merge, else its target
        lane (used to score cut-ins into it)."""
        if self.scenario == "merge" and self.lane_index in RAMP_LANES:
            return ("b", "c", 1)
        return self.target_lane_index

    def _target_lane(self) -> tuple:
        if self.scenario == "merge" and self.lane_index in RAMP_LANES:
            if self.lane_index == ("b", "c", 2):
                return ("b", "c", 1)
        return self.target_lane_index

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
        a = float(np.clip(a, self.dynamics.a_min, self.dynamics.a_max))
        return np.array([a, float(omega_from_steering(delta, self.speed, self.LENGTH))])

    def _static_barriers(self, x: np.ndarray) -> list:
        if self.scenario not in ("merge", "merge-main"):
            return []
        kappa = self.controller.config.kappa
        out = [HalfPlaneBarrier((0.0, 1.0), -1.0, kappa=kappa).evaluate(self.dynamics, x)]
        if self.lane_index not in RAMP_LANES:
            # on the main road: stay out of the merge lane, which ends at an obstacle
            out.append(
                HalfPlaneBarrier((0.0, -1.0), -MAIN_ROAD_EDGE_Y, kappa=kappa).evaluate(
                    self.dynamics, x
                )
            )
        else:
            out += self._ramp_edges(x, kappa)
            cfg = self.ego_config
            end = StoppingDistanceBarrier(
                (1.0, 0.0), s_end=MERGE_END_X - 5.0, b_max=cfg.lane_end_brake_mps2,
                margin=cfg.lane_end_margin_m,
            )  # fmt: skip
            out.append(end.evaluate(self.dynamics, x))
        return out

    def _ramp_edges(self, x: np.ndarray, kappa: float) -> list:
        """Edges of the ramp in its lane frame: the centre stays within 1 m of the lane centre.

        Each edge is the half-plane through the point 1 m beside the lane centre at the ego's
        arc length s, with the lane's normal n(s) (r = n(s)·(p − c(s)) is the lateral offset):
        outer r ≤ 1 m on every ramp lane, inner r ≥ −1 m where grass lies inside (the straight
        ramp j→k and the sine lane k→b; the merge lane b→c is open towards the main road). The
        half-planes turn with the lane, so following the sine lane down is allowed; the error of
        the tangent line against the curved edge is κ_lane·Δs²/2 (< 1 cm over one step here).
        """
        lane = self.road.network.get_lane(self.lane_index)
        s_lane, _ = lane.local_coordinates(self.position)
        c = lane.position(s_lane, 0.0)
        phi = float(lane.heading_at(s_lane))
        n = (-math.sin(phi), math.cos(phi))  # highway-env's lateral direction (+r)
        r_c = n[0] * float(c[0]) + n[1] * float(c[1])
        edges = [HalfPlaneBarrier((-n[0], -n[1]), -(r_c + RAMP_EDGE_OFFSET_M), kappa=kappa)]
        if self.lane_index[:2] in (("j", "k"), ("k", "b")):
            edges.append(HalfPlaneBarrier(n, r_c - RAMP_EDGE_OFFSET_M, kappa=kappa))
        return [e.evaluate(self.dynamics, x) for e in edges]

    # -- Algorithm 1 at every simulation step -------------------------------------------------
    def act(self, action: dict | str | None = None) -> None:
        if self.crashed:
            self.action = {"steering": 0.0, "acceleration": 0.0}
            self.last_info = self._info_dict(None, [], np.zeros(0), {}, 0.0)
            return
        t0 = time.perf_counter()
        u_ref = self.reference_input()
        others_all = self._observed()
        dt = self.sim_dt
        x = self.state_vector()
        others = self._relevant(others_all)
        keep = [k for k, v in enumerate(others_all) if any(v is o for o in others)]
        # the tracker sees every observed car, so that a car ignored for a while (e.g. behind
        # in the ego's lane) has a valid one-step finite difference when it becomes relevant
        ids_all = np.array([getattr(v, "vid", k) for k, v in enumerate(others_all)], dtype=int)
        if others_all:
            P_all = np.array([v.position for v in others_all])
            V_all = np.array([v.velocity for v in others_all])
        else:
            P_all = np.zeros((0, 2))
            V_all = np.zeros((0, 2))
        est_all = self.tracker.update(ids_all, P_all, V_all, dt)
        ids, P = ids_all[keep], P_all[keep]
        est = MotionEstimate(
            y=est_all.y[keep], y_hat=est_all.y_hat[keep], radius=est_all.radius[keep],
            uncertain=est_all.uncertain, accel=est_all.accel[keep],
        )  # fmt: skip
        shape = self._shape(others)
        radius, accel, nominal, extras = est.radius, est.accel, None, None
        estimator = self.controller.estimator
        if getattr(estimator, "name", "") == "road":
            # all observed cars: the road's priority rule involves cars the ego ignores too
            nom = self.nominal_model.update(self, others_all)
            if others:
                D = np.array([v.direction for v in others])
                accel = nom.accel[keep, None] * D
                nominal = nom.nominal[keep, None] * D
                r = x[None, :2] - P
                extras = {
                    "h0": self._position_barrier(others, shape),
                    "lateral_mps2": nom.lateral[keep],
                }
                if nom.parallel is not None:
                    extras["parallel"] = nom.parallel[keep]
                    extras["pacing_mps2"] = nom.pacing[keep]
                if self.scenario != "intersection":
                    phi = self._frame_heading()
                    e = np.array([np.cos(phi), np.sin(phi)])
                    ahead = np.sign(-r @ e)  # +1 for cars ahead of the ego along the road
                    ahead[ahead == 0] = 1.0
                    extras["direction"] = ahead[:, None] * e[None, :]
                radius = radius + estimator.extra_radius(ids)
        nb = Neighbours(
            ids=ids, y=est.y, y_hat=est.y_hat, radius=radius, uncertain=est.uncertain,
            accel=accel, accel_nominal=nominal, shape=shape, extras=extras,
        )  # fmt: skip
        lb = self.dynamics.u_min.copy()
        ub = self.dynamics.u_max.copy()
        lb[0] = max(lb[0], -self.speed / dt)  # never command reversing
        if self.scenario == "intersection":
            lb[1] = ub[1] = float(np.clip(u_ref[1], lb[1], ub[1]))  # route follower steers
        dec = self.controller.decide(
            x, u_ref, nb, dt, static=self._static_barriers(x), lb=lb, ub=ub
        )
        self.last_decision = dec
        # neighbour readings that were NaN/inf (those frames fell back), over the episode
        self.nonfinite_inputs = getattr(self, "nonfinite_inputs", 0) + dec.nonfinite_inputs
        a, omega = float(dec.u[0]), float(dec.u[1])
        delta = float(steering_from_omega(omega, self.speed, self.LENGTH))
        delta = float(np.clip(delta, -self.MAX_STEERING_ANGLE, self.MAX_STEERING_ANGLE))
        self.action = {"steering": delta, "acceleration": a}
        if self.record_info:
            extra = {k: r for k, r in enumerate(dec.neighbour_records())}
            # diagnostics for all observed cars (the ignored followers get h from the same barrier)
            rel_ids = {int(i): k for k, i in enumerate(ids)}
            h_all, merged = self._diagnostic_h(others_all, keep, dec.h), {}
            for k, v in enumerate(others_all):
                j = rel_ids.get(int(getattr(v, "vid", -1)))
                if j is not None:
                    rec = dict(extra[j])
                    rec.pop("id", None)
                    rec.pop("h0", None)
                    merged[k] = rec
            elapsed = time.perf_counter() - t0
            self.last_info = self._info_dict(dec, others_all, h_all, merged, elapsed)
        self.time += dt

    def _diagnostic_h(self, others: list, keep: list, h_kept: np.ndarray) -> np.ndarray:
        """h for every observed car: the decision's values for the cars in the QP (``keep``),
        the same barrier evaluated only for the ignored ones (for the info)."""
        h = np.empty(len(others))
        h[keep] = h_kept
        kept = set(keep)
        rest = [k for k in range(len(others)) if k not in kept]
        if rest:
            ignored = [others[k] for k in rest]
            y = np.array([[*v.position, *v.velocity] for v in ignored])
            bar = pairwise_barrier(self._shape(ignored), self.dynamics, self.state_vector(), y,
                                   kappa=self.controller.config.kappa)  # fmt: skip
            h[rest] = bar.h
        return h

    def _info_dict(self, dec, others, h, extra, elapsed) -> dict:
        return {
            "u": [float(self.action["acceleration"]),
                  float(omega_from_steering(self.action["steering"], self.speed, self.LENGTH))],
            "u_ref": [float(v) for v in dec.u_ref] if dec is not None else [0.0, 0.0],
            "qp_status": dec.status if dec is not None else "none",
            "solve_time_us": float(elapsed * 1e6),
            "fallback": bool(dec.fallback) if dec is not None else False,
            "slack": float(dec.slack) if dec is not None else 0.0,
            "nonfinite_inputs": int(getattr(self, "nonfinite_inputs", 0)),
            "neighbours": self._neighbour_records(others, h, extra),
        }  # fmt: skip

    def predict_trajectory_constant_speed(self, times):  # keeps RegulatedRoad cheap (docs/design.md §6)
        return ControlledVehicle.predict_trajectory_constant_speed(self, times)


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


class IDMEgoVehicle(_EgoMixin, IDMVehicle):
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
        self.target_speed = _scenario_default(ego_config.target_speed_mps, 22.0, 9.0, scenario)
        self.DELTA = 4.0
        self.dynamics = KinematicBicycle(length=self.LENGTH)
        self.controller_mode = "idm"

    def randomize_behavior(self):  # deterministic ego
        pass

    def act(self, action: dict | str | None = None) -> None:
        t0 = time.perf_counter()
        if self.scenario == "merge" and self.lane_index == ("b", "c", 2):
            self.target_lane_index = ("b", "c", 1)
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
    scenario : {"merge", "merge-main", "intersection"}
    config : ScenarioConfig
        Reads ``controller``, ``alpha``, ``solver``, ``trust_model``, ``controller_config`` and,
        if present, ``simulation_frequency``.
    rng : numpy Generator, optional
        Unused by the ego (deterministic), accepted for symmetry with traffic factories.
    dt : float, optional
        Simulation step [s] (default 1/15 s, highway-env's 15 Hz).
    """
    del rng
    if dt is None:
        freq = getattr(config, "simulation_frequency", None) or 15
        dt = 1.0 / float(freq)
    lane = road.network.get_lane(lane_index)
    position = lane.position(longitudinal, 0.0)
    heading = lane.heading_at(longitudinal)
    ctrl_map = dict(getattr(config, "controller_config", None) or {})
    controller = getattr(config, "controller", "trust")
    if controller in ("tactical", "tactical-fixed"):  # the tactical layer (docs/tactical.md)
        from trustcbf_highway.vehicles.tactical_ego import make_tactical_ego

        return make_tactical_ego(road, position, heading, speed, lane_index, route,
                                 scenario=scenario, config=config, dt=dt)  # fmt: skip
    overrides: dict[str, Any] = {}
    if controller != "idm":
        overrides["mode"] = controller
        for key in ("alpha", "solver", "trust_model"):
            if getattr(config, key, None) is not None:
                overrides[key] = getattr(config, key)
    ctrl, ego_cfg = ego_settings(scenario, ctrl_map, overrides)
    if controller == "idm":
        return IDMEgoVehicle(road, position, heading, speed, lane_index, None, route,
                             scenario=scenario, ego_config=ego_cfg, dt=dt)  # fmt: skip
    return TrustCBFVehicle(road, position, heading, speed, lane_index, None, route,
                           scenario=scenario, controller_config=ctrl, ego_config=ego_cfg, dt=dt)  # fmt: skip
