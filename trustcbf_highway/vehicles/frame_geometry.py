"""Lane coordinates of one frame for the nominal model: memoised per (lane, object), on plain floats where highway-env's lane is straight."""

from __future__ import annotations

import numpy as np
from highway_env.road.lane import StraightLane

__all__ = ["_FrameGeometry", "_aimed_lane"]


class _FrameGeometry:
    """Lane coordinates of one frame, each computed once: no vehicle moves while the vehicles
    act, so ``lane.local_coordinates(obj.position)`` is memoised per (lane, object) for the
    duration of one :meth:`IndifferentDriverModel.update` (the same call on the same inputs, so
    the same values); the frame's lanes by index; and the lane the ego aims for, looked up when
    first needed.

    On a ``StraightLane`` the coordinates are highway-env's arithmetic on plain floats:
    δ = p − start, s = 0 + δ₀d₀ + δ₁d₁, r = 0 + δ₀d⊥₀ + δ₁d⊥₁ — what ``np.dot`` of two
    2-vectors computes (its sum starts at +0, which fixes the sign of a zero), bit for bit
    (``tests/vehicles/test_nominal_geometry.py``), without its per-call overhead. The closing
    speed likewise: (v − v_front)·direction on floats."""

    __slots__ = ("_ego", "_local", "_motion", "_floats", "_lanes", "_straight", "_aimed",
                 "aimed_straight")  # fmt: skip

    def __init__(self, ego, motion: dict | None = None) -> None:
        self._ego = ego
        self._local: dict[tuple[int, int], tuple[float, float]] = {}
        self._motion: dict[int, tuple[np.ndarray, np.ndarray]] = dict(motion or {})
        self._floats: dict[int, tuple[float, float, float, float]] = {}
        self._lanes: dict = {}
        self._straight: dict[int, tuple[float, ...] | None] = {}
        self._aimed = None
        self.aimed_straight = False

    def lane(self, index):
        """``road.network.get_lane(index)``, once per index and frame."""
        hit = self._lanes.get(index)
        if hit is None:
            hit = self._lanes[index] = self._ego.road.network.get_lane(index)
        return hit

    def _straight_constants(self, lane) -> tuple[float, ...] | None:
        """(start, direction, lateral direction) of a ``StraightLane`` as six floats, else None."""
        key = id(lane)
        try:
            return self._straight[key]
        except KeyError:
            pass
        if type(lane) is StraightLane:
            (sx, sy), (d0, d1) = lane.start.tolist(), lane.direction.tolist()
            l0, l1 = lane.direction_lateral.tolist()
            hit = (float(sx), float(sy), float(d0), float(d1), float(l0), float(l1))
        else:
            hit = None
        self._straight[key] = hit
        return hit

    def local(self, lane, obj) -> tuple[float, float]:
        """``lane.local_coordinates(obj.position)``: (s, lateral) [m]."""
        key = (id(lane), id(obj))
        hit = self._local.get(key)
        if hit is None:
            c = self._straight_constants(lane)
            if c is None:
                hit = lane.local_coordinates(obj.position)
            else:
                px, py = obj.position.tolist()
                dx, dy = px - c[0], py - c[1]
                hit = (0.0 + dx * c[2] + dy * c[3], 0.0 + dx * c[4] + dy * c[5])
            self._local[key] = hit
        return hit

    def motion(self, obj) -> tuple[np.ndarray, np.ndarray]:
        """highway-env's ``obj.velocity`` and ``obj.direction`` [m/s, -]."""
        key = id(obj)
        hit = self._motion.get(key)
        if hit is None:
            hit = self._motion[key] = (obj.velocity, obj.direction)
        return hit

    def _motion_floats(self, obj) -> tuple[float, float, float, float]:
        """(vx, vy, dx, dy): :meth:`motion` as plain floats."""
        key = id(obj)
        hit = self._floats.get(key)
        if hit is None:
            vel, direction = self.motion(obj)
            hit = self._floats[key] = (*vel.tolist(), *direction.tolist())
        return hit

    def closing(self, v, front) -> float:
        """(v − v_front)·direction of v [m/s] (0 without a leader), on the frame's velocities."""
        if front is None:
            return 0.0
        vx, vy, dx, dy = self._motion_floats(v)
        fx, fy = self._motion_floats(front)[:2]
        return 0.0 + (vx - fx) * dx + (vy - fy) * dy

    def lane_distance(self, v, other) -> float:
        """highway-env's ``v.lane_distance_to(other)``: s of ``other`` minus s of ``v`` on v's lane."""
        lane = v.lane
        return self.local(lane, other)[0] - self.local(lane, v)[0]

    def aimed_lane(self):
        """The lane the ego aims for (:func:`_aimed_lane`, else its own lane)."""
        if self._aimed is None:
            ego = self._ego
            self._aimed = self.lane(_aimed_lane(ego) or ego.lane_index)
            self.aimed_straight = isinstance(self._aimed, StraightLane)
        return self._aimed


def _aimed_lane(ego):
    """The lane the ego aims for (``aimed_lane_index``, else its target lane), or None."""
    return getattr(ego, "aimed_lane_index", None) or getattr(ego, "target_lane_index", None)
