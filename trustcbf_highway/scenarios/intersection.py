"""Four-way intersection scenario on highway-env's intersection road (docs/design.md §6, §8).

Road: nodes ``o{k} → ir{k} → il{..} → o{..}`` with k = 0 south, 1 west, 2 north, 3 east; 100 m
approach lanes, speed limit 10 m/s, lane priorities 3 (horizontal straight and right turns),
2 (horizontal left turns), 1 (vertical), 0 (vertical left turns), on highway-env's
``RegulatedRoad`` (non-MDP ``ControlledVehicle`` s yield by these priorities every 7 frames).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np
from highway_env.envs.intersection_env import IntersectionEnv
from highway_env.road.road import LaneIndex, Route
from highway_env.vehicle.kinematics import Vehicle

from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.base import TrustCBFEnv
from trustcbf_highway.scenarios.config import ScenarioConfig
from trustcbf_highway.scenarios.goals import EXIT_DISTANCE_M, own_exit_reached
from trustcbf_highway.vehicles.behaviors import TrafficVehicle

__all__ = ["TrustIntersectionEnv", "INTERSECTION_IDM_PARAMS"]

#: highway-env's intersection-v0 sets these on ``IDMVehicle`` *globally*; we set them per car.
INTERSECTION_IDM_PARAMS: Mapping[str, float] = {
    "DISTANCE_WANTED": 7.0,
    "COMFORT_ACC_MAX": 6.0,
    "COMFORT_ACC_MIN": -3.0,
}
DESTINATIONS = ("o0", "o1", "o2", "o3")
SPAWN_MIN_DISTANCE_M = 15.0
SPAWN_TRIES = 20


class TrustIntersectionEnv(TrustCBFEnv, IntersectionEnv):
    """``trustcbf/intersection-v0``: the ego crosses or turns at a four-way intersection.

    Ego k (k < 4; vid k) starts on the approach of corner k (ego 0 from the south, heading north)
    at 60 ± 5 m along its 100 m approach lane at 8 m/s, and drives to ``destination`` (highway-env
    key, default ``"o1"``: a left turn for ego 0; ``None`` or the ego's own corner: a random other
    exit, drawn from the env's ``np_random``). Its route is ``[(o{k}, ir{k}, 0), (ir{k}, il.., 0),
    (il.., o{dest}, 0)]``.

    ``vehicles_count`` cars start on the approaches of the corners without an ego (all corners if
    every corner has one), 25–85 m along them at 8 ± 1 m/s (clipped to [4, 10]), at least 15 m
    from any vehicle, each with a random other exit, so that they reach the intersection while the
    ego does. With ``spawn_probability > 0`` (default 0), a new car may also enter at the far end
    of an approach at every step, as in highway-env's intersection-v0; cars that leave are removed.
    Traffic uses highway-env intersection-v0's IDM parameters (jam distance 7 m, comfortable
    acceleration 6 / −3 m/s²) per instance.

    Goal: *its own exit* — at least 25 m into the exit lane of the ego's route, on it and heading
    along it (:func:`~trustcbf_highway.scenarios.goals.own_exit_reached`). highway-env's
    ``has_arrived`` accepted any exit (and read the heading-weighted ``lane_index``, which keeps
    naming the ego's own lane while it drives on the oncoming one): here ``has_arrived`` is the
    own-exit test too, so highway-env's ``arrived_reward`` pays only for the ego's exit, and its
    ``collision_reward`` term also counts a wrong-way / off-road failure. The episode ends when
    every ego reached its exit, crashed or failed, and is truncated after ``duration``.

    Gridlock (``blocked_by = "gridlock"``, scenarios/wrecks.py): the conflict zone is the junction
    lanes ``ir* → il*``.
    """

    SCENARIO: ClassVar[str] = "intersection"
    MAX_EGOS: ClassVar[int] = 4
    SCENARIO_DEFAULTS: ClassVar[dict[str, Any]] = {"vehicles_count": 6, "duration": 20.0}
    HIGHWAY_OVERRIDES: ClassVar[Mapping[str, Any]] = {
        **TrustCBFEnv.HIGHWAY_OVERRIDES,
        "spawn_probability": 0.0,
    }
    REMOVED_KEYS: ClassVar[Mapping[str, str]] = {
        "initial_vehicle_count": "use 'vehicles_count' (the number of traffic cars at reset)",
    }
    EGO_START_M = 60.0  # [m] along the approach lane
    EGO_SPEED_MPS = 8.0

    def _validate(self, sc: ScenarioConfig, cfg: Mapping[str, Any]) -> None:
        super()._validate(sc, cfg)
        dest = cfg.get("destination")
        if dest is not None and dest not in DESTINATIONS:
            raise ConfigError(
                f"destination must be one of {', '.join(map(repr, DESTINATIONS))} or None, "
                f"got {dest!r}"
            )
        p = cfg.get("spawn_probability", 0.0)
        if not isinstance(p, (int, float)) or not 0.0 <= p <= 1.0:
            raise ConfigError(f"spawn_probability must be in [0, 1], got {p!r}")

    def _make_road(self) -> None:
        IntersectionEnv._make_road(self)
        self._rehost_road(regulated=True)

    def _route(self, origin: int, destination: str) -> Route:
        start = (f"o{origin}", f"ir{origin}", 0)
        path = self.road.network.shortest_path(f"ir{origin}", destination)
        return [start] + [(path[i], path[i + 1], 0) for i in range(len(path) - 1)]

    def _other_exit(self, origin: int) -> str:
        others = [c for c in range(4) if c != origin]
        return f"o{others[int(self.np_random.integers(len(others)))]}"

    def _make_vehicles(self) -> None:
        rng = self.np_random
        n_egos = self.scenario_config.controlled_vehicles
        for k in range(n_egos):
            dest = self.config.get("destination")
            if not dest or dest == f"o{k}":
                dest = self._other_exit(k)
            longitudinal = self.EGO_START_M + float(rng.uniform(-5.0, 5.0))
            self._add_ego(
                (f"o{k}", f"ir{k}", 0), longitudinal, self.EGO_SPEED_MPS, self._route(k, dest)
            )
        corners = [c for c in range(4) if c >= n_egos] or [0, 1, 2, 3]
        for _ in range(self.scenario_config.vehicles_count):
            for _ in range(SPAWN_TRIES):
                origin = corners[int(rng.integers(len(corners)))]
                longitudinal = float(rng.uniform(25.0, 85.0))
                speed = float(np.clip(8.0 + rng.normal(), 4.0, 10.0))
                if self._place_traffic(origin, longitudinal, speed) is not None:
                    break

    def _place_traffic(
        self, origin: int, longitudinal: float, speed: float, destination: str | None = None
    ) -> TrafficVehicle | None:
        lane_index = (f"o{origin}", f"ir{origin}", 0)
        position = self.road.network.get_lane(lane_index).position(longitudinal, 0.0)
        if not self._far_enough(position, SPAWN_MIN_DISTANCE_M):
            return None
        destination = destination or self._other_exit(origin)
        vehicle = self._add_traffic(
            lane_index,
            longitudinal,
            speed,
            route=self._route(origin, destination),
            idm_params=INTERSECTION_IDM_PARAMS,
        )
        vehicle.randomize_behavior()
        return vehicle

    def _spawn_vehicle(
        self,
        longitudinal: float = 0,
        position_deviation: float = 1.0,
        speed_deviation: float = 1.0,
        spawn_probability: float = 0.6,
        go_straight: bool = False,
    ) -> Vehicle | None:
        """highway-env's mid-episode spawning, with our labelled traffic (see class docstring)."""
        if spawn_probability <= 0.0 or self.np_random.uniform() > spawn_probability:
            return None
        origin = int(self.np_random.integers(4))
        destination = f"o{(origin + 2) % 4}" if go_straight else self._other_exit(origin)
        longitudinal = longitudinal + 5.0 + float(self.np_random.normal()) * position_deviation
        speed = 8.0 + float(self.np_random.normal()) * speed_deviation
        return self._place_traffic(
            origin, longitudinal, float(np.clip(speed, 4.0, 10.0)), destination
        )

    def _goal_reached(self, ego: Vehicle) -> bool:
        return own_exit_reached(self.road, ego)

    def has_arrived(self, vehicle: Vehicle, exit_distance: float = EXIT_DISTANCE_M) -> bool:
        """The own-exit test for egos (see the class docstring); highway-env's test for traffic."""
        if getattr(vehicle, "trustcbf_route", None):
            return own_exit_reached(self.road, vehicle, exit_distance_m=exit_distance)
        return bool(IntersectionEnv.has_arrived(self, vehicle, exit_distance))

    def _agent_rewards(self, action: Any, vehicle: Vehicle) -> dict[str, float]:
        rewards = dict(IntersectionEnv._agent_rewards(self, action, vehicle))
        failed = self._failure(vehicle) is not None if hasattr(vehicle, "vid") else False
        rewards["collision_reward"] = float(bool(vehicle.crashed) or failed)
        return rewards

    def _conflict_lane(self, lane_index: LaneIndex) -> bool:
        return str(lane_index[0]).startswith("ir")
