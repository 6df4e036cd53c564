"""Scene-level alert: a situation-dependent cap on every α_ij once the ego has met distrusted cars.

Departs from the paper, where each α_ij follows only its own trust, α̇_ij = f_α(ρ_ij)
(Eq. ``eq::alpha_dot``). Per-pair trust cannot protect against a car that looks cooperative until
it strikes (a fake-yielder, docs/design.md §9): its ρ is high exactly when the ego relaxes for it. The
alert uses the ego's *other* observations instead: once it has distrusted ``distrust_count``
distinct neighbours (ρ_j < ``distrust_threshold`` at some step), it takes the traffic to be hostile
and from then on caps every α_ij: after the step's own update (α̇ = f_α(ρ), clip, Theorem 2)

    α_ij(t + dt) ≤ max(α_ij(t) − rate·dt, alpha_alert),

so an α above the cap falls to it at no more than ``rate`` (α stays Lipschitz in time) and one at
or below it can no longer rise above it, whatever its trust. The stored α of cars out of sight
falls the same way (on every step on which the ego rates some car), and cars met after the
alert start at ``min(α_ij(0), alpha_alert)``. The alert is latched until :meth:`SceneAlert.reset`
(the end of an episode). It only ever lowers α (a tighter barrier condition ḣ ≥ −α h); like the
clip to ``[α_min, α_max]`` it takes precedence over Theorem 2's lower bound on α̇, so with
``rates.theorem2`` the QP may need its slack more often.

Off by default (``distrust_count = 0``). On the intersection the best fixed α depends on the
traffic (α = 1 when attacks dominate, α = 2 in mixed traffic); the alert is the scene-level way to
pick between them from what the ego sees. Measured on tuning seeds 0–59 it lost to the best
fixed α in both mixes: the number of distrusted cars separates the two mixes poorly (mixed
traffic raises the alert too, and fake-yielders are not distrusted before they strike), see the
README ("A scene-level α, and the radius gain, at the intersection") and
``benchmarks/scene_distrust.py``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.config import ConfigBase, param

__all__ = ["SceneConfig", "SceneAlert"]


@dataclass(frozen=True)
class SceneConfig(ConfigBase):
    """Parameters of :class:`SceneAlert` (module docstring)."""

    distrust_count: int = param(
        0, ge=0, doc="distinct distrusted neighbours that raise the alert (0: never)"
    )
    distrust_threshold: float = param(
        -0.1, gt=-1.0, le=0.0, doc="ρ below which a neighbour counts as distrusted [-]"
    )
    alpha_alert: float = param(
        1.0, gt=0.0, lt=math.inf, doc="cap on every α_ij once the alert is raised [1/s]"
    )
    rate: float = param(2.0, gt=0.0, lt=math.inf, doc="fastest fall of α_ij towards the cap [1/s²]")


class SceneAlert:
    """The ego's latched scene-level alert (module docstring). Memory: the distrusted ids."""

    def __init__(self, config: SceneConfig | None = None):
        self.config = config or SceneConfig()
        self._distrusted: set[int] = set()

    def reset(self) -> None:
        """Forget every distrusted neighbour (and so the alert)."""
        self._distrusted.clear()

    @property
    def enabled(self) -> bool:
        return self.config.distrust_count > 0

    @property
    def raised(self) -> bool:
        """True once ``distrust_count`` distinct neighbours have been distrusted."""
        return self.enabled and len(self._distrusted) >= self.config.distrust_count

    @property
    def n_distrusted(self) -> int:
        return len(self._distrusted)

    def observe(self, ids: np.ndarray, rho: np.ndarray) -> None:
        """Record the neighbours whose trust ρ (shape (m,), NaN ignored) is below the threshold."""
        if not self.enabled:
            return
        low = np.asarray(rho, dtype=float) < self.config.distrust_threshold
        self._distrusted.update(int(i) for i in np.asarray(ids)[low].tolist())

    def initial_alpha(self, alpha0: float) -> float:
        """α_ij(0) of a neighbour met now: ``alpha0``, or at most ``alpha_alert`` after the alert."""
        return min(alpha0, self.config.alpha_alert) if self.raised else alpha0

    def cap(self, alpha: np.ndarray, alpha_next: np.ndarray, dt: float) -> np.ndarray:
        """``min(α_next, max(α − rate·dt, alpha_alert))`` once raised, else ``α_next`` unchanged.

        ``alpha`` is α_ij at the start of the step, ``alpha_next`` the step's own update of it
        (shape (m,) each); ``dt`` [s] ≥ 0."""
        alpha_next = np.asarray(alpha_next, dtype=float)
        if not self.raised:
            return alpha_next
        bound = np.maximum(
            np.asarray(alpha, dtype=float) - self.config.rate * dt, self.config.alpha_alert
        )
        return np.minimum(alpha_next, bound)
