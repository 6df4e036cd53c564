"""Interactions: one (episode, ego, neighbour) pair over its steps — trust verdicts and harm.

Definitions chosen here (where the design left a choice)
---------------------------------------------------------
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
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.records import TRAFFIC_LABELS, cast_frame
from trustcbf_highway.errors import ConfigError

_TARGET_SIGN = {"cooperative": 1.0, "aggressive": -1.0}
ONSET_WINDOW_S = 2.0  # [s] evidence window after a behaviour's onset for `correct_within_2s`
HARM_BRAKE_MPS2 = 2.0  # [m/s²] ego braking harder than this counts as harm (`harm_table`)
# Dead band of the three-class prediction: ρ ∈ [-1, 1] for the default trust maps, and a mean |ρ|
# below 0.1 is what a car gets that gave no evidence either way.
DEFAULT_COOP_THRESHOLD = 0.1
DEFAULT_AGGR_THRESHOLD = -0.1
_TIME_EPS_S = 1e-9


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
