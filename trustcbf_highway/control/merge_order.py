"""The tactical layer's ordering step and trust direction on a merge: the gap choice orders the
target-lane cars (:class:`GapOrder`), and a car ahead of the ego's gap gives way by speeding up
(:class:`MergeTacticalController`). Control only, no highway-env; the merge ego that feeds them
is ``vehicles/merge_gaps.py`` (docs/tactical.md, "Merge: gap choice")."""

from __future__ import annotations

import dataclasses

import numpy as np

from trustcbf_highway.control.conflicts import ConflictSet
from trustcbf_highway.control.controller import Neighbours
from trustcbf_highway.control.crossing_order import CrossingOrder, OrderResult
from trustcbf_highway.control.gaps import GapChoice, GapChooser, GapConfig, GapSet
from trustcbf_highway.control.tactical_config import TacticalConfig
from trustcbf_highway.control.tactical_controller import TacticalController

__all__ = ["GapOrder", "MergeTacticalController"]


@dataclasses.dataclass(frozen=True)
class _Prepared:
    ego_s: float
    idx: np.ndarray  # neighbour index of each target-lane car
    s: np.ndarray
    v: np.ndarray
    ids: np.ndarray
    zone: tuple[float, float]


class GapOrder:
    """The ordering step of the tactical layer on a merge: the gap choice decides the order of
    the target-lane cars (module docstring). Same ``decide`` signature as
    :class:`~trustcbf_highway.control.tactical.CrossingOrder`."""

    def __init__(self, tactical: TacticalConfig, gaps: GapConfig | None = None):
        self.config = tactical
        self.crossing = CrossingOrder(tactical)
        self.chooser = GapChooser(gaps)
        self._prepared: _Prepared | None = None
        self.last_choice: GapChoice | None = None
        self.last_cars: GapSet | None = None
        self.switches = 0

    @property
    def _last(self) -> dict:  # TacticalController.waiting_for reads it
        return self.crossing._last

    def reset(self) -> None:
        self.crossing.reset()
        self.chooser.reset()
        self._prepared = None
        self.last_choice = None
        self.last_cars = None
        self.switches = 0

    def prepare(self, ego_s: float, idx, s, v, ids, zone: tuple[float, float]) -> None:
        """Target-lane cars of this step (neighbour indices, x, speed, ids) and the merge zone."""
        self._prepared = _Prepared(float(ego_s), np.asarray(idx, int), np.asarray(s, float),
                                   np.asarray(v, float), np.asarray(ids, int), zone)  # fmt: skip

    def clear(self) -> None:
        """No gap choice this step (the ego has merged): the layer's own order."""
        self._prepared = None

    def decide(self, conflicts: ConflictSet, ego_speed: float, other_speed, rho,
               released=None, *args, **kwargs) -> OrderResult:  # fmt: skip
        res = self.crossing.decide(conflicts, ego_speed, other_speed, rho, released, *args,
                                   **kwargs)  # fmt: skip
        p = self._prepared
        if p is None:
            return res
        rho = np.asarray(rho, float)
        cars = GapSet.build(p.s, p.v, rho[p.idx] if len(p.idx) else np.zeros(0), p.ids)
        choice = self.chooser.choose(p.ego_s, ego_speed, cars, p.zone)
        self.switches += int(choice.switched)
        self.last_choice, self.last_cars = choice, cars
        if not len(conflicts) or not len(p.idx):
            return res
        size = int(max(conflicts.car.max(), p.idx.max())) + 1
        per_car = np.zeros(size, dtype=int)
        per_car[p.idx] = choice.order
        mine = np.zeros(size, dtype=bool)
        mine[p.idx] = True
        order = np.where(mine[conflicts.car], per_car[conflicts.car], res.order)
        return dataclasses.replace(res, order=order)


class MergeTacticalController(TacticalController):
    """The layer's controller with the merge's sense of "giving way" for road trust: a car
    ahead of the gap the ego aims for (the chosen gap's lead and the cars in front of it on
    merge-v0, the cars ahead of the ego in its own lane on merge-main-v0) gives way by speeding
    up, not by braking — braking there closes the gap (or is a brake-check) and must not earn
    trust. Every other car gives way by braking (the layer's default). The ego sets
    :attr:`speed_up_ids` before each decision."""

    def __init__(self, *args, **kwargs):
        super().__init__(*args, **kwargs)
        self.speed_up_ids: frozenset[int] = frozenset()

    def reset(self) -> None:
        super().reset()
        self.speed_up_ids = frozenset()

    def give_way_direction(self, nb: Neighbours, heading: np.ndarray) -> np.ndarray:
        d = super().give_way_direction(nb, heading)
        if not self.speed_up_ids or not len(d):
            return d
        ahead = np.isin(np.asarray(nb.ids, int), list(self.speed_up_ids))
        return np.where(ahead[:, None], -d, d)
