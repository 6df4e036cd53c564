"""The ego's per-step diagnostics: gap, TTC, h0 and h per observed car, and the ``step_info`` record (docs/contracts.md)."""

from __future__ import annotations

from typing import Any

import numpy as np

from trustcbf_highway.control.barriers import EllipseBarrier, pairwise_barrier
from trustcbf_highway.control.dynamics import omega_from_steering

__all__ = ["EgoDiagnostics"]


class EgoDiagnostics:
    """Mixin of the egos (``vehicles/ego.py``): what they report about the cars they observe.

    Needs the ego's ``position``, ``velocity``, ``heading``, ``speed``, ``LENGTH``, ``WIDTH``,
    ``_shape``, ``_relevant_index``, ``state_vector``, ``dynamics`` and ``last_info``."""

    last_info: dict[str, Any]

    def _pair_geometry(self, others: list) -> tuple[np.ndarray, np.ndarray]:
        """gap [m] (rectangle separation in the ego frame) and TTC [s] per neighbour."""
        if not others:
            return np.zeros(0), np.zeros(0)
        P = np.array([v.position for v in others])
        V = np.array([v.velocity for v in others])
        r = P - self.position
        c, s = np.cos(self.heading), np.sin(self.heading)
        along = np.abs(r[:, 0] * c + r[:, 1] * s)
        across = np.abs(-r[:, 0] * s + r[:, 1] * c)
        gap = np.maximum(along - self.LENGTH, across - self.WIDTH)
        dist = np.maximum(np.linalg.norm(r, axis=1), 1e-9)
        closing = -np.einsum("mi,mi->m", r, V - self.velocity) / dist
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):  # masked below
            ttc = np.where((closing > 1e-6) & (gap > 0), np.maximum(gap, 0.0) / closing, np.inf)
        ttc = np.where(gap <= 0, 0.0, ttc)
        return gap, ttc

    def _neighbour_records(self, others, h, extra=None) -> list[dict]:
        gap, ttc = self._pair_geometry(others)
        h0 = self._position_barrier(others)
        relevant = set(self._relevant_index(others))
        recs = []
        for k, v in enumerate(others):
            rec = {
                "id": int(getattr(v, "vid", -1)),
                "label": str(getattr(v, "label", "unknown")),
                "h": float(h[k]) if len(h) else float("nan"),
                "h0": float(h0[k]),
                "alpha": float("nan"),
                "rho": float("nan"),
                "rho_d": float("nan"),
                "rho_theta": float("nan"),
                "d": float("nan"),
                "gap_m": float(gap[k]),
                "ttc_s": float(ttc[k]),
                "acting": bool(getattr(v, "acting", False)),
                "relevant": k in relevant,
                "behavior": getattr(v, "behavior", None),  # ground truth, scoring only
            }
            if extra is not None and k in extra:
                rec.update(extra[k])
            recs.append(rec)
        return recs

    def _position_barrier(self, others: list, shape: EllipseBarrier | None = None) -> np.ndarray:
        """h0 = rᵀ M r − 1 of the ego's safety ellipse for each car (r: its centre relative to the
        ego's; docs/design.md §2): < 0 while the car's centre is inside the ellipse. The same
        ellipse for every controller (the tactical layer's rows too), so ``min_h0`` compares
        like with like; it is a margin, not contact (contact is the ``collided`` metric)."""
        if not others:
            return np.zeros(0)
        r = np.array([v.position for v in others], dtype=float) - np.asarray(self.position)[None]
        M, c = (shape or self._shape(others)).matrices(len(others))
        return np.einsum("mi,mij,mj->m", r, M, r) - c

    def step_info(self) -> dict:
        """Per-ego part of ``info["trustcbf"]`` (docs/contracts.md) for the last frame."""
        return dict(self.last_info)

    def _diagnostic_h(self, others: list, keep: list, h_kept: np.ndarray) -> np.ndarray:
        """h for every observed car: the decision's values for the cars in the QP (``keep``),
        the same barrier evaluated only for the ignored ones (for the info)."""
        h = np.empty(len(others))
        h[keep] = h_kept
        kept = set(keep)
        rest = [k for k in range(len(others)) if k not in kept]
        if rest:
            ignored = [others[k] for k in rest]
            y = np.array([[*v.position, *v.velocity] for v in ignored])
            bar = pairwise_barrier(self._shape(ignored), self.dynamics, self.state_vector(), y,
                                   kappa=self.controller.config.kappa)  # fmt: skip
            h[rest] = bar.h
        return h

    def _info_dict(self, dec, others, h, extra, elapsed) -> dict:
        return {
            "u": [float(self.action["acceleration"]),
                  float(omega_from_steering(self.action["steering"], self.speed, self.LENGTH))],
            "u_ref": [float(v) for v in dec.u_ref] if dec is not None else [0.0, 0.0],
            "qp_status": dec.status if dec is not None else "none",
            "solve_time_us": float(elapsed * 1e6),
            "fallback": bool(dec.fallback) if dec is not None else False,
            "slack": float(dec.slack) if dec is not None else 0.0,
            "nonfinite_inputs": int(getattr(self, "nonfinite_inputs", 0)),
            "neighbours": self._neighbour_records(others, h, extra),
        }  # fmt: skip
