"""The controller's per-step records: :class:`Neighbours` (what the ego observes, its input) and :class:`Decision` (its output)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from trustcbf_highway.control.barriers import QuadraticBarrier

__all__ = ["Neighbours", "Decision"]


@dataclass(frozen=True)
class Neighbours:
    """What the ego observes about m neighbours at one step (never their labels or controllers).

    Attributes
    ----------
    ids : (m,) int ndarray
        Stable identifiers (α_ij and estimator memory are keyed by them).
    y : (m, n_j) ndarray
        States: positions (m, 2) or positions and velocities (m, 4).
    y_hat : (m, n_j) ndarray
        Estimate of ẋ_j (velocities, or velocities and accelerations).
    radius : (m,) ndarray
        Radius b_j ≥ 0 of the uncertainty ball F̂_j.
    uncertain : (n_j,) bool ndarray, optional
        Components of ẋ_j the ball covers (default all).
    n_hat : (m, n_j) ndarray, optional
        Nominal motion direction of j (paper's n̂_j), if known.
    accel : (m, 2) ndarray, optional
        Measured acceleration of j.
    accel_nominal : (m, 2) ndarray, optional
        Indifferent-driver nominal acceleration (road-aware trust).
    shape : QuadraticBarrier, optional
        Barrier shape for this step (e.g. an ellipse in the current road frame); defaults to the
        controller's.
    extras : dict, optional
        Passed to the trust estimator.
    """

    ids: np.ndarray
    y: np.ndarray
    y_hat: np.ndarray
    radius: np.ndarray
    uncertain: np.ndarray | None = None
    n_hat: np.ndarray | None = None
    accel: np.ndarray | None = None
    accel_nominal: np.ndarray | None = None
    shape: QuadraticBarrier | None = None
    extras: dict | None = None

    @classmethod
    def empty(cls, n_j: int = 4) -> Neighbours:
        return cls(np.zeros(0, int), np.zeros((0, n_j)), np.zeros((0, n_j)), np.zeros(0))

    def __len__(self) -> int:
        return len(self.ids)


@dataclass(frozen=True)
class Decision:
    """Result of one controller step: input, reference and all per-neighbour diagnostics.

    Per-neighbour arrays have shape (m,) and follow ``ids``; trust fields are NaN when not
    evaluated (modes ``none`` and ``fixed``).
    """

    u: np.ndarray
    u_ref: np.ndarray
    mode: str
    status: str
    slack: float
    solve_time_s: float
    qp_time_s: float
    ids: np.ndarray
    h: np.ndarray
    h0: np.ndarray
    alpha: np.ndarray
    alpha_next: np.ndarray
    rho: np.ndarray
    rho_d: np.ndarray
    rho_theta: np.ndarray
    d: np.ndarray
    lp_infeasible: int = 0
    #: Neighbours with a NaN/inf reading in this frame (the frame then falls back).
    nonfinite_inputs: int = 0

    @property
    def fallback(self) -> bool:
        return self.status == "fallback"

    def neighbour_records(self) -> list[dict]:
        """One dict per neighbour with id, h, α, ρ, ρ_d, ρ_θ, d (plain floats)."""
        return [
            {
                "id": int(self.ids[k]),
                "h": float(self.h[k]),
                "h0": float(self.h0[k]),
                "alpha": float(self.alpha[k]),
                "rho": float(self.rho[k]),
                "rho_d": float(self.rho_d[k]),
                "rho_theta": float(self.rho_theta[k]),
                "d": float(self.d[k]),
            }
            for k in range(len(self.ids))
        ]


def _build(cls: type, **fields: object) -> Any:
    """``cls(**fields)`` for a frozen dataclass given *every* field, without its ``__init__``
    (which sets each field through ``object.__setattr__``); for the per-step results."""
    obj = object.__new__(cls)
    obj.__dict__.update(fields)
    return obj
