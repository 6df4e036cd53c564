"""Estimates of the neighbours' motion ŷ_j and of the uncertainty radius b_j (Assumption 2).

The paper realises Assumption 2 by bounding ẋ_j(t) with ẋ_j(t − Δt): "the maximum normed
difference [...] is 10 % of the norm of ẋ_j(t − Δt)". :class:`MotionTracker` does this from
observations only (never from labels or controllers):

* ``kind="position"`` (single-integrator view, the paper): y_j = p_j, ŷ_j = finite-difference
  velocity of the last step, F̂_j a ball on ẋ_j of radius ``c_rel ‖ŷ_j‖ + c_abs``;
* ``kind="double"`` (vehicles, docs/design.md §2): y_j = (p_j, v_j) with v_j observed, ŷ_j = (v_j, â_j)
  with â_j the finite-difference acceleration, the ball covering the acceleration only, radius
  ``c_rel ‖â_j‖ + c_abs`` [m/s²].

A neighbour seen for the first time — or again after missed observations, whose finite
difference would span several steps — has no history: ŷ uses zero acceleration (or, for
positions, zero velocity) and the ball gets the extra radius ``c_new`` for that step.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from trustcbf_highway.errors import ConfigError

__all__ = ["MotionEstimate", "MotionTracker"]


@dataclass(frozen=True)
class MotionEstimate:
    """ŷ_j (m, n_j), radius b_j (m,), mask of uncertain components (n_j,), accel (m, 2)."""

    y: np.ndarray
    y_hat: np.ndarray
    radius: np.ndarray
    uncertain: np.ndarray
    accel: np.ndarray


@dataclass
class MotionTracker:
    """Finite-difference motion estimates keyed by neighbour id (see module docstring)."""

    kind: str = "double"
    c_rel: float = 0.1
    c_abs: float = 0.2
    c_new: float = 1.0
    _last: dict[int, np.ndarray] = field(default_factory=dict, repr=False)
    _seen: dict[int, int] = field(default_factory=dict, repr=False)
    _step: int = field(default=0, repr=False)

    def __post_init__(self) -> None:
        if self.kind not in ("position", "double"):
            raise ConfigError(
                f"MotionTracker.kind must be 'position' or 'double', got {self.kind!r}"
            )
        if self.c_rel < 0 or self.c_abs < 0 or self.c_new < 0:
            raise ConfigError("MotionTracker radii c_rel, c_abs, c_new must be >= 0")

    def reset(self) -> None:
        self._last.clear()
        self._seen.clear()
        self._step = 0

    def update(
        self, ids: np.ndarray, positions: np.ndarray, velocities: np.ndarray | None, dt: float
    ) -> MotionEstimate:
        """Observe m neighbours at one step and return their estimates.

        Parameters
        ----------
        ids : (m,) int ndarray
        positions : (m, 2) ndarray [m]
        velocities : (m, 2) ndarray [m/s]; required for ``kind="double"``.
        dt : float
            Time since the previous observation [s].
        """
        if not dt > 0:
            raise ConfigError(f"MotionTracker.update: dt must be > 0 s, got {dt}")
        positions = np.asarray(positions, dtype=float).reshape(-1, 2)
        m = len(positions)
        ids = np.asarray(ids, dtype=int)
        if self.kind == "position":
            obs = positions
        else:
            if velocities is None:
                raise ConfigError("MotionTracker(kind='double') needs velocities")
            obs = np.asarray(velocities, dtype=float).reshape(-1, 2)
        rate = np.zeros((m, 2))
        new = np.ones(m, dtype=bool)
        self._step += 1
        prev = np.empty((m, 2))
        kept = obs.copy()  # rows stored below: this step's observations, never written again
        last_of, seen = self._last, self._seen
        for k, i in enumerate(ids.tolist()):
            last = last_of.get(i)
            if last is not None and seen.get(i) == self._step - 1:
                new[k] = False  # else never seen, or missed frames: no valid finite difference
                prev[k] = last
            last_of[i] = kept[k]
            seen[i] = self._step
        old = ~new
        rate[old] = (obs[old] - prev[old]) / dt  # elementwise: the same values row by row
        # ‖rate‖ per row as np.linalg.norm(rate, axis=1) computes it, without its dispatch
        norm = np.sqrt(np.add.reduce(rate * rate, axis=1))
        radius = self.c_rel * norm + self.c_abs + self.c_new * new
        if self.kind == "position":
            return MotionEstimate(
                y=positions,
                y_hat=rate,
                radius=radius,
                uncertain=np.ones(2, bool),
                accel=np.zeros((m, 2)),
            )
        y = np.concatenate((positions, obs), axis=1)  # = np.hstack, without its dispatch
        y_hat = np.concatenate((obs, rate), axis=1)
        mask = np.array([False, False, True, True])
        return MotionEstimate(y=y, y_hat=y_hat, radius=radius, uncertain=mask, accel=rate)
