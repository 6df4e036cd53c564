"""The tables of a run: :class:`BenchmarkResult` (episodes, steps, pairs, summaries, plots)."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from trustcbf_highway.analysis.grid import BenchmarkSpec, EpisodeTask
from trustcbf_highway.analysis.metrics import (
    EGO_STEP_DTYPES,
    METRIC_DOCS,
    METRIC_DTYPES,
    PAIR_STEP_DTYPES,
    cast_frame,
)
from trustcbf_highway.analysis.stats import mean_ci95, wilson_interval
from trustcbf_highway.analysis.store import _read_frame, _read_or_set_aside, _suffix
from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import BenchmarkError

ID_COLUMNS = ("episode", "scenario", "controller", "mix", "seed", "ego")
_HEADLINE_METRICS = (
    "success",
    "collided",
    "ego_at_fault",
    "stuck",
    "time_to_goal_s",
    "min_ttc_s",
    "intervention_mean",
    "trust_accuracy",
    "trust_false_alarm_indifferent",
    "solve_time_us_p50",
)


# -- tables --------------------------------------------------------------------------------------
def _infer_dtype(values: list[Any]) -> str | None:
    present = [v for v in values if v is not None]
    if not present:
        return None
    if all(isinstance(v, bool) for v in present):
        return "boolean"
    if all(isinstance(v, int) and not isinstance(v, bool) for v in present):
        return "Int64"
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
        return "float64"
    return None


def _episodes_frame(ordered: Sequence[tuple[EpisodeTask, Mapping[str, Any]]]) -> pd.DataFrame:
    """One row per (episode, ego) in task order; a failed episode is one row with NA metrics."""
    rows: list[dict[str, Any]] = []
    for task, record in ordered:
        ids = {
            "episode": task.key,
            "scenario": task.scenario,
            "controller": task.controller,
            "mix": task.mix,
            "seed": task.seed,
        }
        metric_rows = record.get("rows") or [{"ego": None}]
        for metric_row in metric_rows:
            rows.append({**ids, **metric_row, "error": record.get("error")})
    extra: dict[str, None] = {}
    for row in rows:
        for k in row:
            if k not in ID_COLUMNS and k != "error" and k not in METRIC_DTYPES:
                extra.setdefault(k)
    present = {k for row in rows for k in row}
    metric_cols = [m for m in METRIC_DTYPES if m in present] + list(extra)
    columns = [*ID_COLUMNS, *metric_cols, "error"]
    data = {c: [row.get(c) for row in rows] for c in columns}
    dtypes: dict[str, str | None] = {"seed": "int64", "ego": "Int64", "error": "object"}
    for c in metric_cols:
        dtypes[c] = METRIC_DTYPES[c] if c in METRIC_DTYPES else _infer_dtype(data[c])
    frame = pd.DataFrame({c: pd.Series(v, dtype=object) for c, v in data.items()}, columns=columns)
    frame = frame.infer_objects()
    return cast_frame(frame, dtypes).reset_index(drop=True)


def _concat(
    frames: Sequence[pd.DataFrame | None], dtypes: Mapping[str, str | None]
) -> pd.DataFrame:
    kept = [f for f in frames if f is not None and len(f)]
    if not kept:
        return cast_frame(pd.DataFrame({c: [] for c in dtypes}), dtypes)
    return cast_frame(pd.concat(kept, ignore_index=True), dtypes)


def _numeric_metric_columns(frame: pd.DataFrame) -> list[str]:
    out = []
    for c in frame.columns:
        if c in ID_COLUMNS or c == "error":
            continue
        dtype = frame[c].dtype
        if pd.api.types.is_bool_dtype(dtype) or pd.api.types.is_numeric_dtype(dtype):
            out.append(c)
    return out


@dataclass
class BenchmarkResult:
    """Tables of a benchmark run.

    Attributes
    ----------
    spec : BenchmarkSpec or None
    episodes : DataFrame
        One row per (episode, ego): ``episode`` (task key), ``scenario``, ``controller``, ``mix``,
        ``seed``, ``ego``, the metrics (:data:`~trustcbf_highway.analysis.metrics.METRIC_DOCS`)
        and ``error`` (None when the episode ran; a failed episode is one row with NA metrics).
    out_dir : Path or None
        Where the run was streamed (``steps``/``pairs`` are read from there on first access).
    missing : tuple of str
        Keys of tasks without a stored result (:meth:`load` of an interrupted run).
    resumed : int
        Episodes :func:`run_benchmark` took from ``out_dir`` instead of running them.
    unreadable : dict of str to str
        Per-step files of ``out_dir`` that could not be read when :attr:`steps` / :attr:`pairs`
        were loaded (e.g. truncated by a full disk): path relative to ``out_dir`` → error. They
        are left out of those frames, and reports name them.
    """

    spec: BenchmarkSpec | None
    episodes: pd.DataFrame
    out_dir: Path | None = None
    _steps: pd.DataFrame | None = field(default=None, repr=False)
    _pairs: pd.DataFrame | None = field(default=None, repr=False)
    missing: tuple[str, ...] = ()
    resumed: int = 0
    unreadable: dict[str, str] = field(default_factory=dict)

    # -- frames ---------------------------------------------------------------------------------
    def _load_steps(self, sub: str, dtypes: Mapping[str, str | None]) -> pd.DataFrame | None:
        if self.out_dir is None or self.spec is None or not (self.out_dir / sub).is_dir():
            return None
        suffix = _suffix(self.spec.steps_format)
        frames = []
        for key in dict.fromkeys(self.episodes["episode"]):
            path = self.out_dir / sub / f"{key}{suffix}"
            if path.exists():
                try:
                    frames.append(_read_frame(path, self.spec.steps_format, dtypes))
                except Exception as exc:  # one bad file must not hide all the others
                    self.unreadable[f"{sub}/{path.name}"] = f"{type(exc).__name__}: {exc}"
        return _concat(frames, dtypes)

    @property
    def steps(self) -> pd.DataFrame | None:
        """Per-step ego records of all episodes (``record_steps=True``), else None."""
        if self._steps is None:
            self._steps = self._load_steps("steps", EGO_STEP_DTYPES)
        return self._steps

    @property
    def pairs(self) -> pd.DataFrame | None:
        """Per-step ego–neighbour records of all episodes (``record_steps=True``), else None."""
        if self._pairs is None:
            self._pairs = self._load_steps("pairs", PAIR_STEP_DTYPES)
        return self._pairs

    @property
    def errors(self) -> pd.DataFrame:
        """The rows of episodes that failed."""
        return self.episodes[self.episodes["error"].notna()]

    def to_pandas(self) -> pd.DataFrame:
        """A copy of :attr:`episodes`."""
        return self.episodes.copy()

    # -- summaries ------------------------------------------------------------------------------
    def summary(
        self,
        by: Sequence[str] = ("scenario", "controller", "mix"),
        metrics: Sequence[str] | None = None,
    ) -> pd.DataFrame:
        """Grouped means with 95 % confidence intervals.

        For each numeric or boolean metric: ``<m>_mean`` and ``<m>_ci95`` = 1.96·sd/√k (normal
        approximation; sd with ddof = 1; k = number of finite values of the metric in the group,
        NaN and ±inf left out; NaN CI when k < 2). Booleans are fractions and also get the 95 %
        Wilson interval ``<m>_lo``, ``<m>_hi`` (inside [0, 1], valid at 0 or k events), which the
        tables print. ``n`` counts the rows
        of episodes that ran, ``n_errors`` the failed episodes. Groups keep the task order.
        """
        by = [by] if isinstance(by, str) else list(by)
        frame = self.episodes
        for col in by:
            if col not in frame.columns:
                raise BenchmarkError(
                    f"cannot group by {col!r}{did_you_mean(col, map(str, frame.columns))}"
                )
        names = _numeric_metric_columns(frame) if metrics is None else list(metrics)
        for m in names:
            if m not in frame.columns:
                raise BenchmarkError(f"unknown metric {m!r}{did_you_mean(m, map(str, frame))}")
        failed = frame["error"].notna()
        # rates (boolean metrics) also get a Wilson interval, which stays inside [0, 1] and is
        # valid at 0 or n events, unlike mean ± 1.96·sd/√k
        rates = {m for m in names if pd.api.types.is_bool_dtype(frame[m])}
        out_rows = []
        for key, group in frame.groupby(by, sort=False, dropna=False):
            key = key if isinstance(key, tuple) else (key,)
            ok = group[~failed.loc[group.index]]
            row: dict[str, Any] = dict(zip(by, key))
            row["n"] = len(ok)
            row["n_errors"] = int(group.loc[failed.loc[group.index], "episode"].nunique())
            for m in names:
                values = ok[m].to_numpy(dtype=float, na_value=np.nan)
                row[f"{m}_mean"], row[f"{m}_ci95"], _ = mean_ci95(values)
                if m in rates:
                    finite = values[np.isfinite(values)]
                    if finite.size:
                        iv = wilson_interval(float(finite.sum()), float(finite.size))
                        row[f"{m}_lo"], row[f"{m}_hi"] = iv.low, iv.high
                    else:
                        row[f"{m}_lo"] = row[f"{m}_hi"] = math.nan
            out_rows.append(row)
        columns = [*by, "n", "n_errors"]
        for m in names:
            columns += [f"{m}_mean", f"{m}_ci95"] + ([f"{m}_lo", f"{m}_hi"] if m in rates else [])
        return pd.DataFrame(out_rows, columns=columns)

    def to_markdown(
        self,
        by: Sequence[str] = ("scenario", "controller", "mix"),
        metrics: Sequence[str] | None = None,
        digits: int = 3,
    ) -> str:
        """A markdown table of :meth:`summary` ("mean ± ci95"), then the metric definitions."""
        by = [by] if isinstance(by, str) else list(by)
        if metrics is None:
            available = _numeric_metric_columns(self.episodes)
            metrics = [m for m in _HEADLINE_METRICS if m in available] or available
        table = self.summary(by, metrics)
        header = [*by, "n", *metrics]
        lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
        for _, row in table.iterrows():
            cells = [str(row[c]) for c in by] + [str(row["n"])]
            for m in metrics:
                mean, ci = row[f"{m}_mean"], row[f"{m}_ci95"]
                if not np.isfinite(mean):
                    cells.append("–")
                elif np.isfinite(ci):
                    cells.append(f"{mean:.{digits}g} ± {ci:.{digits}g}")
                else:
                    cells.append(f"{mean:.{digits}g}")
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        lines.append(
            "mean ± 95 % CI (1.96·sd/√n) over episode rows (one per ego); booleans are fractions."
        )
        for m in metrics:
            if m in METRIC_DOCS:
                lines.append(f"- `{m}`: {METRIC_DOCS[m]}")
        n_failed = self.errors["episode"].nunique()
        if n_failed:
            lines.append(f"\n{n_failed} episode(s) failed; see BenchmarkResult.errors.")
        return "\n".join(lines) + "\n"

    def to_csv(self, directory: str | os.PathLike[str]) -> dict[str, Path]:
        """Write ``episodes.csv``, ``summary.csv`` and, if recorded, ``steps.csv.gz`` and
        ``pairs.csv.gz``; returns name → path."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        paths = {"episodes": d / "episodes.csv", "summary": d / "summary.csv"}
        self.episodes.to_csv(paths["episodes"], index=False)
        self.summary().to_csv(paths["summary"], index=False)
        for name, frame in (("steps", self.steps), ("pairs", self.pairs)):
            if frame is not None:
                paths[name] = d / f"{name}.csv.gz"
                frame.to_csv(paths[name], index=False, compression="gzip")
        return paths

    def plot(
        self, metric: str = "success", by: Sequence[str] = ("controller", "mix"), ax: Any = None
    ) -> Any:
        """Bar chart of one metric's group means with 95 % CI error bars; returns the Axes."""
        import matplotlib.pyplot as plt

        table = self.summary(by, [metric])
        if ax is None:
            _, ax = plt.subplots(figsize=(max(4.0, 0.6 * len(table)), 3.5))
        labels = [
            " / ".join(str(row[c]) for c in table.columns[: len(by)]) for _, row in table.iterrows()
        ]
        ci = table[f"{metric}_ci95"].fillna(0.0)
        ax.bar(range(len(table)), table[f"{metric}_mean"], yerr=ci, capsize=3)
        ax.set_xticks(range(len(table)), labels, rotation=45, ha="right")
        ax.set_ylabel(metric)
        ax.set_title(METRIC_DOCS.get(metric, metric), fontsize=8)
        return ax

    # -- disk -----------------------------------------------------------------------------------
    @classmethod
    def load(cls, out_dir: str | os.PathLike[str]) -> BenchmarkResult:
        """Rebuild the result of a run (finished or not) from its ``out_dir``."""
        out = Path(out_dir)
        spec_path = out / "spec.yaml"
        if not spec_path.exists():
            raise BenchmarkError(f"{str(out)!r} holds no spec.yaml: not a benchmark folder")
        spec = BenchmarkSpec.from_file(spec_path)
        ordered, missing = [], []
        for task in spec.tasks():
            path = out / "episodes" / f"{task.key}.json"
            record = _read_or_set_aside(path, move=False) if path.exists() else None
            if record is not None:
                ordered.append((task, record))
            else:
                missing.append(task.key)
        return cls(
            spec=spec, episodes=_episodes_frame(ordered), out_dir=out, missing=tuple(missing)
        )
