"""Slow cars whose bodies reach into the ego's route: the route sampled once, each frame's cars
tested against it (:func:`~trustcbf_highway.control.path_obstacles.first_contact`); the tactical
ego's obstacle rows (docs/tactical.md §3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.path_obstacles import first_contact
from trustcbf_highway.control.tactical_config import TacticalConfig

__all__ = ["PATH_SAMPLE_M", "RouteSamples", "route_obstacles"]

#: Spacing of the samples of the ego's route searched for bodies on its path [m] (the obstacle
#: test's margin covers half of it).
PATH_SAMPLE_M = 0.25


@dataclass(frozen=True)
class RouteSamples:
    """A route sampled every ``step`` metres: positions ``xy`` (N, 2), headings (N,) and route
    coordinates ``s`` (N,) [m] (lane k's samples start at the route offset of lane k)."""

    xy: np.ndarray
    heading: np.ndarray
    s: np.ndarray

    @classmethod
    def of(cls, lanes: list, offsets: np.ndarray, step: float = PATH_SAMPLE_M) -> RouteSamples:
        """Samples of highway-env lanes (``position(s, 0)``, ``heading_at(s)``, ``length``)
        laid end to end at ``offsets``."""
        xy, hd, rs = [], [], []
        for lane, off in zip(lanes, offsets):
            s = np.arange(0.0, float(lane.length), step)
            xy.extend(lane.position(float(si), 0.0) for si in s)
            hd.extend(float(lane.heading_at(float(si))) for si in s)
            rs.append(float(off) + s)
        return cls(np.asarray(xy, float).reshape(-1, 2), np.asarray(hd, float),
                   np.concatenate(rs) if rs else np.zeros(0))  # fmt: skip


def route_obstacles(
    samples: RouteSamples,
    ego_position: np.ndarray,
    ego_route_s: float,
    ego_half: tuple[float, float],
    cars: list,
    speed: np.ndarray,
    exclude: np.ndarray,
    config: TacticalConfig,
) -> np.ndarray:
    """Per car, the ego's remaining distance along its route to where its footprint (grown by
    ``obstacle_margin_m``) first meets the car's body (inf: none within
    ``obstacle_lookahead_m``), for the cars slower than ``obstacle_speed_mps`` not in
    ``exclude`` (the path leader: it has the rear-end row).

    A car the grown footprint already touches where the ego stands is an obstacle at distance 0
    if its centre lies ahead of the ego (along the path's heading there) — the ego must not
    move on into it — and none if it is level with or behind the ego. A car with a non-finite
    position or heading (a bad reading) gets none (the backstop still guards it).

    ``cars`` are highway-env vehicles (``position``, ``heading``); their rectangles are
    ``config.car_length_m`` × ``config.car_width_m``.
    """
    out = np.full(len(cars), np.inf)
    if config.obstacle_speed_mps is None or not len(cars):
        return out
    slow = np.flatnonzero((np.asarray(speed) < config.obstacle_speed_mps) & ~exclude)
    if not len(slow):
        return out
    rs = samples.s
    win = (rs >= ego_route_s) & (rs <= ego_route_s + config.obstacle_lookahead_m)
    if not np.count_nonzero(win):
        return out
    pos = np.array([np.asarray(cars[k].position, float).reshape(2) for k in slow])
    psi = np.array([float(cars[k].heading) for k in slow])
    # the largest centre distance at which the two bodies can touch: both half-diagonals
    touch = 0.5 * np.hypot(config.car_length_m, config.car_width_m) + np.hypot(*ego_half)
    reach = config.obstacle_lookahead_m + touch + config.obstacle_margin_m
    dist = np.hypot(pos[:, 0] - ego_position[0], pos[:, 1] - ego_position[1])
    near = np.isfinite(psi) & (dist <= reach)  # NaN distances compare False
    idx = slow[near]
    if not len(idx):
        return out
    xy, hd = samples.xy[win], samples.heading[win]
    s_hit = first_contact(
        xy, hd, rs[win], ego_half, pos[near], psi[near],
        (config.car_length_m / 2.0, config.car_width_m / 2.0), config.obstacle_margin_m,
    )  # fmt: skip
    first_s = float(rs[win][0])
    ahead = np.isfinite(s_hit) & (s_hit > first_s)
    out[idx[ahead]] = s_hit[ahead] - ego_route_s
    at_ego = s_hit == first_s  # touching where the ego stands: in front of it, or beside/behind
    if np.count_nonzero(at_ego):
        rel = pos[near][at_ego] - np.asarray(ego_position, float)[None, :2]
        front = rel[:, 0] * np.cos(hd[0]) + rel[:, 1] * np.sin(hd[0]) > 0.0
        out[idx[at_ego][front]] = 0.0
    return out
