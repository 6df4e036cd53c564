"""The tactical layer's liveness guard: detects a stall (a mutual wait) and names the standing
cars the ego may pass (docs/design.md: liveness guard; docs/tactical.md)."""

from __future__ import annotations

import numpy as np

from trustcbf_highway.control.conflicts import ConflictSet
from trustcbf_highway.control.crossing_order import OrderResult
from trustcbf_highway.control.tactical_config import OTHER_FIRST, TacticalConfig

__all__ = ["LivenessGuard"]


class LivenessGuard:
    """Detects a stall and names the standing cars the ego may pass (docs/design.md: liveness guard).

    A stall: the ego slower than ``stall_speed`` for more than ``stall_time`` while every car it
    waits for (an other-first conflict) is standing or, at its current speed, arrives after the
    ego would have cleared — i.e. no car can reach a conflict before the ego; a mutual wait.
    The rule that breaks it: the standing blockers over which the ego has the road's priority
    (or equal priority and is nearer the conflict), or whose yield is trusted, are released
    (passed first); after ``stall_release_any`` every standing, not distrusted blocker is.
    Each stall is counted once (:attr:`stalls`), until the ego moves again.
    """

    def __init__(self, config: TacticalConfig | None = None):
        self.config = config or TacticalConfig()
        self.reset()

    def reset(self) -> None:
        self.slow_s = 0.0
        self.stalls = 0
        self._in_stall = False
        self._released: set[int] = set()

    @property
    def stalled(self) -> bool:
        return self._in_stall

    @property
    def has_released(self) -> bool:
        """Some car is released (:meth:`forget` has something to cancel)."""
        return bool(self._released)

    def released_mask(self, ids: np.ndarray) -> np.ndarray:
        if not self._released:
            return np.zeros(len(ids), bool)
        return np.array([int(i) in self._released for i in np.asarray(ids).tolist()], bool)

    def update(
        self,
        dt: float,
        ego_speed: float,
        ids: np.ndarray,
        conflicts: ConflictSet,
        order: OrderResult,
        other_speed: np.ndarray,
        rho: np.ndarray,
    ) -> None:
        """Advance the stall timer by one step and update the released cars."""
        cfg = self.config
        ids = np.asarray(ids, dtype=int)
        if ego_speed >= cfg.stall_speed_mps:
            if self._in_stall and ego_speed >= 2.0 * cfg.stall_speed_mps:
                self._in_stall = False
            self.slow_s = 0.0
            # keep releases while the ego is still before the released conflicts
            return
        self.slow_s += dt
        if self.slow_s <= cfg.stall_time_s:
            return
        second = np.asarray(order.order) == OTHER_FIRST
        if not second.any():
            return  # standing for some other reason (leader, footprint): not the order's stall
        j = conflicts.car[second]
        vj = np.asarray(other_speed, float)[j]
        standing = vj < cfg.stall_speed_mps
        cv_arrival = np.where(
            standing, np.inf, np.maximum(conflicts.other_in[second], 0.0) / np.maximum(vj, 1e-6)
        )
        if not np.all(standing | (cv_arrival > order.t_clear[second])):
            return  # a moving car really arrives first: waiting is right
        r = np.asarray(rho, float)[j]
        prio = conflicts.priority[second]
        nearer = conflicts.ego_in[second] < conflicts.other_in[second]
        ok = standing & ((prio > 0) | ((prio == 0) & nearer) | (r >= cfg.trust_threshold))
        if self.slow_s > cfg.stall_release_any_s:
            ok |= standing & (r > cfg.distrust_threshold)
        if cfg.release_distrusted:
            ok |= standing & (self.slow_s > cfg.stall_release_any_s)
        if not ok.any():
            return
        if not self._in_stall:
            self.stalls += 1
            self._in_stall = True
        self._released |= set(ids[j[ok]].tolist())

    def forget(self, ids_moving: np.ndarray) -> None:
        """Cancel the release of cars that moved off again (they no longer wait)."""
        for i in np.asarray(ids_moving, dtype=int).tolist():
            self._released.discard(int(i))
