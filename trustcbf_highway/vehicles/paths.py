"""Paths on highway-env's lane graph and their conflicts with the ego's route (docs/tactical.md).

The tactical layer (:mod:`trustcbf_highway.control.tactical`) works on plain arrays: for every
other car, the intervals of arc length where one of the paths that car can still take comes close
to the ego's route. This module builds those arrays from a highway-env ``RoadNetwork``; it is the
only part of the layer that knows highway-env.

Geometry
--------
* A **path** is a tuple of lane indices ``(a, b, k) → (b, c, k') → …``; its arc length s runs from
  the start of its first lane. A car on lane ``(a, b, k)`` can continue onto any ``(b, c, k')``
  with ``c in graph[b]`` (:meth:`ConflictTable.paths_from`, ``depth`` lanes deep). The car's
  hidden route is never read.
* Two lanes **conflict** where their centre-lines, sampled every ``step_m``, come closer than
  ``distance_m`` (car width plus a margin): :func:`conflict_intervals` returns the arc-length
  intervals on both. Crossing, merging (converging) and diverging lane pairs differ only in where
  the interval lies. Lane-pair intervals are computed once per road and cached on the network
  object (:meth:`ConflictTable.for_network`); a path pair's conflicts are the lane pairs'
  intervals shifted by the lanes' offsets in their paths, widened on both sides by half a car
  length plus a margin (``widen_m`` on the ego's path, ``widen_other_m`` on the other's).
* A lane that appears in both paths is a **shared** lane: driving on it one behind the other is a
  rear-end relation, not a conflict, so pairs involving it are skipped (the converging lanes
  before it still conflict: that is the merge point).

At run time a car's distance to each conflict is one ``local_coordinates`` call on its lane plus
table look-ups (:meth:`ConflictTable.car_conflicts`).

Which lane is a car on?
-----------------------
highway-env sets every vehicle's ``lane_index`` to ``network.get_closest_lane_index(position,
heading)`` after each step (``Vehicle.on_state_update``), i.e. from its measured state, so the ego
reads that attribute instead of repeating the search. Near the start of a lane, where sibling
lanes (the right/straight/left continuations of one node) still overlap, every sibling whose
centre-line is within ``ambiguous_lateral_m`` of the car and whose heading is within
``ambiguous_heading_rad`` of the car's is kept as a possible current lane (docs/design.md: "keep only
continuations consistent with its position and heading").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.errors import ConfigError

__all__ = [
    "conflict_intervals",
    "PathConflicts",
    "ConflictTable",
    "CarConflicts",
    "CAR_LENGTH_M",
]

LaneIndex = tuple[str, str, int]
Path = tuple[LaneIndex, ...]

CAR_LENGTH_M = 5.0  # [m] highway-env's Vehicle.LENGTH
_CACHE_ATTR = "_trustcbf_conflict_tables"


def conflict_intervals(
    s_a: np.ndarray, p_a: np.ndarray, s_b: np.ndarray, p_b: np.ndarray, distance_m: float
) -> np.ndarray:
    """Arc-length intervals where two sampled centre-lines come closer than ``distance_m``.

    Parameters
    ----------
    s_a : (n,) ndarray
        Arc length of the samples of curve a [m], increasing.
    p_a : (n, 2) ndarray
        Positions of those samples [m].
    s_b, p_b : (m,) and (m, 2) ndarray
        The same for curve b.
    distance_m : float
        Conflict distance [m] (e.g. a car width plus a margin).

    Returns
    -------
    (k, 4) ndarray
        One row ``(a_in, a_out, b_in, b_out)`` [m] per connected run of close samples along a; the
        b interval spans every b sample close to that run. Empty (0, 4) if the curves never meet.
    """
    if not distance_m > 0:
        raise ConfigError(f"conflict distance_m must be > 0 m, got {distance_m!r}")
    s_a, s_b = np.asarray(s_a, float), np.asarray(s_b, float)
    p_a, p_b = np.asarray(p_a, float).reshape(-1, 2), np.asarray(p_b, float).reshape(-1, 2)
    if len(s_a) != len(p_a) or len(s_b) != len(p_b):
        raise ConfigError("conflict_intervals: s and p must have the same number of samples")
    out = np.zeros((0, 4))
    if not len(p_a) or not len(p_b):
        return out
    lo_a, hi_a = p_a.min(axis=0) - distance_m, p_a.max(axis=0) + distance_m
    if np.any(p_b.max(axis=0) < lo_a) or np.any(p_b.min(axis=0) > hi_a):
        return out  # bounding boxes apart
    d2 = ((p_a[:, None, :] - p_b[None, :, :]) ** 2).sum(axis=2)
    close = d2 < distance_m**2
    rows = close.any(axis=1)
    if not rows.any():
        return out
    # connected runs of close rows along a
    edges = np.diff(np.concatenate(([0], rows.astype(np.int8), [0])))
    starts, stops = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
    result = []
    for i0, i1 in zip(starts, stops):
        cols = np.flatnonzero(close[i0:i1].any(axis=0))
        result.append((s_a[i0], s_a[i1 - 1], s_b[cols[0]], s_b[cols[-1]]))
    return np.array(result, dtype=float)


@dataclass(frozen=True)
class PathConflicts:
    """Conflicts between the ego's path and one other path, in the two paths' arc lengths.

    Attributes
    ----------
    ego_in, ego_out : (k,) ndarray
        Widened conflict interval on the ego's path [m].
    other_in, other_out : (k,) ndarray
        The same interval on the other path [m].
    ego_priority, other_priority : (k,) ndarray
        ``lane.priority`` of the lane each path is on where the conflict starts [-].
    """

    ego_in: np.ndarray
    ego_out: np.ndarray
    other_in: np.ndarray
    other_out: np.ndarray
    ego_priority: np.ndarray
    other_priority: np.ndarray

    def __len__(self) -> int:
        return len(self.ego_in)


@dataclass(frozen=True)
class CarConflicts:
    """Every conflict of one car with the ego's route at one instant (distances remaining).

    Attributes
    ----------
    ego_in, ego_out : (k,) ndarray
        The ego's remaining distance to the conflict's (widened) entry and exit [m].
    other_in, other_out : (k,) ndarray
        The car's remaining distance along the path that conflict lies on [m].
    priority : (k,) int ndarray
        +1 the ego's lane has priority, −1 the car's lane has, 0 equal.
    route_s : (k,) ndarray
        Entry of the conflict in the ego's route coordinates [m] (stable while the ego drives;
        used to key the order's hysteresis).
    """

    ego_in: np.ndarray
    ego_out: np.ndarray
    other_in: np.ndarray
    other_out: np.ndarray
    priority: np.ndarray
    route_s: np.ndarray

    @classmethod
    def empty(cls) -> CarConflicts:
        z = np.zeros(0)
        return cls(z, z, z, z, np.zeros(0, int), z)

    def __len__(self) -> int:
        return len(self.ego_in)


class ConflictTable:
    """Lane-pair conflicts of one road network, computed lazily once and cached on the network.

    Parameters
    ----------
    network : highway_env RoadNetwork
        ``graph[from][to] -> [lanes]``; lanes give ``length``, ``position(s, 0)``,
        ``local_coordinates(p)``, ``heading_at(s)`` and ``priority``.
    step_m : float
        Sampling step of the centre-lines [m].
    distance_m : float
        Conflict distance between centre-lines [m] (car width 2 m plus margin).
    widen_m : float
        Widening of each interval on the ego's path, both sides [m] (half a car length plus a
        margin: where the ego's centre must stop).
    widen_other_m : float
        The same on the other car's path [m] (half a car length plus a smaller margin, so that a
        car that stops with its front at the edge of the zone is seen standing outside it).
    depth : int
        How many lanes deep a car's possible paths reach (its lane included).
    ambiguous_s_m, ambiguous_lateral_m, ambiguous_heading_rad : float
        :meth:`possible_lanes`: near a lane's start (s ≤ ``ambiguous_s_m`` [m]) every sibling
        within ``ambiguous_lateral_m`` [m] and ``ambiguous_heading_rad`` [rad] stays possible.
    continuity_m : float
        A successor lane in the graph continues a lane only if it starts within this distance
        of the lane's end [m] (:meth:`next_lanes`).
    """

    def __init__(
        self,
        network: Any,
        *,
        step_m: float = 0.5,
        distance_m: float = 3.2,
        widen_m: float = 0.5 * CAR_LENGTH_M + 1.0,
        widen_other_m: float = 0.5 * CAR_LENGTH_M + 0.5,
        depth: int = 3,
        ambiguous_s_m: float = 8.0,
        ambiguous_lateral_m: float = 1.5,
        ambiguous_heading_rad: float = 0.3,
        continuity_m: float = 1.0,
    ):
        for name, value in (("step_m", step_m), ("distance_m", distance_m),
                            ("continuity_m", continuity_m)):  # fmt: skip
            if not value > 0:
                raise ConfigError(f"ConflictTable.{name} must be > 0 m, got {value!r}")
        for name, value in (("widen_m", widen_m), ("widen_other_m", widen_other_m)):
            if value < 0:
                raise ConfigError(f"ConflictTable.{name} must be >= 0 m, got {value!r}")
        if int(depth) < 1:
            raise ConfigError(f"ConflictTable.depth must be >= 1, got {depth!r}")
        self.network = network
        self.step_m = float(step_m)
        self.distance_m = float(distance_m)
        self.widen_m = float(widen_m)
        self.widen_other_m = float(widen_other_m)
        self.depth = int(depth)
        self.ambiguous_s_m = float(ambiguous_s_m)
        self.ambiguous_lateral_m = float(ambiguous_lateral_m)
        self.ambiguous_heading_rad = float(ambiguous_heading_rad)
        self.continuity_m = float(continuity_m)
        self._next: dict[LaneIndex, list[LaneIndex]] = {}
        self._samples: dict[LaneIndex, tuple[np.ndarray, np.ndarray]] = {}
        self._pairs: dict[tuple[LaneIndex, LaneIndex], np.ndarray] = {}
        self._paths: dict[LaneIndex, tuple[Path, ...]] = {}
        self._path_pairs: dict[tuple[Path, Path], PathConflicts] = {}
        self._lanes: dict[LaneIndex, Any] = {}
        self._lane_rows: dict[tuple[Path, LaneIndex], np.ndarray] = {}

    @classmethod
    def for_network(cls, network: Any, **options: Any) -> ConflictTable:
        """The table of ``network`` with these options, built once and kept on the network
        object (so that every ego on the road shares it and it dies with the road)."""
        tables = getattr(network, _CACHE_ATTR, None)
        if tables is None:
            tables = {}
            setattr(network, _CACHE_ATTR, tables)
        key = tuple(sorted(options.items()))
        table = tables.get(key)
        if table is None:
            table = tables[key] = cls(network, **options)
        return table

    # -- lanes ------------------------------------------------------------------------------
    def lane(self, index: LaneIndex) -> Any:
        lane = self._lanes.get(index)
        if lane is None:
            lane = self._lanes[index] = self.network.get_lane(index)
        return lane

    def samples(self, index: LaneIndex) -> tuple[np.ndarray, np.ndarray]:
        """Arc lengths (n,) and centre-line points (n, 2) of a lane, every ``step_m``."""
        out = self._samples.get(index)
        if out is None:
            lane = self.lane(index)
            length = float(lane.length)
            n = max(int(np.ceil(length / self.step_m)), 1) + 1
            s = np.linspace(0.0, length, n)
            p = np.array([lane.position(float(x), 0.0) for x in s], dtype=float)
            out = self._samples[index] = (s, p)
        return out

    def lane_pair(self, a: LaneIndex, b: LaneIndex) -> np.ndarray:
        """Raw conflict intervals (k, 4) ``(a_in, a_out, b_in, b_out)`` of two lanes [m]."""
        key = (a, b)
        out = self._pairs.get(key)
        if out is None:
            rev = self._pairs.get((b, a))
            if rev is not None:
                out = rev[:, [2, 3, 0, 1]]
            else:
                s_a, p_a = self.samples(a)
                s_b, p_b = self.samples(b)
                out = conflict_intervals(s_a, p_a, s_b, p_b, self.distance_m)
            self._pairs[key] = out
        return out

    def next_lanes(self, index: LaneIndex) -> list[LaneIndex]:
        """Lanes a car can drive onto from the end of ``index``: the graph's successors whose
        start lies within ``continuity_m`` of its end (cached). highway-env's intersection
        names an exit lane's end and the approach beside it with one node (``il0 → o0`` and
        ``o0 → ir0``), 4 m apart: a car that leaves is not a car that comes back."""
        out = self._next.get(index)
        if out is None:
            _, to, _ = index
            end = np.asarray(self.lane(index).position(float(self.lane(index).length), 0.0))
            out = []
            for c, lanes in self.network.graph.get(to, {}).items():
                for k in range(len(lanes)):
                    start = np.asarray(self.lane((to, c, k)).position(0.0, 0.0))
                    if float(np.hypot(*(start - end))) <= self.continuity_m:
                        out.append((to, c, k))
            self._next[index] = out
        return out

    def paths_from(self, index: LaneIndex) -> tuple[Path, ...]:
        """Every path of ``depth`` lanes (or until the graph ends) starting with lane ``index``."""
        out = self._paths.get(index)
        if out is None:
            paths: list[Path] = [(index,)]
            for _ in range(self.depth - 1):
                grown: list[Path] = []
                for p in paths:
                    nxt = [n for n in self.next_lanes(p[-1]) if n not in p]
                    grown.extend(p + (n,) for n in nxt) if nxt else grown.append(p)
                paths = grown
            out = self._paths[index] = tuple(paths)
        return out

    def offsets(self, path: Path) -> np.ndarray:
        """Arc length at which each lane of ``path`` starts [m], (len(path) + 1,) with the end."""
        return np.concatenate(([0.0], np.cumsum([float(self.lane(li).length) for li in path])))

    def path_pair(self, ego_path: Path, other_path: Path) -> PathConflicts:
        """Widened conflicts between two paths, in their own arc lengths (cached)."""
        key = (ego_path, other_path)
        out = self._path_pairs.get(key)
        if out is not None:
            return out
        shared = set(ego_path) & set(other_path)
        off_e, off_o = self.offsets(ego_path), self.offsets(other_path)
        rows = []
        for i, a in enumerate(ego_path):
            if a in shared:
                continue
            for j, b in enumerate(other_path):
                if b in shared:
                    continue
                for a_in, a_out, b_in, b_out in self.lane_pair(a, b):
                    rows.append((
                        off_e[i] + a_in - self.widen_m, off_e[i] + a_out + self.widen_m,
                        off_o[j] + b_in - self.widen_other_m,
                        off_o[j] + b_out + self.widen_other_m,
                        float(getattr(self.lane(a), "priority", 0)),
                        float(getattr(self.lane(b), "priority", 0)),
                    ))  # fmt: skip
        arr = _merge_overlaps(np.array(rows, float).reshape(-1, 6))
        out = PathConflicts(*(arr[:, k].copy() for k in range(6)))
        self._path_pairs[key] = out
        return out

    # -- run time ---------------------------------------------------------------------------
    def possible_lanes(self, index: LaneIndex, position: np.ndarray, heading: float) -> list:
        """The car's lane and, near the start of a lane, every sibling lane consistent with its
        position and heading; returns ``[(lane_index, s), ...]``."""
        lane = self.lane(index)
        s, _ = lane.local_coordinates(position)
        out = [(index, float(s))]
        if s > self.ambiguous_s_m:
            return out
        start = index[0]
        for c, lanes in self.network.graph.get(start, {}).items():
            for k, other in enumerate(lanes):
                li = (start, c, k)
                if li == index:
                    continue
                s2, lat = other.local_coordinates(position)
                if not (-1.0 <= s2 <= self.ambiguous_s_m + 2.0):
                    continue
                dh = (float(other.heading_at(s2)) - heading + np.pi) % (2 * np.pi) - np.pi
                if abs(lat) <= self.ambiguous_lateral_m and abs(dh) <= self.ambiguous_heading_rad:
                    out.append((li, float(s2)))
        return out

    def car_conflicts(
        self,
        ego_path: Path,
        ego_s: float,
        ego_route_offset: float,
        lanes: list,
    ) -> CarConflicts:
        """Conflicts of a car on one of ``lanes`` (from :meth:`possible_lanes`) with the ego.

        Parameters
        ----------
        ego_path : tuple of lane indices
            The ego's remaining route, starting with its current lane.
        ego_s : float
            The ego's arc length on its current lane [m].
        ego_route_offset : float
            Arc length of the start of ``ego_path`` in the ego's full route [m].
        lanes : list of (lane_index, s)
            The car's possible current lanes and its arc length on each [m].

        Conflicts already passed by the car or by the ego (exit behind) are dropped.
        """
        parts = []
        for lane_index, s in lanes:
            arr = self.lane_conflicts(ego_path, lane_index)
            if not len(arr):
                continue
            keep = (arr[:, 3] > s) & (arr[:, 1] > ego_s)
            if keep.any():
                part = arr[keep]
                part[:, 0:2] -= ego_s
                part[:, 2:4] -= s
                part[:, 5] += ego_route_offset
                parts.append(part)
        if not parts:
            return CarConflicts.empty()
        a = parts[0] if len(parts) == 1 else np.concatenate(parts)
        return CarConflicts(a[:, 0], a[:, 1], a[:, 2], a[:, 3], a[:, 4].astype(int), a[:, 5])

    def lane_conflicts(self, ego_path: Path, lane_index: LaneIndex) -> np.ndarray:
        """Conflicts of every path from ``lane_index`` with ``ego_path`` (cached), one row
        ``(ego_in, ego_out, other_in, other_out, priority sign, ego_in)`` each [m]."""
        key = (ego_path, lane_index)
        out = self._lane_rows.get(key)
        if out is None:
            rows = []
            for path in self.paths_from(lane_index):
                pc = self.path_pair(ego_path, path)
                if len(pc):
                    pr = np.sign(pc.ego_priority - pc.other_priority)
                    rows.append(np.c_[pc.ego_in, pc.ego_out, pc.other_in, pc.other_out, pr,
                                      pc.ego_in])  # fmt: skip
            out = np.concatenate(rows) if rows else np.zeros((0, 6))
            self._lane_rows[key] = out
        return out


def _merge_overlaps(rows: np.ndarray) -> np.ndarray:
    """Merge conflicts that overlap on both paths (one physical conflict split across lanes);
    the merged conflict keeps the priorities of the one that starts first on the ego path."""
    if len(rows) <= 1:
        return rows
    rows = rows[np.argsort(rows[:, 0], kind="stable")]
    merged = [rows[0].copy()]
    for r in rows[1:]:
        m = merged[-1]
        if r[0] <= m[1] and r[2] <= m[3] and r[3] >= m[2]:
            m[1] = max(m[1], r[1])
            m[2] = min(m[2], r[2])
            m[3] = max(m[3], r[3])
        else:
            merged.append(r.copy())
    return np.array(merged)
