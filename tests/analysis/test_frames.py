"""The legend strip of rendered frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from trustcbf_highway.analysis.frames import LEGEND_HEIGHT_PX, add_legend
from trustcbf_highway.errors import TrustCBFError
from trustcbf_highway.vehicles.palette import LEGEND


def _has(img: np.ndarray, rgb) -> bool:
    return bool(np.all(img == np.array(rgb, dtype=np.uint8), axis=-1).any())


def test_legend_strip_shows_every_colour_below_an_unchanged_frame():
    frame = np.full((60, 600, 3), 100, dtype=np.uint8)
    out = add_legend(frame)
    assert out.shape == (60 + LEGEND_HEIGHT_PX, 600, 3) and out.dtype == np.uint8
    assert np.array_equal(out[:60], frame)
    strip = out[60:]
    for _, rgb in LEGEND:
        assert _has(strip, rgb), rgb


@settings(max_examples=25, deadline=None)
@given(width=st.integers(1, 700), height=st.integers(1, 40))
def test_any_frame_size_gets_a_strip_of_its_width(width, height):
    out = add_legend(np.zeros((height, width, 3), dtype=np.uint8))
    assert out.shape == (height + LEGEND_HEIGHT_PX, width, 3)


def test_narrow_frames_keep_whole_entries_only():
    strip = add_legend(np.zeros((10, 90, 3), dtype=np.uint8))[10:]
    assert _has(strip, LEGEND[0][1]) and not _has(strip, LEGEND[-1][1])


@pytest.mark.parametrize("shape", [(10, 10), (10, 10, 4), (3,)])
def test_not_an_rgb_frame_is_refused(shape):
    with pytest.raises(TrustCBFError, match="expected an H×W×3 RGB frame"):
        add_legend(np.zeros(shape, dtype=np.uint8))
