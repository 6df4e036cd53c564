"""Safety filter for learning agents: the trust-tuned CBF-QP between any policy and the road.

:class:`TrustCBFSafetyFilter` is a :class:`gymnasium.Wrapper` that takes the policy's action as the
ego's reference input u_ref and lets :class:`~trustcbf_highway.vehicles.ego.TrustCBFVehicle` filter
it through its CBF-QP at **every simulation step** (the ego's ``reference_action`` replaces its own
reference; docs/design.md §2). ``info["safety_filter"]`` reports the filtered action, the size of the
intervention and trust/α per neighbour.

:func:`register_rl_envs` registers ``trustcbf/merge-rl-v0``, ``trustcbf/merge-main-rl-v0`` and
``trustcbf/intersection-rl-v0``: the scenario env in ``action_mode="reference"`` (continuous
``[a, steering]`` action) with the filter added by gymnasium's ``additional_wrappers``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from trustcbf_highway.control.dynamics import omega_from_steering, steering_from_omega
from trustcbf_highway.errors import ConfigError, TrustCBFError

__all__ = [
    "TrustCBFSafetyFilter",
    "ActionError",
    "register_rl_envs",
    "RL_ENV_IDS",
    "META_ACTION_MAP",
    "DEFAULT_META_ACCELERATION_MPS2",
]

#: RL variant → the scenario it wraps.
RL_ENV_IDS: Mapping[str, str] = {
    "trustcbf/merge-rl-v0": "trustcbf/merge-v0",
    "trustcbf/merge-main-rl-v0": "trustcbf/merge-main-v0",
    "trustcbf/intersection-rl-v0": "trustcbf/intersection-v0",
}

#: The controller names the filter takes (the vocabulary of trustcbf_highway/controllers.py, the
#: filtering ones; ``"fixed"`` with ``alpha=`` is the mode-name spelling of ``"fixed:<α>"``).
FILTER_CONTROLLERS = ("trust-road", "trust", "fixed:<α>")
DEFAULT_FILTER_CONTROLLER = "trust-road"
#: Scenarios where the filter owns the steering (the policy's steering is replaced by the route
#: follower's; see the class docstring, "Steering at the intersection").
ROUTE_STEERING_SCENARIOS = ("intersection",)
SPEED_GOVERNOR_TIME_S = 0.5  # [s] time constant of the speed-limit cap of route steering
DEFAULT_META_ACCELERATION_MPS2 = 2.0

#: How a DiscreteMetaAction becomes a reference (acceleration; steering), see the class docstring.
META_ACTION_MAP: Mapping[str, str] = {
    "FASTER": "a = +meta_acceleration_mps2; steer to the target lane",
    "SLOWER": "a = -meta_acceleration_mps2; steer to the target lane",
    "IDLE": "a = 0 (hold the current speed); steer to the target lane (hold it)",
    "LANE_LEFT": "target lane id - 1 if reachable (highway-env's rule); a = 0; steer to it",
    "LANE_RIGHT": "target lane id + 1 if reachable (highway-env's rule); a = 0; steer to it",
}


class ActionError(TrustCBFError, ValueError):
    """An action passed to the safety filter is not usable (NaN/inf, wrong shape or index)."""


def _lmap(v: float, lo_hi: tuple[float, float]) -> float:
    """Physical value in ``lo_hi`` → normalised [-1, 1] (inverse of highway-env's ``lmap``)."""
    lo, hi = float(lo_hi[0]), float(lo_hi[1])
    return 2.0 * (float(v) - lo) / (hi - lo) - 1.0


def _filter_controller(controller: Any, alpha: Any) -> tuple[str, str | None, float | None]:
    """``(mode, trust_model, alpha)`` of a filter's controller name (see :data:`FILTER_CONTROLLERS`).

    ``alpha`` [1/s] is the fixed rate (``"fixed"``) or the initial rate of the trust controllers;
    None keeps the env's. :class:`ConfigError` names a bad name or a rate given twice differently.
    """
    from trustcbf_highway.controllers import parse_controller

    if alpha is not None and (
        isinstance(alpha, bool)
        or not isinstance(alpha, (int, float))
        or not math.isfinite(alpha)
        or alpha <= 0
    ):
        raise ConfigError(
            f"TrustCBFSafetyFilter alpha must be a finite number > 0 or None, got {alpha!r}"
        )
    allowed = ", ".join(repr(c) for c in FILTER_CONTROLLERS)
    if controller == "fixed":  # the mode name: the rate comes from alpha= (or the env's)
        return "fixed", None, None if alpha is None else float(alpha)
    if controller == "none":
        raise ConfigError(
            "TrustCBFSafetyFilter controller 'none' does not filter: use filter=False (the same "
            f"info fields, for A/B comparisons), or one of {allowed}"
        )
    try:
        choice = parse_controller(controller)
    except ConfigError as err:
        raise ConfigError(f"TrustCBFSafetyFilter: {err} (the filter takes {allowed})") from None
    if choice.kind not in ("trust", "trust-road", "fixed"):
        why = (
            "the tactical layer drives its own route and cannot filter a policy"
            if choice.kind.startswith("tactical")
            else "highway-env's IDM driver ignores the policy"
        )
        raise ConfigError(
            f"TrustCBFSafetyFilter controller {controller!r}: {why}; the filter takes {allowed}"
        )
    keys = choice.env_config()
    if alpha is not None and choice.alpha is not None and float(alpha) != choice.alpha:
        raise ConfigError(
            f"TrustCBFSafetyFilter controller {controller!r} sets alpha={choice.alpha!r}, but "
            f"alpha={alpha!r} is given too; drop one of them"
        )
    rate = choice.alpha if choice.alpha is not None else alpha
    trust_model = keys.get("trust_model", "paper" if choice.kind == "trust" else None)
    return keys["controller"], trust_model, None if rate is None else float(rate)


def _refuse_second_filter(env: gym.Env) -> None:
    """:class:`ConfigError` if ``env`` already has a TrustCBFSafetyFilter in its wrapper chain
    (the ``-rl-`` IDs carry one): a second filter would silently filter an "unfiltered" run."""
    inner: Any = env
    while inner is not None:
        if isinstance(inner, TrustCBFSafetyFilter):
            spec = getattr(env, "spec", None)
            name = f" {spec.id!r}" if spec is not None else ""
            raise ConfigError(
                f"the env{name} is already wrapped in TrustCBFSafetyFilter (the trustcbf/*-rl-v0 "
                "IDs carry one); wrap the plain scenario ID instead, e.g. "
                "TrustCBFSafetyFilter(gym.make('trustcbf/merge-v0'), filter=False)"
            )
        inner = getattr(inner, "env", None)


class _FrameHook:
    """Replaces ``ego.act`` on the instance: per-frame reference (meta-actions) and a record.

    A plain object (not a closure) so that deep copies of the road re-bind it to the copied ego.
    """

    def __init__(self, ego: Any, norm: _Normaliser, meta: bool, route_steering: bool) -> None:
        self.ego = ego
        self.norm = norm
        self.meta_mode = meta
        self.route_steering = route_steering
        self.meta: str | None = None
        self.policy_ref: dict[str, float] | None = None
        self.frames: list[dict[str, Any]] = []
        self.decided = False

    def __call__(self, action: Any = None) -> None:
        ego = self.ego
        if self.meta_mode and self.meta is not None and not ego.crashed:
            ego.reference_action = _meta_reference(ego, self.meta, self.norm)
        crashed = bool(ego.crashed)
        speed = float(ego.speed)
        if self.route_steering and self.policy_ref is not None:
            ref = dict(self.policy_ref)
            if not crashed:
                ego.reference_action = _route_reference(ego, ref, self.norm)
        else:
            ref = dict(ego.reference_action or {"acceleration": 0.0, "steering": 0.0})
        type(ego).act(ego, action)
        self.frames.append(self.norm.frame_record(ego, ref, speed, crashed))
        self.decided = self.decided or not crashed


class _Normaliser:
    """Physical (a, δ) ↔ the normalised action, and per-frame intervention records."""

    def __init__(
        self, acc_range, steer_range, longitudinal: bool, lateral: bool, meta_acceleration: float
    ) -> None:
        self.meta_acceleration = float(meta_acceleration)
        self.acc_range = (float(acc_range[0]), float(acc_range[1]))
        self.steer_range = (float(steer_range[0]), float(steer_range[1]))
        self.longitudinal = longitudinal
        self.lateral = lateral

    def normalise(self, a: float, delta: float) -> np.ndarray:
        return np.array([_lmap(a, self.acc_range), _lmap(delta, self.steer_range)])

    def as_action(self, vec2: np.ndarray) -> np.ndarray:
        """The [a, steering] normalised pair in the shape of the action (1 or 2 entries)."""
        keep = [i for i, on in enumerate((self.longitudinal, self.lateral)) if on]
        return np.asarray(vec2, dtype=np.float32)[keep]

    def frame_record(self, ego: Any, ref: dict, speed: float, crashed: bool) -> dict[str, Any]:
        ref_n = self.normalise(ref["acceleration"], ref["steering"])
        applied = ego.action
        out_n = self.normalise(applied["acceleration"], applied["steering"])
        u = [float(applied["acceleration"]),
             float(omega_from_steering(applied["steering"], speed, ego.LENGTH))]  # fmt: skip
        dec = None if crashed else ego.last_decision
        if dec is not None:
            u_ref = np.asarray(dec.u_ref, dtype=float)
            dyn = ego.dynamics
            lb, ub = np.array(dyn.u_min, float), np.array(dyn.u_max, float)
            lb[0] = max(lb[0], -speed / ego.sim_dt)  # the ego's own box (no reversing)
            box = np.clip(u_ref, lb, ub)
            d_box = float(steering_from_omega(box[1], speed, ego.LENGTH))
            d_box = float(np.clip(d_box, -ego.MAX_STEERING_ANGLE, ego.MAX_STEERING_ANGLE))
            box_n = self.normalise(box[0], d_box)
            status = str(dec.status)
        else:
            u_ref = np.array([float(ref["acceleration"]),
                              float(omega_from_steering(ref["steering"], speed, ego.LENGTH))])  # fmt: skip
            box_n = out_n
            status = "crashed" if crashed else "none"
        total = 0.0 if crashed else float(np.linalg.norm(out_n - ref_n))
        return {
            "reference": [float(x) for x in ref_n],
            "filtered_action": [float(x) for x in out_n],
            "intervention": total,
            "cbf_intervention": 0.0 if crashed else float(np.linalg.norm(out_n - box_n)),
            "u": u,
            "u_ref": [float(x) for x in u_ref],
            "qp_status": status,
            "crashed": crashed,
        }


def _meta_reference(ego: Any, name: str, norm: _Normaliser) -> dict[str, float]:
    """Reference of a meta-action for the current frame (highway-env's lane-following law)."""
    ego.follow_road()
    delta = float(ego.steering_control(ego.target_lane_index))
    delta = float(np.clip(delta, *norm.steer_range))
    acc = {"FASTER": 1.0, "SLOWER": -1.0}.get(name, 0.0) * norm.meta_acceleration
    return {"acceleration": float(np.clip(acc, *norm.acc_range)), "steering": delta}


def _route_reference(ego: Any, policy_ref: dict[str, float], norm: _Normaliser) -> dict[str, float]:
    """The policy's reference projected onto the ego's route: the route follower's steering
    (highway-env's lane-following law toward the route's next lane) and the policy's
    acceleration, capped so that the speed settles at the lane's speed limit,
    ``a ≤ (v_limit − v) / SPEED_GOVERNOR_TIME_S`` (the turns can be followed at that speed with
    the ego's turn-rate bound; 10 m/s at the intersection)."""
    ego.follow_road()
    delta = float(np.clip(ego.steering_control(ego.target_lane_index), *norm.steer_range))
    lane = ego.road.network.get_lane(ego.lane_index)
    limit = getattr(lane, "speed_limit", None)
    a = float(policy_ref["acceleration"])
    if limit is not None:
        a = min(a, (float(limit) - float(ego.speed)) / SPEED_GOVERNOR_TIME_S)
    return {"acceleration": a, "steering": delta}


def _change_lane(ego: Any, name: str) -> None:
    """highway-env's ``ControlledVehicle`` rule for LANE_LEFT / LANE_RIGHT on ``target_lane_index``."""
    step = {"LANE_LEFT": -1, "LANE_RIGHT": 1}.get(name)
    if step is None:
        return
    _from, _to, _id = ego.target_lane_index
    n_lanes = len(ego.road.network.graph[_from][_to])
    target = (_from, _to, int(np.clip(_id + step, 0, n_lanes - 1)))
    if ego.road.network.get_lane(target).is_reachable_from(ego.position):
        ego.target_lane_index = target


class TrustCBFSafetyFilter(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Put the trust-tuned CBF-QP between a policy and the road (a gymnasium wrapper).

    The policy's action is the ego's **reference input** u_ref; the ego's CBF-QP filters it at
    every simulation step (``TrustCBFVehicle.reference_action``), so a policy at 5 Hz is filtered at
    15 Hz against the traffic's current motion. Spaces are the wrapped env's (unchanged).

    Parameters
    ----------
    env : gymnasium.Env
        A ``trustcbf/*`` env, or any highway-env env whose (single) ego is a
        :class:`~trustcbf_highway.vehicles.ego.TrustCBFVehicle` after ``reset`` (see below).
    controller : {"trust", "fixed"}
        CBF rate: trust-tuned α_ij (Algorithm 1) or a fixed α.
    alpha : float, optional
        Initial (``"trust"``) or fixed (``"fixed"``) α [1/s]; ``None`` keeps the env's ``alpha``.
    filter : bool
        ``False`` runs the ego's controller in mode ``"none"`` (for A/B): the reference is only
        clipped to the ego's input box (below), with the same ``info`` fields.
    meta_acceleration_mps2 : float
        |a| of FASTER / SLOWER for DiscreteMetaAction spaces.

    Actions
    -------
    * ``ContinuousAction`` (Box in [-1, 1]: ``[a, steering]``, or one of them): mapped exactly as
      highway-env does (``ContinuousAction.get_action``: clipped to [-1, 1], then onto
      ``acceleration_range`` [m/s²] and ``steering_range`` [rad], default ±5 and ±π/4), and held
      for the policy step. ``DiscreteAction`` indices are first mapped to their continuous action.
    * ``DiscreteMetaAction`` (see :data:`META_ACTION_MAP`), recomputed at every simulation frame:
      FASTER / SLOWER → a = ±``meta_acceleration_mps2``; IDLE → a = 0 (holds the speed);
      LANE_LEFT / LANE_RIGHT → the ego's ``target_lane_index`` moves one lane if the lane is
      reachable (highway-env's ``ControlledVehicle`` rule), a = 0. Every meta-action steers by
      highway-env's ``steering_control`` toward ``target_lane_index`` (after ``follow_road``,
      so lane succession follows the ego's route), clipped to ±π/4. Reported in normalised
      ``[a, steering]`` with highway-env's default ContinuousAction ranges (±5 m/s², ±π/4).
    * NaN/inf entries, a wrong shape or an invalid index raise :class:`ActionError` naming the
      value. Any finite action in (or out of) the action space is accepted: highway-env clips it
      to [-1, 1], and the filter never raises on it.

    The ego's input box (applied with and without the filter, by the QP or by mode ``"none"``):
    a ∈ [a_min, a_max] ([-6, 4] m/s², EgoConfig defaults), no reversing (a ≥ -v/dt), |ω| ≤ ω_max (0.3 rad/s on
    merges, 1.5 at intersections; at 20 m/s, 0.3 rad/s is |δ| ≈ 0.075 rad ≈ 0.1 of the
    normalised steering range).

    Steering at the intersection
    ----------------------------
    With the filter on, at the intersection (:data:`ROUTE_STEERING_SCENARIOS`) the policy's
    steering is **projected onto the ego's route**: on every frame the steering reference is
    the route follower's (highway-env's lane-following law toward the next lane of the ego's
    route, the same the autonomous CBF egos use), the policy's acceleration is kept but capped
    at ``(v_limit − v) / 0.5 s`` (the speed settles at the lane's limit, 10 m/s, at which the
    turns can be followed with |ω| ≤ 1.5 rad/s), and the QP filters the acceleration only. The
    policy chooses *when* to go, not *where*: it cannot leave its route, drive onto the
    oncoming lane or take another exit. The alternative, lane-keeping barriers on a free
    steering input, was rejected: the CBF prototype at this intersection gave 0–3/20 successes
    with them (steering lets the QP swerve instead of brake, and the barrier set of a turning
    lane is not convex), while drivers — and our CBF egos — avoid crossing traffic by braking.
    ``info["safety_filter"]["route_steering"]`` says whether it is on; ``reference`` stays the
    policy's action, so ``intervention_*`` includes the projection and ``cbf_intervention_*``
    only the barriers. On the merge roads the policy keeps its steering (bounded by |ω| ≤ 0.3
    rad/s and the road-edge barriers); with ``filter=False`` nothing is projected.

    How the controller is set
    -------------------------
    On a ``trustcbf/*`` env the wrapper calls ``env.unwrapped.configure({"controller": mode,
    "alpha": alpha})`` (mode = ``controller`` or ``"none"`` when ``filter=False``), plus
    ``"action_mode": "reference"`` when the action is a ContinuousAction; ``reset(options=
    {"config": ...})`` keeps these keys. So the ego built at every ``reset`` runs the chosen mode
    and ``info["trustcbf"]`` reports it. On other envs, after every ``reset`` the ego's
    ``controller.config`` is replaced by one with this ``mode`` / ``alpha``. Call ``reset`` after
    wrapping (an ego built before the wrapper is switched too, at the first step).

    ``info["safety_filter"]`` (every ``step``)
    ------------------------------------------
    ``filter`` (bool), ``controller`` ("trust" | "fixed" | "none"), ``action`` (the policy's action
    as given), ``reference`` and ``filtered_action`` (normalised, last frame of the step; float32
    arrays in the action's shape, ``[a, steering]`` for meta-actions; ``filtered_action`` may leave
    [-1, 1] when the QP brakes harder than ``acceleration_range``), ``intervention_mean`` /
    ``intervention_max`` (‖filtered − reference‖₂ in normalised units over the step's frames: the
    whole change of the policy's action), ``cbf_intervention_mean`` / ``cbf_intervention_max``
    (‖filtered − box-clipped reference‖₂: the part due to the barriers; 0 with ``filter=False``),
    ``frames`` (per simulation frame: ``reference``, ``filtered_action``, ``intervention``,
    ``cbf_intervention``, ``u`` and ``u_ref`` = (a [m/s²], ω [rad/s]), ``qp_status``,
    ``crashed``), ``qp_status`` (last frame), ``fallback_frames`` and ``relaxed_frames`` (counts),
    and ``neighbours`` (last QP decision of the step: ``id``, ``alpha``, ``alpha_next``, ``trust``
    = ρ, ``h``; α and ρ are NaN with ``filter=False``, α is constant with ``"fixed"``). Frames
    after the ego crashed carry no decision and count as 0.

    Example
    -------
    >>> import gymnasium as gym, trustcbf_highway
    >>> from trustcbf_highway.safety_filter import TrustCBFSafetyFilter
    >>> env = TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), controller="trust")
    >>> obs, info = env.reset(seed=0)
    >>> obs, r, terminated, truncated, info = env.step(env.action_space.sample())
    >>> sorted(info["safety_filter"])[:3]
    ['action', 'cbf_intervention_max', 'cbf_intervention_mean']

    highway-env's own envs
    ----------------------
    Swap the ego for a :class:`TrustCBFVehicle` after every reset (an inner wrapper), give every
    vehicle a stable ``vid`` (the ego tracks neighbours by it), then add the filter::

        from types import SimpleNamespace
        from trustcbf_highway.vehicles.ego import make_ego_vehicle

        class SwapEgo(gym.Wrapper):
            def reset(self, **kwargs):
                obs, info = self.env.reset(**kwargs)
                u = self.env.unwrapped
                old = u.vehicle
                ego = make_ego_vehicle(
                    u.road, old.lane_index, old.lane.local_coordinates(old.position)[0],
                    old.speed, route=None, scenario="merge-main",
                    config=SimpleNamespace(controller="trust", alpha=1.0,
                                           simulation_frequency=u.config["simulation_frequency"]))
                u.road.vehicles[u.road.vehicles.index(old)] = ego
                u.controlled_vehicles[0] = ego
                for vid, v in enumerate(u.road.vehicles):
                    v.vid = vid
                return u.observation_type.observe(), info

        env = gym.make("highway-v0", config={"action": {"type": "ContinuousAction"}})
        env = TrustCBFSafetyFilter(SwapEgo(env), controller="trust", alpha=1.0)

    On such envs the wrapper steps the inner env with ``action=None`` (the ego already holds the
    reference; highway-env would otherwise run ``ego.act`` twice on the first frame), so their
    ``info["action"]`` is None; the policy's action is in ``info["safety_filter"]["action"]``.
    Vehicles spawned later need a ``vid`` too. Only single-ego envs are supported.
    """

    def __init__(
        self,
        env: gym.Env,
        controller: str = DEFAULT_FILTER_CONTROLLER,
        alpha: float | None = None,
        filter: bool = True,  # noqa: A002 - the issue's name
        meta_acceleration_mps2: float = DEFAULT_META_ACCELERATION_MPS2,
    ) -> None:
        gym.utils.RecordConstructorArgs.__init__(
            self, controller=controller, alpha=alpha, filter=filter,
            meta_acceleration_mps2=meta_acceleration_mps2,
        )  # fmt: skip
        gym.Wrapper.__init__(self, env)
        mode, trust_model, alpha = _filter_controller(controller, alpha)
        _refuse_second_filter(env)
        if not isinstance(filter, (bool, np.bool_)):
            raise ConfigError(f"TrustCBFSafetyFilter filter must be a bool, got {filter!r}")
        m = meta_acceleration_mps2
        if isinstance(m, bool) or not isinstance(m, (int, float)) or not math.isfinite(m) or m <= 0:
            raise ConfigError(
                f"TrustCBFSafetyFilter meta_acceleration_mps2 must be a finite number > 0, got {m!r}"
            )
        self.filter = bool(filter)
        self.controller = controller
        self.alpha = None if alpha is None else float(alpha)
        self.mode = mode if self.filter else "none"
        self.trust_model = trust_model
        self._hook: _FrameHook | None = None
        self._ego: Any = None

        from highway_env.envs.common.action import (
            ContinuousAction,
            DiscreteAction,
            DiscreteMetaAction,
        )

        from trustcbf_highway.scenarios.base import TrustCBFEnv

        base = env.unwrapped
        kind = getattr(base, "action_type", None)
        if isinstance(kind, DiscreteAction):
            self._kind = "discrete"
            cont = ContinuousAction.space(kind)
            axes = np.linspace(cont.low, cont.high, kind.actions_per_axis).T
            self._discrete_actions = [np.array(a, float) for a in itertools.product(*axes)]
        elif isinstance(kind, ContinuousAction):
            self._kind = "continuous"
        elif isinstance(kind, DiscreteMetaAction):
            self._kind = "meta"
        else:
            raise ConfigError(
                "TrustCBFSafetyFilter needs a single-ego highway-env action type ContinuousAction, "
                f"DiscreteAction or DiscreteMetaAction, got {type(kind).__name__}"
            )
        if self._kind == "meta":
            self._norm = _Normaliser(ContinuousAction.ACCELERATION_RANGE,
                                     ContinuousAction.STEERING_RANGE, True, True, m)  # fmt: skip
        else:
            self._norm = _Normaliser(kind.acceleration_range, kind.steering_range,
                                     kind.longitudinal, kind.lateral, m)  # fmt: skip
        self._action_type = kind
        self._ours = isinstance(base, TrustCBFEnv)
        self._forced: dict[str, Any] = {}
        if self._ours:
            self._forced = {"controller": self.mode}
            if self.trust_model is not None:
                self._forced["trust_model"] = self.trust_model
            if self.alpha is not None:
                self._forced["alpha"] = self.alpha
            if self._kind == "continuous":
                self._forced["action_mode"] = "reference"
            self._check_controller(base)
            base.configure(self._forced)

    # -- setup ------------------------------------------------------------------------------------
    def _check_controller(self, base: Any) -> None:
        """ConfigError now (not at reset) if mode/alpha do not fit the env's controller_config
        (validated as ``make_ego_vehicle`` will at reset)."""
        from trustcbf_highway.vehicles.ego import ego_settings

        cfg = base.config
        overrides = {
            "mode": self.mode,
            "alpha": float(self.alpha if self.alpha is not None else cfg["alpha"]),
        }
        for key in ("solver", "trust_model"):
            if cfg.get(key) is not None:
                overrides[key] = cfg[key]
        if self.trust_model is not None:
            overrides["trust_model"] = self.trust_model
        ego_settings(base.SCENARIO, dict(cfg.get("controller_config") or {}), overrides)

    def _install(self) -> Any:
        base = self.env.unwrapped
        egos = list(getattr(base, "controlled_vehicles", []) or [])
        if len(egos) != 1:
            raise ConfigError(
                f"TrustCBFSafetyFilter supports one controlled vehicle, the env has {len(egos)}"
            )
        ego = egos[0]
        if not (hasattr(ego, "reference_action") and hasattr(ego, "controller")):
            raise ConfigError(
                f"TrustCBFSafetyFilter needs a TrustCBFVehicle ego, got {type(ego).__name__}; "
                "on highway-env's own envs swap it in with "
                "trustcbf_highway.vehicles.ego.make_ego_vehicle (see the class docstring)"
            )
        cfg = ego.controller.config
        alpha = self.alpha if self.alpha is not None else cfg.alpha
        trust_model = self.trust_model or cfg.trust_model
        if not self._ours and (
            cfg.mode != self.mode or cfg.alpha != alpha or cfg.trust_model != trust_model
        ):  # on our envs the ego was built from the forced keys (trust-road clips its α0)
            ego.controller.config = cfg.replace(
                mode=self.mode, alpha=alpha, trust_model=trust_model
            )
        route = self.filter and getattr(ego, "scenario", None) in ROUTE_STEERING_SCENARIOS
        hook = _FrameHook(ego, self._norm, self._kind == "meta", route)
        ego.act = hook
        self._ego, self._hook = ego, hook
        return ego

    # -- gymnasium API ----------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        if self._forced and options and options.get("config") is not None:
            options = {**options, "config": {**dict(options["config"]), **self._forced}}
        obs, info = self.env.reset(seed=seed, options=options)
        self._install()
        return obs, info

    def step(self, action: Any):
        ref, meta = self._reference(action)
        ego = self._ego
        base_ego = (getattr(self.env.unwrapped, "controlled_vehicles", None) or [None])[0]
        if ego is None or ego is not base_ego or getattr(ego, "act", None) is not self._hook:
            ego = self._install()
        hook = self._hook
        assert hook is not None
        hook.frames = []
        hook.decided = False
        if meta is not None:
            _change_lane(ego, meta)
            hook.meta = meta
            if not ego.crashed:
                ref = _meta_reference(ego, meta, self._norm)
        ego.reference_action = ref
        # the hook projects it onto the route on every frame (the env's reference mode writes
        # the raw action into reference_action at the start of the step)
        hook.policy_ref = None if meta is not None else dict(ref)
        obs, reward, terminated, truncated, info = self.env.step(action if self._ours else None)
        info = dict(info)
        info["safety_filter"] = self._report(action, ego, hook)
        return obs, reward, terminated, truncated, info

    # -- actions ----------------------------------------------------------------------------------
    def _reference(self, action: Any) -> tuple[dict[str, float], str | None]:
        if self._kind in ("discrete", "meta"):
            idx = self._index(action)
            if self._kind == "meta":
                return {"acceleration": 0.0, "steering": 0.0}, self._action_type.actions[idx]
            vec = self._discrete_actions[idx]
        else:
            vec = self._vector(action)
        ref = self._action_type.get_action(vec)
        return {
            "acceleration": float(ref["acceleration"]),
            "steering": float(ref["steering"]),
        }, None

    def _vector(self, action: Any) -> np.ndarray:
        try:
            vec = np.asarray(action, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ActionError(f"action {action!r} is not numeric: {exc}") from None
        shape = self.action_space.shape
        if vec.size != int(np.prod(shape)):
            raise ActionError(
                f"action {action!r} has shape {vec.shape}, the action space needs {shape}"
            )
        vec = vec.reshape(-1)
        bad = [i for i, x in enumerate(vec) if not math.isfinite(float(x))]
        if bad:
            names = ("acceleration", "steering") if vec.size == 2 else ("action",)
            shown = ", ".join(
                f"{names[min(i, len(names) - 1)]}[{i}]={float(vec[i])!r}" for i in bad
            )
            raise ActionError(f"action {action!r} has non-finite entries: {shown}")
        return vec

    def _index(self, action: Any) -> int:
        n = int(self.action_space.n)
        arr = np.asarray(action)
        if arr.size != 1:
            raise ActionError(f"action {action!r} must be one index in 0..{n - 1}")
        value = arr.reshape(-1)[0]
        if isinstance(value, (float, np.floating)):
            if not math.isfinite(float(value)) or float(value) != int(value):
                raise ActionError(f"action {action!r} must be an integer index in 0..{n - 1}")
        try:
            idx = int(value)
        except (TypeError, ValueError):
            raise ActionError(f"action {action!r} must be an integer index in 0..{n - 1}") from None
        if not 0 <= idx < n:
            raise ActionError(f"action {action!r} is out of range 0..{n - 1}")
        return idx

    # -- info -------------------------------------------------------------------------------------
    def _report(self, action: Any, ego: Any, hook: _FrameHook) -> dict[str, Any]:
        frames = hook.frames
        live = [f for f in frames if not f["crashed"]]
        total = [f["intervention"] for f in live] or [0.0]
        cbf = [f["cbf_intervention"] for f in live] or [0.0]
        last = frames[-1] if frames else None
        if last is not None:
            reference = self._shaped(last["reference"])
            filtered = self._shaped(last["filtered_action"])
        else:  # pragma: no cover - every step simulates at least one frame
            reference = filtered = self._shaped([0.0, 0.0])
        neighbours = []
        dec = ego.last_decision if hook.decided else None
        if dec is not None:
            for k, i in enumerate(dec.ids):
                neighbours.append({
                    "id": int(i), "alpha": float(dec.alpha[k]),
                    "alpha_next": float(dec.alpha_next[k]), "trust": float(dec.rho[k]),
                    "h": float(dec.h[k]),
                })  # fmt: skip
        if isinstance(action, np.ndarray):
            action = action.copy()
        return {
            "filter": self.filter,
            "controller": self.mode,
            "route_steering": bool(hook.route_steering and not self._kind == "meta"),
            "action": action,
            "reference": reference,
            "filtered_action": filtered,
            "intervention_mean": float(np.mean(total)),
            "intervention_max": float(np.max(total)),
            "cbf_intervention_mean": float(np.mean(cbf)),
            "cbf_intervention_max": float(np.max(cbf)),
            "qp_status": last["qp_status"] if last is not None else "none",
            "fallback_frames": sum(f["qp_status"] == "fallback" for f in frames),
            "relaxed_frames": sum(f["qp_status"] == "relaxed" for f in frames),
            "frames": frames,
            "neighbours": neighbours,
        }

    def _shaped(self, vec2: list[float]) -> np.ndarray:
        """Normalised [a, steering] in the action's shape (continuous) or as a pair (others)."""
        if self._kind == "continuous":
            return self._norm.as_action(np.asarray(vec2))
        return np.asarray(vec2, dtype=np.float32)


def register_rl_envs() -> None:
    """Register :data:`RL_ENV_IDS` with gymnasium (idempotent: skips IDs already registered).

    Each is the scenario env with ``config={"action_mode": "reference"}`` (its default action is
    highway-env's ContinuousAction ``[a, steering]``) and :class:`TrustCBFSafetyFilter`
    (``controller="trust-road"``) added by ``additional_wrappers``, so ``env.unwrapped`` is the plain
    scenario env and ``gym.make(env.spec)`` rebuilds the same stack. Other filter settings: wrap
    the plain ID, e.g. ``TrustCBFSafetyFilter(gym.make("trustcbf/merge-v0"), filter=False)``.
    """
    from gymnasium.envs.registration import register, registry

    from trustcbf_highway.scenarios.registry import ENTRY_POINTS

    wrapper = TrustCBFSafetyFilter.wrapper_spec(
        controller=DEFAULT_FILTER_CONTROLLER, alpha=None, filter=True,
        meta_acceleration_mps2=DEFAULT_META_ACCELERATION_MPS2,
    )  # fmt: skip
    for env_id, base_id in RL_ENV_IDS.items():
        if env_id in registry:
            continue
        register(
            id=env_id,
            entry_point=ENTRY_POINTS[base_id],
            kwargs={"config": {"action_mode": "reference"}},
            additional_wrappers=(wrapper,),
        )


# Idempotent registration (the package's register_envs skips these IDs while this module is
# still being imported, when importing it is what first imported gymnasium).
register_rl_envs()
