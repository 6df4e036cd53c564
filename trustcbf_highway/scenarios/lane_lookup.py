"""highway-env's closest-lane look-up, pruned by lane bounding boxes: the same answer, fewer lanes
evaluated (issue 21: a third of an intersection episode's time was this loop)."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, RoadNetwork

__all__ = ["ClosestLane", "install_closest_lane"]

#: Sample spacing along a lane for its bounding box [m]; the box is grown by this much, so it
#: holds every point of the lane (a point of a lane lies within half a spacing of a sample).
BOX_STEP_M = 1.0

#: Lanes whose lower bound exceeds the best distance by more than this are skipped [m]: slack
#: against rounding in the box distance (the skipped lanes are farther by far more).
BOUND_SLACK_M = 1e-6


class ClosestLane:
    """``RoadNetwork.get_closest_lane_index(position, heading)``, returning the same index.

    highway-env evaluates ``lane.distance_with_heading`` for every lane and takes the first
    minimum. That distance is ``|r| + (s − L)⁺ + (−s)⁺ (+ |Δψ|)`` in the lane's local coordinates,
    never less than the Euclidean distance from the position to the lane's curve, hence never
    less than the distance to the lane's bounding box. So lanes are evaluated in order of that
    box distance, and the search stops at the first whose box is farther than the best distance
    found: every lane that could equal the minimum has been evaluated with highway-env's own
    method, and ties go to the first lane in the network's order, as in ``np.argmin``.

    The boxes are built on the first call and rebuilt when the network gains nodes, edges or
    lanes (:meth:`_graph_key`; a lane *replaced* in place is not detected). A
    non-finite position falls back to highway-env's loop (its ``argmin`` handles NaN).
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
                    n = max(int(math.ceil(float(lane.length) / BOX_STEP_M)), 1) + 1
                    pts = np.array([lane.position(s, 0.0) for s in np.linspace(0.0, lane.length, n)])
                    lanes.append(lane)
                    indexes.append((_from, _to, _id))
                    lo.append(pts.min(axis=0) - BOX_STEP_M)
                    hi.append(pts.max(axis=0) + BOX_STEP_M)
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


def install_closest_lane(network: RoadNetwork) -> RoadNetwork:
    """Give ``network`` the pruned look-up (idempotent; the network's own instance only)."""
    if not isinstance(network.__dict__.get("get_closest_lane_index"), ClosestLane):
        network.get_closest_lane_index = ClosestLane(network)  # type: ignore[method-assign]
    return network
