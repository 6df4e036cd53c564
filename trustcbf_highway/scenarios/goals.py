"""Goals decided geometrically: the intersection ego's own exit, and merged on merge-v0.

Intersection: ≥ 25 m into the exit lane of *its* route.

highway-env's ``IntersectionEnv.has_arrived`` accepts *any* ``il* → o*`` exit lane 25 m in, and it
reads ``vehicle.lane_index``, which highway-env picks as the closest lane *weighted by heading*
(1 m per rad): a car driving north on the southbound exit lane right beside its start still has
its own northbound approach as ``lane_index``, and a car that swerves onto the oncoming exit
"arrives". Both made random policies "succeed" in under 2 s.

:func:`own_exit_reached` decides geometrically, from the position and heading only: the ego is on
the exit lane of its route (centre within half the lane width of the lane centre), at least
``exit_distance_m`` along it, and heading along the lane (less than 90° off). Any other exit, the
oncoming lane, or the right exit driven backwards is not a goal. The tactical layer and the envs
use this one test.

Example
-------
>>> import gymnasium as gym, trustcbf_highway
>>> env = gym.make("trustcbf/intersection-v0")
>>> _ = env.reset(seed=0)
>>> ego = env.unwrapped.controlled_vehicles[0]
>>> own_exit_reached(env.unwrapped.road, ego)
False
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from highway_env.road.road import LaneIndex, Road, RoadNetwork

from trustcbf_highway.errors import ConfigError

__all__ = [
    "EXIT_DISTANCE_M",
    "MAIN_ROAD_LANES",
    "MERGED_LATERAL_M",
    "exit_lane_index",
    "merged",
    "own_exit_reached",
]

EXIT_DISTANCE_M = 25.0  # [m] along the exit lane (highway-env's has_arrived distance)


def _network(road: Road | RoadNetwork) -> RoadNetwork:
    return road if isinstance(road, RoadNetwork) else road.network


def exit_lane_index(
    road: Road | RoadNetwork,
    route: Sequence[LaneIndex] | None = None,
    destination: str | None = None,
) -> LaneIndex:
    """The exit lane of a route (its last lane) or the lane leading into node ``destination``.

    Parameters
    ----------
    road
        The env's road (or its network).
    route
        The ego's planned route (e.g. ``ego.trustcbf_route``); its last lane is the exit.
    destination
        Exit node, e.g. ``"o1"``, used when ``route`` is None: the (unique) lane ending there.

    Raises
    ------
    ConfigError
        Neither given, an empty route, or a destination no lane leads into (or several do).
    """
    if route is not None:
        if len(route) == 0:
            raise ConfigError("exit_lane_index: the route is empty")
        return tuple(route[-1])  # type: ignore[return-value]
    if destination is None:
        raise ConfigError("exit_lane_index needs a route or a destination node")
    net = _network(road)
    into = [
        (a, b, i)
        for a, targets in net.graph.items()
        for b, lanes in targets.items()
        for i in range(len(lanes))
        if b == destination
    ]
    if len(into) != 1:
        nodes = sorted({b for targets in net.graph.values() for b in targets})
        raise ConfigError(
            f"destination {destination!r} must be a node exactly one lane leads into, "
            f"found {len(into)}; nodes are: {', '.join(nodes)}"
        )
    return into[0]


def own_exit_reached(
    road: Road | RoadNetwork,
    vehicle: Any,
    route: Sequence[LaneIndex] | None = None,
    *,
    destination: str | None = None,
    exit_distance_m: float = EXIT_DISTANCE_M,
) -> bool:
    """Whether ``vehicle`` is at least ``exit_distance_m`` into the exit lane of its own route.

    Parameters
    ----------
    road
        The env's road (or its network).
    vehicle
        Anything with ``position`` [m] (2,) and ``heading`` [rad].
    route
        Its planned route; default ``vehicle.trustcbf_route`` (set by our envs), else
        ``vehicle.route``. ``destination`` (an exit node) is used when there is neither.
    exit_distance_m
        Distance along the exit lane [m] (default 25 m, highway-env's).

    Returns
    -------
    bool
        True when the vehicle's centre lies on that lane (|lateral| ≤ half its width), at
        ``exit_distance_m ≤ s ≤ length`` along it, heading less than 90° off the lane's direction.
    """
    if route is None:
        route = getattr(vehicle, "trustcbf_route", None) or getattr(vehicle, "route", None)
    lane_index = exit_lane_index(road, route or None, destination)
    lane = _network(road).get_lane(lane_index)
    position = np.asarray(vehicle.position, dtype=float)
    s, r = lane.local_coordinates(position)
    if not (exit_distance_m <= s <= lane.length and abs(r) <= lane.width_at(s) / 2.0):
        return False
    return bool(np.cos(float(vehicle.heading) - float(lane.heading_at(s))) > 0.0)


#: Main-road lanes a merging ego may settle in (merge-v0's goal).
MAIN_ROAD_LANES: tuple[LaneIndex, ...] = (
    ("b", "c", 0), ("b", "c", 1), ("c", "d", 0), ("c", "d", 1),
)  # fmt: skip
MERGED_LATERAL_M = 1.0  # [m] centre within this of a main lane's centre: merged


def merged(road: Road | RoadNetwork, vehicle: Any, lateral_m: float = MERGED_LATERAL_M) -> bool:
    """merge-v0's goal, decided geometrically: the vehicle's centre is within ``lateral_m`` of the
    centre of a main-road lane (:data:`MAIN_ROAD_LANES`), inside its length, heading along it
    (less than 90° off).

    highway-env's ``lane_index`` is the closest lane *weighted by heading*, so an ego that only
    swerves towards lane 1 (centre 2 m from the line at y = 6, heading −0.35 rad) has lane 1 as
    its ``lane_index`` for a frame and then steers back onto the merge lane: with the goal read
    off ``lane_index`` (and latched), such a brush counted as a merge and ended the episode.
    """
    net = _network(road)
    position = np.asarray(vehicle.position, dtype=float)
    for index in MAIN_ROAD_LANES:
        lane = net.get_lane(index)
        s, r = lane.local_coordinates(position)
        if 0.0 <= s <= lane.length and abs(r) <= lateral_m:
            if abs(lane.local_angle(float(vehicle.heading), s)) < np.pi / 2:
                return True
    return False
