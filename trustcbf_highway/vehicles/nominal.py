"""What an indifferent driver would do: the counterfactual nominal of road-aware trust (docs/design.md §9).

:class:`IndifferentDriverModel` predicts, for every car the ego observes, the longitudinal
acceleration an *indifferent* driver would command in its place — one that ignores the ego but
obeys the road — and compares it with the acceleration the car actually commanded. It uses only
what a sensor or the road map gives: positions, speeds, headings, lanes, the observed leader, the
road's priority rule and the car's planned route at intersections (its turn signal). Never labels,
behaviours or internal controller state.

* **Car following**: IDM with the road's norms (:class:`IDMParams`: highway-env's constants on the
  merge road, intersection-v0's at the intersection; δ = 4) and the car's observed leader
  (highway-env's own lane logic).
* **Desired speed** v0: prior = the lane's speed limit; refined over the first second the car is
  in view by inverting IDM on informative samples (:func:`idm_desired_speed`), then frozen; a car
  gives no evidence during that second;
  always clipped to the speed limit (IDM does the same). A car the priority rule releases from
  yielding gets the speed limit as its desired speed (what ``RegulatedRoad`` does).
* **Priority rule** (intersections): highway-env's ``RegulatedRoad`` rule replicated on observed
  states at its own cadence — a car that must yield to any other car (the ego included) brakes to a
  stop (IDM with v0 = 0, i.e. −6 m/s²). The replica predicts each car along the route the road
  will use this frame (a car past its lane's end drops the route's first step in its own ``act``,
  after the ego's). A held car may brake anywhere between that yield and its free nominal: the
  nominal is the measured acceleration clipped to that band, so braking or standing while the
  rule holds a car is never hostile evidence (highway-env releases and re-holds a yielder at every
  regulation step, and the replica's timing is only approximate).
* **Timing**: a car's measured acceleration over the last frame is what it commanded one frame
  ago, so it is compared with the nominal predicted one frame ago (same information).
* **Wrecks**: a crashed car gives no evidence.
* **Lane changes** (merges): a car that moves laterally into the ego's lane (the lane it aims
  for: main lane 1 while the ego is still on the on-ramp) ahead of it while the
  ego would have to brake harder than MOBIL's safety limit (2 m/s²) behind it breaks the rule an
  indifferent MOBIL driver follows; that excess braking is reported as (negative) lateral evidence.
  A car within :data:`LANE_KEEP_M` of its own lane's centre-line gives none: its heading may lag
  a curved lane's (the on-ramp) without any lane change.
* **Parallel lanes** (merge road, on with ``lane_changes``): a car in a lane that does not meet the
  ego's path — neither the ego's lane nor the lane it aims for, nor the on-ramp when one of those
  is main lane 1, which the ramp merges into — cannot yield anything to the ego by its speed. It is
  flagged ``parallel``, and its departure from the nominal *towards the ego's speed* is reported as
  (negative) pacing evidence, −max(c·(a − a_n), 0) with c = clip((v_ego − v)/1 m/s, −1, 1)
  (:data:`PACING_SPEED_BAND_MPS`): a car speeding up to a faster ego or braking to a slower one
  is pacing it, the set-up of a cut-in or a block (docs/design.md §3).
"""

from __future__ import annotations

import inspect
import math
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
from highway_env import utils
from highway_env.road.regulation import RegulatedRoad

from trustcbf_highway.vehicles.behaviors import MERGE_TARGET_LANE, merge_lane_role, no_reverse
from trustcbf_highway.vehicles.frame_geometry import _aimed_lane, _FrameGeometry

__all__ = [
    "IDMParams",
    "HIGHWAY_IDM",
    "INTERSECTION_IDM",
    "idm_acceleration",
    "idm_desired_speed",
    "IndifferentDriverModel",
    "NominalEstimate",
    "conflict_possible",
]

ACC_MAX = 6.0  # [m/s²] highway-env's acceleration clip
MOBIL_SAFE_BRAKING = 2.0  # [m/s²] LANE_CHANGE_MAX_BRAKING_IMPOSED
#: [m] a car closer than this to its own lane's centre-line is keeping its lane: its heading may
#: lag the lane's (the on-ramp's curve, just after it) without any lane change
LANE_KEEP_M = 0.3
DESIRED_SPEED_WINDOW_S = 1.0  # [s]
PACING_SPEED_BAND_MPS = 1.0  # [m/s] speed difference over which "towards the ego's speed" saturates


@dataclass(frozen=True)
class IDMParams:
    """The road's driving norms: IDM constants of its traffic population (not of any one car).

    Defaults: highway-env's IDMVehicle. :data:`INTERSECTION_IDM` are those highway-env's
    intersection-v0 uses for its traffic (a = 6 m/s², b = 3 m/s², s0 = 7 m)."""

    a: float = 3.0  # [m/s²] comfortable acceleration (COMFORT_ACC_MAX)
    b: float = 5.0  # [m/s²] comfortable deceleration (-COMFORT_ACC_MIN)
    s0: float = 10.0  # [m] jam distance, centre to centre (DISTANCE_WANTED)
    T: float = 1.5  # [s] time gap (TIME_WANTED)

    def desired_gap(self, speed: float, closing_speed: float) -> float:
        """IDM s* [m]; ``closing_speed`` = (v − v_leader)·direction [m/s] (highway-env's form)."""
        return self.s0 + speed * self.T + speed * closing_speed / (2.0 * math.sqrt(self.a * self.b))


HIGHWAY_IDM = IDMParams()
INTERSECTION_IDM = IDMParams(a=6.0, b=3.0, s0=7.0, T=1.5)


def idm_acceleration(
    speed: float, v0: float, gap: float, closing_speed: float, p: IDMParams = HIGHWAY_IDM
) -> float:
    """IDM acceleration [m/s²] (``gap`` centre to centre [m], inf: free road; ``closing_speed`` =
    (v − v_leader)·direction [m/s]), clipped to ±6."""
    acc = p.a * (1.0 - (max(speed, 0.0) / max(v0, 1e-2)) ** 4)
    if math.isfinite(gap):
        acc -= p.a * (p.desired_gap(speed, closing_speed) / max(gap, 1e-3)) ** 2
    # min/max on floats: np.clip's value (NaN stays NaN) without its per-call overhead
    return float(min(max(acc, -ACC_MAX), ACC_MAX))


def idm_desired_speed(
    speed: float, accel: float, gap: float, closing_speed: float, p: IDMParams = HIGHWAY_IDM
) -> float | None:
    """Desired speed v0 [m/s] that makes IDM produce ``accel``, or None if not identifiable.

    a = A (1 − (v/v0)⁴ − (s*/s)²) ⇒ v0 = v / (1 − a/A − (s*/s)²)^¼. The sample is informative only
    when the car moves and the bracket is clearly inside (0, 1): near 0 the car accelerates at
    full IDM rate (v0 ≫ v, any large value fits), below 0 it brakes for its leader. An
    acceleration at or beyond the clip ±:data:`ACC_MAX` is no sample of the unclipped law."""
    if not abs(accel) < ACC_MAX:
        return None
    rest = 1.0 - accel / p.a
    if math.isfinite(gap):
        rest -= (p.desired_gap(speed, closing_speed) / max(gap, 1e-3)) ** 2
    if speed < 1.0 or not 0.1 < rest < 1.5:
        return None
    return float(speed / rest**0.25)


_CONFLICT_DEFAULTS = inspect.signature(RegulatedRoad.is_conflict_possible).parameters
_CONFLICT_HORIZON_S = _CONFLICT_DEFAULTS["horizon"].default  # highway-env's 3 s ...
_CONFLICT_STEP_S = _CONFLICT_DEFAULTS["step"].default  # ... in 0.25 s steps
#: the prediction times of the priority check (once, not per regulation frame)
_CONFLICT_TIMES = np.arange(_CONFLICT_STEP_S, _CONFLICT_HORIZON_S, _CONFLICT_STEP_S)
_CONFLICT_TIMES.flags.writeable = False


def conflict_possible(v1, v2, path_1, path_2) -> bool:
    """``RegulatedRoad.is_conflict_possible(v1, v2)`` (highway-env 1.12, default horizon and
    step) on the cars' predicted trajectories ``path_k = v_k.predict_trajectory_constant_speed(
    times)``, given: at each time in order, the spherical pre-check and the rectangle test.

    The pre-check ``np.linalg.norm(p_2 - p_1) > L`` is evaluated for all times at once; where a
    distance is within 1e-9 (relative) of L, where the two roundings could disagree, it is
    evaluated as highway-env does."""
    positions_1, headings_1 = path_1
    positions_2, headings_2 = path_2
    P1 = np.asarray(positions_1, dtype=float)
    P2 = np.asarray(positions_2, dtype=float)
    n = min(len(P1), len(P2))
    if not n:
        return False
    P1, P2 = P1[:n], P2[:n]
    d = P2 - P1
    dist = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1])
    length = v1.LENGTH
    near = np.abs(dist - length) <= 1e-9 * length
    for k in np.flatnonzero(~(dist > length) | near).tolist():
        if near[k] and np.linalg.norm(P2[k] - P1[k]) > length:  # the exact pre-check
            continue
        if utils.rotated_rectangles_intersect(
            (P1[k], 1.5 * v1.LENGTH, 0.9 * v1.WIDTH, headings_1[k]),
            (P2[k], 1.5 * v2.LENGTH, 0.9 * v2.WIDTH, headings_2[k]),
        ):
            return True
    return False


@dataclass(frozen=True)
class NominalEstimate:
    """Per observed car (arrays of shape (m,)): measured and nominal longitudinal acceleration
    [m/s²] for the last frame, the lateral (lane-change rule) evidence [m/s², ≤ 0], whether the car
    is in a parallel lane (one that does not meet the ego's path) and, for those, the pacing
    evidence [m/s², ≤ 0] (module docstring)."""

    accel: np.ndarray
    nominal: np.ndarray
    lateral: np.ndarray
    parallel: np.ndarray | None = None
    pacing: np.ndarray | None = None


@dataclass
class IndifferentDriverModel:
    """Counterfactual nominal of every observed car (see module docstring); one per ego."""

    dt: float
    idm: IDMParams = HIGHWAY_IDM
    lane_changes: bool = True  # score cut-ins by MOBIL's safety rule (multi-lane roads)
    _speed: dict[int, float] = field(default_factory=dict, repr=False)
    _nominal: dict[int, float] = field(default_factory=dict, repr=False)
    #: free (not held) nominal of a car the rule holds: the band's top (module docstring)
    _nominal_free: dict[int, float] = field(default_factory=dict, repr=False)
    _v0: dict[int, tuple[float, float]] = field(default_factory=dict, repr=False)
    #: count a car's yield *to the ego* under the priority rule as cooperative evidence: its
    #: nominal is then the driver that does not yield to the ego (the tactical ego sets it;
    #: off, such a yield is indifferent — the rule's — behaviour)
    yield_to_ego_is_evidence: bool = False
    _yielders: set[int] = field(default_factory=set, repr=False)
    _yield_to_ego: set[int] = field(default_factory=set, repr=False)
    _seen: dict[int, int] = field(default_factory=dict, repr=False)
    _frame: int = 0
    time: float = 0.0

    def reset(self) -> None:
        self._speed.clear()
        self._nominal.clear()
        self._nominal_free.clear()
        self._v0.clear()
        self._yielders.clear()
        self._yield_to_ego.clear()
        self._seen.clear()
        self._frame = 0
        self.time = 0.0

    def _update_yielders(self, ego, cars: list) -> None:
        """RegulatedRoad.enforce_road_rules on observed states: who must yield to whom.

        Every pair is tested as ``RegulatedRoad.is_conflict_possible`` does
        (:func:`conflict_possible`), on each car's constant-speed trajectory predicted once for
        the frame rather than once per pair — along the routes the road will use this frame
        (:func:`_routes_after_act`)."""
        vehicles = [ego, *cars]
        times = _CONFLICT_TIMES
        paths: list = []
        yielders: set[int] = set()
        to_ego: set[int] = set()
        with _routes_after_act(cars):
            for v in vehicles:
                positions, headings = v.predict_trajectory_constant_speed(times)
                paths.append((np.asarray(positions, dtype=float), headings))
            for a in range(len(vehicles)):
                for b in range(a + 1, len(vehicles)):
                    va, vb = vehicles[a], vehicles[b]
                    if conflict_possible(va, vb, paths[a], paths[b]):
                        y = RegulatedRoad.respect_priorities(va, vb)
                        if y is not ego and y is not None:
                            yielders.add(int(getattr(y, "vid", -1)))
                            if va is ego:
                                to_ego.add(int(getattr(y, "vid", -1)))
        self._yield_to_ego = to_ego
        # the rule releases a yielder with its desired speed set to the speed limit
        for vid in self._yielders - yielders:
            first, _ = self._v0.get(vid, (self.time, None))
            self._v0[vid] = (first - 2 * DESIRED_SPEED_WINDOW_S, np.inf)
        self._yielders = yielders

    def _regulation_due(self, road) -> bool:
        if not isinstance(road, RegulatedRoad):
            return False
        period = int(1 / self.dt / RegulatedRoad.REGULATION_FREQUENCY)
        return (road.steps + 1) % period == 0

    def update(self, ego, cars: list, motion: dict | None = None) -> NominalEstimate:
        """Observe ``cars`` at this frame; return their last-frame evidence inputs. ``motion``:
        ``id(car) → (car.velocity, car.direction)`` of this frame, if the caller has them."""
        m = len(cars)  # per-car values in lists, one array each at the end
        accel, nominal, lateral = [0.0] * m, [0.0] * m, [0.0] * m
        parallel, pacing = [False] * m, [0.0] * m
        conflict = _conflict_roles(ego) if self.lane_changes else None
        geo = _FrameGeometry(ego, motion)  # lane coordinates of this frame, each computed once
        road = ego.road
        self._frame += 1
        for k, v in enumerate(cars):
            vid = int(getattr(v, "vid", k))
            speed = float(v.speed)
            if self._seen.get(vid) != self._frame - 1:  # new, or back in view after a gap
                self._speed.pop(vid, None)
                self._nominal.pop(vid, None)
                self._nominal_free.pop(vid, None)
            self._seen[vid] = self._frame
            prev = self._speed.get(vid)
            a_meas = (speed - prev) / self.dt if prev is not None else 0.0
            accel[k] = a_meas
            lo = self._nominal.get(vid, a_meas)  # first frame: no evidence
            nominal[k] = min(max(a_meas, lo), self._nominal_free.get(vid, lo))
            front, _ = road.neighbour_vehicles(v, v.lane_index)
            gap = geo.lane_distance(v, front) if front is not None else math.inf
            v_lead = geo.closing(v, front)
            limit = getattr(v.lane, "speed_limit", None)
            first, v0 = self._v0.get(vid, (self.time, None))
            learning = self.time - first <= DESIRED_SPEED_WINDOW_S
            if learning:
                nominal[k] = a_meas  # no evidence while the car's norms are being learnt
            if prev is not None and learning:
                est = idm_desired_speed(speed, a_meas, gap, v_lead, self.idm)
                if est is not None:
                    v0 = est if v0 is None else 0.7 * v0 + 0.3 * est
            self._v0[vid] = (first, v0)
            if v0 is None:  # prior: the road's speed limit, else the speed at first sight
                v0 = float(limit) if limit is not None else max(speed, 1.0)
            if limit is not None:
                v0 = min(v0, float(limit))
            a_nom = idm_acceleration(speed, v0, gap, v_lead, self.idm)
            target = _heading_to(v, geo)  # the lane its route turns into next (turn signal)
            if target is not None and target != v.lane_index:
                front_t, _ = road.neighbour_vehicles(v, target)
                if front_t is not None:
                    gap_t = geo.lane_distance(v, front_t)
                    a_t = idm_acceleration(speed, v0, gap_t, geo.closing(v, front_t), self.idm)
                    a_nom = min(a_nom, a_t)
            a_hi = a_nom = no_reverse(a_nom, speed, self.dt)  # road traffic does not reverse
            if self.yield_to_ego_is_evidence and vid in self._yield_to_ego:
                pass  # held for the ego: its braking is measured against the free nominal
            elif vid in self._yielders:  # the rule holds it: IDM with v0 = 0
                a_yield = idm_acceleration(speed, 0.0, gap, v_lead, self.idm)
                a_nom = min(no_reverse(a_yield, speed, self.dt), a_hi)
                # it may brake anywhere between the yield and its free nominal: the rule's timing
                # is only replicated, and highway-env releases and re-holds a yielder at every
                # regulation step — braking or standing there is no hostility
            if v.crashed:  # a wreck's motion says nothing about intent
                a_nom = a_hi = a_meas
                nominal[k] = a_meas
            self._nominal[vid] = a_nom
            if a_hi > a_nom:
                self._nominal_free[vid] = a_hi
            else:
                self._nominal_free.pop(vid, None)
            self._speed[vid] = speed
            if self.lane_changes and not learning:
                lateral[k] = self._lane_change_evidence(ego, v, geo)
            if conflict:
                role = _lane_role(v.lane_index)
                if role is not None and role not in conflict:
                    parallel[k] = True
                    towards = (float(ego.speed) - speed) / PACING_SPEED_BAND_MPS
                    towards = min(max(towards, -1.0), 1.0)  # np.clip's value, without its overhead
                    pacing[k] = -max(towards * (accel[k] - nominal[k]), 0.0)
        if self._regulation_due(road):
            self._update_yielders(ego, cars)
        self.time += self.dt
        return NominalEstimate(
            accel=np.array(accel, dtype=float), nominal=np.array(nominal, dtype=float),
            lateral=np.array(lateral, dtype=float), parallel=np.array(parallel, dtype=bool),
            pacing=np.array(pacing, dtype=float),
        )  # fmt: skip

    @staticmethod
    def _lane_change_evidence(ego, v, geo: _FrameGeometry | None = None) -> float:
        """Braking beyond MOBIL's safety limit that v's lane change into the ego's lane imposes on
        the ego (≤ 0 m/s²; 0 when v is not cutting in ahead of it). ``geo``: the frame's
        :class:`_FrameGeometry` (built here if not given)."""
        geo = geo or _FrameGeometry(ego)
        lane = geo.aimed_lane()
        if not geo.aimed_straight or v.lane is lane:
            return 0.0
        s_own, lat_own = geo.local(v.lane, v)
        if abs(lat_own) < LANE_KEEP_M:  # on its lane's centre: a heading lag, not a lane change
            return 0.0
        s_e = geo.local(lane, ego)[0]
        s_v, offset = geo.local(lane, v)  # offset from the lane the ego aims for
        ahead = s_v - s_e
        if ahead <= 0.0 or abs(offset) < 0.5 or abs(offset) > 5.0:
            return 0.0
        lat_speed = v.speed * np.sin(v.heading - v.lane.heading_at(s_own))  # w.r.t. its own lane
        if lat_speed * offset >= -0.3:  # not moving towards the ego's lane
            return 0.0
        imposed = idm_acceleration(
            float(ego.speed), max(float(ego.speed), 1.0), ahead, geo.closing(ego, v)
        )
        return float(min(imposed + MOBIL_SAFE_BRAKING, 0.0))


_LANE_ROLES: dict = {}


def _lane_role(lane_index):
    """:func:`merge_lane_role`, memoised by lane index (a pure function of the index)."""
    try:
        return _LANE_ROLES[lane_index]
    except KeyError:
        role = _LANE_ROLES[lane_index] = merge_lane_role(lane_index)
        return role
    except TypeError:  # an unhashable index (a list): not memoised
        return merge_lane_role(lane_index)


def _conflict_roles(ego) -> set:
    """Merge-road lane roles that meet the ego's path: its lane, the lane it aims for, and the
    on-ramp when one of them is main lane 1 (which the ramp merges into). Empty off the merge
    road (every car then counts as in a conflict lane)."""
    roles = {merge_lane_role(ego.lane_index), merge_lane_role(_aimed_lane(ego))}
    roles.discard(None)
    if MERGE_TARGET_LANE in roles:
        roles.add("ramp")
    return roles


@contextmanager
def _routes_after_act(cars: list):
    """Cars' routes as highway-env's ``RegulatedRoad`` will see them this frame.

    The ego acts first; each car's own ``act`` (``follow_road`` → ``next_lane``) then drops the
    route's first step once the car is past its target lane's end, before the road enforces the
    rule. The replica drops it too (temporarily), so both predict the same trajectories — without
    it a car just past a lane's end was predicted along its old lane and flagged as a yielder the
    road never held (then its normal braking looked like hostility against the −6 m/s² yield)."""
    saved = []
    for v in cars:
        route, target = getattr(v, "route", None), getattr(v, "target_lane_index", None)
        if not route or target is None or route[0][:2] != tuple(target[:2]):
            continue
        try:
            past_end = v.road.network.get_lane(target).after_end(v.position)
        except (KeyError, IndexError, AttributeError):
            continue
        if past_end:
            saved.append((v, route))
            v.route = list(route[1:])
    try:
        yield
    finally:
        for v, route in saved:
            v.route = route


def _heading_to(v, geo: _FrameGeometry | None = None):
    """The lane v will follow next, as highway-env's ``follow_road`` decides at this frame: its
    target lane, or — once past that lane's end — the next lane of its planned route."""
    target = getattr(v, "target_lane_index", None)
    if target is None:
        return None
    network = v.road.network
    lane = geo.lane(target) if geo is not None else network.get_lane(target)
    s_v = geo.local(lane, v)[0] if geo is not None else None
    if not lane.after_end(v.position, longitudinal=s_v):
        return target
    for step in getattr(v, "route", None) or ():
        if step[0] == target[1]:
            nxt = (step[0], step[1], step[2] if step[2] is not None else target[2])
            try:
                network.get_lane(nxt)
            except (KeyError, IndexError):
                return target
            return nxt
    return target
