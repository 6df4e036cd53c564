"""Vehicles: the highway-env egos driven by the controller (``ego``, ``tactical_ego``) and
ground-truth traffic behaviours (``behaviors``). The ego abstractions they use
(``KinematicBicycle``, ...) live in the control core, ``trustcbf_highway.control.dynamics``.

The traffic classes are exported lazily so that importing this package does not import
highway-env.
"""

from __future__ import annotations

from trustcbf_highway.lazy import lazy_exports

__all__ = [
    "TrafficVehicle",
    "IndifferentVehicle",
    "CooperativeVehicle",
    "AggressiveVehicle",
    "TRAFFIC_CLASSES",
    "make_traffic_vehicle",
]


__getattr__, __dir__ = lazy_exports(
    __name__, dict.fromkeys(__all__, "trustcbf_highway.vehicles.behaviors"), globals()
)
