"""highway-env's closest-lane look-up, pruned by lane bounding boxes: the same answer, fewer lanes
evaluated (issue 21: a third of an intersection episode's time was this loop)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env.road.lane import CircularLane, SineLane, StraightLane
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["ClosestLane", "install_closest_lane"]

#: Sample spacing along a circular lane for its bounding box [m]; the box is grown by this much,
#: so it holds every point of the arc (a point of an arc lies within half a spacing of a sample).
BOX_STEP_M = 1.0

#: Lanes whose lower bound exceeds the best distance by more than this are skipped [m]: slack
#: against rounding in the box distance (the skipped lanes are farther by far more).
BOUND_SLACK_M = 1e-6


class ClosestLane:
    """``RoadNetwork.get_closest_lane_index(position, heading)``, returning the same index.

    highway-env evaluates ``lane.distance_with_heading`` for every lane and takes the first
    minimum. That distance is ``|r| + (s − L)⁺ + (−s)⁺ (+ |Δψ|)`` in the lane's local coordinates
    and is never less than the distance from the position to a box that holds the lane
    (:func:`_lane_box`): for a straight lane the box of its two ends (the distance is at least
    the Euclidean distance to the segment); for a circular lane the box of samples every
    ``BOX_STEP_M`` along the arc, grown by ``BOX_STEP_M``; for a sine lane the box of the
    rectangle ``[0, L] × [−|A|, |A|]`` of its frame (``r`` is measured from the sine, which stays
    inside that band, also continued past the lane's ends). Any other lane class, and a lane
    whose box is not finite, gets the bound −inf: it is always evaluated. Lanes are evaluated in
    order of that bound, with highway-env's own method, and the search stops at the first whose
    bound is farther than the best distance found: every lane that could equal the minimum has
    been evaluated, and ties go to the first lane in the network's order, as in ``np.argmin``.

    The boxes are built on the first call and rebuilt when the network gains or loses nodes,
    edges or lanes (:meth:`_graph_key`; an edge's lane list *replaced* by another of the same
    length is not detected). A non-finite position, or a NaN distance, falls back to
    highway-env's loop (its ``argmin`` handles NaN).
    """

    def __init__(self, network: RoadNetwork):
        self.network = network
        self._key: tuple | None = None
        self._lanes: list[Any] = []
        self._indexes: list[LaneIndex] = []
        self._lo = self._hi = np.zeros((0, 2))
        self._lists: list[list] = []

    def _build(self) -> None:
        lanes, indexes, lo, hi, lists = [], [], [], [], []
        for _from, to_dict in self.network.graph.items():
            for _to, lane_list in to_dict.items():
                lists.append(lane_list)
                for _id, lane in enumerate(lane_list):
                    box_lo, box_hi = _lane_box(lane)
                    lanes.append(lane)
                    indexes.append((_from, _to, _id))
                    lo.append(box_lo)
                    hi.append(box_hi)
        self._lanes, self._indexes, self._lists = lanes, indexes, lists
        self._lo, self._hi = np.array(lo, float).reshape(-1, 2), np.array(hi, float).reshape(-1, 2)
        self._key = self._graph_key()

    def _graph_key(self) -> tuple:
        """Cheap fingerprint of the network's lanes: nodes, edges and lanes per edge list."""
        graph = self.network.graph
        return len(graph), sum(map(len, graph.values())), sum(map(len, self._lists))

    def __call__(self, position: np.ndarray, heading: float | None = None) -> LaneIndex:
        if self._key is None or self._key != self._graph_key():
            self._build()
        p = np.asarray(position, float)
        if not self._lanes or p.shape != (2,) or not np.isfinite(p).all():
            return RoadNetwork.get_closest_lane_index(self.network, position, heading)
        gap = np.maximum(np.maximum(self._lo - p, p - self._hi), 0.0)
        bound = np.hypot(gap[:, 0], gap[:, 1])
        bound[~np.isfinite(bound)] = -math.inf  # no usable box: always evaluated
        best = math.inf
        found: list[tuple[int, float]] = []
        for k in np.argsort(bound, kind="stable").tolist():
            if bound[k] > best + BOUND_SLACK_M:
                break
            d = self._lanes[k].distance_with_heading(position, heading)
            if d != d:  # NaN: highway-env's argmin would return it; let it answer
                return RoadNetwork.get_closest_lane_index(self.network, position, heading)
            found.append((k, d))
            if d < best:
                best = d
        if not found or not math.isfinite(best):  # no finite distance: highway-env's own answer
            return RoadNetwork.get_closest_lane_index(self.network, position, heading)
        return self._indexes[min(k for k, d in found if d == best)]


def _lane_box(lane) -> tuple[np.ndarray, np.ndarray]:
    """(low, high) corners of a box that holds ``lane`` and bounds its distance from below
    (:class:`ClosestLane`); NaN corners for a lane class it cannot bound, or a degenerate lane
    (length not positive and finite, e.g. a zero-length segment whose distances are NaN): those
    are always evaluated."""
    length = float(lane.length)
    if not (math.isfinite(length) and length > 0.0):
        return np.full(2, np.nan), np.full(2, np.nan)
    if isinstance(lane, SineLane):  # before StraightLane: a SineLane is one
        a = abs(float(lane.amplitude)) * np.asarray(lane.direction_lateral, float)
        start, end = np.asarray(lane.start, float), np.asarray(lane.end, float)
        pts = np.array([start + a, start - a, end + a, end - a])
        return pts.min(axis=0), pts.max(axis=0)
    if isinstance(lane, StraightLane):
        pts = np.array([lane.start, lane.end], float)
        return pts.min(axis=0), pts.max(axis=0)
    if isinstance(lane, CircularLane):
        n = max(int(math.ceil(abs(float(lane.length)) / BOX_STEP_M)), 1) + 1
        pts = np.array([lane.position(s, 0.0) for s in np.linspace(0.0, lane.length, n)], float)
        return pts.min(axis=0) - BOX_STEP_M, pts.max(axis=0) + BOX_STEP_M
    return np.full(2, np.nan), np.full(2, np.nan)


def install_closest_lane(network: RoadNetwork) -> RoadNetwork:
    """Give ``network`` the pruned look-up (idempotent; the network's own instance only). A
    network class with its own ``get_closest_lane_index`` (e.g. highway-env's
    ``PartitionedRoadNetwork``) keeps it."""
    if type(network).get_closest_lane_index is not RoadNetwork.get_closest_lane_index:
        return network
    if not isinstance(network.__dict__.get("get_closest_lane_index"), ClosestLane):
        network.get_closest_lane_index = ClosestLane(network)  # type: ignore[method-assign]
    return network
