"""Wrecks and gridlock: clearing crashed traffic, and flagging episodes the ego could not win.

Traffic crashes among itself (highway-env's IDM cars and our attackers are not collision-free),
and highway-env leaves a crashed car where it stopped for the rest of the episode. On the ego's
path such a wreck makes the episode unwinnable for every controller.

:class:`WreckClearer` removes a crashed *traffic* vehicle from the road ``clear_after_s`` seconds
after it crashed (the env key ``wreck_clear_s``, default 5 s: a tow truck that comes at once;
``None`` keeps highway-env's behaviour, wrecks stay). Egos are never removed.

:class:`PathBlockMonitor` flags, per ego and latched, why its path was blocked before it reached
its goal (``blocked_by``):

* ``"wreck"`` — a crashed traffic vehicle's centre lay on the ego's *remaining* route (a route
  lane from the one the ego is on, ahead of the ego on that lane; up to the goal distance plus a
  car length on the exit lane) within :data:`WRECK_LOOKAHEAD_M` of the ego;
* ``"gridlock"`` — a traffic vehicle that was not acting on an intent toward the ego (not
  yielding to it, not faking a yield: ground truth ``acting`` false) stood still (speed below
  :data:`STANDSTILL_MPS`) in the conflict zone on the ego's remaining path for
  :data:`GRIDLOCK_TIME_S` in a row. The conflict zone is given by the scenario: the junction lanes
  (``ir* → il*``) at the intersection, none on the merge roads.

"On a lane" means the centre within half the lane width of its centre line: a 2 m wide car there
overlaps a 2 m wide ego driving the centre line. The first cause seen is kept.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road, RoadNetwork

from trustcbf_highway.scenarios.goals import EXIT_DISTANCE_M

__all__ = [
    "DEFAULT_WRECK_CLEAR_S",
    "WRECK_LOOKAHEAD_M",
    "STANDSTILL_MPS",
    "GRIDLOCK_TIME_S",
    "BLOCKED_BY",
    "WreckClearer",
    "PathBlockMonitor",
    "remaining_route",
    "on_path",
]

DEFAULT_WRECK_CLEAR_S = 5.0  # [s] a crashed traffic car is removed this long after its crash
WRECK_LOOKAHEAD_M = 30.0  # [m] a wreck on the remaining route within this distance blocks
STANDSTILL_MPS = 0.5  # [m/s] slower than this counts as standing (as the `stuck` metric)
GRIDLOCK_TIME_S = 3.0  # [s] standing this long in the conflict zone on the ego's path
BLOCKED_BY = ("wreck", "gridlock")
_CAR_LENGTH_M = 5.0


@dataclass
class WreckClearer:
    """Removes crashed traffic ``clear_after_s`` after the crash (module docstring).

    ``crashed_at`` maps ``id(vehicle)`` → simulation time [s] of the first frame it was seen
    crashed. ``clear_after_s = None`` only records.
    """

    clear_after_s: float | None = DEFAULT_WRECK_CLEAR_S
    crashed_at: dict[int, float] = field(default_factory=dict)
    cleared: int = 0

    def update(self, road: Road, t_s: float, keep: Callable[[Any], bool]) -> None:
        """Note new wrecks at time ``t_s`` [s] and remove the expired ones (never ``keep(v)``)."""
        expired = []
        for v in road.vehicles:
            if not v.crashed or keep(v):
                continue
            since = self.crashed_at.setdefault(id(v), float(t_s))
            if self.clear_after_s is not None and t_s - since >= self.clear_after_s - 1e-9:
                expired.append(v)
        if expired:
            gone = {id(v) for v in expired}
            road.vehicles = [v for v in road.vehicles if id(v) not in gone]
            for k in gone:
                self.crashed_at.pop(k, None)
            self.cleared += len(expired)


def _on(lane: Any, position: np.ndarray) -> tuple[bool, float]:
    s, r = lane.local_coordinates(position)
    return bool(-1e-9 <= s <= lane.length and abs(r) <= lane.width_at(s) / 2.0), float(s)


def remaining_route(
    network: RoadNetwork, route: Sequence[LaneIndex], position: np.ndarray
) -> tuple[list[LaneIndex], float]:
    """The route lanes from the one the ego is on, and its position ``s`` [m] along the first.

    The ego's lane is the *last* route lane it lies on (overlapping lanes at a lane change or the
    junction entry count as progress); off its route, the closest route lane by distance.
    """
    position = np.asarray(position, dtype=float)
    k_on, s_on = None, 0.0
    for k, li in enumerate(route):
        on, s = _on(network.get_lane(li), position)
        if on:
            k_on, s_on = k, s
    if k_on is None:
        dist = [network.get_lane(li).distance(position) for li in route]
        k_on = int(np.argmin(dist))
        s_on = float(network.get_lane(route[k_on]).local_coordinates(position)[0])
    return [tuple(li) for li in route[k_on:]], s_on  # type: ignore[misc]


def on_path(
    network: RoadNetwork,
    lanes: Sequence[LaneIndex],
    s_ego: float,
    position: np.ndarray,
    *,
    exit_limit_m: float | None = EXIT_DISTANCE_M + _CAR_LENGTH_M,
) -> bool:
    """Whether ``position`` lies on the remaining path ``lanes`` (ahead of ``s_ego`` on the first).

    ``exit_limit_m`` bounds the last lane (the exit: beyond the goal nothing blocks), None: no bound.
    """
    position = np.asarray(position, dtype=float)
    for k, li in enumerate(lanes):
        on, s = _on(network.get_lane(li), position)
        if not on:
            continue
        if k == 0 and s <= s_ego:
            continue
        if k == len(lanes) - 1 and exit_limit_m is not None and len(lanes) > 1 and s > exit_limit_m:
            continue
        return True
    return False


@dataclass
class PathBlockMonitor:
    """Per-ego ``blocked_by`` flag (module docstring); ``update`` once per policy step."""

    conflict: Callable[[LaneIndex], bool] = lambda li: False
    exit_limit_m: float | None = EXIT_DISTANCE_M + _CAR_LENGTH_M
    blocked_by: str | None = None
    _still_since: dict[int, float] = field(default_factory=dict, repr=False)

    def update(
        self, network: RoadNetwork, ego: Any, route: Sequence[LaneIndex], traffic: Iterable[Any],
        t_s: float,
    ) -> str | None:  # fmt: skip
        """Look at ``traffic`` (non-ego vehicles) at time ``t_s`` [s]; return the latched flag."""
        if self.blocked_by is not None:
            return self.blocked_by
        lanes, s_ego = remaining_route(network, route, ego.position)
        zone = [li for li in lanes if self.conflict(li)]
        still: dict[int, float] = {}
        for v in traffic:
            p = np.asarray(v.position, dtype=float)
            if v.crashed:
                if (
                    np.linalg.norm(p - ego.position) <= WRECK_LOOKAHEAD_M
                    and on_path(network, lanes, s_ego, p, exit_limit_m=self.exit_limit_m)
                ):
                    self.blocked_by = "wreck"
                    return self.blocked_by
                continue
            if not zone or v.speed >= STANDSTILL_MPS or getattr(v, "acting", False):
                continue
            s0 = s_ego if zone[0] == lanes[0] else -1.0
            if on_path(network, zone, s0, p, exit_limit_m=None):
                since = self._still_since.get(id(v), float(t_s))
                still[id(v)] = since
                if t_s - since >= GRIDLOCK_TIME_S - 1e-9:
                    self.blocked_by = "gridlock"
                    return self.blocked_by
        self._still_since = still
        return None
