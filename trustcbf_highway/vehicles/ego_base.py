"""What every ego perceives: the cars in sensing range, their motion estimate, which of them the QP considers, and the barrier shape of the scenario profile (docs/design.md §2)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.control.barriers import EllipseBarrier
from trustcbf_highway.control.estimation import MotionEstimate, MotionTracker
from trustcbf_highway.vehicles.ego_config import EgoConfig, Scenario
from trustcbf_highway.vehicles.ego_diagnostics import EgoDiagnostics
from trustcbf_highway.vehicles.ego_profile import EgoProfile
from trustcbf_highway.vehicles.nominal import IndifferentDriverModel
from trustcbf_highway.vehicles.palette import EGO_COLOR, DrawnColor
from trustcbf_highway.vehicles.profiles import ego_profile

__all__ = ["EgoBase", "Perception"]


def _or(value, default):
    """``value`` unless it is None (an :class:`EgoConfig` entry left to the profile)."""
    return default if value is None else value


@dataclass(frozen=True)
class Perception:
    """What the ego perceived at one frame (:meth:`EgoBase._perceive`).

    ``cars`` are every observed car (by vid), ``keep`` the indices of those in the QP
    (``relevant``, :meth:`EgoBase._relevant_index`), ``ids`` and ``est`` their ids and motion
    estimate, ``P`` the positions of every observed car, ``motion`` each observed car's
    ``(velocity, direction)`` by ``id`` (read once per frame), ``D`` the directions of every
    observed car as an (n, 2) array (the rows of ``motion``)."""

    cars: list
    keep: list[int]
    relevant: list
    ids: np.ndarray
    P: np.ndarray
    est: MotionEstimate
    motion: dict
    D: np.ndarray


def _take(est: MotionEstimate, keep: list[int]) -> MotionEstimate:
    """The rows ``keep`` of a motion estimate."""
    return MotionEstimate(
        y=est.y[keep], y_hat=est.y_hat[keep], radius=est.radius[keep], uncertain=est.uncertain,
        accel=est.accel[keep],
    )  # fmt: skip


def _in_range(ego) -> tuple[list, np.ndarray]:
    """The other vehicles within ``sensing_range_m`` of ``ego``, by vid, and their positions (an
    (n, 2) array, rows in the same order).

    One distance per car as ``np.linalg.norm(v.position - ego.position) <= range``: √(Δx² + Δy²)
    on plain floats, and the per-car norm itself only for the cars within 1e-9 (relative) of
    the range, where the two roundings could disagree."""
    rng = ego.ego_config.sensing_range_m
    others = [v for v in ego.road.vehicles if v is not ego]
    if not others:
        return [], np.zeros((0, 2))
    P = np.array([v.position for v in others], dtype=float)
    ex, ey = np.asarray(ego.position, dtype=float).tolist()
    rows = []
    for k, (px, py) in enumerate(P.tolist()):
        rx, ry = px - ex, py - ey
        d = math.sqrt(rx * rx + ry * ry)  # sqrt is correctly rounded: np.sqrt's value
        if abs(d - rng) <= 1e-9 * rng:  # near the range: the per-car norm decides
            if np.linalg.norm(others[k].position - ego.position) <= rng:
                rows.append(k)
        elif d <= rng:
            rows.append(k)
    rows.sort(key=lambda k: getattr(others[k], "vid", id(others[k])))  # stable, as before
    return [others[k] for k in rows], P[rows]


def _motion(cars: list) -> tuple[np.ndarray, np.ndarray]:
    """Every car's highway-env ``velocity`` and ``direction`` as (n, 2) arrays, in one pass: the
    properties' own arithmetic (d = (cos ψ, sin ψ), v = speed · d) on all headings at once — the
    same ufuncs, element by element, so the same values (``tests/vehicles/test_ego_base.py``)."""
    if not cars:
        return np.zeros((0, 2)), np.zeros((0, 2))
    heading = np.array([v.heading for v in cars], dtype=float)
    direction = np.empty((len(cars), 2))
    direction[:, 0] = np.cos(heading)
    direction[:, 1] = np.sin(heading)
    speed = np.array([v.speed for v in cars], dtype=float)
    return speed[:, None] * direction, direction


class EgoBase(EgoDiagnostics):
    """Observation and barrier geometry shared by the trust and IDM egos (diagnostics:
    :class:`~trustcbf_highway.vehicles.ego_diagnostics.EgoDiagnostics`)."""

    label = "ego"
    #: Drawn in highway-env's ego green (red once crashed), whatever the controller.
    color = DrawnColor(lambda vehicle: EGO_COLOR)
    #: Build the ``step_info`` diagnostics in ``act`` (the env clears it on the frames of a policy
    #: step whose info nobody reads: all but the last; the decision is computed either way).
    record_info = True
    vid: int
    scenario: str
    profile: EgoProfile
    ego_config: EgoConfig
    sim_dt: float

    def _setup(self, scenario: Scenario, ego_config: EgoConfig, dt: float) -> None:
        self.profile = p = ego_profile(scenario)
        self.scenario = p.name
        self.ego_config = ego_config
        self.sim_dt = float(dt)
        self.semi_long = _or(ego_config.semi_long_m, p.semi_long_m)
        self.semi_lat = _or(ego_config.semi_lat_m, p.semi_lat_m)
        self.c_abs = _or(ego_config.c_abs, p.c_abs_mps2)
        self.tracker = MotionTracker(kind="double", c_rel=ego_config.c_rel, c_abs=self.c_abs)
        self.last_info: dict[str, Any] = {}
        self.goal_reached = False
        self.time = 0.0
        self.nominal_model = IndifferentDriverModel(
            dt=self.sim_dt, idm=p.idm, lane_changes=p.scores_lane_changes
        )

    # -- observation ------------------------------------------------------------------------
    def _observed(self) -> list:
        """The other vehicles within ``sensing_range_m`` of the ego, by vid (:func:`_in_range`)."""
        return _in_range(self)[0]

    def _lane_frame(self) -> tuple[Any, float, float]:
        """The ego's lane, its arc length s on it and the lane's heading there, computed once per
        frame (no vehicle moves while the vehicles act): memoised on (lane, position)."""
        p = self.position
        key = (self.lane_index, float(p[0]), float(p[1]))
        memo = self.__dict__.get("_lane_frame_memo")
        if memo is None or memo[0] != key:
            lane = self.road.network.get_lane(self.lane_index)
            s, _ = lane.local_coordinates(p)
            memo = self._lane_frame_memo = (key, lane, s, float(lane.heading_at(s)))
        return memo[1], memo[2], memo[3]

    def _frame_heading(self) -> float:
        """Heading of the ego's lane at the ego (the road frame of the barrier)."""
        return self._lane_frame()[2]

    def _shape(self, others: list) -> EllipseBarrier:
        """The pairwise barrier for ``others``: in the ego's road frame, or aligned with each
        car's heading (the profile's ``barrier_frame``)."""
        if self.profile.barrier_frame == "car":
            heading = np.array([v.heading for v in others]) if others else 0.0
        else:
            heading = self._frame_heading()
        return EllipseBarrier(self.semi_long, self.semi_lat, heading)

    def _relevant_index(self, others: list, P: np.ndarray | None = None) -> list[int]:
        """Indices of ``others`` the QP considers: not directly behind in the same lane and
        direction (the ego cannot act on those), unless ``ignore_following`` is off. The
        along/across offsets on plain floats (the same products and sums as on arrays); the
        heading test only for the cars behind and in line. ``P``: the cars' positions, if
        the caller has them."""
        if not self.ego_config.ignore_following or not others:
            return list(range(len(others)))
        c, s = float(np.cos(self.heading)), float(np.sin(self.heading))
        rows = P.tolist() if P is not None else [v.position.tolist() for v in others]
        ex, ey = np.asarray(self.position, dtype=float).tolist()
        keep = []
        for k, ((px, py), v) in enumerate(zip(rows, others)):
            rx, ry = px - ex, py - ey  # on floats: the same products and sums as on arrays
            if rx * c + ry * s < 0 and abs(-rx * s + ry * c) < 2.0:  # behind and in line
                if np.cos(v.heading - self.heading) > 0.7:
                    continue
            keep.append(k)
        return keep

    def _perceive(self) -> Perception:
        """Observe and track: the tracker sees every observed car, so that a car ignored for a
        while (e.g. behind in the ego's lane) has a valid one-step finite difference when it
        becomes relevant; the estimate returned is that of the relevant cars."""
        cars, P_all = _in_range(self)
        keep = self._relevant_index(cars, P_all)
        ids_all = np.array([getattr(v, "vid", k) for k, v in enumerate(cars)], dtype=int)
        V_all, D_all = _motion(cars)
        motion = {id(v): (V_all[k], D_all[k]) for k, v in enumerate(cars)}
        est_all = self.tracker.update(ids_all, P_all, V_all, self.sim_dt)
        return Perception(cars=cars, keep=keep, relevant=[cars[k] for k in keep],
                          ids=ids_all[keep], P=P_all, est=_take(est_all, keep),
                          motion=motion, D=D_all)  # fmt: skip

    def state_vector(self) -> np.ndarray:
        return np.array([self.position[0], self.position[1], self.heading, self.speed], float)
