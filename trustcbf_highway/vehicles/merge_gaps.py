"""The tactical layer on highway-env's merge road: gap choice (merge-v0) and mergers in front of
a main-road ego (merge-main-v0) (docs/tactical.md, "Merge: gap choice").

Which of the two the ego does is data of its scenario, not its name: the profile's
``tactical_role`` (:class:`~trustcbf_highway.vehicles.ego_profile.EgoProfile`) is ``"ramp"``
(merge-v0's profile: :attr:`MergeTacticalEgoVehicle.chooses_gap`) or ``"main-road"``
(merge-main-v0's: :attr:`MergeTacticalEgoVehicle.watches_mergers`); any other role does neither
(the layer's own scene, with the merge's trust direction below).

highway-env glue around :mod:`trustcbf_highway.control.gaps` and the tactical layer
(:mod:`trustcbf_highway.control.tactical`). The main road runs along x (lanes ``a→b→c→d``,
straight), so a car's position along the target lane is its x [m].

Ramp ego (merge-v0, ``tactical_role="ramp"``)
---------------------------------------------
* **Target-lane cars**: every observed car on lane 1 of the main road (``(·, ·, 1)``).
* **Merge zone**: the merge lane ``("b", "c", 2)``, x ∈ [``MERGE_ZONE_START``, ``MERGE_ZONE_END``]
  (it ends at an obstacle at x = 310; the lane-end stopping barrier stays as a static row).
* **Merge point**: where the ramp meets the main lane, x = ``MERGE_POINT_X``; each target-lane car
  that has not passed it is a :class:`~trustcbf_highway.control.tactical.ConflictSet` entry
  (ego's and car's remaining distances to it).
* **Order**: :class:`GapOrder` replaces the layer's ordering step. It runs the layer's
  :class:`~trustcbf_highway.control.tactical.CrossingOrder` (for commitment and the times the
  liveness guard needs) and then sets the order of every target-lane car from the chosen gap
  (:class:`~trustcbf_highway.control.gaps.GapChooser`, fed with the controller's own trust ρ, so
  ``tactical-optimistic`` / ``-pessimistic`` / ``-oracle`` change the gap choice consistently).
  The controller then builds its rows from that order: a stopping row at the merge point towards
  the lead (and the cars in front of it) while they are behind the ego along x and have not
  passed the point — the ego must not reach the merge point before its lead — and nothing
  path-based towards the lag (footprint backstop).
* **Rear-end row to the lead**, once the lead is ahead of the ego along x: the layer's rear-end
  row on the gap ``x_lead − x_ego − L`` (the virtual-leader form of the merging papers'
  conflict-point barrier), or towards the car ahead in the ego's own lane if that is nearer.
* **Speed reference** follows the gap chosen at the last step
  (:func:`~trustcbf_highway.control.gaps.gap_reference`), under IDM towards the ego's own-lane
  leader — from ``GapConfig.follow_from_x_m`` on (:data:`MERGE_GAP_DEFAULTS`: 225 m, just before
  the merge zone; before it the ego keeps its own IDM speed, as the Euclidean egos do);
  **steering** aims for lane 1 only when the ego is on the merge lane and inside the chosen
  gap's worst-case admissible interval now (or has already started to move over); the
  footprint backstop guards the move.
* **Lane-end standstill**: slower than ``stall_speed`` for more than ``stall_time`` on the merge
  lane counts as one stall (added to the layer's ``stalls``).

Main-road ego (merge-main-v0, ``tactical_role="main-road"``; ramp cars merge in front of it)
--------------------------------------------------------------------------------------------
The main road has priority; the ego does not open gaps as a courtesy. Each ramp car (on the ramp
or the merge lane) is decided by :func:`~trustcbf_highway.control.gaps.mergers_first` with the
trust of the last step: a **distrusted** merger ahead of the ego, moving, with room for the ego
to let it in (the rear-end row towards it starts satisfied) **goes first** — the nearest such car
is the ego's *virtual leader*: the layer's rear-end row on the projected gap ``x_j − x_e − L``
(the OCBF merging papers' conflict-point barrier in its virtual-leader form), unless the ego's
own-lane leader is nearer; the reference opens the gap by IDM towards it, braking at most
``GapConfig.merger_yield_brake_mps2``. Trusted and neutral mergers, and standing ones (they wait
for the ego), get no row (footprint backstop). Path conflicts of the lane graph with ramp cars
are dropped: the rule owns them.

Trust direction (:class:`MergeTacticalController`)
--------------------------------------------------
Road trust scores acceleration above the indifferent nominal along a "gives way" direction. The
layer's default is braking; on a merge the chosen gap's lead and the cars ahead of it (merge-v0),
and the cars ahead in the ego's lane (both roads), give way by speeding up — a lead that brakes in
front of a merging ego closes the gap and is not trusted for it.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from typing import Any

import numpy as np

from trustcbf_highway.control.gaps import GapConfig, gap_reference, mergers_first
from trustcbf_highway.control.merge_order import GapOrder, MergeTacticalController
from trustcbf_highway.control.tactical import OTHER_FIRST, ConflictSet
from trustcbf_highway.control.tactical_controller import TacticalScene
from trustcbf_highway.errors import ConfigError
from trustcbf_highway.vehicles.ego import MERGE_END_X, RAMP_LANES
from trustcbf_highway.vehicles.tactical_ego import TacticalEgoVehicle

__all__ = [
    "GapOrder",
    "MergeTacticalController",
    "MergeTacticalEgoVehicle",
    "MERGE_POINT_X",
    "MERGE_ZONE_START",
    "MERGE_ZONE_END",
    "MERGE_TACTICAL_DEFAULTS",
    "MERGE_GAP_DEFAULTS",
]

MERGE_POINT_X = 235.0  # [m] the ramp's merge lane is fully beside lane 1 from here
MERGE_ZONE_START = 232.0  # [m] the ego may enter lane 1 from here ...
MERGE_ZONE_END = MERGE_END_X - 15.0  # [m] ... to here (the lane ends at x = 310)
TARGET_LANE = ("b", "c", 1)
MERGE_LANE = ("b", "c", 2)
MERGE_LOOKAHEAD_S = 1.0  # [s] merge-main: a merger enters lane 1 about this far ahead of it
LANE_CHANGE_STARTED_M = 1.0  # [m] lateral progress towards lane 1 after which the ego goes on

#: Defaults of the merge profile's gap choice under the user's ``controller_config["gaps"]``:
#: the ramp ego keeps its own IDM speed until x = 225 m (7 m before the merge zone) and only then
#: follows the chosen gap. Following from the ramp's start, the ego dropped back behind a
#: distrusted lag long before the zone and a ``block`` attacker mirrored it to a standstill;
#: tuned on seeds 0-8 (mixed + attack-heavy, 18 episodes: 9 from the start; 11 / 12 / 11 / 11
#: from x = 200 / 225 / 232 / 245; all-cooperative and all-indifferent 18/18 either way).
MERGE_GAP_DEFAULTS: dict[str, Any] = {"follow_from_x_m": 225.0}

#: Defaults of the merge profile under the user's ``controller_config`` (tuned on seeds 0-99):
#: the rear-end headway of the merge papers' conflict-point barrier, shorter than the
#: intersection's 1 s, and the QP's weight on ω as for the Euclidean merge egos (steering is
#: costlier than braking). The order's margins and its trusted-yield test stay those the merge
#: was tuned and measured with (the intersection's were changed after, docs/tactical.md).
MERGE_TACTICAL_DEFAULTS: dict[str, Any] = {
    "tactical": {"headway_s": 0.5, "time_margin_s": 1.0, "hysteresis_s": 0.5,
                 "yield_margin_m": 1.0, "yield_needs_braking": False},  # fmt: skip
    "input_weight": (1.0, 100.0),
}


class MergeTacticalEgoVehicle(TacticalEgoVehicle):
    """The tactical ego on merge-v0 (gap choice) and merge-main-v0 (mergers), module docstring;
    its profile's ``tactical_role`` says which (:attr:`chooses_gap`, :attr:`watches_mergers`)."""

    def __init__(self, *args, gap_config: GapConfig | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.gap_config = gap_config or _gap_config(None)
        self.controller = MergeTacticalController(self.dynamics, self.controller.config,
                                                  self.tactical_config)  # fmt: skip
        if self.chooses_gap:
            self.controller.order = GapOrder(self.tactical_config, self.gap_config)
        self.lane_end_stalls = 0
        self._slow_s = 0.0
        self._in_lane_end_stall = False
        self._lane_change_y0: float | None = None
        self._rho_by_id: dict[int, float] = {}  # trust of the last step (merge-main rule)
        self._mergers_first: set[int] = set()
        self._virtual_leader: tuple[float, float] | None = None  # (gap [m], speed [m/s])

    @property
    def chooses_gap(self) -> bool:
        """``tactical_role == "ramp"``: the ego merges from the ramp into a chosen gap
        (:class:`GapOrder`, the gap reference and steering, the lane-end stalls)."""
        return self.profile.tactical_role == "ramp"

    @property
    def watches_mergers(self) -> bool:
        """``tactical_role == "main-road"``: the ramp cars are the merger rule's
        (:func:`~trustcbf_highway.control.gaps.mergers_first`, the virtual leader)."""
        return self.profile.tactical_role == "main-road"

    # -- ramp ego: reference and steering follow the chosen gap --------------------------------
    def _gap_order(self) -> GapOrder | None:
        order = self.controller.order
        return order if isinstance(order, GapOrder) else None

    def _merging(self) -> bool:
        return self.chooses_gap and tuple(self.lane_index) in RAMP_LANES

    def _target_lane(self) -> tuple:
        if not self._merging():
            return super()._target_lane()
        if tuple(self.lane_index) != MERGE_LANE:
            return self.target_lane_index
        lane = self.road.network.get_lane(MERGE_LANE)
        _, lat = lane.local_coordinates(self.position)
        if lat < -LANE_CHANGE_STARTED_M:  # already moving over: go on
            return TARGET_LANE
        go = self._gap_order()
        choice = go.last_choice if go is not None else None
        x = float(self.position[0])
        if choice is not None and choice.open_now and x >= MERGE_ZONE_START:
            return TARGET_LANE
        if choice is None and x >= MERGE_ZONE_START:
            return TARGET_LANE
        return MERGE_LANE

    def reference_input(self) -> np.ndarray:
        u = super().reference_input()
        if self.watches_mergers:
            if self._virtual_leader is not None and self.reference_action is None:
                # open a gap behind the merger that goes first (IDM with it as leader, the
                # merging papers' virtual leader), gently: the rear-end row is the hard limit
                from trustcbf_highway.vehicles.tactical_ego import _idm

                a = max(_idm(self.speed, self.target_speed, *self._virtual_leader),
                        -self.gap_config.merger_yield_brake_mps2)  # fmt: skip
                u = np.array([min(float(u[0]), a), u[1]])
            return u
        go = self._gap_order()
        if go is None or not self._merging() or self.reference_action is not None:
            return u
        choice, cars = go.last_choice, go.last_cars
        if choice is None or cars is None:
            return u
        start = self.gap_config.follow_from_x_m
        if start is not None and float(self.position[0]) < start:
            return u  # not yet: keep the ego's own speed (the block attack mirrors a drop-back)
        a_gap, _, _ = gap_reference(float(self.position[0]), float(self.speed), cars, choice,
                                    self.gap_config)  # fmt: skip
        if not np.isfinite(a_gap):
            return u
        # own-lane IDM (the ramp's leader) stays an upper bound; the target lane's IDM is
        # replaced by the gap reference (its "front car" may be the lag the ego passes)
        front, _ = self.road.neighbour_vehicles(self, self.lane_index)
        from highway_env.vehicle.behavior import IDMVehicle

        from trustcbf_highway.vehicles.ego import _IDM_REFERENCE

        a_own = IDMVehicle.acceleration(_IDM_REFERENCE, self, front_vehicle=front)
        a = float(np.clip(min(a_gap, a_own), -self.gap_config.ego_brake_mps2,
                          self.dynamics.a_max))  # fmt: skip
        return np.array([a, u[1]])

    # -- scene ------------------------------------------------------------------------------
    def _scene(self, cars: list) -> tuple[TacticalScene, np.ndarray]:
        if self.chooses_gap:
            scene, speed = self._merge_scene(cars)
        else:
            scene, speed = super()._scene(cars)
            if self.watches_mergers:
                scene = self._add_mergers(scene, cars, speed)
        self._set_speed_up(cars)
        return scene, speed

    def _set_speed_up(self, cars: list) -> None:
        """Tell the controller which cars give way by speeding up (:class:`MergeTacticalController`):
        while merging, the chosen gap's lead and the target-lane cars in front of it (before any
        choice: the target-lane cars ahead of the ego); otherwise the cars ahead in the ego's
        own lane."""
        ctrl = self.controller
        if not isinstance(ctrl, MergeTacticalController):
            return
        go = self._gap_order()
        x_e = float(self.position[0])
        if self._merging() and go is not None:
            choice, gset = go.last_choice, go.last_cars
            if choice is not None and gset is not None and len(gset):
                ids = gset.ids[choice.order == OTHER_FIRST]
            else:
                ids = [int(getattr(v, "vid", k)) for k, v in enumerate(cars)
                       if v.lane_index is not None and tuple(v.lane_index)[2] == 1
                       and tuple(v.lane_index) not in RAMP_LANES
                       and float(v.position[0]) > x_e]  # fmt: skip
        else:
            lane = self.road.network.get_lane(self.lane_index)
            s_e, _ = lane.local_coordinates(self.position)
            ids = []
            for k, v in enumerate(cars):
                s_j, lat = lane.local_coordinates(v.position)
                if abs(lat) < 2.0 and s_j > s_e:
                    ids.append(int(getattr(v, "vid", k)))
        ctrl.speed_up_ids = frozenset(int(i) for i in ids)

    def _own_lane_leader(self, cars: list) -> tuple[int, float]:
        """The nearest car ahead in the ego's lane (centre within 2 m of the lane's centre-line)
        that is ahead bumper to bumper (a car beside the ego is the backstop's)."""
        leader, gap = -1, np.inf
        lane = self.road.network.get_lane(self.lane_index)
        s_e, _ = lane.local_coordinates(self.position)
        for k, v in enumerate(cars):
            s_j, lat = lane.local_coordinates(v.position)
            d = float(s_j - s_e)
            if abs(lat) < 2.0 and self.LENGTH < d < gap:
                leader, gap = k, d
        return leader, gap

    def _merge_scene(self, cars: list) -> tuple[TacticalScene, np.ndarray]:
        m = len(cars)
        speed = np.array([max(float(v.speed), 0.0) for v in cars]) if m else np.zeros(0)
        x_e = float(self.position[0])
        leader, gap = self._own_lane_leader(cars)
        go = self._gap_order()
        if not self._merging() or go is None:
            if go is not None:
                go.clear()
            gap_m = gap - self.LENGTH if leader >= 0 else np.inf
            return TacticalScene(ConflictSet.empty(), speed, leader=leader,
                                 leader_gap_m=float(gap_m)), speed  # fmt: skip
        idx = [k for k, v in enumerate(cars) if v.lane_index is not None
               and v.lane_index[2] == 1 and v.lane_index[:2] in (("a", "b"), ("b", "c"),
                                                                  ("c", "d"))]  # fmt: skip
        xs = np.array([float(cars[k].position[0]) for k in idx])
        vs = speed[idx] if idx else np.zeros(0)
        ids = np.array([int(getattr(cars[k], "vid", k)) for k in idx], dtype=int)
        go.prepare(x_e, idx, xs, vs, ids, (MERGE_ZONE_START, MERGE_ZONE_END))
        # the lead of the last choice: rear-end row once it is ahead along x
        choice = go.last_choice
        if choice is not None and choice.lead_id >= 0:
            lead = np.flatnonzero(ids == choice.lead_id)
            if len(lead):
                k = idx[int(lead[0])]
                d = float(cars[k].position[0]) - x_e
                # only once the lead is ahead bumper to bumper: beside the ego the barrier
                # would start violated and brake a standing ego for ever
                if self.LENGTH < d < gap:
                    leader, gap = k, d
        # merge-point conflicts for target-lane cars that have not passed it
        L = self.LENGTH
        half = 0.5 * L + 1.0
        ego_in = MERGE_POINT_X - x_e - half
        car_k, o_in = [], []
        for j, k in enumerate(idx):
            d = MERGE_POINT_X - float(xs[j])
            # cars ahead of the ego along x reach the point first anyway: the rear-end row
            # (lead) or nothing; the point's row is for cars the ego must let pass
            if d + half > 0.0 and float(xs[j]) <= x_e:
                car_k.append(k)
                o_in.append(d - half)
        if car_k and ego_in + 2 * half > 0.0:
            n = len(car_k)
            o_in_a = np.array(o_in)
            ids_c = np.array([int(getattr(cars[k], "vid", k)) for k in car_k], dtype=int)
            cs = ConflictSet.build(car=car_k, ego_in=np.full(n, ego_in),
                                   ego_out=np.full(n, ego_in + 2 * half), other_in=o_in_a,
                                   other_out=o_in_a + 2 * half, priority=np.full(n, -1),
                                   key=ids_c * 4096 + 4095)  # fmt: skip
        else:
            cs = ConflictSet.empty()
        gap_m = gap - L if leader >= 0 else np.inf
        return TacticalScene(cs, speed, leader=leader, leader_gap_m=float(gap_m)), speed

    def _add_mergers(self, scene: TacticalScene, cars: list, speed: np.ndarray) -> TacticalScene:
        """The main-road ego (merge-main-v0): the ramp cars are the merger rule's
        (:func:`mergers_first`); the nearest one that goes first is the ego's virtual leader
        (rear-end row on the projected gap ``x_j − x_e − L``), unless its own-lane leader is
        nearer."""
        self._virtual_leader = None
        ramp = [k for k, v in enumerate(cars)
                if v.lane_index is not None and tuple(v.lane_index) in RAMP_LANES]  # fmt: skip
        c = scene.conflicts
        if len(c) and ramp:  # path conflicts with ramp cars: the merger rule decides them
            keep = ~np.isin(c.car, ramp)
            scene = dataclasses.replace(scene, conflicts=ConflictSet(
                *(getattr(c, f)[keep] for f in ("car", "ego_in", "ego_out", "other_in",
                                                "other_out", "priority", "key"))))  # fmt: skip
        on_main = tuple(self.lane_index)[2] == 1 and tuple(self.lane_index)[:2] != ("c", "d")
        if not ramp or not on_main:
            self._mergers_first = set()
            return scene
        x_e = float(self.position[0])
        L = self.LENGTH
        ids = np.array([int(getattr(cars[k], "vid", k)) for k in ramp], dtype=int)
        x = np.array([float(cars[k].position[0]) for k in ramp])
        rho = np.array([self._rho_by_id.get(int(i), 0.0) for i in ids])
        before = np.array([int(i) in self._mergers_first for i in ids], dtype=bool)
        tac = self.tactical_config
        room = x - x_e - L - tac.headway_s * max(float(self.speed), 0.0) - tac.standstill_gap_m
        first = mergers_first(x - x_e, speed[ramp], room, rho, before, self.gap_config)
        self._mergers_first = {int(i) for i in ids[first]}
        if not first.any():
            return scene
        j = int(np.argmin(np.where(first, x, np.inf)))
        gap = float(x[j] - x_e - L)
        if gap < scene.leader_gap_m:
            k = ramp[j]
            self._virtual_leader = (gap, float(speed[k]))
            scene = dataclasses.replace(scene, leader=k, leader_gap_m=gap)
        return scene

    def _remember_trust(self) -> None:
        dec = self.last_decision
        if dec is not None and len(dec.ids):
            self._rho_by_id = dict(zip(np.asarray(dec.ids, int).tolist(),
                                       np.asarray(dec.rho, float).tolist()))  # fmt: skip

    # -- one step: the lane-end standstill is a stall -----------------------------------------
    def act(self, action: dict | str | None = None) -> None:
        super().act(action)
        self._remember_trust()
        tac = self.tactical_config
        on_merge_lane = self.chooses_gap and tuple(self.lane_index) == MERGE_LANE
        if on_merge_lane and self.speed < tac.stall_speed_mps and not self.crashed:
            self._slow_s += self.sim_dt
            if self._slow_s > tac.stall_time_s and not self._in_lane_end_stall:
                self.lane_end_stalls += 1
                self._in_lane_end_stall = True
        else:
            self._slow_s = 0.0
            if self.speed >= 2.0 * tac.stall_speed_mps:
                self._in_lane_end_stall = False
        info = self.last_info
        info["stalls"] = int(info.get("stalls", 0)) + self.lane_end_stalls
        if self.watches_mergers:
            info["mergers_first"] = len(self._mergers_first)
        go = self._gap_order()
        if go is not None and go.last_choice is not None and self._merging():
            ch = go.last_choice
            info["gap"] = {"lead": ch.lead_id, "lag": ch.lag_id, "feasible": ch.feasible,
                           "open": ch.open_now, "merge_time_s": ch.merge_time_s,
                           "switches": go.switches}  # fmt: skip


def make_merge_tactical_ego(
    road, position, heading, speed, lane_index, route, *, scenario: str, config, dt: float,
    mode: str,
) -> MergeTacticalEgoVehicle:
    """The tactical ego of the merge scenarios (profiles with ``tactical_role`` ``"ramp"`` or
    ``"main-road"``): ``controller_config`` may also hold ``"gaps"``
    (:class:`~trustcbf_highway.control.gaps.GapConfig`, or a mapping of its fields);
    :data:`MERGE_TACTICAL_DEFAULTS` and :data:`MERGE_GAP_DEFAULTS` sit under the user's settings.
    ``mode``: ``"trust"`` or ``"fixed"``."""
    from trustcbf_highway.vehicles.tactical_ego import tactical_settings

    ctrl_map = dict(getattr(config, "controller_config", None) or {})
    gaps = _gap_config(ctrl_map.pop("gaps", None))
    for key, value in MERGE_TACTICAL_DEFAULTS.items():
        if isinstance(value, dict):
            ctrl_map[key] = {**value, **dict(ctrl_map.get(key) or {})}
        else:
            ctrl_map.setdefault(key, value)
    overrides: dict[str, Any] = {"mode": mode}
    for key in ("alpha", "solver", "trust_model"):
        if getattr(config, key, None) is not None:
            overrides[key] = getattr(config, key)
    ctrl, ego_cfg, tac = tactical_settings(scenario, ctrl_map, overrides)
    return MergeTacticalEgoVehicle(road, position, heading, speed, lane_index, None, route,
                                   scenario=scenario, controller_config=ctrl, ego_config=ego_cfg,
                                   tactical_config=tac, dt=dt, gap_config=gaps)  # fmt: skip


def _gap_config(raw: Any) -> GapConfig:
    """``controller_config["gaps"]``: a :class:`GapConfig` as given, or a mapping of its fields
    over :data:`MERGE_GAP_DEFAULTS` (None: the defaults)."""
    if isinstance(raw, GapConfig):
        return raw
    if raw is None:
        raw = {}
    if not isinstance(raw, Mapping):
        raise ConfigError(
            f"controller_config['gaps'] must be a mapping of GapConfig fields or a GapConfig, "
            f"got {type(raw).__name__} {raw!r}"
        )
    return GapConfig.from_dict({**MERGE_GAP_DEFAULTS, **dict(raw)})
