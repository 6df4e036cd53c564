"""Logic shared by our environments: config validation, vehicle ids and labels, egos, collisions,
goals, termination and ``info["trustcbf"]`` (docs/contracts.md).

:class:`TrustCBFEnv` is a mixin placed before a highway-env env class
(``class TrustMergeEnv(TrustCBFEnv, MergeEnv)``). A scenario module provides ``SCENARIO``,
``_make_road`` (highway-env's road re-hosted on a :class:`ContactRecordingRoad`),
``_make_vehicles`` (through :meth:`TrustCBFEnv._add_ego` and :meth:`TrustCBFEnv._add_traffic`) and
``_goal_reached``.

Config
    highway-env's ``default_config()`` keys plus :class:`~trustcbf_highway.scenarios.config.ScenarioConfig`
    keys; anything else raises :class:`ConfigError` with the closest valid key. Validated in
    ``configure`` (so in ``__init__`` and on ``reset(options={"config": ...})``), before any
    simulation.
Vehicles
    Every vehicle gets ``vid`` (egos first, then traffic in creation order) and ``label``. Traffic
    labels and behaviours are drawn from the env's seeded ``np_random``: same seed and config give
    identical trajectories and info, also across processes.
Egos
    Built by :func:`trustcbf_highway.vehicles.ego.make_ego_vehicle` for every controller (``"idm"``
    included) as ``make_ego_vehicle(road, lane_index, longitudinal, speed, route=route,
    scenario=SCENARIO, config=scenario_config, rng=np_random)`` (plus ``dt=1/simulation_frequency``
    when the factory accepts it). The env sets ``vid``, ``label = "ego"`` and ``trustcbf_route``
    (the planned route as a tuple, which traffic uses to find conflict zones) on the returned
    vehicle. With ``action_mode="reference"`` the action of ``step`` (highway-env's
    ``ContinuousAction``, normalised [a, steering]) is mapped to ``{"acceleration", "steering"}`` and
    written to ``ego.reference_action`` at the start of every policy step; autonomous egos ignore it.
Control loop
    Every simulation frame runs ``road.act()`` then ``road.step(dt)`` (docs/design.md §6); the observation
    is computed once per policy step (highway-env's ``step``) — or not at all with
    ``compute_observation=False`` (:class:`SkippedObservation`). ``policy_frequency`` defaults to
    5 Hz (highway-env: 1 Hz) so that the per-step info resolves the interactions; the action
    space is highway-env's ``ContinuousAction`` (ignored by autonomous egos).
Collisions
    :class:`~trustcbf_highway.scenarios.contacts.ContactRecordingRoad` (module
    :mod:`~trustcbf_highway.scenarios.contacts`, re-exported here) reports each *new* contact between two solid objects (the frame
    highway-env sets ``crashed`` or a collision impulse). The first contact of an ego fixes its
    ``collision_with`` (other's vid; ``-1`` for static obstacles), ``collision_label`` (other's
    label, ``"obstacle"`` for static objects) and ``ego_at_fault`` (:func:`ego_at_fault`).
    ``info["trustcbf"]["collisions"]`` lists the contacts of the step (``b = -1`` for obstacles).
Info values
    ``info["trustcbf"]`` is a :class:`~trustcbf_highway.scenarios.step_info.StepInfo` of plain
    python values (numpy scalars converted); it reads like the contract's dict and compares
    NaN-aware and without timings, so the infos of identical runs compare equal (gymnasium's
    determinism check), everything else in them being deterministic.
Failures, wrecks, blocked paths
    Once per policy step every ego still driving is checked for wrong-way / off-road driving
    (:mod:`~trustcbf_highway.scenarios.failures`): more than 1 s of it sets the ego's ``failure``
    (it counts as done, never reaches its goal afterwards). After every frame crashed traffic is
    cleared ``wreck_clear_s`` after its crash (:mod:`~trustcbf_highway.scenarios.wrecks`);
    ``info["trustcbf"]["traffic_collisions"]`` counts traffic–traffic contacts and each ego's
    ``blocked_by`` tells whether a wreck or gridlock blocked its remaining route before its goal
    (scenarios give the conflict zone by ``_conflict_lane``).
Termination
    ``terminated`` once every ego has crashed or failed, or every ego has crashed, failed or
    reached its goal and ``settle_time`` seconds have passed since (the others keep driving meanwhile; a crashed ego
    brakes to a stop, highway-env's crash handling); ``truncated`` once the simulated time reaches
    ``duration``. Goals are latched: once reached, ``goal_reached`` stays True (also if the ego
    crashes afterwards, e.g. into a brake-checker during the settle time).
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np
from highway_env.envs.common.action import ContinuousAction, MultiAgentAction
from highway_env.road.road import LaneIndex, Route
from highway_env.vehicle.kinematics import Vehicle
from highway_env.vehicle.objects import RoadObject

from trustcbf_highway.config import check_keys
from trustcbf_highway.controllers import controller_env_keys
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.scenarios.config import SCENARIO_KEYS, ScenarioConfig
from trustcbf_highway.scenarios.contacts import (
    ContactRecordingRegulatedRoad,
    ContactRecordingRoad,
    _label,
    _rehost_road,
    _vid,
    ego_at_fault,
)
from trustcbf_highway.scenarios.failures import FailureMonitor, road_status
from trustcbf_highway.scenarios.lane_lookup import install_closest_lane
from trustcbf_highway.scenarios.observation import SkippedObservation, zero_observation
from trustcbf_highway.scenarios.step_info import CollisionInfo, EgoInfo, NeighbourInfo, StepInfo
from trustcbf_highway.scenarios.wrecks import PathBlockMonitor, WreckClearer
from trustcbf_highway.vehicles.behaviors import TrafficVehicle, make_traffic_vehicle

__all__ = [
    "TrustCBFEnv",
    "ContactRecordingRoad",
    "ContactRecordingRegulatedRoad",
    "ego_at_fault",
    "HIGHWAY_KEY_DOCS",
    "SkippedObservation",
    "zero_observation",
]

#: One-line docs of highway-env's own config keys (for ``describe_env``).
HIGHWAY_KEY_DOCS: Mapping[str, str] = {
    "observation": "highway-env observation config (computed once per policy step)",
    "action": "highway-env action config (used by action_mode='reference'; else only the space)",
    "simulation_frequency": "simulation steps per second [Hz]; egos act on every one",
    "policy_frequency": "env.step calls per second [Hz]",
    "other_vehicles_type": "not used: traffic comes from traffic_mix (must stay the default)",
    "screen_width": "render width [px]",
    "screen_height": "render height [px]",
    "centering_position": "render centre relative to the first ego",
    "scaling": "render scale [px/m]",
    "show_trajectories": "draw recent trajectories",
    "render_agent": "draw the egos",
    "offscreen_rendering": "render without a window (set from render_mode)",
    "manual_control": "keyboard control of the ego (highway-env)",
    "real_time_rendering": "throttle rendering to real time",
    "neighbour_vehicles_connected_lanes": "search connected lane segments for leaders",
    "collision_reward": "reward weight of a crash",
    "right_lane_reward": "reward weight of driving in the right main lane",
    "high_speed_reward": "reward weight of speed in reward_speed_range",
    "reward_speed_range": "speeds mapped to [0, 1] for high_speed_reward [m/s]",
    "merging_speed_reward": "reward weight of ramp cars' slowdown (altruistic term)",
    "lane_change_reward": "reward weight of lane changes (unused: continuous control)",
    "destination": "ego exit node (o1 west, o2 north, o3 east; None: random)",
    "spawn_probability": "probability per step of spawning a new car (0: only the initial traffic)",
    "arrived_reward": "reward of reaching the exit",
    "normalize_reward": "map the reward to [0, 1]",
    "offroad_terminal": "terminate when the first ego leaves the road",
}


def _opt_int(value: Any) -> int | None:
    return None if value is None else int(value)


def _opt_str(value: Any) -> str | None:
    return None if value is None else str(value)


def _neighbour(rec: Mapping[str, Any]) -> NeighbourInfo:
    """A neighbour record of the ego's step dict as a typed record (unknown keys: TypeError)."""
    rec = dict(rec)
    for key in ("h", "alpha", "rho", "rho_d", "rho_theta", "d", "gap_m", "ttc_s"):
        rec[key] = float(rec[key])
    if "h0" in rec:
        rec["h0"] = float(rec["h0"])
    rec["id"] = int(rec["id"])
    rec["label"] = str(rec["label"])
    for key in ("acting", "relevant", "attacking"):
        if key in rec:
            rec[key] = bool(rec[key])
    rec["behavior"] = _opt_str(rec.get("behavior"))
    rec["order"] = _opt_int(rec.get("order"))
    return NeighbourInfo(**rec)


class TrustCBFEnv:
    """Mixin for our highway-env environments (module docstring)."""

    SCENARIO: ClassVar[str] = "merge"
    MAX_EGOS: ClassVar[int] = 1
    #: Defaults of ScenarioConfig keys for this env.
    SCENARIO_DEFAULTS: ClassVar[Mapping[str, Any]] = {}
    #: highway-env keys whose default differs from the parent env's.
    HIGHWAY_OVERRIDES: ClassVar[Mapping[str, Any]] = {
        "action": {"type": "ContinuousAction", "longitudinal": True, "lateral": True},
        "policy_frequency": 5,
    }
    #: highway-env keys this env replaces, with the message shown when a user sets them.
    REMOVED_KEYS: ClassVar[Mapping[str, str]] = {}

    # set by configure / reset
    scenario_config: ScenarioConfig
    config: dict[str, Any]
    road: ContactRecordingRoad
    controlled_vehicles: list[Vehicle]

    # -- config -----------------------------------------------------------------------------------
    @classmethod
    def default_config(cls) -> dict[str, Any]:
        cfg: dict[str, Any] = super().default_config()  # type: ignore[misc]
        for key in cls.REMOVED_KEYS:
            cfg.pop(key, None)
        cfg.update(
            {
                k: (dict(v) if isinstance(v, Mapping) else v)
                for k, v in cls.HIGHWAY_OVERRIDES.items()
            }
        )
        cfg.update(ScenarioConfig().to_dict())
        cfg.update(cls.SCENARIO_DEFAULTS)
        return cfg

    def configure(self, config: Mapping[str, Any] | None) -> None:
        """Merge ``config`` into the env config and validate it (ConfigError on a bad key/value)."""
        if config is not None and not isinstance(config, Mapping):
            raise ConfigError(
                f"{type(self).__name__} config must be a mapping, got {type(config).__name__}"
            )
        config = dict(config or {})
        for key in config:
            if not isinstance(key, str):
                raise ConfigError(f"config keys must be strings, got {key!r}")
            if key in self.REMOVED_KEYS:
                raise ConfigError(
                    f"{key!r} is not a key of {type(self).__name__}: {self.REMOVED_KEYS[key]}"
                )
        check_keys(config, self.config, f"{type(self).__name__} config")
        default_type = type(self).default_config()["other_vehicles_type"]
        if config.get("other_vehicles_type", default_type) != default_type:
            raise ConfigError(
                f"other_vehicles_type is not used by {type(self).__name__}: traffic behaviours "
                "come from traffic_mix, aggressive_behaviors and indifferent_behaviors"
            )
        if "controller" in config:  # the controller vocabulary: 'trust-road', 'fixed:5', ...
            config.update(controller_env_keys(config))
        merged = {**self.config, **config}
        scenario_config = ScenarioConfig.from_dict({k: merged[k] for k in SCENARIO_KEYS})
        self._validate(scenario_config, merged)
        super().configure(config)  # type: ignore[misc]
        self.config.update(scenario_config.to_dict())
        self.scenario_config = scenario_config

    def _validate(self, sc: ScenarioConfig, cfg: Mapping[str, Any]) -> None:
        name = type(self).__name__
        if sc.controlled_vehicles > self.MAX_EGOS:
            raise ConfigError(
                f"{name} supports at most {self.MAX_EGOS} controlled vehicles, "
                f"got controlled_vehicles={sc.controlled_vehicles}"
            )
        sc.attacks_for(self.SCENARIO)
        sim, pol = cfg["simulation_frequency"], cfg["policy_frequency"]
        if not (isinstance(sim, (int, float)) and isinstance(pol, (int, float)) and pol > 0):
            raise ConfigError(f"{name}: simulation_frequency and policy_frequency must be > 0")
        if int(sim // pol) < 1:
            raise ConfigError(
                f"{name}: policy_frequency ({pol}) must not exceed simulation_frequency ({sim})"
            )
        if sc.action_mode == "reference":
            action = cfg.get("action") or {}
            kind = action.get("type")
            if kind == "MultiAgentAction":
                kind = (action.get("action_config") or {}).get("type")
                multi = True
            else:
                multi = False
            if kind != "ContinuousAction":
                raise ConfigError(
                    f"{name}: action_mode='reference' needs a ContinuousAction action "
                    f"(or MultiAgentAction of ContinuousAction), got {action.get('type')!r}"
                )
            if sc.controlled_vehicles > 1 and not multi:
                raise ConfigError(
                    f"{name}: action_mode='reference' with {sc.controlled_vehicles} egos needs "
                    "action type 'MultiAgentAction' (one ContinuousAction per ego)"
                )

    def define_spaces(self) -> None:
        """highway-env's spaces; with ``compute_observation=False`` a :class:`SkippedObservation`.

        highway-env builds new space objects at every ``reset``, which dropped the generator of
        a space seeded before it (``env.action_space.seed(s); env.reset(seed=s)`` sampled
        unseeded actions). A space equal to the previous one is kept, generator and all.
        """
        previous = {name: self.__dict__.get(name) for name in ("action_space", "observation_space")}
        super().define_spaces()  # type: ignore[misc]
        if not self.config["compute_observation"]:
            self.observation_type = SkippedObservation(self, self.observation_type)
        for name, old in previous.items():
            if old is not None and old == getattr(self, name):
                setattr(self, name, old)

    # -- episode ----------------------------------------------------------------------------------
    def _reset(self) -> None:
        self._vid_next = 0
        self._labels: dict[int, str] = {}
        self._goal: dict[int, bool] = {}
        self._ego_collision: dict[int, tuple[int, str, bool]] = {}
        self._step_collisions: list[dict[str, Any]] = []
        self._all_done_s: float | None = None  # when every ego had crashed or reached its goal
        self._failures: dict[int, FailureMonitor] = {}
        self._blocks: dict[int, PathBlockMonitor] = {}
        self._traffic_collisions = 0
        self._wrecks = WreckClearer(self.scenario_config.wreck_clear_s)
        self._attacks = self.scenario_config.attacks_for(self.SCENARIO)
        self.controlled_vehicles = []
        self._make_road()
        self.road.contact_callback = self._on_contact
        self._make_vehicles()

    def _make_road(self) -> None:  # pragma: no cover - provided by the scenario
        raise NotImplementedError

    def _make_vehicles(self) -> None:  # pragma: no cover - provided by the scenario
        raise NotImplementedError

    def _goal_reached(self, ego: Vehicle) -> bool:  # pragma: no cover - provided by the scenario
        raise NotImplementedError

    def _rehost_road(self, regulated: bool = False) -> None:
        """Move highway-env's freshly built ``self.road`` onto a contact-recording road."""
        cls = ContactRecordingRegulatedRoad if regulated else ContactRecordingRoad
        self.road = _rehost_road(self.road, cls)
        install_closest_lane(self.road.network)  # the same lanes, found faster (lane_lookup)

    @property
    def dt(self) -> float:
        """Simulation step [s]."""
        return 1.0 / float(self.config["simulation_frequency"])

    @property
    def time_s(self) -> float:
        """Simulated time [s] (frames × dt; no drift from summing policy periods)."""
        return float(self.road.sim_steps * self.dt) if self.road is not None else 0.0

    def _next_vid(self) -> int:
        vid = self._vid_next
        self._vid_next += 1
        return vid

    def _add_ego(
        self, lane_index: LaneIndex, longitudinal: float, speed: float, route: Route
    ) -> Vehicle:
        """Create an ego with the lead's factory and register it (vid, label, route)."""
        from trustcbf_highway.vehicles.ego import make_ego_vehicle

        route = [tuple(li) for li in route]  # type: ignore[misc]
        kwargs: dict[str, Any] = {
            "route": list(route),
            "scenario": self.SCENARIO,
            "config": self.scenario_config,
            "rng": self.np_random,  # type: ignore[attr-defined]
        }
        try:
            if "dt" in inspect.signature(make_ego_vehicle).parameters:
                kwargs["dt"] = self.dt
        except (TypeError, ValueError):  # pragma: no cover - builtins / C callables
            pass
        ego = make_ego_vehicle(self.road, lane_index, longitudinal, speed, **kwargs)
        ego.vid = self._next_vid()
        if getattr(ego, "label", None) != "ego":
            ego.label = "ego"
        ego.trustcbf_route = tuple(route)
        self._labels[ego.vid] = "ego"
        self._goal[ego.vid] = False
        self._failures[ego.vid] = FailureMonitor()
        self._blocks[ego.vid] = PathBlockMonitor(conflict=self._conflict_lane)
        self.road.vehicles.append(ego)
        self.controlled_vehicles.append(ego)
        return ego

    def _sample_label(self) -> str:
        labels, p = self.scenario_config.fractions()
        return labels[int(self.np_random.choice(len(labels), p=p))]  # type: ignore[attr-defined]

    def _add_traffic(
        self,
        lane_index: LaneIndex,
        longitudinal: float,
        speed: float,
        *,
        route: Route | None = None,
        idm_params: Mapping[str, float] | None = None,
        label: str | None = None,
    ) -> TrafficVehicle:
        """Create a traffic vehicle with a label drawn from ``traffic_mix`` and register it."""
        label = label or self._sample_label()
        sc = self.scenario_config
        vehicle = make_traffic_vehicle(
            label,
            self.road,
            lane_index,
            longitudinal,
            speed,
            scenario=self.SCENARIO,
            rng=self.np_random,  # type: ignore[attr-defined]
            vid=self._vid_next,
            route=route,
            aggressive_behaviors=self._attacks,
            indifferent_behaviors=sc.indifferent_behaviors,
            idm_params=idm_params,
        )
        self._next_vid()
        self._labels[vehicle.vid] = vehicle.label
        self.road.vehicles.append(vehicle)
        return vehicle

    # -- simulation -------------------------------------------------------------------------------
    def _simulate(self, action: Any = None) -> None:
        """Run one policy step: ``road.act()`` + ``road.step(dt)`` on every frame (docs/design.md §6)."""
        self._step_collisions = []
        frames = int(self.config["simulation_frequency"] // self.config["policy_frequency"])
        if (
            action is not None
            and self.scenario_config.action_mode == "reference"
            and not self.config["manual_control"]
        ):
            self._apply_reference(action)
        for frame in range(frames):
            # info["trustcbf"] reports the last frame: the egos skip their diagnostics before it
            for ego in self.controlled_vehicles:
                ego.record_info = frame == frames - 1
            self.road.act()
            self.road.step(self.dt)
            self._wrecks.update(self.road, self.time_s, self._is_ego)
            self.steps += 1  # type: ignore[attr-defined]
            if frame < frames - 1:
                self._automatic_rendering()  # type: ignore[attr-defined]
        self.enable_auto_render = False
        self._update_goals()

    def _apply_reference(self, action: Any) -> None:
        action_type = self.action_type  # type: ignore[attr-defined]
        if isinstance(action_type, MultiAgentAction):
            pairs = list(zip(action_type.agents_action_types, action))
        else:
            pairs = [(action_type, action)]
        for (kind, agent_action), ego in zip(pairs, self.controlled_vehicles):
            if not isinstance(kind, ContinuousAction):  # pragma: no cover - validated in configure
                continue
            ref = kind.get_action(np.asarray(agent_action, dtype=float).reshape(-1))
            ego.reference_action = {
                "acceleration": float(ref["acceleration"]),
                "steering": float(ref["steering"]),
            }

    def _is_ego(self, vehicle: Any) -> bool:
        return any(vehicle is e for e in self.controlled_vehicles)

    def _conflict_lane(self, lane_index: LaneIndex) -> bool:
        """Whether a lane is a conflict zone for the gridlock flag (scenarios/wrecks.py)."""
        return False

    def _update_goals(self) -> None:
        t = self.time_s
        network = self.road.network
        traffic = [v for v in self.road.vehicles if not self._is_ego(v)]
        for ego in self.controlled_vehicles:
            vid = ego.vid
            if self._goal[vid] or ego.crashed:
                continue
            if self._failures[vid].failure is None:
                status = road_status(network, ego.position, ego.heading)
                if self._failures[vid].update(status, t) is not None:
                    continue
            else:
                continue
            if self._goal_reached(ego):
                self._goal[vid] = True
                continue
            route = getattr(ego, "trustcbf_route", None)
            if route:
                self._blocks[vid].update(network, ego, route, traffic, t)
        if self._all_done_s is None and all(self._ego_done(e) for e in self.controlled_vehicles):
            self._all_done_s = self.time_s

    def _on_contact(self, a: RoadObject, b: RoadObject) -> None:
        self._step_collisions.append(
            {"a": _vid(a), "b": _vid(b), "label_a": _label(a), "label_b": _label(b)}
        )
        if (
            isinstance(a, Vehicle)
            and isinstance(b, Vehicle)
            and not self._is_ego(a)
            and not self._is_ego(b)
        ):
            self._traffic_collisions += 1
        for ego, other in ((a, b), (b, a)):
            if (
                any(ego is e for e in self.controlled_vehicles)
                and ego.vid not in self._ego_collision
            ):
                self._ego_collision[ego.vid] = (
                    _vid(other),
                    _label(other),
                    ego_at_fault(
                        ego,
                        other,
                        self.road.velocity_before(ego),
                        self.road.velocity_before(other),
                    ),
                )

    # -- termination ------------------------------------------------------------------------------
    def _failure(self, ego: Vehicle) -> str | None:
        monitor = self._failures.get(ego.vid)
        return None if monitor is None else monitor.failure

    def _ego_done(self, ego: Vehicle) -> bool:
        return bool(ego.crashed or self._goal[ego.vid] or self._failure(ego) is not None)

    def _is_terminated(self) -> bool:
        if all(ego.crashed or self._failure(ego) for ego in self.controlled_vehicles):
            done = True
        else:
            settle = float(self.scenario_config.settle_time)
            done = self._all_done_s is not None and self.time_s - self._all_done_s >= settle - 1e-9
        if self.config.get("offroad_terminal") and self.vehicle is not None:  # type: ignore[attr-defined]
            done = done or not self.vehicle.on_road  # type: ignore[attr-defined]
        return bool(done)

    def _is_truncated(self) -> bool:
        return bool(self.time_s >= float(self.config["duration"]) - 1e-9)

    # -- rendering --------------------------------------------------------------------------------
    def render(self) -> np.ndarray | None:
        """highway-env's render; ``rgb_array`` also draws under ``SDL_VIDEODRIVER=dummy``."""
        if self.render_mode == "rgb_array" and self.viewer is None:  # type: ignore[attr-defined]
            from highway_env.envs.common.graphics import EnvViewer

            self.viewer = EnvViewer(self)
            # highway-env 1.12 disables all drawing when SDL_VIDEODRIVER=dummy (black frames),
            # but offscreen pygame surfaces draw fine without a display
            self.viewer.enabled = True
        return super().render()  # type: ignore[misc, no-any-return]

    # -- info -------------------------------------------------------------------------------------
    def _info(self, obs: Any, action: Any = None) -> dict[str, Any]:
        info: dict[str, Any] = super()._info(obs, action)  # type: ignore[misc]
        if isinstance(info.get("action"), np.ndarray):  # never hand back the caller's buffer
            info["action"] = info["action"].copy()
        info["trustcbf"] = self._trustcbf_info()
        return info

    def _trustcbf_info(self) -> StepInfo:
        present = {v.vid: v for v in self.road.vehicles if getattr(v, "vid", None) is not None}
        return StepInfo(
            time_s=float(self.time_s),
            egos=tuple(self._ego_info(ego, present) for ego in self.controlled_vehicles),
            collisions=tuple(CollisionInfo(**c) for c in self._step_collisions),
            traffic_collisions=int(self._traffic_collisions),
        )

    def _ego_info(self, ego: Vehicle, present: Mapping[int, Vehicle]) -> EgoInfo:
        step = dict(ego.step_info()) if hasattr(ego, "step_info") else {}
        nan = float("nan")
        neighbours = []
        for rec in step.get("neighbours", ()) or ():
            rec = dict(rec)
            vid = rec.get("id")
            if vid is not None and int(vid) in self._labels:
                rec["label"] = self._labels[int(vid)]
                other = present.get(int(vid))
                if other is not None:
                    rec["acting"] = bool(getattr(other, "acting", False))
                    rec["attacking"] = bool(getattr(other, "attacking", False))
            neighbours.append(_neighbour(rec))
        collision = self._ego_collision.get(ego.vid)
        return EgoInfo(
            ego=int(ego.vid),
            controller=str(self.scenario_config.controller),
            x_m=float(ego.position[0]),
            y_m=float(ego.position[1]),
            heading_rad=float(ego.heading),
            speed_mps=float(ego.speed),
            u=tuple(float(x) for x in step.get("u", (nan, nan))),
            u_ref=tuple(float(x) for x in step.get("u_ref", (nan, nan))),
            qp_status=str(step.get("qp_status", "none")),
            solve_time_us=float(step.get("solve_time_us", nan)),
            fallback=bool(step.get("fallback", False)),
            slack=float(step.get("slack", 0.0)),
            nonfinite_inputs=int(step.get("nonfinite_inputs", 0)),
            goal_reached=bool(self._goal[ego.vid]),
            stalls=_opt_int(step.get("stalls")),  # tactical layer only (docs/tactical.md)
            path_fallbacks=_opt_int(step.get("path_fallbacks")),
            crashed=bool(ego.crashed),
            collision_with=_opt_int(collision[0]) if collision else None,
            collision_label=_opt_str(collision[1]) if collision else None,
            ego_at_fault=bool(collision[2]) if collision else None,
            failure=_opt_str(self._failure(ego)),
            blocked_by=_opt_str(self._blocks[ego.vid].blocked_by),
            neighbours=tuple(neighbours),
        )

    # -- helpers for scenarios --------------------------------------------------------------------
    def _far_enough(
        self, position: np.ndarray, min_distance: float, among: Sequence[Vehicle] | None = None
    ) -> bool:
        among = self.road.vehicles if among is None else among
        return all(np.linalg.norm(v.position - position) >= min_distance for v in among)
