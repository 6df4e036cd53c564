"""The wrapper: :class:`TrustCBFSafetyFilter` between any policy and the road (docs/safety_filter.md)."""

from __future__ import annotations

import itertools
import math
from typing import Any

import gymnasium as gym
import numpy as np

from trustcbf_highway.errors import ConfigError, TrustCBFError
from trustcbf_highway.safety_filter.frames import (
    _change_lane,
    _FrameHook,
    _meta_reference,
    _Normaliser,
)
from trustcbf_highway.safety_filter.vocabulary import (
    DEFAULT_FILTER_CONTROLLER,
    DEFAULT_META_ACCELERATION_MPS2,
    _filter_controller,
)


class ActionError(TrustCBFError, ValueError):
    """An action passed to the safety filter is not usable (NaN/inf, wrong shape or index)."""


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
    With the filter on, where the ego's profile lets the route steer (``EgoProfile.route_steers``:
    the intersection) the policy's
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
                    old.speed, route=None, scenario="highway",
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
        profile = getattr(ego, "profile", None)
        route = self.filter and bool(getattr(profile, "route_steers", False))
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
