"""The ``out_dir`` of a run: episode JSON records, per-step files, the spec and resume."""

from __future__ import annotations

import dataclasses
import json
import os
import shutil
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from trustcbf_highway.analysis.episode import EpisodeOutcome
from trustcbf_highway.analysis.files import (
    LOCK_NAME,
    atomic_write,
    remove_stale_temp_files,
    write_text,
)
from trustcbf_highway.analysis.grid import BenchmarkSpec, _plain
from trustcbf_highway.analysis.metrics import (
    cast_frame,
)
from trustcbf_highway.errors import BenchmarkError, ConfigError

_RECORD_FORMAT = 1


def _record(outcome: EpisodeOutcome) -> tuple[dict[str, Any], str]:
    """The episode's JSON record, as a dict equal to what reading its file gives, and its text."""
    raw = {
        "format": _RECORD_FORMAT,
        "key": outcome.task.key,
        "task": outcome.task.to_dict(),
        "rows": outcome.rows,
        "error": outcome.error,
        "wall_time_s": outcome.wall_time_s,
    }
    text = json.dumps(raw, indent=1)
    return json.loads(text), text


# -- files ---------------------------------------------------------------------------------------
def _write_frame(path: Path, frame: pd.DataFrame, fmt: str) -> None:
    if fmt == "parquet":
        atomic_write(path, lambda tmp: frame.to_parquet(tmp, index=False))
    else:
        atomic_write(path, lambda tmp: frame.to_csv(tmp, index=False, compression="gzip"))


def _read_frame(path: Path, fmt: str, dtypes: Mapping[str, str | None]) -> pd.DataFrame:
    if fmt == "parquet":
        frame = pd.read_parquet(path)
    else:
        frame = pd.read_csv(path, compression="gzip")
    return cast_frame(frame, dtypes)


def _suffix(fmt: str) -> str:
    return ".parquet" if fmt == "parquet" else ".csv.gz"


def _read_record(path: Path) -> dict[str, Any]:
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise BenchmarkError(f"cannot read episode file {str(path)!r}: {exc}") from exc
    if not isinstance(record, dict) or record.get("format") != _RECORD_FORMAT:
        raise BenchmarkError(f"{str(path)!r} is not an episode file of this version")
    return record


def _read_or_set_aside(path: Path, move: bool = True) -> dict[str, Any] | None:
    """The episode record at ``path``, or ``None`` (with a warning) when it cannot be read — a
    file truncated by a crash or a full disk. With ``move`` (a resuming run) the file is renamed
    to ``<name>.corrupt`` so that its episode runs again and the bad bytes stay for inspection;
    a report (``move=False``) only counts the episode as missing."""
    try:
        return _read_record(path)
    except BenchmarkError as exc:
        if move:
            aside = path.with_name(path.name + ".corrupt")
            os.replace(path, aside)
            where = f"moved to {aside.name}; its episode runs again"
        else:
            where = "its episode is counted as missing; re-run the benchmark to redo it"
        warnings.warn(f"{exc} — {where}", RuntimeWarning, stacklevel=3)
        return None


_OWN_ENTRIES = ("spec.yaml", "episodes", "steps", "pairs")


def _clear(out: Path) -> None:
    for name in _OWN_ENTRIES:
        p = out / name
        if p.is_dir():
            shutil.rmtree(p)
        elif p.exists():
            p.unlink()


#: Spec fields a re-run may grow (add values to) and still resume the folder's episodes.
GROWABLE_FIELDS = ("scenarios", "controllers", "mixes", "seeds", "episodes")


def extends(old: BenchmarkSpec, new: BenchmarkSpec) -> bool:
    """Whether ``new`` only adds scenarios, controllers, mixes or seeds to ``old``: every other
    field is equal and every episode of ``old`` is an episode of ``new``, unchanged (same key,
    same traffic fractions, duration, env config). Such a run keeps the stored episodes and
    runs the new ones."""
    if any(name not in GROWABLE_FIELDS for name in _spec_diff(old, new)):
        return False
    grown = {task.key: task for task in new.tasks()}
    return all(grown.get(task.key) == task for task in old.tasks())


def _spec_diff(a: BenchmarkSpec, b: BenchmarkSpec) -> list[str]:
    return [f.name for f in dataclasses.fields(a) if getattr(a, f.name) != getattr(b, f.name)]


def _write_spec(path: Path, spec: BenchmarkSpec) -> None:
    import yaml

    text = yaml.safe_dump(_plain(spec.to_dict(), "spec"), sort_keys=False)
    write_text(path, text)


def _prepare_out_dir(out: Path, spec: BenchmarkSpec, overwrite: bool) -> None:
    spec_path = out / "spec.yaml"
    if spec_path.exists():
        try:
            old = BenchmarkSpec.from_file(spec_path)
        except ConfigError as exc:
            if not overwrite:
                raise BenchmarkError(
                    f"cannot read {str(spec_path)!r} ({exc}); pass overwrite=True to start over"
                ) from exc
            old = None
        if old is not None and old != spec and not overwrite and extends(old, spec):
            _write_spec(spec_path, spec)  # the grid grew: every stored episode stays valid
        elif old != spec:
            if not overwrite:
                diff = ", ".join(_spec_diff(old, spec)) if old is not None else "?"
                raise BenchmarkError(
                    f"{str(out)!r} holds results of a different BenchmarkSpec (differs in: {diff});"
                    " a spec that only adds scenarios, controllers, mixes or seeds extends a run,"
                    " any other change needs another out_dir, or overwrite=True to discard them"
                )
            _clear(out)
        elif overwrite:
            _clear(out)
    elif out.is_dir() and any(p.name != LOCK_NAME for p in out.iterdir()):
        if not overwrite:
            raise BenchmarkError(
                f"out_dir {str(out)!r} is not empty and holds no spec.yaml; use a new folder, "
                "or overwrite=True to replace its episodes/, steps/ and pairs/"
            )
        _clear(out)
    (out / "episodes").mkdir(parents=True, exist_ok=True)
    if spec.record_steps:
        (out / "steps").mkdir(exist_ok=True)
        (out / "pairs").mkdir(exist_ok=True)
    for sub in (".", "episodes", "steps", "pairs"):
        remove_stale_temp_files(out / sub)  # left by killed runs; a live writer's are kept
    if not spec_path.exists():
        _write_spec(spec_path, spec)
