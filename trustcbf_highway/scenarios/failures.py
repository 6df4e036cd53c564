"""Wrong-way and off-road driving: the episode failures every controller is judged by.

An ego fails when, for longer than :data:`FAILURE_TIME_S` in a row, it is

* ``"wrong_way"`` — its centre lies on one or more lanes of the road, and on none of them does it
  head along the lane (every such lane's direction is more than 90° off the ego's heading): e.g.
  driving north on the southbound exit lane beside the intersection approach;
* ``"off_road"`` — its centre lies on no lane at all (highway-env's ``on_lane``: within half the
  lane width of the centre line, up to one car length past a lane's ends), e.g. across the
  corner of the intersection.

The test is geometric (position and heading only). highway-env's own ``lane_index`` is the closest
lane weighted by heading, so it keeps naming the ego's own lane while the ego drives on the
oncoming one beside it; it is not used here. Checked once per policy step (the env's rate), so
the 1 s runs in policy steps: a failure is declared at the first check at least 1 s after the
first bad one, and a good check in between resets the count.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from highway_env.road.road import RoadNetwork

__all__ = ["FAILURE_TIME_S", "FAILURES", "road_status", "FailureMonitor"]

FAILURE_TIME_S = 1.0  # [s] wrong way / off road this long in a row ends the episode
FAILURES = ("wrong_way", "off_road")


def road_status(network: RoadNetwork, position: np.ndarray, heading: float) -> str | None:
    """``None`` (on a lane, heading along it), ``"wrong_way"`` or ``"off_road"`` (module doc).

    Parameters
    ----------
    network
        The road network.
    position
        Centre of the vehicle [m], shape (2,).
    heading
        Its heading [rad].
    """
    position = np.asarray(position, dtype=float)
    on_any = False
    for targets in network.graph.values():
        for lanes in targets.values():
            for lane in lanes:
                s, r = lane.local_coordinates(position)
                if not lane.on_lane(position, s, r):
                    continue
                on_any = True
                psi = float(lane.heading_at(float(np.clip(s, 0.0, lane.length))))
                if np.cos(float(heading) - psi) > 0.0:
                    return None
    return "wrong_way" if on_any else "off_road"


@dataclass
class FailureMonitor:
    """Per-ego debounce of :func:`road_status` over time (module docstring).

    ``update(status, t_s)`` returns the failure (``"wrong_way"`` / ``"off_road"``) once the
    status has been bad at every check from ``t_s - FAILURE_TIME_S`` on, else None; the failure is
    latched (later calls return it). A run that mixes the two bad statuses counts as one run and
    is named after its last check.
    """

    hold_s: float = FAILURE_TIME_S
    failure: str | None = None
    _bad_since_s: float | None = field(default=None, repr=False)

    def update(self, status: str | None, t_s: float) -> str | None:
        if self.failure is not None:
            return self.failure
        if status is None:
            self._bad_since_s = None
            return None
        if self._bad_since_s is None:
            self._bad_since_s = float(t_s)
        if float(t_s) - self._bad_since_s >= self.hold_s - 1e-9:
            self.failure = status
        return self.failure
