"""Per-step records and per-episode metrics of trust-CBF episodes.

Data flows one way (docs/design.md §4): the per-step ``info["trustcbf"]`` dicts of an episode
(``docs/contracts.md``) → :func:`step_records` (two tidy frames) → :func:`episode_metrics` (one row
per episode and ego) → benchmark tables. Every metric is one small named function registered in
:data:`EPISODE_METRICS`, with a one-line definition and unit in :data:`METRIC_DOCS` (the README and
the reports print that table); column names carry their unit (``min_ttc_s``, ``solve_time_us_p99``).

The per-step records live in :mod:`~trustcbf_highway.analysis.records`, the interaction
tables (and their definitions) in :mod:`~trustcbf_highway.analysis.interactions`; both are
re-exported here.

Definitions chosen here (where the design left a choice)
---------------------------------------------------------
* **Time.** ``t_s`` is the simulation time at the *end* of a policy step (``info["trustcbf"]
  ["time_s"]``); an episode starts at ``t = 0``, so ``time_to_goal_s`` is the ``t_s`` of the first
  step with ``goal_reached``.
* **Intervention.** ``intervention_mean`` is the mean over steps of ``‖u − u_ref‖₂`` with
  ``u = (a [m/s²], ω [rad/s])`` taken as plain numbers (no weighting, mixed units): 1 m/s² of
  braking and 1 rad/s of yaw rate count the same. Both inputs are the applied/reference inputs of the
  last simulation frame of the step.
* **Jerk.** ``mean_abs_jerk_mps3`` is the mean of ``|Δa / Δt|`` over consecutive policy steps (the
  first step has no predecessor and contributes nothing).
* **Stuck.** ``stuck`` is true when the ego drove slower than :data:`STUCK_SPEED_MPS` for at least
  :data:`STUCK_DURATION_S` in a row (``steps × dt_s``) before reaching its goal and before crashing.

Timing metrics (``solve_time_us_*``) are the only ones that are not determined by the episode seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.interactions import (
    _TARGET_SIGN,
    DEFAULT_AGGR_THRESHOLD,
    DEFAULT_COOP_THRESHOLD,
    HARM_BRAKE_MPS2,
    ONSET_WINDOW_S,
    classify_interactions,
    confusion_matrix,
    harm_table,
    interaction_table,
    scene_trust_counts,
)
from trustcbf_highway.analysis.records import (
    EGO_STEP_DTYPES,
    PAIR_STEP_DTYPES,
    TRAFFIC_LABELS,
    cast_frame,
    step_records,
)
from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import BenchmarkError, ConfigError

STUCK_SPEED_MPS = 0.5  # [m/s] below this the ego counts as standing
STUCK_DURATION_S = 3.0  # [s] standing this long (without goal) makes the episode `stuck`
INFEASIBLE_QP_STATUSES = ("relaxed", "fallback")

__all__ = [
    "TRAFFIC_LABELS",
    "STUCK_SPEED_MPS",
    "STUCK_DURATION_S",
    "ONSET_WINDOW_S",
    "DEFAULT_COOP_THRESHOLD",
    "DEFAULT_AGGR_THRESHOLD",
    "INFEASIBLE_QP_STATUSES",
    "EGO_STEP_DTYPES",
    "PAIR_STEP_DTYPES",
    "METRIC_DTYPES",
    "EPISODE_METRICS",
    "METRIC_DOCS",
    "EgoEpisode",
    "step_records",
    "episode_metrics",
    "interaction_table",
    "classify_interactions",
    "confusion_matrix",
    "scene_trust_counts",
    "HARM_BRAKE_MPS2",
    "harm_table",
    "cast_frame",
    "DERIVED_METRIC_DOCS",
    "with_derived_metrics",
]


# -- one ego in one episode ------------------------------------------------------------------
@dataclass
class EgoEpisode:
    """One ego's records in one episode: the argument of every metric function.

    Attributes
    ----------
    episode, ego
        Identifiers.
    steps : DataFrame
        This ego's rows of ``ego_steps``, sorted by ``t_s``.
    pairs : DataFrame
        This ego's rows of ``pair_steps``.
    dt_s : float
        Policy step [s].
    """

    episode: Any
    ego: int
    steps: pd.DataFrame
    pairs: pd.DataFrame
    dt_s: float

    @cached_property
    def interactions(self) -> pd.DataFrame:
        """This ego's rows of :func:`interaction_table` (default thresholds)."""
        return interaction_table(self.pairs)

    def column(self, name: str) -> np.ndarray:
        """A float column of ``steps`` as an array."""
        return self.steps[name].to_numpy(dtype=float, na_value=np.nan)

    def first_crash(self) -> pd.Series | None:
        """The first step row with ``crashed``, or ``None``."""
        crashed = self.steps["crashed"].to_numpy(dtype=bool)
        if not crashed.any():
            return None
        return self.steps.iloc[int(np.argmax(crashed))]


def _nanmin(values: pd.Series) -> float:
    arr = values.to_numpy(dtype=float, na_value=np.nan)
    arr = arr[~np.isnan(arr)]
    return float(arr.min()) if arr.size else math.nan


def _nanmean(arr: np.ndarray) -> float:
    arr = arr[~np.isnan(arr)]
    return float(arr.mean()) if arr.size else math.nan


# -- the metrics ---------------------------------------------------------------------------------
def collided(ep: EgoEpisode) -> bool:
    """The ego crashed at some step."""
    return bool(ep.steps["crashed"].any())


def collision_label(ep: EgoEpisode) -> str | None:
    """Label of what the ego first crashed into (``"obstacle"`` for static objects)."""
    row = ep.first_crash()
    if row is None:
        return None
    label = row["collision_label"]
    return None if pd.isna(label) else str(label)


def ego_at_fault(ep: EgoEpisode) -> bool | None:
    """Whether the ego was at fault in its first crash (None without crash or verdict)."""
    row = ep.first_crash()
    if row is None or pd.isna(row["ego_at_fault"]):
        return None
    return bool(row["ego_at_fault"])


def _first_flag(ep: EgoEpisode, column: str) -> str | None:
    if column not in ep.steps.columns:  # records written before the column existed
        return None
    values = ep.steps[column].dropna()
    return str(values.iloc[0]) if len(values) else None


def failure(ep: EgoEpisode) -> str | None:
    """How the episode failed without a crash: ``"wrong_way"`` / ``"off_road"`` for > 1 s; None."""
    return _first_flag(ep, "failure")


def success(ep: EgoEpisode) -> bool:
    """Goal reached, and no crash and no failure (wrong way / off road) in the episode."""
    return bool(ep.steps["goal_reached"].any()) and not collided(ep) and failure(ep) is None


def blocked_by(ep: EgoEpisode) -> str | None:
    """Why the ego's path was blocked before its goal: ``"wreck"``, ``"gridlock"`` or None."""
    return _first_flag(ep, "blocked_by")


def traffic_collisions(ep: EgoEpisode) -> float | int:
    """Traffic–traffic crashes in the episode [count] (the last step's running count; NA if
    the records do not have it)."""
    if "traffic_collisions" not in ep.steps.columns:
        return pd.NA  # type: ignore[return-value]
    counts = ep.steps["traffic_collisions"].dropna()
    return int(counts.max()) if len(counts) else pd.NA  # type: ignore[return-value]


def time_to_goal_s(ep: EgoEpisode) -> float:
    """Simulation time of the first step with the goal reached [s]; NaN if never."""
    reached = ep.steps["goal_reached"].to_numpy(dtype=bool)
    return float(ep.steps["t_s"].iloc[int(np.argmax(reached))]) if reached.any() else math.nan


def min_h(ep: EgoEpisode) -> float:
    """Smallest barrier value h over the relevant neighbours and steps; NaN without any.

    Relevant = the cars the ego's barriers act on (all but those directly behind it in its lane,
    which the ego cannot act on); the same rule for every controller, so that ``idm`` and
    ``none`` are scored on the same pairs as the CBF controllers."""
    return _nanmin(_relevant_pairs(ep)["h"])


def min_h0(ep: EgoEpisode) -> float:
    """Smallest position barrier h0 of the ego's safety ellipse over the relevant neighbours and
    steps; < 0 = a car's centre came inside the ellipse (a margin, not contact). NaN without any
    neighbour, or for records written before the ``h0`` column existed.

    ``min_h`` (the high-order h = ḣ0 + κ h0) can be < 0 with h0 > 0 — the car approached faster
    than κ h0 allows — which the CBF-QP bounds; ``min_h0`` says how close cars actually came."""
    pairs = _relevant_pairs(ep)
    return _nanmin(pairs["h0"]) if "h0" in pairs.columns else math.nan


def _relevant_pairs(ep: EgoEpisode) -> pd.DataFrame:
    """The pair steps of the cars the ego's barriers act on (``relevant``; all when unknown)."""
    pairs = ep.pairs
    if "relevant" in pairs.columns:
        pairs = pairs[pairs["relevant"].to_numpy(dtype=bool)]
    return pairs


def min_ttc_s(ep: EgoEpisode) -> float:
    """Smallest time to collision over neighbours and steps [s] (inf: never closing)."""
    return _nanmin(ep.pairs["ttc_s"])


def min_gap_m(ep: EgoEpisode) -> float:
    """Smallest gap to any neighbour [m]."""
    return _nanmin(ep.pairs["gap_m"])


def mean_speed_mps(ep: EgoEpisode) -> float:
    """Mean ego speed over steps [m/s]."""
    return _nanmean(ep.column("speed_mps"))


def intervention_mean(ep: EgoEpisode) -> float:
    """Mean ‖u − u_ref‖₂ over steps, u = (a [m/s²], ω [rad/s]) unweighted (mixed units)."""
    da = ep.column("a_mps2") - ep.column("a_ref_mps2")
    dw = ep.column("omega_radps") - ep.column("omega_ref_radps")
    return _nanmean(np.hypot(da, dw))


def mean_abs_jerk_mps3(ep: EgoEpisode) -> float:
    """Mean |Δa/Δt| over consecutive steps [m/s³]; NaN with fewer than two steps."""
    a, t = ep.column("a_mps2"), ep.column("t_s")
    if a.size < 2:
        return math.nan
    da, dt = np.diff(a), np.diff(t)
    ok = dt > 0
    return _nanmean(np.abs(da[ok] / dt[ok]))


def qp_infeasible_steps(ep: EgoEpisode) -> int:
    """Steps whose QP was infeasible as posed (status "relaxed" or "fallback")."""
    return int(ep.steps["qp_status"].isin(INFEASIBLE_QP_STATUSES).sum())


def fallback_steps(ep: EgoEpisode) -> int:
    """Steps on which the controller used its fallback (brake) input."""
    return int(ep.steps["fallback"].sum())


def nonfinite_inputs(ep: EgoEpisode) -> int:
    """Neighbour readings with a NaN/inf the controller met in the episode (each cost one
    fallback frame); the per-step column is the running count, so this is its last value."""
    col = ep.steps["nonfinite_inputs"]
    return int(col.max()) if len(col) else 0


def stuck(ep: EgoEpisode) -> bool:
    """Slower than 0.5 m/s for ≥ 3 s in a row, before goal and crash (a deadlock)."""
    slow = (
        (ep.column("speed_mps") < STUCK_SPEED_MPS)
        & ~ep.steps["goal_reached"].to_numpy(dtype=bool)
        & ~ep.steps["crashed"].to_numpy(dtype=bool)
    )
    need = STUCK_DURATION_S / ep.dt_s - 1e-6  # float slack: 3 / 0.1 = 29.999...
    run = 0
    for s in slow:
        run = run + 1 if s else 0
        if run >= need:
            return True
    return False


def _last_count(ep: EgoEpisode, name: str) -> Any:
    if name not in ep.steps.columns:
        return pd.NA
    col = ep.steps[name].dropna()
    return int(col.max()) if len(col) else pd.NA


def stalls(ep: EgoEpisode) -> Any:
    """Stalls the tactical layer's liveness guard detected and broke (NA without the layer)."""
    return _last_count(ep, "stalls")


def path_fallbacks(ep: EgoEpisode) -> Any:
    """Car-frames the tactical layer had no lane/path for (footprint backstop only; NA without
    the layer)."""
    return _last_count(ep, "path_fallbacks")


def solve_time_us_p50(ep: EgoEpisode) -> float:
    """Median controller decision time [µs]."""
    t = ep.column("solve_time_us")
    t = t[~np.isnan(t)]
    return float(np.percentile(t, 50)) if t.size else math.nan


def solve_time_us_p99(ep: EgoEpisode) -> float:
    """99th percentile of the controller decision time [µs] (linear interpolation)."""
    t = ep.column("solve_time_us")
    t = t[~np.isnan(t)]
    return float(np.percentile(t, 99)) if t.size else math.nan


def _sign_accuracy(inter: pd.DataFrame) -> float:
    inter = inter[inter["label"].isin(tuple(_TARGET_SIGN)) & np.isfinite(inter["mean_rho"])]
    if not len(inter):
        return math.nan
    target = inter["label"].map(_TARGET_SIGN).to_numpy(dtype=float)
    return float(np.mean(np.sign(inter["mean_rho"].to_numpy(dtype=float)) == target))


def trust_accuracy(ep: EgoEpisode) -> float:
    """Fraction of cooperative/aggressive interactions whose mean ρ has the label's sign."""
    return _sign_accuracy(ep.interactions)


def trust_accuracy_acted(ep: EgoEpisode) -> float:
    """trust_accuracy over the interactions whose behaviour acted on its intent."""
    inter = ep.interactions
    return _sign_accuracy(inter[inter["acted"]])


def trust_false_alarm_indifferent(ep: EgoEpisode) -> float:
    """Fraction of indifferent interactions with mean ρ < 0 (taken as aggressive)."""
    inter = ep.interactions
    inter = inter[(inter["label"] == "indifferent") & np.isfinite(inter["mean_rho"])]
    if not len(inter):
        return math.nan
    return float(np.mean(inter["mean_rho"].to_numpy(dtype=float) < 0))


def time_to_classify_s(ep: EgoEpisode) -> float:
    """Mean time until the running-mean ρ sign matches the label for good [s]."""
    inter = ep.interactions
    t = inter.loc[inter["label"].isin(tuple(_TARGET_SIGN)), "time_to_classify_s"]
    return _nanmean(t.to_numpy(dtype=float))


MetricFn = Callable[[EgoEpisode], Any]

#: name -> function of one :class:`EgoEpisode`; :func:`episode_metrics` computes them in this order.
#: Add your own by registering a function here and a line in :data:`METRIC_DOCS`.
EPISODE_METRICS: dict[str, MetricFn] = {
    "collided": collided,
    "collision_label": collision_label,
    "ego_at_fault": ego_at_fault,
    "success": success,
    "failure": failure,
    "blocked_by": blocked_by,
    "traffic_collisions": traffic_collisions,
    "time_to_goal_s": time_to_goal_s,
    "min_h": min_h,
    "min_h0": min_h0,
    "min_ttc_s": min_ttc_s,
    "min_gap_m": min_gap_m,
    "mean_speed_mps": mean_speed_mps,
    "intervention_mean": intervention_mean,
    "mean_abs_jerk_mps3": mean_abs_jerk_mps3,
    "qp_infeasible_steps": qp_infeasible_steps,
    "fallback_steps": fallback_steps,
    "nonfinite_inputs": nonfinite_inputs,
    "stuck": stuck,
    "stalls": stalls,
    "path_fallbacks": path_fallbacks,
    "solve_time_us_p50": solve_time_us_p50,
    "solve_time_us_p99": solve_time_us_p99,
    "trust_accuracy": trust_accuracy,
    "trust_accuracy_acted": trust_accuracy_acted,
    "trust_false_alarm_indifferent": trust_false_alarm_indifferent,
    "time_to_classify_s": time_to_classify_s,
}

#: name -> one-line definition with unit (for the README and reports).
METRIC_DOCS: dict[str, str] = {
    "collided": "the ego crashed (bool)",
    "collision_label": "label of what the ego first crashed into; 'obstacle' = static object",
    "ego_at_fault": "the ego was at fault in its first crash (bool; NA without crash)",
    "success": "goal reached (at the intersection: the ego's own exit) and no crash or failure (bool)",
    "failure": "'wrong_way' (on lanes only against their direction) or 'off_road' (on no lane) "
    "for > 1 s, which ends the episode; None otherwise",
    "blocked_by": "'wreck' (crashed traffic on the ego's remaining route within 30 m) or "
    "'gridlock' (traffic not acting toward the ego standing < 0.5 m/s for >= 3 s in the conflict "
    "zone on its path) before its goal; None = winnable episode",
    "traffic_collisions": "traffic-traffic crashes in the episode [count]",
    "time_to_goal_s": "simulation time when the goal was first reached [s]; NaN if never",
    "min_h": "smallest barrier value h (high-order: h = dh0/dt + kappa h0) over relevant neighbours and steps [m/s for the road ellipse]; < 0 = violated",
    "min_h0": "smallest position barrier h0 = r^T M r - 1 of the ego's safety ellipse over relevant neighbours and steps [-]; < 0 = a car's centre came inside the ellipse (a margin breach, not contact: see collided)",
    "min_ttc_s": "smallest time to collision over neighbours and steps [s]; inf = never closing",
    "min_gap_m": "smallest gap to any neighbour [m]",
    "mean_speed_mps": "mean ego speed [m/s]",
    "intervention_mean": "mean ||u - u_ref|| over steps, u = (a [m/s^2], omega [rad/s]) unweighted",
    "mean_abs_jerk_mps3": "mean |da/dt| between consecutive policy steps [m/s^3]",
    "qp_infeasible_steps": "steps whose QP was infeasible as posed (status relaxed/fallback) [count]",
    "fallback_steps": "steps on which the controller fell back to braking [count]",
    "nonfinite_inputs": "neighbour readings with NaN/inf met by the controller (each made that "
    "simulation frame fall back, memory untouched) [count of readings over all frames]",
    "stuck": "slower than 0.5 m/s for >= 3 s in a row before goal and crash (bool)",
    "stalls": "stalls (slower than 0.5 m/s > 2 s, no car able to arrive first) the tactical "
    "layer's liveness guard detected and broke [count]; NA without the layer",
    "path_fallbacks": "car-frames the tactical layer found no lane/path for (backstop only) "
    "[count]; NA without the layer",
    "solve_time_us_p50": "median controller decision time [us] (not seed-determined)",
    "solve_time_us_p99": "99th percentile controller decision time [us] (not seed-determined)",
    "trust_accuracy": "fraction of cooperative/aggressive interactions with sign(mean rho) "
    "matching the label (coop > 0, aggr < 0)",
    "trust_accuracy_acted": "trust_accuracy over interactions whose behaviour acted on its intent",
    "trust_false_alarm_indifferent": "fraction of indifferent interactions with mean rho < 0",
    "time_to_classify_s": "mean time from an interaction's first step until the running mean of "
    "rho has the label's sign for good [s] (correct coop/aggr interactions)",
}

#: name -> dtype of the metric columns (nullable so that failed episodes can hold NA).
METRIC_DTYPES: dict[str, str | None] = {
    "collided": "boolean",
    "collision_label": "object",
    "ego_at_fault": "boolean",
    "success": "boolean",
    "failure": "object",
    "blocked_by": "object",
    "traffic_collisions": "Int64",
    "time_to_goal_s": "float64",
    "min_h": "float64",
    "min_h0": "float64",
    "min_ttc_s": "float64",
    "min_gap_m": "float64",
    "mean_speed_mps": "float64",
    "intervention_mean": "float64",
    "mean_abs_jerk_mps3": "float64",
    "qp_infeasible_steps": "Int64",
    "fallback_steps": "Int64",
    "nonfinite_inputs": "Int64",
    "stuck": "boolean",
    "stalls": "Int64",
    "path_fallbacks": "Int64",
    "solve_time_us_p50": "float64",
    "solve_time_us_p99": "float64",
    "trust_accuracy": "float64",
    "trust_accuracy_acted": "float64",
    "trust_false_alarm_indifferent": "float64",
    "time_to_classify_s": "float64",
}


def _infer_dt(t_s: np.ndarray) -> float:
    dt = np.diff(np.unique(t_s))
    if not dt.size:
        raise BenchmarkError("dt_s is needed for an episode with a single step")
    return float(np.median(dt))


def episode_metrics(
    ego_steps: pd.DataFrame,
    pair_steps: pd.DataFrame,
    dt_s: float | None = None,
    *,
    metrics: Sequence[str] | None = None,
) -> pd.DataFrame:
    """One row per (episode, ego) with every metric of :data:`EPISODE_METRICS`.

    Parameters
    ----------
    ego_steps, pair_steps
        The frames of :func:`step_records` (any number of episodes).
    dt_s
        Policy step [s] (``1 / policy_frequency``); inferred from ``t_s`` when ``None``.
    metrics
        Names to compute (default: all, in registry order).

    Returns
    -------
    DataFrame
        Columns ``episode, ego`` and one per metric (dtypes :data:`METRIC_DTYPES`), in the order
        the (episode, ego) pairs first appear in ``ego_steps``.
    """
    names = list(EPISODE_METRICS) if metrics is None else list(metrics)
    for name in names:
        if name not in EPISODE_METRICS:
            raise ConfigError(f"unknown metric {name!r}{did_you_mean(name, EPISODE_METRICS)}")
    if dt_s is not None and not (dt_s > 0 and math.isfinite(dt_s)):
        raise ConfigError(f"dt_s must be a positive number of seconds, got {dt_s!r}")
    pair_groups = (
        {k: g for k, g in pair_steps.groupby(["episode", "ego"], sort=False)}
        if len(pair_steps)
        else {}
    )
    empty_pairs = pair_steps.iloc[0:0]
    rows = []
    for (episode, ego), steps in ego_steps.groupby(["episode", "ego"], sort=False):
        steps = steps.sort_values("t_s", kind="stable")
        ep = EgoEpisode(
            episode=episode,
            ego=int(ego),
            steps=steps,
            pairs=pair_groups.get((episode, ego), empty_pairs),
            dt_s=dt_s if dt_s is not None else _infer_dt(steps["t_s"].to_numpy(dtype=float)),
        )
        row: dict[str, Any] = {"episode": episode, "ego": int(ego)}
        for name in names:
            row[name] = EPISODE_METRICS[name](ep)
        rows.append(row)
    frame = pd.DataFrame(rows, columns=["episode", "ego", *names])
    return cast_frame(frame, {"ego": "int64", **{n: METRIC_DTYPES.get(n) for n in names}})


#: Derived per-episode columns the report adds (name -> definition with unit).
DERIVED_METRIC_DOCS: dict[str, str] = {
    "at_fault_collision": "the ego crashed and was at fault in its first crash (bool)",
    "failed": "the episode ended in a failure (wrong_way / off_road) (bool)",
    "winnable": "the ego's path was never blocked (blocked_by is None) (bool)",
    "success_winnable": "success over the winnable episodes only (bool; NA when blocked)",
}


def with_derived_metrics(episodes: pd.DataFrame) -> pd.DataFrame:
    """``episodes`` plus the columns of :data:`DERIVED_METRIC_DOCS` (when their inputs exist)."""
    out = episodes.copy()
    if {"collided", "ego_at_fault"} <= set(out.columns):
        collided = out["collided"].astype("boolean")
        at_fault = out["ego_at_fault"].astype("boolean").fillna(False)
        derived = (collided & at_fault).astype("boolean")
        derived[collided.isna().to_numpy()] = pd.NA  # unknown, not "no at-fault crash"
        if "error" in out.columns:
            derived[out["error"].notna().to_numpy()] = pd.NA
        out["at_fault_collision"] = derived
    errored = out["error"].notna().to_numpy() if "error" in out.columns else None
    if "failure" in out.columns:
        failed = out["failure"].notna().astype("boolean")
        if errored is not None:
            failed[errored] = pd.NA
        out["failed"] = failed
    if "blocked_by" in out.columns:
        winnable = out["blocked_by"].isna().astype("boolean")
        if errored is not None:
            winnable[errored] = pd.NA
        out["winnable"] = winnable
        if "success" in out.columns:
            out["success_winnable"] = (
                out["success"]
                .astype("boolean")
                .where(winnable.fillna(False).to_numpy(dtype=bool), pd.NA)
            )
    return out
