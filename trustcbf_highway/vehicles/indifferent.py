"""Indifferent traffic: plain IDM/MOBIL or constant speed, whatever the ego does."""

from __future__ import annotations

from collections.abc import Mapping
from typing import ClassVar

from trustcbf_highway.vehicles.traffic_base import TrafficVehicle
from trustcbf_highway.vehicles.traffic_shared import (
    INDIFFERENT_BEHAVIORS,
    SCENARIOS,
)


class IndifferentVehicle(TrafficVehicle):
    """Drives its route ignoring the ego: IDM/MOBIL (``"idm"``) or constant speed (``"constant"``)."""

    label: ClassVar[str] = "indifferent"
    BEHAVIORS: ClassVar[Mapping[str, tuple[str, ...]]] = {
        s: INDIFFERENT_BEHAVIORS for s in SCENARIOS
    }

    def _init_behavior(self) -> None:
        if self.behavior == "constant":
            self.enable_lane_change = False

    def _behave(self, a_idm: float) -> bool:
        if self.behavior == "constant":
            self._command(0.0)
        return False
