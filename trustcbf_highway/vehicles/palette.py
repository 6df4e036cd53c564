"""Vehicle colours of rendered frames and plots: highway-env's ego and crash colours, one colour per label.

highway-env draws the controlled vehicle in ``VehicleGraphics.EGO_COLOR`` (green), plain traffic in
``BLUE`` and a crashed vehicle in ``RED``; rendered frames of this package keep that convention for
the egos, crashes and indifferent (plain IDM/MOBIL) traffic and give the two other intents
colours highway-env does not use for anything else. :func:`matplotlib_color` gives the same
colours to the plots, and :func:`trustcbf_highway.analysis.frames.add_legend` draws the legend.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from typing import Any

__all__ = [
    "EGO_COLOR", "CRASHED_COLOR", "LABEL_COLORS", "LEGEND", "DrawnColor", "matplotlib_color"
]  # fmt: skip

RGB = tuple[int, int, int]

#: Every ego (any controller): highway-env's ego green.
EGO_COLOR: RGB = (50, 200, 0)  # VehicleGraphics.EGO_COLOR (a test checks the equality)
#: A crashed vehicle, ego or traffic: highway-env's red.
CRASHED_COLOR: RGB = (255, 100, 100)  # VehicleGraphics.RED
#: Traffic by ground-truth label (labels are drawn for the reader; egos never read them).
LABEL_COLORS: Mapping[str, RGB] = {
    "cooperative": (200, 0, 150),  # VehicleGraphics.PURPLE
    "aggressive": (230, 120, 30),  # orange: not one of highway-env's colours
    "indifferent": (100, 200, 255),  # VehicleGraphics.BLUE, highway-env's plain traffic
}
#: The legend of a rendered frame, in drawing order.
LEGEND: tuple[tuple[str, RGB], ...] = (
    ("ego", EGO_COLOR),
    *((label, color) for label, color in LABEL_COLORS.items()),
    ("crashed", CRASHED_COLOR),
)


def matplotlib_color(rgb: RGB) -> tuple[float, float, float]:
    """An 8-bit RGB triple as matplotlib's [0, 1] floats."""
    return (rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0)


_NO_OVERRIDE = object()


class DrawnColor:
    """The ``color`` attribute highway-env's renderer reads, as a descriptor on a vehicle class.

    ``default(vehicle)`` gives the vehicle's colour; a crashed vehicle returns ``None`` so that
    highway-env draws its red. highway-env's ``RegulatedRoad`` sets ``color`` on a car while it
    yields and deletes it afterwards: a set value overrides the default until it is deleted.
    """

    def __init__(self, default: Callable[[Any], RGB | None]) -> None:
        self.default = default

    def __get__(self, vehicle: Any, owner: type | None = None) -> Any:
        if vehicle is None:
            return self
        override = vehicle.__dict__.get("_color_override", _NO_OVERRIDE)
        if override is not _NO_OVERRIDE:
            return override
        return None if vehicle.crashed else self.default(vehicle)

    def __set__(self, vehicle: Any, value: RGB | None) -> None:
        vehicle.__dict__["_color_override"] = value

    def __delete__(self, vehicle: Any) -> None:
        vehicle.__dict__.pop("_color_override", None)
