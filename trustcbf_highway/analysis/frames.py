"""Rendered frames for people: a legend strip naming the vehicle colours (vehicles/palette.py)."""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw, ImageFont

from trustcbf_highway.errors import TrustCBFError
from trustcbf_highway.vehicles.palette import LEGEND

__all__ = ["add_legend", "LEGEND_HEIGHT_PX"]

LEGEND_HEIGHT_PX = 22
_BACKGROUND = (255, 255, 255)
_TEXT = (40, 40, 40)
_SWATCH_PX = (18, 10)  # [px] width, height of a colour sample: about a car's shape


def add_legend(frame: np.ndarray) -> np.ndarray:
    """``frame`` (H×W×3 uint8, ``env.render()``) with a white strip below naming each colour.

    The strip is :data:`LEGEND_HEIGHT_PX` high and lists, left to right, the ego (highway-env's
    green), the three traffic labels and a crashed vehicle, each as a car-shaped swatch followed
    by its name. A frame narrower than the legend gets the entries that fit (never a wrapped or
    clipped entry).

    Raises
    ------
    TrustCBFError
        If ``frame`` is not an H×W×3 array.
    """
    arr = np.asarray(frame)
    if arr.ndim != 3 or arr.shape[2] != 3:
        raise TrustCBFError(f"add_legend: expected an H×W×3 RGB frame, got shape {arr.shape}")
    height, width = arr.shape[:2]
    strip = Image.new("RGB", (width, LEGEND_HEIGHT_PX), _BACKGROUND)
    draw = ImageDraw.Draw(strip)
    font = ImageFont.load_default()
    x = 6
    sw, sh = _SWATCH_PX
    y0 = (LEGEND_HEIGHT_PX - sh) // 2
    for name, color in LEGEND:
        text_w = int(draw.textlength(name, font=font))
        if x + sw + 4 + text_w > width - 4:
            break
        draw.rectangle([x, y0, x + sw, y0 + sh], fill=color, outline=(60, 60, 60))
        draw.text((x + sw + 4, y0 - 1), name, fill=_TEXT, font=font)
        x += sw + 4 + text_w + 12
    return np.concatenate([arr.astype(np.uint8, copy=False), np.asarray(strip)], axis=0)
