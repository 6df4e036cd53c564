"""The frame hook of the safety filter: the policy's action as the ego's reference, every frame.

:class:`_FrameHook` replaces ``ego.act`` on the instance; :class:`_Normaliser` maps between
highway-env's normalised ``[a, steering]`` and physical units (docs/safety_filter.md).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from trustcbf_highway.control.dynamics import omega_from_steering, steering_from_omega
from trustcbf_highway.safety_filter.vocabulary import SPEED_GOVERNOR_TIME_S


def _lmap(v: float, lo_hi: tuple[float, float]) -> float:
    """Physical value in ``lo_hi`` → normalised [-1, 1] (inverse of highway-env's ``lmap``)."""
    lo, hi = float(lo_hi[0]), float(lo_hi[1])
    return 2.0 * (float(v) - lo) / (hi - lo) - 1.0


class _FrameHook:
    """Replaces ``ego.act`` on the instance: per-frame reference (meta-actions) and a record.

    A plain object (not a closure) so that deep copies of the road re-bind it to the copied ego.
    """

    def __init__(self, ego: Any, norm: _Normaliser, meta: bool, route_steering: bool) -> None:
        self.ego = ego
        self.norm = norm
        self.meta_mode = meta
        self.route_steering = route_steering
        self.meta: str | None = None
        self.policy_ref: dict[str, float] | None = None
        self.frames: list[dict[str, Any]] = []
        self.decided = False

    def __call__(self, action: Any = None) -> None:
        ego = self.ego
        if self.meta_mode and self.meta is not None and not ego.crashed:
            ego.reference_action = _meta_reference(ego, self.meta, self.norm)
        crashed = bool(ego.crashed)
        speed = float(ego.speed)
        if self.route_steering and self.policy_ref is not None:
            ref = dict(self.policy_ref)
            if not crashed:
                ego.reference_action = _route_reference(ego, ref, self.norm)
        else:
            ref = dict(ego.reference_action or {"acceleration": 0.0, "steering": 0.0})
        type(ego).act(ego, action)
        self.frames.append(self.norm.frame_record(ego, ref, speed, crashed))
        self.decided = self.decided or not crashed


class _Normaliser:
    """Physical (a, δ) ↔ the normalised action, and per-frame intervention records."""

    def __init__(
        self, acc_range, steer_range, longitudinal: bool, lateral: bool, meta_acceleration: float
    ) -> None:
        self.meta_acceleration = float(meta_acceleration)
        self.acc_range = (float(acc_range[0]), float(acc_range[1]))
        self.steer_range = (float(steer_range[0]), float(steer_range[1]))
        self.longitudinal = longitudinal
        self.lateral = lateral

    def normalise(self, a: float, delta: float) -> np.ndarray:
        return np.array([_lmap(a, self.acc_range), _lmap(delta, self.steer_range)])

    def as_action(self, vec2: np.ndarray) -> np.ndarray:
        """The [a, steering] normalised pair in the shape of the action (1 or 2 entries)."""
        keep = [i for i, on in enumerate((self.longitudinal, self.lateral)) if on]
        return np.asarray(vec2, dtype=np.float32)[keep]

    def frame_record(self, ego: Any, ref: dict, speed: float, crashed: bool) -> dict[str, Any]:
        ref_n = self.normalise(ref["acceleration"], ref["steering"])
        applied = ego.action
        out_n = self.normalise(applied["acceleration"], applied["steering"])
        u = [float(applied["acceleration"]),
             float(omega_from_steering(applied["steering"], speed, ego.LENGTH))]  # fmt: skip
        dec = None if crashed else ego.last_decision
        if dec is not None:
            u_ref = np.asarray(dec.u_ref, dtype=float)
            dyn = ego.dynamics
            lb, ub = np.array(dyn.u_min, float), np.array(dyn.u_max, float)
            lb[0] = max(lb[0], -speed / ego.sim_dt)  # the ego's own box (no reversing)
            box = np.clip(u_ref, lb, ub)
            d_box = float(steering_from_omega(box[1], speed, ego.LENGTH))
            d_box = float(np.clip(d_box, -ego.MAX_STEERING_ANGLE, ego.MAX_STEERING_ANGLE))
            box_n = self.normalise(box[0], d_box)
            status = str(dec.status)
        else:
            u_ref = np.array([float(ref["acceleration"]),
                              float(omega_from_steering(ref["steering"], speed, ego.LENGTH))])  # fmt: skip
            box_n = out_n
            status = "crashed" if crashed else "none"
        total = 0.0 if crashed else float(np.linalg.norm(out_n - ref_n))
        return {
            "reference": [float(x) for x in ref_n],
            "filtered_action": [float(x) for x in out_n],
            "intervention": total,
            "cbf_intervention": 0.0 if crashed else float(np.linalg.norm(out_n - box_n)),
            "u": u,
            "u_ref": [float(x) for x in u_ref],
            "qp_status": status,
            "crashed": crashed,
        }


def _meta_reference(ego: Any, name: str, norm: _Normaliser) -> dict[str, float]:
    """Reference of a meta-action for the current frame (highway-env's lane-following law)."""
    ego.follow_road()
    delta = float(ego.steering_control(ego.target_lane_index))
    delta = float(np.clip(delta, *norm.steer_range))
    acc = {"FASTER": 1.0, "SLOWER": -1.0}.get(name, 0.0) * norm.meta_acceleration
    return {"acceleration": float(np.clip(acc, *norm.acc_range)), "steering": delta}


def _route_reference(ego: Any, policy_ref: dict[str, float], norm: _Normaliser) -> dict[str, float]:
    """The policy's reference projected onto the ego's route: the route follower's steering
    (highway-env's lane-following law toward the route's next lane) and the policy's
    acceleration, capped so that the speed settles at the lane's speed limit,
    ``a ≤ (v_limit − v) / SPEED_GOVERNOR_TIME_S`` (the turns can be followed at that speed with
    the ego's turn-rate bound; 10 m/s at the intersection)."""
    ego.follow_road()
    delta = float(np.clip(ego.steering_control(ego.target_lane_index), *norm.steer_range))
    lane = ego.road.network.get_lane(ego.lane_index)
    limit = getattr(lane, "speed_limit", None)
    a = float(policy_ref["acceleration"])
    if limit is not None:
        a = min(a, (float(limit) - float(ego.speed)) / SPEED_GOVERNOR_TIME_S)
    return {"acceleration": a, "steering": delta}


def _change_lane(ego: Any, name: str) -> None:
    """highway-env's ``ControlledVehicle`` rule for LANE_LEFT / LANE_RIGHT on ``target_lane_index``."""
    step = {"LANE_LEFT": -1, "LANE_RIGHT": 1}.get(name)
    if step is None:
        return
    _from, _to, _id = ego.target_lane_index
    n_lanes = len(ego.road.network.graph[_from][_to])
    target = (_from, _to, int(np.clip(_id + step, 0, n_lanes - 1)))
    if ego.road.network.get_lane(target).is_reachable_from(ego.position):
        ego.target_lane_index = target
