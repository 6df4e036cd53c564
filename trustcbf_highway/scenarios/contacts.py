"""Collisions: a road that reports each new contact between solid objects, and who was at fault."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from highway_env.road.lane import StraightLane
from highway_env.road.regulation import RegulatedRoad
from highway_env.road.road import LaneIndex, Road
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import Landmark, RoadObject

FAULT_SPEED_TOL_MPS = 0.1  # [m/s] closing speeds closer than this do not decide a fault


def _vid(obj: Any) -> int:
    vid = getattr(obj, "vid", None)
    return int(vid) if vid is not None else -1


def _label(obj: Any) -> str:
    label = getattr(obj, "label", None)
    if label is not None:
        return str(label)
    return "unknown" if isinstance(obj, Vehicle) else "obstacle"


def ego_at_fault(
    ego: RoadObject,
    other: RoadObject,
    ego_velocity: np.ndarray | None = None,
    other_velocity: np.ndarray | None = None,
) -> bool:
    """Whether ``ego`` caused its contact with ``other`` (positions of the contact frame).

    ``ego_velocity`` / ``other_velocity`` [m/s] are the velocities with which the two moved into
    contact — those of the frame *before* the contact (:class:`ContactRecordingRoad` keeps them),
    since an ego may brake to a stop in the very frame it touches; default: the current ones.

    The ego is at fault when

    * its **front hit** the other: the other's centre lies ahead of the ego within ±45° of the
      ego's heading (``lon > 0`` and ``|lat| < lon`` in the ego's body frame) *and the ego closed
      on it*: along the line of centres the ego moves toward the other faster than the other moves
      toward the ego, by more than :data:`FAULT_SPEED_TOL_MPS` — rear-ending a braking leader,
      driving into a crossing car's side, hitting the lane-end obstacle (a stationary ego that a
      car drives into is not at fault, even if that car is ahead of it); or
    * it **moved laterally into** the other: in the road frame of the ego's lane, with the two
      side by side (longitudinal centre distance < 0.8 × half the summed lengths), the ego's
      lateral speed toward the other exceeds the other's lateral speed toward the ego by more
      than 0.1 m/s.

    A car that rear-ends the ego, or swerves into its side, leaves the ego not at fault. A car
    that cuts in so tightly that the ego's front touches it counts against the ego.
    """
    v_ego = np.asarray(ego.velocity if ego_velocity is None else ego_velocity, float)
    v_other = np.asarray(other.velocity if other_velocity is None else other_velocity, float)
    rel = np.asarray(other.position, float) - np.asarray(ego.position, float)
    heading = np.array([np.cos(ego.heading), np.sin(ego.heading)])
    lon = float(rel @ heading)
    lat = float(rel @ np.array([-heading[1], heading[0]]))
    if lon > 0.0 and abs(lat) < lon:
        r = rel / max(float(np.hypot(*rel)), 1e-9)
        ego_closing = float(v_ego @ r)
        other_closing = -float(v_other @ r)
        if ego_closing > FAULT_SPEED_TOL_MPS and ego_closing > other_closing + FAULT_SPEED_TOL_MPS:
            return True
    lane = getattr(ego, "lane", None)
    if lane is not None:
        s, _ = lane.local_coordinates(ego.position)
        psi = float(lane.heading_at(s))
        t = np.array([np.cos(psi), np.sin(psi)])
    else:
        t = heading
    n = np.array([-t[1], t[0]])
    along, across = float(rel @ t), float(rel @ n)
    if abs(along) >= 0.8 * (ego.LENGTH + other.LENGTH) / 2 or across == 0.0:
        return False
    side = np.sign(across)
    ego_toward = float(v_ego @ n) * side
    other_toward = -float(v_other @ n) * side
    return ego_toward > FAULT_SPEED_TOL_MPS and ego_toward > other_toward + FAULT_SPEED_TOL_MPS


def _straight_lane_rows(lane: StraightLane, objs: list) -> list[tuple[Any, float]]:
    """``(object, s)`` of the objects on a straight lane (margin 1 m), all at once.

    The same arithmetic as ``StraightLane.local_coordinates`` (δ = p − start; s = δ·d,
    r = δ·d⊥, each a two-term dot product) and ``on_lane`` (|r| ≤ w/2 + 1 and
    −L ≤ s < length + L), on arrays: one numpy pass per lane instead of a Python call per object.
    """
    delta = np.array([o.position for o in objs], dtype=float) - lane.start
    s = delta @ lane.direction
    r = delta @ lane.direction_lateral
    length = lane.VEHICLE_LENGTH
    on = (np.abs(r) <= lane.width / 2 + 1) & (-length <= s) & (s < lane.length + length)
    return [(objs[k], float(s[k])) for k in np.flatnonzero(on)]


class ContactRecordingRoad(Road):
    """A highway-env :class:`Road` that reports new contacts and keeps the simulation time.

    ``step`` is highway-env's ``Road.step`` (move every vehicle, then ``handle_collisions`` for
    every pair and every object) with, around each ``handle_collisions``, a check of whether it
    crashed one of the two or gave it a collision impulse: the first such frame of a pair calls
    ``contact_callback(a, b)``. ``time_s`` is the time of the frame being simulated
    (``sim_steps × dt``), read by the traffic for ``acted_time_s``. ``velocity_before(obj)`` is
    an object's velocity at the start of the frame being simulated (for :func:`ego_at_fault`).
    """

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        self.sim_steps = 0
        self.time_s = 0.0
        self.contact_callback: Callable[[RoadObject, RoadObject], None] | None = None
        self._contact_pairs: set[tuple[int, int]] = set()
        self._velocity_before: dict[int, np.ndarray] = {}
        self._neighbour_memo: dict[tuple, tuple] | None = None
        self._lane_tables: dict[LaneIndex, tuple[Any, list[tuple[Any, float]]]] = {}
        self._frame_objects: list[RoadObject] | None = None

    def act(self) -> None:
        """highway-env's ``Road.act`` with :meth:`neighbour_vehicles` memoised for its duration.

        No vehicle moves while the vehicles decide, so within one ``act`` the leader/follower of a
        (vehicle, lane) pair cannot change: the traffic's own IDM/MOBIL look-ups and the egos'
        (reference input, the road-aware trust's nominal model of every observed car) share one
        search per pair and frame. Results are the very objects highway-env's search returns.
        """
        self._neighbour_memo, self._lane_tables, self._frame_objects = {}, {}, None
        try:
            super().act()
        finally:
            self._neighbour_memo, self._lane_tables, self._frame_objects = None, {}, None

    def neighbour_vehicles(
        self, vehicle: Vehicle, lane_index: LaneIndex | None = None
    ) -> tuple[Vehicle | None, Vehicle | None]:
        """highway-env's leader/follower search; during :meth:`act` memoised per (vehicle, lane,
        position) and run on a per-frame table of each lane's objects and their ``s`` (the same
        loop and comparisons, so the same result). With ``neighbour_vehicles_connected_lanes``
        highway-env's search runs unchanged."""
        memo = getattr(self, "_neighbour_memo", None)
        if memo is None or self.neighbour_vehicles_connected_lanes:
            return super().neighbour_vehicles(vehicle, lane_index)
        lane_index = lane_index or vehicle.lane_index
        if not lane_index:
            return None, None
        p = vehicle.position
        key = (id(vehicle), lane_index, float(p[0]), float(p[1]))
        hit = memo.get(key)
        if hit is not None and hit[0] is vehicle:  # the object too: ids of temporaries recur
            return hit[1]
        lane, on_lane = self._lane_table(lane_index)
        s = lane.local_coordinates(vehicle.position)[0]
        s_front = s_rear = None
        v_front = v_rear = None
        for v, s_v in on_lane:  # highway-env's loop, on the frame's table of the lane
            if v is vehicle:
                continue
            if s <= s_v and (s_front is None or s_v <= s_front):
                s_front = s_v
                v_front = v
            if s_v < s and (s_rear is None or s_v > s_rear):
                s_rear = s_v
                v_rear = v
        found = (v_front, v_rear)
        memo[key] = (vehicle, found)
        return found

    def _lane_table(self, lane_index: LaneIndex) -> tuple[Any, list[tuple[Any, float]]]:
        """The lane and, in road order, every (object, s) on it (highway-env's on_lane test with
        margin 1 m), computed once per lane during :meth:`act`."""
        tables = self._lane_tables
        entry = tables.get(lane_index)
        if entry is None:
            lane = self.network.get_lane(lane_index)
            objs = self._frame_objects  # the frame's solid objects, listed once for all lanes
            if objs is None:
                objs = [v for v in self.vehicles + self.objects if not isinstance(v, Landmark)]
                self._frame_objects = objs
            if type(lane) is StraightLane and objs:
                rows = _straight_lane_rows(lane, objs)
            else:
                rows = []
                for v in objs:
                    s_v, lat_v = lane.local_coordinates(v.position)
                    if lane.on_lane(v.position, s_v, lat_v, margin=1):
                        rows.append((v, s_v))
            entry = tables[lane_index] = (lane, rows)
        return entry

    def velocity_before(self, obj: RoadObject) -> np.ndarray:
        """``obj``'s velocity [m/s] at the start of the last simulated frame (now if unknown)."""
        v = self._velocity_before.get(id(obj))
        return np.asarray(obj.velocity, float) if v is None else v

    def step(self, dt: float) -> None:
        self._velocity_before = {id(v): np.array(v.velocity, float) for v in self.vehicles}
        for vehicle in self.vehicles:
            vehicle.step(dt)
        for a, b in self._pairs_in_reach(dt):
            self._collide(a, b, dt)
        self.sim_steps += 1
        self.time_s = self.sim_steps * dt

    def _pairs_in_reach(self, dt: float) -> list[tuple[RoadObject, RoadObject]]:
        """highway-env's collision pairs (each vehicle with the later vehicles, then with every
        object; same order) less those its own spherical pre-check rejects for sure.

        ``handle_collisions`` does nothing when ``|p_b - p_a| > (diag_a + diag_b)/2 + v_a dt``;
        the pairs dropped here miss that bound by more than 1e-6 (1 + bound) m, far beyond
        rounding, and every other pair goes through highway-env's exact check — one vectorised
        distance matrix instead of a Python call per pair, with the same contacts.
        """
        vehicles, objects = self.vehicles, self.objects
        n = len(vehicles)
        everything = vehicles + objects
        if n == 0 or len(everything) < 2:
            return []
        pos = np.array([o.position for o in everything], dtype=float)
        diag = np.array([o.diagonal for o in everything], dtype=float)
        reach = np.array([v.speed for v in vehicles], dtype=float) * dt
        dist = np.hypot(
            pos[None, :, 0] - pos[:n, None, 0], pos[None, :, 1] - pos[:n, None, 1]
        )  # (n, n + objects)
        bound = (diag[:n, None] + diag[None, :]) / 2 + reach[:, None]
        near = dist <= bound + 1e-6 * (1.0 + np.abs(bound))
        near[:, :n] &= np.triu(np.ones((n, n), dtype=bool), k=1)  # vehicle pairs a < b
        return [(everything[i], everything[j]) for i, j in zip(*np.nonzero(near))]

    def _collide(self, a: RoadObject, b: RoadObject, dt: float) -> None:
        before = (a.crashed, b.crashed, getattr(a, "impact", None), getattr(b, "impact", None))
        a.handle_collisions(b, dt)
        after = (a.crashed, b.crashed, getattr(a, "impact", None), getattr(b, "impact", None))
        contact = (
            (after[0] and not before[0])
            or (after[1] and not before[1])
            or (after[2] is not None and after[2] is not before[2])
            or (after[3] is not None and after[3] is not before[3])
        )
        if not contact:
            return
        key = (id(a), id(b))
        if key in self._contact_pairs:
            return
        self._contact_pairs.add(key)
        if self.contact_callback is not None:
            self.contact_callback(a, b)


class _PredictionMemo:
    """One vehicle's ``predict_trajectory_constant_speed``, computed once per set of times."""

    __slots__ = ("_predict", "_cache")

    def __init__(self, predict: Callable[[np.ndarray], Any]):
        self._predict = predict
        self._cache: dict[bytes, Any] = {}

    def __call__(self, times: np.ndarray) -> Any:
        key = np.asarray(times, float).tobytes()
        got = self._cache.get(key)
        if got is None:
            got = self._cache[key] = self._predict(times)
        return got


class ContactRecordingRegulatedRoad(RegulatedRoad, ContactRecordingRoad):
    """highway-env's :class:`RegulatedRoad` (priority yielding) on a :class:`ContactRecordingRoad`."""

    def enforce_road_rules(self) -> None:
        """highway-env's rule unchanged, with each vehicle's constant-speed prediction made once
        per pass: ``is_conflict_possible`` predicts both vehicles of every pair, i.e. each
        vehicle n − 1 times, and nothing a prediction reads (position, speed, lane, route)
        changes within the pass (the pass only sets yielding vehicles' target speeds)."""
        shadowed = []
        try:
            for v in self.vehicles:
                if "predict_trajectory_constant_speed" not in v.__dict__:
                    v.__dict__["predict_trajectory_constant_speed"] = _PredictionMemo(
                        v.predict_trajectory_constant_speed
                    )
                    shadowed.append(v)
            super().enforce_road_rules()
        finally:
            for v in shadowed:
                v.__dict__.pop("predict_trajectory_constant_speed", None)


def _rehost_road(road: Road, cls: type[ContactRecordingRoad]) -> ContactRecordingRoad:
    # positional: Road calls the objects "road_objects", RegulatedRoad "obstacles"
    new = cls(
        road.network,
        list(road.vehicles),
        list(road.objects),
        road.np_random,
        road.record_history,
        road.neighbour_vehicles_connected_lanes,
    )
    for obj in [*new.vehicles, *new.objects]:
        obj.road = new
    return new
