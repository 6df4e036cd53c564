"""Vehicles: the highway-env egos driven by the controller (``ego``, ``tactical_ego``) and
ground-truth traffic behaviours (``behaviors``). The ego abstractions they use
(``KinematicBicycle``, ...) live in the control core, ``trustcbf_highway.control.dynamics``.

The traffic classes are exported lazily so that importing this package does not import
highway-env.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "TrafficVehicle",
    "IndifferentVehicle",
    "CooperativeVehicle",
    "AggressiveVehicle",
    "TRAFFIC_CLASSES",
    "make_traffic_vehicle",
]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from trustcbf_highway.vehicles import behaviors

        return getattr(behaviors, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
