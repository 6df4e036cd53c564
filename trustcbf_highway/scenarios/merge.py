"""Merge scenarios on highway-env's merge road (docs/design.md §6).

Road: main road ``a→b→c→d`` (x 0–460) with lanes 0 (left, y = 0) and 1 (right, y = 4); on-ramp
``j→k`` (y = 14.5, x 0–150) and ``k→b`` (sine, x 150–230) joining lane 1 on the merge lane
``("b", "c", 2)`` (y = 8, x 230–310), which ends at an obstacle at (310, 8). Every lane's speed
limit is 20 m/s.

* ``trustcbf/merge-v0`` — :class:`TrustMergeEnv`: the ego starts on the ramp and must merge.
* ``trustcbf/merge-main-v0`` — :class:`TrustMergeMainEnv`: the ego drives in the right main lane
  while ramp traffic merges in front of it.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
from highway_env import utils
from highway_env.envs.merge_env import MergeEnv
from highway_env.vehicle.controller import ControlledVehicle
from highway_env.vehicle.kinematics import Vehicle

from trustcbf_highway.scenarios.base import TrustCBFEnv
from trustcbf_highway.scenarios.goals import merged

__all__ = ["TrustMergeEnv", "TrustMergeMainEnv", "RAMP_ROUTE", "MAIN_ROUTE"]

RAMP_ROUTE = [("j", "k", 0), ("k", "b", 0), ("b", "c", 1), ("c", "d", 1)]
"""Route of a merging vehicle: highway-env puts it on the merge lane ("b", "c", 2) after the
ramp (the next road has more lanes), and the ("b", "c", 1) entry tells it to change into lane 1."""
MAIN_ROUTE = [("a", "b", 1), ("b", "c", 1), ("c", "d", 1)]

MERGE_SPEED_MPS = 20.0  # [m/s] speed limit of every lane of the road
SPAWN_SPACING_M = 18.0  # [m] minimum same-lane distance between spawned vehicles
SPAWN_TRIES = 20
MAIN_ROAD_GOAL_X = 370.0  # [m] merge-main-v0 goal: past the merge area (highway-env's end test)


class _MergeBase(TrustCBFEnv, MergeEnv):
    """Shared road, rewards and spawning of the two merge scenarios."""

    MAX_EGOS: ClassVar[int] = 3

    def _make_road(self) -> None:
        MergeEnv._make_road(self)
        self._rehost_road()

    def _spawn_main_traffic(
        self, count: int, x_range: tuple[float, float], p_lanes: tuple[float, float]
    ) -> None:
        """``count`` cars on lanes 0/1 of ``a→b`` in ``x_range``, ≥ 18 m from same-lane cars."""
        rng = self.np_random
        lo, hi = max(5.0, x_range[0]), min(225.0, x_range[1])
        for _ in range(count):
            for _ in range(SPAWN_TRIES):
                lane_id = int(rng.choice(2, p=list(p_lanes)))
                x = float(rng.uniform(lo, hi))
                if self._lane_free(("a", "b", lane_id), x):
                    speed = MERGE_SPEED_MPS + float(rng.uniform(-1.0, 1.0))
                    self._add_traffic(("a", "b", lane_id), x, speed)
                    break

    def _spawn_ramp_traffic(self, count: int, x_range: tuple[float, float]) -> None:
        rng = self.np_random
        lo, hi = max(5.0, x_range[0]), min(145.0, x_range[1])
        for _ in range(count):
            for _ in range(SPAWN_TRIES):
                x = float(rng.uniform(lo, hi))
                if self._lane_free(("j", "k", 0), x, spacing=15.0):
                    speed = MERGE_SPEED_MPS + float(rng.uniform(-1.0, 1.0))
                    self._add_traffic(("j", "k", 0), x, speed, route=RAMP_ROUTE)
                    break

    def _lane_free(
        self, lane_index: tuple[str, str, int], x: float, spacing: float = SPAWN_SPACING_M
    ) -> bool:
        for v in self.road.vehicles:
            if tuple(v.lane_index) == lane_index and abs(v.position[0] - x) < spacing:
                return False
        return True

    # highway-env's MergeEnv._rewards assumes a discrete action and a single ego; these are the
    # same named terms for continuous actions, averaged over the egos.
    def _rewards(self, action: Any) -> dict[str, float]:
        altruistic = sum(
            (v.target_speed - v.speed) / v.target_speed
            for v in self.road.vehicles
            if v.lane_index == ("b", "c", 2)
            and isinstance(v, ControlledVehicle)
            and getattr(v, "label", None) != "ego"
            and v.target_speed > 0
        )
        terms = [self._ego_rewards(ego) for ego in self.controlled_vehicles]
        out = {name: float(np.mean([t[name] for t in terms])) for name in terms[0]}
        out["lane_change_reward"] = 0.0
        out["merging_speed_reward"] = float(altruistic)
        return out

    def _ego_rewards(self, ego: Vehicle) -> dict[str, float]:
        scaled = utils.lmap(ego.speed, self.config["reward_speed_range"], [0, 1])
        on_right = (
            ego.lane_index[:2] in (("a", "b"), ("b", "c"), ("c", "d")) and ego.lane_index[2] == 1
        )
        return {
            "collision_reward": float(ego.crashed),
            "right_lane_reward": float(on_right),
            "high_speed_reward": float(np.clip(scaled, 0.0, 1.0)),
        }


class TrustMergeEnv(_MergeBase):
    """``trustcbf/merge-v0``: the ego merges from the on-ramp into main-road traffic.

    The ego (vid 0; more egos start 30 m apart behind it) starts on the ramp ``("j", "k", 0)`` at
    x = 80 ± 5 m and 20 m/s, route :data:`RAMP_ROUTE`. ``vehicles_count`` cars start on the main
    road (lane 1 with probability 0.6, lane 0 otherwise) between 60 m behind and 80 m ahead of
    the ego at 20 ± 1 m/s, at least 18 m apart in a lane, so that they are around the merge area
    when the ego gets there; cars that do not fit are skipped.

    Goal: *merged* — the ego's centre is within 1 m of the centre of main lane 0 or 1 of
    ``b→c`` or ``c→d``, heading along it (:func:`~trustcbf_highway.scenarios.goals.merged`; a
    swerve that only brushes the lane line is no merge). The episode ends
    ``settle_time`` (default 3 s) after every ego merged or crashed — so that what happens right
    after a merge (a brake-check, a tailgater) is part of the episode — or when all crashed, and
    is truncated after ``duration`` seconds.
    """

    SCENARIO: ClassVar[str] = "merge"
    SCENARIO_DEFAULTS: ClassVar[dict[str, Any]] = {
        "vehicles_count": 8,
        "duration": 20.0,
        "settle_time": 3.0,
    }
    EGO_START_X = 80.0  # [m]
    EGO_SPACING_M = 30.0  # [m]

    def _make_vehicles(self) -> None:
        rng = self.np_random
        for i in range(self.scenario_config.controlled_vehicles):
            x = self.EGO_START_X - self.EGO_SPACING_M * i + float(rng.uniform(-5.0, 5.0))
            self._add_ego(("j", "k", 0), x, MERGE_SPEED_MPS, RAMP_ROUTE)
        ego_x = float(self.controlled_vehicles[0].position[0])
        self._spawn_main_traffic(
            self.scenario_config.vehicles_count, (ego_x - 60.0, ego_x + 80.0), (0.4, 0.6)
        )

    def _goal_reached(self, ego: Vehicle) -> bool:
        return merged(self.road, ego)


class TrustMergeMainEnv(_MergeBase):
    """``trustcbf/merge-main-v0``: the ego drives on the main road while ramp traffic merges.

    The ego (vid 0; more egos start 30 m apart behind it) starts in the right main lane
    ``("a", "b", 1)`` at x = 60 ± 5 m and 20 m/s, route :data:`MAIN_ROUTE`. Half of
    ``vehicles_count`` (rounded up) start on the ramp between 20 m behind and 50 m ahead of the
    ego, so that they merge into lane 1 around it; the rest start on the main road (either lane)
    between 60 m behind and 100 m ahead, at least 18 m from any car in their lane.

    Goal: the ego passed the merge area, x ≥ 370 m (highway-env merge-v0's end test). The episode
    ends when every ego reached it or crashed, and is truncated after ``duration`` seconds.
    """

    SCENARIO: ClassVar[str] = "merge-main"
    SCENARIO_DEFAULTS: ClassVar[dict[str, Any]] = {"vehicles_count": 8, "duration": 25.0}
    EGO_START_X = 60.0  # [m]
    EGO_SPACING_M = 30.0  # [m]

    def _make_vehicles(self) -> None:
        rng = self.np_random
        for i in range(self.scenario_config.controlled_vehicles):
            x = self.EGO_START_X - self.EGO_SPACING_M * i + float(rng.uniform(-5.0, 5.0))
            self._add_ego(("a", "b", 1), x, MERGE_SPEED_MPS, MAIN_ROUTE)
        ego_x = float(self.controlled_vehicles[0].position[0])
        count = self.scenario_config.vehicles_count
        ramp = (count + 1) // 2
        self._spawn_ramp_traffic(ramp, (ego_x - 20.0, ego_x + 50.0))
        self._spawn_main_traffic(count - ramp, (ego_x - 60.0, ego_x + 100.0), (0.5, 0.5))

    def _goal_reached(self, ego: Vehicle) -> bool:
        return bool(ego.position[0] >= MAIN_ROAD_GOAL_X)
