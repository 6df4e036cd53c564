"""The ego driven by the tactical layer (controllers ``tactical*``; docs/tactical.md).

:class:`TacticalEgoVehicle` is a :class:`~trustcbf_highway.vehicles.ego.TrustCBFVehicle` whose
decision at every simulation step is made by
:class:`~trustcbf_highway.control.tactical_controller.TacticalController`:

* its **route** (known to the ego) and every other car's **lane** (highway-env's
  ``lane_index``, set from the car's measured position and heading) give the path conflicts
  (:class:`~trustcbf_highway.vehicles.paths.ConflictTable`, built once per road);
* the car ahead on the ego's route gets the rear-end row;
* trust comes from the road-aware estimator fed with the indifferent-driver nominal
  (``vehicles/nominal.py``), or is fixed (``optimistic``/``pessimistic``), or comes from the
  ground truth (``oracle``, :mod:`trustcbf_highway.vehicles.oracle` — not deployable);
* **the ego owns its yielding**: writes by highway-env's ``RegulatedRoad`` to ``target_speed``
  are ignored (its desired speed stays the scenario's), so the only yield is the layer's.

The rules against other egos of this layer (peer order, the group liveness rule, the shared
``held`` / ``standing_since``) are the mixin
:class:`~trustcbf_highway.vehicles.peer_egos.PeerEgo`.

A car without a lane, or whose lane look-up fails, gets no conflicts and is guarded by the
footprint backstop only; each such car and frame is counted (``path_fallbacks`` in the step
info). Stalls broken by the liveness guard are reported as ``stalls`` (cumulative count).

Like the base ego it never branches on a scenario's name: :meth:`TacticalEgoVehicle.act` is the
base ego's perception (:meth:`~trustcbf_highway.vehicles.ego_base.EgoBase._perceive`), input
bounds (the profile's ``route_steers``) and command, around the layer's scene, neighbours and
records.
"""

from __future__ import annotations

import dataclasses
import time
from typing import Any

import numpy as np

from trustcbf_highway.config import check_keys
from trustcbf_highway.control.barriers import pairwise_barrier
from trustcbf_highway.control.controller import ControllerConfig, Neighbours
from trustcbf_highway.control.tactical import (
    EGO_FIRST,
    ConflictSet,
    TacticalConfig,
    footprint_axes,
)
from trustcbf_highway.control.tactical_controller import (
    FootprintEllipse,
    TacticalController,
    TacticalScene,
)
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego import ROAD_TRUST_DEFAULTS, EgoConfig, TrustCBFVehicle
from trustcbf_highway.vehicles.ego_base import Perception
from trustcbf_highway.vehicles.paths import ConflictTable
from trustcbf_highway.vehicles.peer_egos import PeerEgo
from trustcbf_highway.vehicles.route_obstacles import RouteSamples, route_obstacles

__all__ = [
    "TacticalEgoVehicle",
    "tactical_settings",
    "make_tactical_ego",
    "TACTICAL_DEFAULTS",
    "TACTICAL_CONTROLLERS",
    "INTERSECTION_TACTICAL_DEFAULTS",
]

#: The ego waits this far before the node where its lane branches into the junction [m]:
#: turning cars sweep wider than their centre-lines (a car turning into the exit lane beside the
#: approach clipped an ego that waited at the junction's mouth).
STOP_LINE_M = 3.0

#: A car slower than this whose lane leader is the ego waits for it (:meth:`_waits_behind_ego`)
WAITS_BEHIND_SPEED_MPS = 2.0

#: Env-level ``controller`` values served by this ego: trust-tuned α or fixed α on the rows.
TACTICAL_CONTROLLERS = {"tactical": "trust", "tactical-fixed": "fixed"}

#: Defaults of the layer's controller settings, under the user's ``controller_config``: α_ij in
#: [2, 6] 1/s (the env's α(0), default 1, is clipped into it; 2 is the value the prototype of
#: docs/tactical.md crossed with), adapted at k_α = 1 (trusted cars' rows relax, distrusted ones'
#: tighten), and the intersection's road-trust settings (README "Trust that tells intent").
TACTICAL_DEFAULTS: dict[str, dict[str, Any]] = {
    "rates": {"alpha_min": 2.0, "alpha_max": 6.0, "k_alpha": 1.0},
    "road": dict(ROAD_TRUST_DEFAULTS["intersection"]["road"]),
}


#: Defaults of the intersection's layer under the user's ``controller_config["tactical"]``
#: (tuned on seeds 0-11, docs/results/tactical-intersection/README.md): the ego clears a conflict
#: it takes first at its full 4 m/s² (``KinematicBicycle.a_max``; the reference follows it,
#: :meth:`TacticalEgoVehicle.reference_input`), so the gap it needs is that much shorter; the
#: footprint backstop's high-order barrier uses κ = 4 1/s (2 braked the ego to a crawl past every
#: car standing at its zone's edge: tuning successes 25 -> 29 of 48) — but only against cars out
#: of the game; against a car that could still reach one of its conflicts before the ego clears
#: it (the order's gap test not passed: the ego relies on its promise) κ stays 2
#: (``backstop_kappa_reach``, :func:`~trustcbf_highway.control.tactical_rows.backstop_kappas`):
#: κ = 4 everywhere let two fake-yielders hit the ego on held-out seeds 9004 / 9008. A slow car
#: whose body reaches into the ego's swept path gets a stopping row before it whatever the order
#: (``obstacle_speed_mps``, :meth:`TacticalEgoVehicle._obstacles`): the backstop's ellipse has no
#: braking limit, and a trusted fake-yielder creeping with its nose in the ego's left-turn path
#: was hit on held-out seed 9106. Trust threshold 0: a car without evidence against it (ρ ≥ 0;
#: every car starts at 0) counts as trusted, so the order's kinematic yield test (braking now or
#: standing, able to stop) applies at once; only distrust (ρ ≤ −0.3) withholds it (tuning seeds
#: 0-11: 28 -> 29 of 48, all-cooperative median 15.0 -> 13.0 s, no ego-at-fault crash).
INTERSECTION_TACTICAL_DEFAULTS: dict[str, Any] = {
    "ego_accel_mps2": 4.0, "backstop_kappa": 4.0, "backstop_kappa_reach": 2.0,
    "obstacle_speed_mps": 1.0, "trust_threshold": 0.0,
}  # fmt: skip


def tactical_settings(
    scenario: str, mapping: dict | None, overrides: dict | None = None
) -> tuple[ControllerConfig, EgoConfig, TacticalConfig]:
    """Split ``controller_config`` into controller, ego and tactical settings.

    ``mapping`` may hold ControllerConfig keys, ``"ego"`` (:class:`EgoConfig`) and
    ``"tactical"`` (:class:`TacticalConfig`); ``overrides`` are the env's top-level keys
    (``mode``, ``alpha``, ``solver``, ``trust_model``), which win and must not contradict the
    mapping."""
    mapping = dict(mapping or {})
    overrides = dict(overrides or {})
    ego = EgoConfig.from_dict(mapping.pop("ego", {}) or {})
    tac = TacticalConfig.from_dict(mapping.pop("tactical", {}) or {})
    check_keys(
        mapping, {f[0] for f in ControllerConfig.describe()} | {"ego", "tactical"},
        "controller_config",
    )  # fmt: skip
    for key in ("alpha", "solver", "trust_model", "mode"):
        if key in mapping and key in overrides and mapping[key] != overrides[key]:
            raise ConfigError(
                f"controller_config[{key!r}] = {mapping[key]!r} would be overridden by the env's "
                f"top-level value {overrides[key]!r}; set the top-level key instead"
            )
    for key, value in TACTICAL_DEFAULTS.items():
        mapping[key] = {**value, **dict(mapping.get(key) or {})}
    mode = overrides.get("mode", mapping.get("mode", "trust"))
    if mode == "trust" and "alpha" in overrides:  # start inside [α_min, α_max]
        rates = mapping["rates"]
        overrides["alpha"] = float(
            np.clip(overrides["alpha"], rates["alpha_min"], rates["alpha_max"])
        )
    ctrl = ControllerConfig.from_dict({"input_weight": (1.0, 1.0), **mapping, **overrides})
    return ctrl, ego, tac


class TacticalEgoVehicle(PeerEgo, TrustCBFVehicle):
    """highway-env ego whose CBF-QP is fronted by the tactical layer (module docstring)."""

    def __init__(
        self,
        road,
        position,
        heading: float = 0.0,
        speed: float = 0.0,
        target_lane_index=None,
        target_speed: float | None = None,
        route=None,
        *,
        scenario: str = "intersection",
        controller_config: ControllerConfig | None = None,
        ego_config: EgoConfig | None = None,
        tactical_config: TacticalConfig | None = None,
        dt: float = 1.0 / 15.0,
    ):
        self._own_target_speed: float | None = None
        ctrl = controller_config or ControllerConfig()
        # the parent builds a Euclidean controller we replace: give it an estimator it knows
        super().__init__(road, position, heading, speed, target_lane_index, target_speed, route,
                         scenario=scenario, controller_config=ctrl.replace(trust_model="road"),
                         ego_config=ego_config, dt=dt)  # fmt: skip
        self._target_locked = True  # from here on RegulatedRoad cannot change it
        model = getattr(self, "nominal_model", None)
        if model is not None and hasattr(model, "yield_to_ego_is_evidence"):
            # a car the priority rule holds for this ego gives way to it: cooperative evidence
            model.yield_to_ego_is_evidence = True
        self.tactical_config = tactical_config or TacticalConfig()
        self.controller = TacticalController(self.dynamics, ctrl, self.tactical_config)
        self.full_route = tuple(tuple(li) for li in (route or ()))
        self._route_offsets = None
        self._route_samples: RouteSamples | None = None
        self.table = ConflictTable.for_network(road.network)
        self.network_graph = road.network.graph
        self.path_fallbacks = 0
        self._init_peer_state()
        self._path_leader: tuple[float, float] = (np.inf, 0.0)

    # -- the ego owns its yielding ------------------------------------------------------------
    @property
    def target_speed(self) -> float:  # type: ignore[override]
        return float(self._own_target_speed if self._own_target_speed is not None else 0.0)

    @target_speed.setter
    def target_speed(self, value: float) -> None:
        # RegulatedRoad sets 0 to make "ControlledVehicle"s yield and the lane's limit to release
        # them; the tactical ego decides its yields itself (docs/tactical.md §4)
        if not getattr(self, "_target_locked", False):
            self._own_target_speed = float(value)

    # -- route geometry ---------------------------------------------------------------------
    def _ego_path(self) -> tuple[tuple, float, float] | None:
        """(remaining route, s on its first lane, that lane's offset in the route) or None."""
        route = self.full_route
        if not route:
            return None
        if self._route_offsets is None:
            self._route_offsets = self.table.offsets(route)
        lane = tuple(self.target_lane_index) if self.target_lane_index else None
        if lane not in route:
            lane = tuple(self.lane_index) if self.lane_index else None
            if lane not in route:
                return None
        k = route.index(lane)
        s, _ = self.table.lane(lane).local_coordinates(self.position)
        return route[k:], float(s), float(self._route_offsets[k])

    def _scene(self, cars: list) -> tuple[TacticalScene, np.ndarray]:
        m = len(cars)
        speed = np.array([max(float(v.speed), 0.0) for v in cars]) if m else np.zeros(0)
        degenerate = np.zeros(m, dtype=bool)
        ego = self._ego_path()
        if ego is None:
            self.path_fallbacks += m
            return TacticalScene(ConflictSet.empty(), speed, degenerate=np.ones(m, bool)), speed
        path, ego_s, offset = ego
        ego_route_s = offset + ego_s
        on_path = {li: k for k, li in enumerate(path)}
        path_off = self._route_offsets[len(self.full_route) - len(path):] - offset
        parts, leader, gap = [], -1, np.inf
        lane_pos: dict[tuple, list] = {}
        limit = np.full(m, np.inf)
        for k, v in enumerate(cars):
            try:
                li = tuple(v.lane_index)
                lane = self.table.lane(li)
                if getattr(lane, "speed_limit", None) is not None:
                    limit[k] = float(lane.speed_limit)
                s_lane, _ = lane.local_coordinates(v.position)
                lane_pos.setdefault(li, []).append((float(s_lane), k))
                if li in on_path:  # same path: ahead → leader candidate; behind → ignored
                    d = path_off[on_path[li]] + float(s_lane) - ego_s
                    if d > 0 and d < gap:
                        leader, gap = k, d
                    continue
                peer = self._peer_conflicts(v, path, ego_s, ego_route_s - ego_s)
                if peer is not None:
                    c, decision = peer
                else:
                    lanes = self.table.possible_lanes(li, v.position, float(v.heading))
                    c = self.table.car_conflicts(path, ego_s, ego_route_s - ego_s, lanes)
                    decision = 0
            except Exception:  # noqa: BLE001 - a bad lane never stops the control loop
                degenerate[k] = True
                continue
            if decision == 0 and self._waits_behind_ego(v):
                decision = EGO_FIRST
            if len(c):
                key = int(getattr(v, "vid", k)) * 4096 + np.clip(c.route_s, 0, 4095).astype(int)
                parts.append((np.full(len(c), k), c, key, np.full(len(c), decision)))
        self.path_fallbacks += int(degenerate.sum())
        if parts:
            cs = ConflictSet(
                car=np.concatenate([p[0] for p in parts]),
                ego_in=np.concatenate([p[1].ego_in for p in parts]),
                ego_out=np.concatenate([p[1].ego_out for p in parts]),
                other_in=np.concatenate([p[1].other_in for p in parts]),
                other_out=np.concatenate([p[1].other_out for p in parts]),
                priority=np.concatenate([p[1].priority for p in parts]),
                key=np.concatenate([p[2] for p in parts]),
            )
            forced = np.concatenate([p[3] for p in parts])
        else:
            cs = ConflictSet.empty()
            forced = np.zeros(0, int)
        gap_m = gap - self.LENGTH if leader >= 0 else np.inf
        # stop line: STOP_LINE_M before the node where the ego's lane branches (a junction)
        stop_line = np.inf
        if len(path) > 1 and len(self.network_graph.get(path[0][1], {})) > 1:
            stop_line = float(path_off[1]) - ego_s - STOP_LINE_M
            if stop_line < 0:
                stop_line = np.inf
        q_leader, q_gap = self._queues(lane_pos, m)
        obstacle = None
        if self.tactical_config.obstacle_speed_mps is not None and m:
            lead = np.zeros(m, dtype=bool)
            if leader >= 0:
                lead[leader] = True
            try:
                obstacle = self._obstacles(cars, speed, ego_route_s, lead)
            except Exception:  # noqa: BLE001 - a bad reading never stops the control loop
                self.path_fallbacks += 1
        return TacticalScene(cs, speed, leader=leader, leader_gap_m=float(gap_m),
                             degenerate=degenerate, queue_leader=q_leader,
                             queue_gap=q_gap, stop_line_m=stop_line, speed_limit=limit,
                             forced=forced if forced.any() else None,
                             obstacle_m=obstacle), speed  # fmt: skip

    def _samples(self) -> RouteSamples:
        """The ego's whole route sampled (built once; the route does not change)."""
        if self._route_samples is None:
            lanes = [self.table.lane(li) for li in self.full_route]
            self._route_samples = RouteSamples.of(lanes, self._route_offsets)
        return self._route_samples

    def _obstacles(self, cars: list, speed: np.ndarray, ego_route_s: float,
                   leader: np.ndarray) -> np.ndarray:  # fmt: skip
        """Per car, the distance the ego may still drive before its body meets the car's
        (:func:`~trustcbf_highway.vehicles.route_obstacles.route_obstacles`; the path leader
        has the rear-end row instead)."""
        return route_obstacles(self._samples(), self.position, ego_route_s,
                               (self.LENGTH / 2.0, self.WIDTH / 2.0), cars, speed, leader,
                               self.tactical_config)  # fmt: skip

    def _waits_behind_ego(self, v) -> bool:
        """A slow car whose leader on its own lane is this ego (highway-env's lane logic on the
        observed positions) waits for the ego: it cannot reach a conflict before the ego has
        left its lane, so the ego goes first through its conflicts (otherwise both wait — on
        tuning seed 11, all-indifferent, the ego stood between two conflicts with a car that
        crept up behind it for the last 5 s)."""
        if float(v.speed) >= WAITS_BEHIND_SPEED_MPS or getattr(v, "crashed", False):
            return False
        try:
            front, _ = self.road.neighbour_vehicles(v, v.lane_index)
        except Exception:  # noqa: BLE001 - a car on no lane: not behind the ego
            return False
        return front is self

    def _queues(self, lane_pos: dict, m: int) -> tuple[np.ndarray, np.ndarray]:
        """The car directly ahead of each car on its lane or on a lane it leads onto, and the
        bumper-to-bumper distance to it [m] (cars cannot overtake at the intersection)."""
        q_leader, q_gap = np.full(m, -1), np.full(m, np.inf)
        for li, queue in lane_pos.items():
            queue.sort()
            length = float(self.table.lane(li).length)
            nxt = [(s, k) for n in self.table.next_lanes(li) for s, k in lane_pos.get(n, ())]
            first_next = min(nxt) if nxt else None
            for pos, (s0, k0) in enumerate(queue):
                if pos + 1 < len(queue):
                    s1, k1 = queue[pos + 1]
                    q_leader[k0], q_gap[k0] = k1, s1 - s0 - self.LENGTH
                elif first_next is not None:
                    q_leader[k0] = first_next[1]
                    q_gap[k0] = length - s0 + first_next[0] - self.LENGTH
        return q_leader, q_gap

    # -- reference ----------------------------------------------------------------------------
    def reference_input(self) -> np.ndarray:
        """u_ref = (a, ω): where the profile's route follower steers (``route_steers``: crossing
        traffic), route-following steering and IDM towards the desired speed with the car ahead
        **on the ego's route** as leader (set by :meth:`_path_scene` from the path look-up);
        elsewhere the base ego's reference.

        highway-env's own leader search (``neighbour_vehicles``) also returns crossing cars that
        stand on the ego's next lane; at a junction those are the layer's business (orders and
        rows), not the car-following reference's."""
        if self.reference_action is not None or not self.profile.route_steers:
            return super().reference_input()
        self.follow_road()
        delta = self.steering_control(self.target_lane_index)
        if self._clearing():  # going first: accelerate as the order's t_clear assumes
            a = _idm(self.speed, self.target_speed, *self._path_leader,
                     a_max=self.tactical_config.ego_accel_mps2, delta=CLEARING_IDM_DELTA)  # fmt: skip
        else:
            a = _idm(self.speed, self.target_speed, *self._path_leader)
        a = float(np.clip(a, self.dynamics.a_min, self.dynamics.a_max))
        from trustcbf_highway.control.dynamics import omega_from_steering

        return np.array([a, float(omega_from_steering(delta, self.speed, self.LENGTH))])

    def _clearing(self) -> bool:
        """The last decision took every conflict first (some, none second) and had no stopping
        row (e.g. for a body on its path): the ego is clearing."""
        dec = self.last_decision
        order = getattr(dec, "car_order", None)
        if order is None or not len(order):
            return False
        order = np.asarray(order)
        h_stop = getattr(dec, "h_stop", None)
        if (order < 0).any() or (h_stop is not None and np.isfinite(h_stop).any()):
            return False
        return bool((order > 0).any())

    # -- one simulation step ------------------------------------------------------------------
    def act(self, action: dict | str | None = None) -> None:
        """One step of the layer: perceive (the base ego's :meth:`_perceive`) → scene (paths,
        leader) → reference → neighbours → decide → apply → records (module docstring)."""
        if self.crashed:
            self._idle()
            return
        t0 = time.perf_counter()
        seen = self._perceive()
        x = self.state_vector()
        scene = self._path_scene(seen)
        u_ref = self.reference_input()  # follows the scene's path leader
        nb = self._tactical_neighbours(seen, x)
        scene = self._with_ground_truth(scene, seen)
        lb, ub = self._input_bounds(u_ref)
        static = self._static_barriers(x)
        dec = self.controller.decide(x, u_ref, nb, scene, self.sim_dt, static=static, lb=lb, ub=ub)
        self._command(dec)
        self._update_peer_state(dec, scene)
        self._record(dec, seen, t0)  # always: the merge ego adds its counts to this frame's info
        self.time += self.sim_dt

    def _path_scene(self, seen: Perception) -> TacticalScene:
        """The layer's scene of the relevant cars (:meth:`_scene`); the car ahead on the ego's
        route becomes the leader of :meth:`reference_input`."""
        scene, _ = self._scene(seen.relevant)
        lead = scene.leader
        self._path_leader = (
            (scene.leader_gap_m, float(seen.relevant[lead].speed)) if lead >= 0 else (np.inf, 0.0)
        )
        return scene

    def _tactical_neighbours(self, seen: Perception, x: np.ndarray) -> Neighbours:
        """The controller's view of the relevant cars: their motion estimate and headings and,
        for road trust, the nominal's evidence (:meth:`_nominal_along`) with the relevance
        h0 = (d / semi_long)² − 1 of each car at distance d. A nominal that fails (e.g. a car
        on no lane) gives no evidence this frame and is counted in ``path_fallbacks``."""
        est = seen.est
        accel, nominal, radius, extras = est.accel, None, est.radius, {}
        if seen.relevant:
            extras["heading"] = np.array([v.heading for v in seen.relevant])
        if self.controller.trust_model == "road":
            nom = None
            try:
                nom = self.nominal_model.update(self, seen.cars, seen.motion)
            except Exception:  # noqa: BLE001 - e.g. a car on no lane: no evidence this frame
                self.path_fallbacks += 1
            if seen.relevant and nom is not None:
                accel, nominal, radius = self._nominal_along(seen, nom)
                dist = np.linalg.norm(seen.P[seen.keep] - x[None, :2], axis=1)
                extras["h0"] = (dist / self.semi_long) ** 2 - 1.0  # relevance (road trust)
                extras["lateral_mps2"] = nom.lateral[seen.keep]
        return Neighbours(
            ids=seen.ids, y=est.y, y_hat=est.y_hat, radius=radius, uncertain=est.uncertain,
            accel=accel, accel_nominal=nominal, extras=extras,
        )  # fmt: skip

    def _with_ground_truth(self, scene: TacticalScene, seen: Perception) -> TacticalScene:
        """The scene with the ground-truth trust of the relevant cars for ``trust_model="oracle"``
        (:mod:`~trustcbf_highway.vehicles.oracle`, not deployable); else the scene unchanged."""
        if self.controller.trust_model != "oracle":
            return scene
        from trustcbf_highway.vehicles.oracle import oracle_trust

        return dataclasses.replace(scene, rho=oracle_trust(seen.relevant))

    def _record(self, dec, seen: Perception, t0: float) -> None:
        """``last_info`` for every observed car: the decision's records (with the car's
        ``order``) for the relevant cars, the footprint backstop's h for all, the stalls and
        path fallbacks so far."""
        merged = self._kept_records(dec, seen)
        for j, k in enumerate(seen.keep):
            merged[k]["order"] = int(dec.car_order[j])
        h_all = self._backstop_h(seen.cars)
        info = self._info_dict(dec, seen.cars, h_all, merged, time.perf_counter() - t0)
        info["stalls"] = int(dec.stalls)
        info["path_fallbacks"] = int(self.path_fallbacks)
        self.last_info = info

    def _backstop_h(self, cars: list) -> np.ndarray:
        """The footprint backstop's h for every observed car (diagnostics, ``min_h``)."""
        if not cars:
            return np.zeros(0)
        tac = self.tactical_config
        y = np.array([[*v.position, *v.velocity] for v in cars])
        heading = np.array([v.heading for v in cars])
        shape = FootprintEllipse(*footprint_axes(heading, float(self.heading), tac), heading)
        return pairwise_barrier(shape, self.dynamics, self.state_vector(), y, order=2,
                                kappa=tac.backstop_kappa).h  # fmt: skip

    def _info_dict(self, dec, others, h, extra, elapsed) -> dict:
        info = super()._info_dict(dec, others, h, extra, elapsed)
        info.setdefault("stalls", int(getattr(dec, "stalls", 0)) if dec is not None else
                        int(self.controller.guard.stalls))  # fmt: skip
        info.setdefault("path_fallbacks", int(self.path_fallbacks))
        return info


def make_tactical_ego(
    road, position, heading, speed, lane_index, route, *, scenario: str, config, dt: float
) -> TacticalEgoVehicle:
    """The :class:`TacticalEgoVehicle` for an env whose ``controller`` is ``"tactical"`` (α_ij
    trust-tuned) or ``"tactical-fixed"`` (fixed α); reads ``alpha``, ``solver``,
    ``trust_model`` and ``controller_config`` from the scenario config.

    The scenario's profile picks the ego by its ``tactical_role``, never by its name:
    ``"ramp"`` and ``"main-road"`` the merge ego
    (:func:`~trustcbf_highway.vehicles.merge_gaps.make_merge_tactical_ego`), ``"junction"`` this
    ego with :data:`INTERSECTION_TACTICAL_DEFAULTS` under the user's
    ``controller_config["tactical"]``, ``"lanes"`` this ego with the layer's own defaults."""
    from trustcbf_highway.vehicles.profiles import ego_profile

    controller = getattr(config, "controller", "tactical")
    if controller not in TACTICAL_CONTROLLERS:
        raise ConfigError(
            f"make_tactical_ego: controller must be one of {', '.join(TACTICAL_CONTROLLERS)}, "
            f"got {controller!r}"
        )
    role = ego_profile(scenario).tactical_role
    if role in ("ramp", "main-road"):  # gap choice and mergers (vehicles/merge_gaps.py)
        from trustcbf_highway.vehicles.merge_gaps import make_merge_tactical_ego

        return make_merge_tactical_ego(road, position, heading, speed, lane_index, route,
                                       scenario=scenario, config=config, dt=dt,
                                       mode=TACTICAL_CONTROLLERS[controller])  # fmt: skip
    overrides: dict[str, Any] = {"mode": TACTICAL_CONTROLLERS[controller]}
    for key in ("alpha", "solver", "trust_model"):
        if getattr(config, key, None) is not None:
            overrides[key] = getattr(config, key)
    ctrl_map = dict(getattr(config, "controller_config", None) or {})
    if role == "junction":
        layer = dict(ctrl_map.get("tactical") or {})
        merged = {**INTERSECTION_TACTICAL_DEFAULTS, **layer}
        if "backstop_kappa_reach" not in layer and merged.get("backstop_kappa") is not None:
            # a user's κ below the default reach κ: the reach κ follows it (never above κ)
            merged["backstop_kappa_reach"] = min(merged["backstop_kappa_reach"],
                                                 float(merged["backstop_kappa"]))  # fmt: skip
        ctrl_map["tactical"] = merged
    ctrl, ego_cfg, tac = tactical_settings(scenario, ctrl_map, overrides)
    return TacticalEgoVehicle(road, position, heading, speed, lane_index, None, route,
                              scenario=scenario, controller_config=ctrl, ego_config=ego_cfg,
                              tactical_config=tac, dt=dt)  # fmt: skip


#: IDM's acceleration exponent while clearing: nearly the full ``ego_accel_mps2`` up to the
#: desired speed (δ = 4 gives 2.5 of 4 m/s² at 7 of 9 m/s), as the order's t_clear assumes
CLEARING_IDM_DELTA = 16.0


def _idm(
    v: float, v0: float, gap: float, v_lead: float, a_max: float = 3.0, delta: float = 4.0
) -> float:
    """IDM acceleration [m/s²] (Treiber et al. 2000) with highway-env's ego reference
    parameters (a 3 m/s², b 5 m/s², s0 10 m, T 1.5 s, δ 4), leader at bumper gap ``gap``."""
    b, s0, tau = 5.0, 10.0, 1.5
    v0 = max(float(v0), 1e-3)
    acc = a_max * (1.0 - (max(v, 0.0) / v0) ** delta)
    if np.isfinite(gap):
        s_star = s0 + max(v, 0.0) * tau + v * (v - v_lead) / (2.0 * np.sqrt(a_max * b))
        acc -= a_max * (max(s_star, 0.0) / max(gap, 1e-2)) ** 2
    return float(acc)
