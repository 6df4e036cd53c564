"""Per-step records and per-episode metrics of trust-CBF episodes.

Data flows one way (docs/design.md §4): the per-step ``info["trustcbf"]`` dicts of an episode
(``docs/contracts.md``) → :func:`step_records` (two tidy frames) → :func:`episode_metrics` (one row
per episode and ego) → benchmark tables. Every metric is one small named function registered in
:data:`EPISODE_METRICS`, with a one-line definition and unit in :data:`METRIC_DOCS` (the README and
the reports print that table); column names carry their unit (``min_ttc_s``, ``solve_time_us_p99``).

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
* **Interactions.** An *interaction* is all steps of one (episode, ego, neighbour) pair. Its trust
  is the mean of ρ over those steps (NaN values — the ``"idm"``/``"none"`` controllers — ignored; an
  interaction with no finite ρ takes part in no trust metric). The episode metrics judge the
  **sign** of that mean against the ground-truth label: cooperative ↔ ρ > 0, aggressive ↔ ρ < 0
  (ρ = 0 matches neither). :func:`classify_interactions` instead predicts three classes with a dead
  band (:data:`DEFAULT_COOP_THRESHOLD`, :data:`DEFAULT_AGGR_THRESHOLD`).
* **Time to classify.** For one cooperative/aggressive interaction: the time from its first step to
  the step from which the sign of the running mean of ρ matches the label and stays so until the
  interaction ends (0 if it matches from the first step). Interactions whose final sign is wrong never
  classified and are left out; ``time_to_classify_s`` is the mean over the others (those counted as
  correct by ``trust_accuracy``).
* **Onset window.** ``correct_within_2s`` (per interaction, :func:`classify_interactions`) is the
  estimator's verdict 2 s after the onset: the ρ of the last step with ``onset_s ≤ t_s ≤ onset_s +
  2 s`` (``onset_s`` = the first step the neighbour's behaviour acted on its intent), put through
  the same thresholds, must give the label (if the interaction ends earlier, its last step counts). It is NA for interactions that never acted, so that scores are taken where the
  behaviour could be told from an indifferent car at all (docs/design.md §9).
  ``correct_within_2s_of_attack`` is the same verdict from the onset of the *decisive* phase
  (``attack_onset_s``: the first ``attacking`` step, see ``vehicles/behaviors.py``): for a cut-in
  its lane change rather than the speed adjustment before it, for a brake-check its braking, for a
  fake-yield its acceleration. Set-up phases are, by design, what a cooperative or indifferent
  driver does too; both verdicts are reported. For cooperative cars the two are the same.
* **Flagged before harm.** For an aggressive interaction that reached its decisive phase
  (:func:`harm_table`): *harm* is the first step from ``attack_onset_s`` on at which the ego brakes
  harder than :data:`HARM_BRAKE_MPS2` (applied ``a_mps2 < −2``) or the pair reaches its closest
  approach (the smallest finite ``gap_m`` from the onset on), whichever comes first. The car is
  *flagged before harm* when ρ of the last step before that moment (any step of the interaction,
  set-up included) is below :data:`DEFAULT_AGGR_THRESHOLD` (−0.1); with no step before it, it was
  not. The ego's braking is not attributed to the car: any hard braking from the onset on counts.

Timing metrics (``solve_time_us_*``) are the only ones that are not determined by the episode seed.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import BenchmarkError, ConfigError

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

TRAFFIC_LABELS = ("cooperative", "aggressive", "indifferent")
_TARGET_SIGN = {"cooperative": 1.0, "aggressive": -1.0}

STUCK_SPEED_MPS = 0.5  # [m/s] below this the ego counts as standing
STUCK_DURATION_S = 3.0  # [s] standing this long (without goal) makes the episode `stuck`
ONSET_WINDOW_S = 2.0  # [s] evidence window after a behaviour's onset for `correct_within_2s`
HARM_BRAKE_MPS2 = 2.0  # [m/s²] ego braking harder than this counts as harm (`harm_table`)
# Dead band of the three-class prediction: ρ ∈ [-1, 1] for the default trust maps, and a mean |ρ|
# below 0.1 is what a car gets that gave no evidence either way.
DEFAULT_COOP_THRESHOLD = 0.1
DEFAULT_AGGR_THRESHOLD = -0.1
INFEASIBLE_QP_STATUSES = ("relaxed", "fallback")
_TIME_EPS_S = 1e-9

# Column name -> dtype of the two step frames. "object" = Python objects with None for missing
# (labels and statuses: the same on pandas 2 and 3 and after a CSV round trip); None = leave the
# column as it is (the episode id, whatever its type).
EGO_STEP_DTYPES: dict[str, str | None] = {
    "episode": None,
    "ego": "int64",
    "t_s": "float64",
    "x_m": "float64",
    "y_m": "float64",
    "heading_rad": "float64",
    "speed_mps": "float64",
    "a_mps2": "float64",
    "omega_radps": "float64",
    "a_ref_mps2": "float64",
    "omega_ref_radps": "float64",
    "qp_status": "object",
    "solve_time_us": "float64",
    "fallback": "bool",
    "slack": "float64",
    "nonfinite_inputs": "int64",
    "goal_reached": "bool",
    "crashed": "bool",
    "collision_with": "Int64",
    "collision_label": "object",
    "ego_at_fault": "boolean",
    "controller": "object",
    "stalls": "Int64",
    "path_fallbacks": "Int64",
    "failure": "object",
    "blocked_by": "object",
    "traffic_collisions": "Int64",
}
PAIR_STEP_DTYPES: dict[str, str | None] = {
    "episode": None,
    "ego": "int64",
    "t_s": "float64",
    "neighbour": "int64",
    "label": "object",
    "h": "float64",
    "alpha": "float64",
    "rho": "float64",
    "rho_d": "float64",
    "rho_theta": "float64",
    "d": "float64",
    "gap_m": "float64",
    "ttc_s": "float64",
    "acting": "bool",
    "attacking": "bool",
    "relevant": "bool",
    "behavior": "object",
}


#: Columns added after records were first written, and the column whose value they take where
#: older records (read back or concatenated on resume) lack them: a missing ``attacking`` is
#: ``acting`` (the decisive-phase onset of an older record is its acting onset).
_FILL_FROM = {"attacking": "acting"}


def cast_frame(frame: pd.DataFrame, dtypes: Mapping[str, str | None]) -> pd.DataFrame:
    """Return ``frame`` with the columns of ``dtypes`` cast (those mapped to ``None`` untouched;
    ``"object"`` columns hold Python objects with ``None`` for missing values). Missing values of
    a column of :data:`_FILL_FROM` are taken from its source column first (a NaN would otherwise
    cast to ``True``)."""
    for c, source in _FILL_FROM.items():
        if c in dtypes and source in frame.columns:
            if c not in frame.columns:
                frame = frame.assign(**{c: frame[source]})
            elif frame[c].isna().any():
                frame = frame.assign(**{c: frame[c].where(frame[c].notna(), frame[source])})
    casts = {c: t for c, t in dtypes.items() if t not in (None, "object") and c in frame.columns}
    out = frame.astype(casts) if casts else frame.copy()
    for c, t in dtypes.items():
        if t == "object" and c in out.columns:
            col = out[c].astype(object)
            out[c] = col.where(col.notna(), None)
    return out


def _nan(x: Any) -> float:
    return math.nan if x is None else float(x)


def _count(x: Any) -> Any:
    """A cumulative counter of the step info (``pd.NA`` when the ego does not report it)."""
    return pd.NA if x is None else int(x)


def _pair(u: Any) -> tuple[float, float]:
    if u is None:
        return math.nan, math.nan
    return _nan(u[0]), _nan(u[1])


# -- per-step records --------------------------------------------------------------------------
def step_records(
    infos: Iterable[Mapping[str, Any]], episode_id: Any
) -> tuple[pd.DataFrame, pd.DataFrame]:
    """Flatten an episode's ``info["trustcbf"]`` dicts into two tidy frames.

    Parameters
    ----------
    infos
        One dict per ``env.step`` in step order: either ``info["trustcbf"]`` itself or the whole
        ``info`` holding it under ``"trustcbf"`` (``docs/contracts.md``).
    episode_id
        Value of the ``episode`` column (the runner uses the task key).

    Returns
    -------
    ego_steps : DataFrame
        One row per (step, ego); columns and dtypes :data:`EGO_STEP_DTYPES`. ``u``/``u_ref`` become
        ``a_mps2, omega_radps`` / ``a_ref_mps2, omega_ref_radps``.
    pair_steps : DataFrame
        One row per (step, ego, neighbour); columns :data:`PAIR_STEP_DTYPES`.

    Missing optional fields get NaN / ``None`` / ``False`` (``neighbours`` → none); a dict without
    ``time_s`` or ``egos``, or an ego entry without ``ego``, raises :class:`BenchmarkError`.
    """
    ego_cols: dict[str, list[Any]] = {c: [] for c in EGO_STEP_DTYPES}
    pair_cols: dict[str, list[Any]] = {c: [] for c in PAIR_STEP_DTYPES}
    for i, info in enumerate(infos):
        if "trustcbf" in info and "egos" not in info:
            info = info["trustcbf"]
        for key in ("time_s", "egos"):
            if key not in info:
                raise BenchmarkError(
                    f"step {i}: info['trustcbf'] has no {key!r} (see docs/contracts.md)"
                )
        t_s = float(info["time_s"])
        for entry in info["egos"]:
            if "ego" not in entry:
                raise BenchmarkError(f"step {i}: an entry of info['trustcbf']['egos'] has no 'ego'")
            ego = int(entry["ego"])
            a, omega = _pair(entry.get("u"))
            a_ref, omega_ref = _pair(entry.get("u_ref"))
            at_fault = entry.get("ego_at_fault")
            collision_with = entry.get("collision_with")
            row = {
                "episode": episode_id,
                "ego": ego,
                "t_s": t_s,
                "x_m": _nan(entry.get("x_m")),
                "y_m": _nan(entry.get("y_m")),
                "heading_rad": _nan(entry.get("heading_rad")),
                "speed_mps": _nan(entry.get("speed_mps")),
                "a_mps2": a,
                "omega_radps": omega,
                "a_ref_mps2": a_ref,
                "omega_ref_radps": omega_ref,
                "qp_status": entry.get("qp_status", "none"),
                "solve_time_us": _nan(entry.get("solve_time_us")),
                "fallback": bool(entry.get("fallback", False)),
                "slack": _nan(entry.get("slack")),
                "nonfinite_inputs": int(entry.get("nonfinite_inputs", 0)),
                "goal_reached": bool(entry.get("goal_reached", False)),
                "crashed": bool(entry.get("crashed", False)),
                "collision_with": None if collision_with is None else int(collision_with),
                "collision_label": entry.get("collision_label"),
                "ego_at_fault": None if at_fault is None else bool(at_fault),
                "controller": entry.get("controller"),
                "stalls": _count(entry.get("stalls")),
                "path_fallbacks": _count(entry.get("path_fallbacks")),
                "failure": entry.get("failure"),
                "blocked_by": entry.get("blocked_by"),
                "traffic_collisions": info.get("traffic_collisions"),
            }
            for c, v in row.items():
                ego_cols[c].append(v)
            for nb in entry.get("neighbours", ()):
                pair_cols["episode"].append(episode_id)
                pair_cols["ego"].append(ego)
                pair_cols["t_s"].append(t_s)
                pair_cols["neighbour"].append(int(nb["id"]))
                pair_cols["label"].append(nb.get("label"))
                for c in ("h", "alpha", "rho", "rho_d", "rho_theta", "d", "gap_m", "ttc_s"):
                    pair_cols[c].append(_nan(nb.get(c)))
                pair_cols["acting"].append(bool(nb.get("acting", False)))
                pair_cols["attacking"].append(bool(nb.get("attacking", False)))
                pair_cols["relevant"].append(bool(nb.get("relevant", True)))
                pair_cols["behavior"].append(nb.get("behavior"))
    ego_steps = cast_frame(pd.DataFrame(ego_cols), EGO_STEP_DTYPES)
    pair_steps = cast_frame(pd.DataFrame(pair_cols), PAIR_STEP_DTYPES)
    return ego_steps, pair_steps


# -- interactions --------------------------------------------------------------------------------
def _sign_matches(values: np.ndarray, label: str) -> np.ndarray:
    target = _TARGET_SIGN[label]
    return np.sign(values) == target  # NaN and 0 never match


def _predict(mean_rho: float, coop_threshold: float, aggr_threshold: float) -> str | None:
    if not math.isfinite(mean_rho):
        return None
    if mean_rho > coop_threshold:
        return "cooperative"
    if mean_rho < aggr_threshold:
        return "aggressive"
    return "indifferent"


def _interaction_row(
    t_s: np.ndarray,
    rho: np.ndarray,
    acting: np.ndarray,
    label: Any,
    coop_threshold: float,
    aggr_threshold: float,
    attacking: np.ndarray | None = None,
) -> dict[str, Any]:
    """Summarise one interaction (arrays sorted by time); see the module docstring."""
    finite = np.isfinite(rho)
    n_finite = int(finite.sum())
    mean_rho = float(rho[finite].mean()) if n_finite else math.nan
    time_to_classify = math.nan
    if label in _TARGET_SIGN and n_finite:
        counts = np.cumsum(finite)
        with np.errstate(invalid="ignore", divide="ignore"):
            running = np.cumsum(np.where(finite, rho, 0.0)) / counts
        running[-1] = mean_rho  # the same rounding as the interaction's sign everywhere else
        ok = _sign_matches(running, label)
        if ok[-1]:
            wrong = np.flatnonzero(~ok)
            first_ok = int(wrong[-1]) + 1 if wrong.size else 0
            time_to_classify = float(t_s[first_ok] - t_s[0])
    acted = bool(acting.any())
    onset, rho_window, correct = _onset_verdict(
        t_s, rho, finite, acting, label, coop_threshold, aggr_threshold
    )
    if attacking is None:
        attacking = acting
    attacked = bool(attacking.any())
    attack_onset, rho_attack, correct_attack = _onset_verdict(
        t_s, rho, finite, attacking, label, coop_threshold, aggr_threshold
    )
    return {
        "label": label,
        "n_steps": int(t_s.size),
        "first_t_s": float(t_s[0]),
        "mean_rho": mean_rho,
        "predicted": _predict(mean_rho, coop_threshold, aggr_threshold),
        "time_to_classify_s": time_to_classify,
        "acted": acted,
        "onset_s": onset,
        "rho_within_2s": rho_window,
        "correct_within_2s": correct,
        "attacked": attacked,
        "attack_onset_s": attack_onset,
        "rho_within_2s_of_attack": rho_attack,
        "correct_within_2s_of_attack": correct_attack,
    }


def _onset_verdict(
    t_s: np.ndarray,
    rho: np.ndarray,
    finite: np.ndarray,
    flags: np.ndarray,
    label: Any,
    coop_threshold: float,
    aggr_threshold: float,
) -> tuple[float, float, bool | None]:
    """Onset (first flagged step), ρ at the end of the onset window and its verdict (module
    docstring, "Onset window"); ``(nan, nan, None)`` if no step is flagged."""
    if not flags.any():
        return math.nan, math.nan, None
    onset = float(t_s[np.argmax(flags)])
    in_window = (t_s >= onset - _TIME_EPS_S) & (t_s <= onset + ONSET_WINDOW_S + _TIME_EPS_S)
    window = rho[in_window & finite]
    if not window.size:
        return onset, math.nan, None
    rho_window = float(window[-1])
    correct = None
    if label in TRAFFIC_LABELS:
        correct = _predict(rho_window, coop_threshold, aggr_threshold) == label
    return onset, rho_window, correct


_INTERACTION_DTYPES: dict[str, str | None] = {
    "episode": None,
    "ego": "int64",
    "neighbour": "int64",
    "label": "object",
    "behavior": "object",
    "n_steps": "int64",
    "first_t_s": "float64",
    "mean_rho": "float64",
    "predicted": "object",
    "time_to_classify_s": "float64",
    "acted": "bool",
    "onset_s": "float64",
    "rho_within_2s": "float64",
    "correct_within_2s": "boolean",
    "attacked": "bool",
    "attack_onset_s": "float64",
    "rho_within_2s_of_attack": "float64",
    "correct_within_2s_of_attack": "boolean",
}


def _check_thresholds(coop_threshold: float, aggr_threshold: float) -> None:
    if not (math.isfinite(coop_threshold) and math.isfinite(aggr_threshold)):
        raise ConfigError("classification thresholds must be finite numbers")
    if aggr_threshold > coop_threshold:
        raise ConfigError(
            f"aggr_threshold ({aggr_threshold}) must not exceed coop_threshold ({coop_threshold})"
        )


def interaction_table(
    pair_steps: pd.DataFrame,
    coop_threshold: float = DEFAULT_COOP_THRESHOLD,
    aggr_threshold: float = DEFAULT_AGGR_THRESHOLD,
) -> pd.DataFrame:
    """One row per (episode, ego, neighbour) interaction; the columns of
    :func:`classify_interactions` (which is this function under its public name)."""
    _check_thresholds(coop_threshold, aggr_threshold)
    rows = []
    if len(pair_steps):
        ordered = pair_steps.sort_values(["t_s"], kind="stable")
        for (episode, ego, neighbour), g in ordered.groupby(
            ["episode", "ego", "neighbour"], sort=False
        ):
            row = {"episode": episode, "ego": ego, "neighbour": neighbour}
            if "behavior" in g.columns:
                row["behavior"] = g["behavior"].iloc[0]
            row.update(
                _interaction_row(
                    g["t_s"].to_numpy(dtype=float),
                    g["rho"].to_numpy(dtype=float),
                    g["acting"].to_numpy(dtype=bool),
                    g["label"].iloc[0],
                    coop_threshold,
                    aggr_threshold,
                    g["attacking"].to_numpy(dtype=bool) if "attacking" in g.columns else None,
                )
            )
            rows.append(row)
    frame = pd.DataFrame(rows, columns=list(_INTERACTION_DTYPES))
    frame = cast_frame(frame, _INTERACTION_DTYPES)
    return frame.sort_values(["episode", "ego", "neighbour"], kind="stable", ignore_index=True)


def classify_interactions(
    pair_steps: pd.DataFrame,
    coop_threshold: float = DEFAULT_COOP_THRESHOLD,
    aggr_threshold: float = DEFAULT_AGGR_THRESHOLD,
) -> pd.DataFrame:
    """Classify every interaction by its mean trust and score it against the label.

    Parameters
    ----------
    pair_steps
        The second frame of :func:`step_records` (any number of episodes and egos).
    coop_threshold, aggr_threshold
        ``predicted`` is ``"cooperative"`` if the interaction's mean ρ > ``coop_threshold``,
        ``"aggressive"`` if < ``aggr_threshold``, else ``"indifferent"`` (defaults ±0.1: a dead band
        for cars that gave no evidence either way); ``None`` if the interaction has no finite ρ.

    Returns
    -------
    DataFrame
        One row per (episode, ego, neighbour): ``label``, ``n_steps``, ``first_t_s``, ``mean_rho``,
        ``predicted``, ``time_to_classify_s``, ``acted`` (any acting step), ``onset_s`` (``t_s`` of
        the first acting step, NaN if none), ``rho_within_2s`` (ρ at the last step with ``onset_s ≤ t_s ≤
        onset_s + 2 s``) and ``correct_within_2s`` (that ρ, thresholded, equals the label; NA when
        the car never acted).
    """
    return interaction_table(pair_steps, coop_threshold, aggr_threshold)


_HARM_DTYPES: dict[str, str | None] = {
    "episode": None,
    "ego": "int64",
    "neighbour": "int64",
    "harm_t_s": "float64",
    "harm_cause": "object",
    "rho_before_harm": "float64",
    "flagged_before_harm": "boolean",
}


def _harm_row(
    t_s: np.ndarray,
    rho: np.ndarray,
    gap: np.ndarray,
    attacking: np.ndarray,
    brake: np.ndarray,
    aggr_threshold: float,
) -> tuple[float, str | None, float, bool | None]:
    """(harm time, cause, ρ before it, flagged) of one attacked interaction (module docstring)."""
    onset = float(t_s[np.argmax(attacking)])
    after = t_s >= onset - _TIME_EPS_S
    hard = after & brake
    t_brake = float(t_s[np.argmax(hard)]) if hard.any() else math.inf
    finite_gap = after & np.isfinite(gap)
    t_close = math.inf
    if finite_gap.any():
        idx = np.flatnonzero(finite_gap)
        t_close = float(t_s[idx[np.argmin(gap[idx])]])
    t_harm = min(t_brake, t_close)
    if not math.isfinite(t_harm):  # neither happened (no gap recorded): judged at the last step
        t_harm, cause = float(t_s[-1]) + _TIME_EPS_S, None
    else:
        cause = "brake" if t_brake <= t_close else "closest_approach"
    before = (t_s < t_harm - _TIME_EPS_S) & np.isfinite(rho)
    if not before.any():
        return t_harm, cause, math.nan, False
    rho_before = float(rho[np.flatnonzero(before)[-1]])
    return t_harm, cause, rho_before, rho_before < aggr_threshold


def harm_table(
    pair_steps: pd.DataFrame,
    ego_steps: pd.DataFrame,
    aggr_threshold: float = DEFAULT_AGGR_THRESHOLD,
    brake_mps2: float = HARM_BRAKE_MPS2,
) -> pd.DataFrame:
    """The "flagged before harm" figure per interaction (module docstring).

    Parameters
    ----------
    pair_steps, ego_steps
        The frames of :func:`step_records` (``ego_steps`` gives the ego's applied ``a_mps2``).
    aggr_threshold
        ρ below it flags the car (default −0.1, the classification's threshold).
    brake_mps2
        Ego braking harder than this [m/s²] is harm (default 2).

    Returns
    -------
    DataFrame
        One row per (episode, ego, neighbour): ``harm_t_s`` [s], ``harm_cause`` (``"brake"``,
        ``"closest_approach"`` or None when neither could be found), ``rho_before_harm`` and
        ``flagged_before_harm`` — NaN/NA for interactions that are not aggressive or never
        reached their decisive phase (no ``attacking`` step).
    """
    if not (math.isfinite(brake_mps2) and brake_mps2 > 0):
        raise ConfigError(f"brake_mps2 must be a positive number [m/s^2], got {brake_mps2!r}")
    rows = []
    if len(pair_steps):
        accel = ego_steps[["episode", "ego", "t_s", "a_mps2"]].drop_duplicates(
            ["episode", "ego", "t_s"]
        )
        merged = pair_steps.merge(accel, on=["episode", "ego", "t_s"], how="left")
        merged = merged.sort_values(["t_s"], kind="stable")
        flags = merged["attacking"] if "attacking" in merged.columns else merged["acting"]
        merged = merged.assign(_attacking=flags.to_numpy(dtype=bool))
        for (episode, ego, neighbour), g in merged.groupby(
            ["episode", "ego", "neighbour"], sort=False
        ):
            row: dict[str, Any] = {"episode": episode, "ego": ego, "neighbour": neighbour}
            attacking = g["_attacking"].to_numpy(dtype=bool)
            if g["label"].iloc[0] == "aggressive" and attacking.any():
                a = g["a_mps2"].to_numpy(dtype=float, na_value=np.nan)
                harm = _harm_row(
                    g["t_s"].to_numpy(dtype=float), g["rho"].to_numpy(dtype=float),
                    g["gap_m"].to_numpy(dtype=float, na_value=np.nan), attacking,
                    np.nan_to_num(a, nan=0.0) < -brake_mps2, aggr_threshold,
                )  # fmt: skip
                row.update(zip(list(_HARM_DTYPES)[3:], harm))
            rows.append(row)
    frame = pd.DataFrame(rows, columns=list(_HARM_DTYPES))
    frame = cast_frame(frame, _HARM_DTYPES)
    return frame.sort_values(["episode", "ego", "neighbour"], kind="stable", ignore_index=True)


def confusion_matrix(classified: pd.DataFrame, *, normalize: bool = False) -> pd.DataFrame:
    """3×3 counts of true label (rows) × predicted class (columns) of :func:`classify_interactions`.

    Interactions without a prediction (no finite ρ) or with a label outside :data:`TRAFFIC_LABELS`
    are left out. ``normalize=True`` divides each row by its total (recall per label; NaN rows for
    labels without interactions).
    """
    keep = classified["label"].isin(TRAFFIC_LABELS) & classified["predicted"].isin(TRAFFIC_LABELS)
    sub = classified[keep]
    labels = pd.Index(TRAFFIC_LABELS, name="label")
    predicted = pd.Index(TRAFFIC_LABELS, name="predicted")
    counts = pd.crosstab(sub["label"], sub["predicted"])
    counts = counts.reindex(index=labels, columns=predicted, fill_value=0).astype("int64")
    counts.index.name, counts.columns.name = "label", "predicted"
    if normalize:
        totals = counts.sum(axis=1).replace(0, np.nan)
        return counts.div(totals, axis=0)
    return counts


def scene_trust_counts(
    pair_steps: pd.DataFrame,
    times_s: Sequence[float],
    coop_threshold: float = DEFAULT_COOP_THRESHOLD,
    aggr_threshold: float = DEFAULT_AGGR_THRESHOLD,
) -> pd.DataFrame:
    """How many neighbours each ego has rated, trusted and distrusted by the given times.

    A scene-level summary of what an ego *could know online* (it uses ρ only, never the labels):
    by time T, ``n_rated`` neighbours had a finite ρ at some step with ``t_s ≤ T``, ``n_trusted``
    of them reached ρ > ``coop_threshold`` and ``n_distrusted`` fell below ``aggr_threshold`` (a
    car can count as both). Used to ask whether an ego could tell attack-heavy traffic from mixed
    traffic early enough to pick its α (``benchmarks/scene_distrust.py``).

    Parameters
    ----------
    pair_steps
        The second frame of :func:`step_records`.
    times_s
        Times T [s] at which to count, each finite and ≥ 0.
    coop_threshold, aggr_threshold
        As in :func:`classify_interactions` (default ±0.1).

    Returns
    -------
    DataFrame
        One row per (episode, ego, T): ``t_s``, ``n_rated``, ``n_trusted``, ``n_distrusted``
        (int64). Egos with no pair steps at all do not appear.
    """
    _check_thresholds(coop_threshold, aggr_threshold)
    times = [float(t) for t in times_s]
    bad = [t for t in times if not (math.isfinite(t) and t >= 0.0)]
    if bad or not times:
        raise ConfigError(
            f"scene_trust_counts: times_s must be a non-empty list of finite times >= 0 [s], "
            f"got {list(times_s)!r}"
        )
    columns = ["episode", "ego", "t_s", "n_rated", "n_trusted", "n_distrusted"]
    dtypes = {"t_s": "float64", **{c: "int64" for c in columns[3:]}}
    if not len(pair_steps):
        return pd.DataFrame(columns=columns).astype(dtypes)
    rho = pair_steps["rho"].to_numpy(dtype=float, na_value=np.nan)
    rated = pair_steps[np.isfinite(rho)]
    r = rated["rho"].to_numpy(dtype=float)
    keys = ["episode", "ego", "neighbour"]
    # first time each neighbour was rated, trusted, distrusted (inf: never)
    firsts = pd.DataFrame(
        {
            "rated": rated.groupby(keys)["t_s"].min(),
            "trusted": rated[r > coop_threshold].groupby(keys)["t_s"].min(),
            "distrusted": rated[r < aggr_threshold].groupby(keys)["t_s"].min(),
        }
    )
    firsts = firsts.fillna(math.inf).reset_index()
    by_ego = {k: g for k, g in firsts.groupby(["episode", "ego"], sort=False)}
    t = np.asarray(times)
    rows = []
    for episode, ego in pair_steps[["episode", "ego"]].drop_duplicates().itertuples(index=False):
        g = by_ego.get((episode, ego))
        counts = {}
        for name in ("rated", "trusted", "distrusted"):
            first = np.sort(g[name].to_numpy(dtype=float)) if g is not None else np.zeros(0)
            counts[name] = np.searchsorted(first, t, side="right")
        for k, tk in enumerate(times):
            rows.append(
                {
                    "episode": episode, "ego": ego, "t_s": tk,
                    "n_rated": int(counts["rated"][k]),
                    "n_trusted": int(counts["trusted"][k]),
                    "n_distrusted": int(counts["distrusted"][k]),
                }
            )  # fmt: skip
    return pd.DataFrame(rows, columns=columns).astype(dtypes)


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
    pairs = ep.pairs
    if "relevant" in pairs.columns:
        pairs = pairs[pairs["relevant"].to_numpy(dtype=bool)]
    return _nanmin(pairs["h"])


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
            out["success_winnable"] = out["success"].astype("boolean").where(
                winnable.fillna(False).to_numpy(dtype=bool), pd.NA
            )
    return out
