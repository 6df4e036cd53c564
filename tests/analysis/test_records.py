"""Per-step records: the frames step_records builds typed equal what cast_frame gives."""

from __future__ import annotations

import pandas as pd
import pytest

from trustcbf_highway.analysis.records import (
    EGO_STEP_DTYPES,
    PAIR_STEP_DTYPES,
    cast_frame,
    step_records,
)
from trustcbf_highway.errors import BenchmarkError


def _info(t: float, crashed: bool = False) -> dict:
    return {
        "time_s": t,
        "traffic_collisions": None if t < 0.2 else 1,
        "egos": [
            {
                "ego": 0, "x_m": 1.0 + t, "y_m": None, "u": (0.5, None), "u_ref": None,
                "qp_status": "optimal", "crashed": crashed, "collision_with": 3 if crashed else None,
                "collision_label": "aggressive" if crashed else None,
                "ego_at_fault": False if crashed else None, "stalls": None if t < 0.2 else 2,
                "failure": None, "controller": "trust",
                "neighbours": [
                    {"id": 3, "label": "aggressive", "h": 0.3, "rho": None, "behavior": "block"},
                    {"id": 4, "label": None, "acting": True},
                ],
            },
            {"ego": 1, "qp_status": "none"},
        ],
    }  # fmt: skip


def _cast_after_inference(frame: pd.DataFrame, dtypes) -> pd.DataFrame:
    return cast_frame(pd.DataFrame({c: list(frame[c]) for c in frame.columns}), dtypes)


def test_typed_frames_equal_the_cast_of_the_inferred_frames() -> None:
    ego, pairs = step_records([_info(0.1), _info(0.2), _info(0.3, crashed=True)], "ep")
    assert list(ego.columns) == list(EGO_STEP_DTYPES) and list(pairs.columns) == list(
        PAIR_STEP_DTYPES
    )
    pd.testing.assert_frame_equal(ego, _cast_after_inference(ego, EGO_STEP_DTYPES))
    pd.testing.assert_frame_equal(pairs, _cast_after_inference(pairs, PAIR_STEP_DTYPES))
    assert ego["qp_status"].dtype == object and ego["collision_with"].dtype == "Int64"
    assert ego["collision_label"].tolist()[:2] == [None, None]
    assert pairs["label"].tolist()[1] is None


def test_typed_frame_equals_cast_frame_of_the_raw_columns() -> None:
    """Against the old path itself: the raw columns inferred by pandas, then cast — with NaN
    and NA in object columns (cast_frame gives None for both)."""
    import math

    from trustcbf_highway.analysis.records import _typed_frame

    cols = {c: [] for c in EGO_STEP_DTYPES}
    ego, _ = step_records([_info(0.1), _info(0.3, crashed=True)], "ep")
    for c in cols:
        cols[c] = list(ego[c])
    n = len(ego)
    cols["collision_label"] = [math.nan, pd.NA] + ["aggressive"] * (n - 2)
    cols["failure"] = ["off_road"] + [None] * (n - 1)
    typed = _typed_frame(cols, EGO_STEP_DTYPES)
    pd.testing.assert_frame_equal(typed, cast_frame(pd.DataFrame(cols), EGO_STEP_DTYPES))
    assert typed["collision_label"].tolist()[:2] == [None, None]


def test_no_steps_gives_typed_empty_frames() -> None:
    ego, pairs = step_records([], "ep")
    assert len(ego) == 0 and len(pairs) == 0
    assert ego.dtypes.to_dict() == _cast_after_inference(ego, EGO_STEP_DTYPES).dtypes.to_dict()
    assert pairs.dtypes.to_dict() == _cast_after_inference(pairs, PAIR_STEP_DTYPES).dtypes.to_dict()


def test_a_step_without_egos_is_refused() -> None:
    with pytest.raises(BenchmarkError, match="step 0: info\\['trustcbf'\\] has no 'egos'"):
        step_records([{"time_s": 0.0}], "ep")
