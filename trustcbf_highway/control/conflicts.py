"""Path conflicts of the tactical layer as plain arrays (:class:`ConflictSet`) and the per-car
summary of their order (:func:`car_orders`); docs/tactical.md."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from trustcbf_highway.control.tactical_config import OTHER_FIRST
from trustcbf_highway.errors import ConfigError

__all__ = ["ConflictSet", "car_orders"]


@dataclass(frozen=True)
class ConflictSet:
    """n conflicts between the ego's path and the paths of m cars (remaining distances).

    Attributes
    ----------
    car : (n,) int ndarray
        Index of the car (into the step's neighbour arrays, 0..m-1).
    ego_in, ego_out : (n,) ndarray
        Ego's remaining distance to the conflict's entry and exit along its path [m].
    other_in, other_out : (n,) ndarray
        The car's remaining distance to the same conflict along the path it lies on [m].
    priority : (n,) int ndarray
        +1: the ego's lane has priority; −1: the car's; 0: equal.
    key : (n,) int ndarray
        Stable identity of the conflict across steps (hysteresis), e.g. car id and the entry's
        position on the ego's route.
    """

    car: np.ndarray
    ego_in: np.ndarray
    ego_out: np.ndarray
    other_in: np.ndarray
    other_out: np.ndarray
    priority: np.ndarray
    key: np.ndarray

    @classmethod
    def empty(cls) -> ConflictSet:
        z = np.zeros(0)
        zi = np.zeros(0, dtype=int)
        return cls(zi, z, z, z, z, zi, zi)

    @classmethod
    def build(
        cls,
        car,
        ego_in,
        ego_out,
        other_in,
        other_out,
        priority=None,
        key=None,
    ) -> ConflictSet:
        """Validated construction from array-likes (hand-built geometry, tests, merges).

        ``priority`` defaults to 0 (equal), ``key`` to ``car * 1000 + k``.
        """
        car = np.asarray(car, dtype=int).reshape(-1)
        n = len(car)
        arrs = []
        for name, a in (("ego_in", ego_in), ("ego_out", ego_out), ("other_in", other_in),
                        ("other_out", other_out)):  # fmt: skip
            a = np.asarray(a, dtype=float).reshape(-1)
            if a.shape != (n,):
                raise ConfigError(f"ConflictSet.{name} needs {n} entries, got {a.shape[0]}")
            if not np.all(np.isfinite(a)):
                raise ConfigError(f"ConflictSet.{name} must be finite")
            arrs.append(a)
        if np.any(arrs[1] < arrs[0]) or np.any(arrs[3] < arrs[2]):
            raise ConfigError("ConflictSet: every interval needs in <= out")
        pr = np.zeros(n, int) if priority is None else np.sign(np.asarray(priority)).astype(int)
        ky = car * 1000 + np.arange(n) if key is None else np.asarray(key, dtype=int).reshape(-1)
        if pr.shape != (n,) or ky.shape != (n,):
            raise ConfigError(f"ConflictSet.priority and key need {n} entries")
        return cls(car, *arrs, pr, ky)

    def __len__(self) -> int:
        return len(self.car)


def car_orders(conflicts: ConflictSet, order: np.ndarray, m: int) -> np.ndarray:
    """Per car: OTHER_FIRST if any of its conflicts is other first, EGO_FIRST if it has
    conflicts and all are ego first, NO_CONFLICT without conflicts; (m,) int."""
    out = np.zeros(m, dtype=int)
    if len(conflicts.car):
        out[conflicts.car] = 1  # EGO_FIRST
        out[conflicts.car[np.asarray(order) == OTHER_FIRST]] = OTHER_FIRST
    return out
