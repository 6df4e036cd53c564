"""Per-step records: ``info["trustcbf"]`` of an episode as two tidy frames, their dtypes.

:func:`step_records` flattens the per-step info (``docs/contracts.md``) into one row per
(step, ego) and one per (step, ego, neighbour); :func:`cast_frame` gives any frame read back
from disk the same dtypes. The metrics (:mod:`~trustcbf_highway.analysis.metrics`) and the
interaction tables (:mod:`~trustcbf_highway.analysis.interactions`) read these frames.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.errors import BenchmarkError

TRAFFIC_LABELS = ("cooperative", "aggressive", "indifferent")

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
    "h0": "float64",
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
                for c in ("h", "h0", "alpha", "rho", "rho_d", "rho_theta", "d", "gap_m", "ttc_s"):
                    pair_cols[c].append(_nan(nb.get(c)))
                pair_cols["acting"].append(bool(nb.get("acting", False)))
                pair_cols["attacking"].append(bool(nb.get("attacking", False)))
                pair_cols["relevant"].append(bool(nb.get("relevant", True)))
                pair_cols["behavior"].append(nb.get("behavior"))
    return _typed_frame(ego_cols, EGO_STEP_DTYPES), _typed_frame(pair_cols, PAIR_STEP_DTYPES)


def _typed_frame(columns: Mapping[str, list[Any]], dtypes: Mapping[str, str | None]) -> pd.DataFrame:
    """The frame :func:`cast_frame` would give for these columns, built typed at once (no
    inferred column to cast afterwards: pandas would infer text columns as strings first)."""
    data: dict[str, Any] = {}
    for c, t in dtypes.items():
        values = columns[c]
        if t is None:
            data[c] = values
        elif t == "object":
            col = pd.Series(values, dtype=object)
            data[c] = col.where(col.notna(), None)  # as cast_frame: NaN / NA -> None
        elif t in ("float64", "int64", "bool"):
            data[c] = np.asarray(values, dtype=t) if values else np.empty(0, dtype=t)
        else:
            data[c] = pd.array(values, dtype=t)
    return pd.DataFrame(data)
