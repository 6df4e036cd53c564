"""Road-aware trust: evidence against an indifferent-driver nominal (docs/design.md §9). Departs from the paper.

Why a second estimator
----------------------
On the road the paper's trust sign comes from the margin d alone (Eq. (trust)): a car that rushes
through a conflict *adds* margin and looks cooperative, a cooperative car stopped beside the ego's
path removes margin and looks hostile, and the angle direction score is ≈ 0.96 for every label
(docs/design.md §2, §7–8). What tells intent is not the margin but *what the car chose compared with what
a driver who ignores the ego would have done*.

The idea
--------
For every neighbour j the ego predicts the acceleration a_j^n of an **indifferent driver** in j's
place — IDM with j's observed leader and desired speed and, at intersections, the road's priority
rule (a virtual stop line when j must yield) — computed by the ego from observations only
(``vehicles/ego.py``). The instantaneous evidence is j's measured deviation from that nominal,
projected on the direction in which j's velocity raises the barrier (docs/design.md §2):

    δ_j = ŝ_a · (a_j − a_j^n),   ŝ_a = (∂h_ij/∂v_j) / ‖∂h_ij/∂v_j‖,

δ_j > 0: j gives up its nominal motion for i's safety (cooperative); δ_j < 0: j departs from its
nominal *against* i's safety (adversarial); δ_j ≈ 0: j ignores i (indifferent). Evidence is
accumulated with a leaky integrator, gained slowly and lost fast:

    Ė_j = −E_j/τ + w_j g(δ_j),   g(δ) = k₊ (δ − δ₀)₊ − k₋ (−δ − δ₀)₊,   ρ_j = tanh(E_j/E₀),

optionally with E_j ≤ E_max (``max_evidence``: trust banked in a long cooperative-looking phase
— a cut-in's set-up, a fake-yielder's wait — is capped, so that the attack takes it back within
a few frames; off by default, see the README's "What was tried"), where δ_j also carries the
(negative) lane-change evidence of ``vehicles/nominal.py`` — braking beyond MOBIL's safety limit
that j's cut-in imposes on i — with a dead zone δ₀ for model mismatch and a relevance weight
w_j = 1/(1 + max(h0_j,0)/h_w) that discounts cars far from any conflict. ρ_j feeds the same
bounded, Lipschitz α̇ = f_α(ρ) as the paper's metric.

For a car in a **parallel lane** (one that does not meet the ego's path, ``extras["parallel"]``)
only adversarial longitudinal evidence counts: such a car cannot yield anything to the ego by its
speed, so a departure that opens the gap is not cooperative, while one that closes the gap or
brings its speed towards the ego's (*pacing*, ``vehicles/nominal.py``) is the set-up of a cut-in
or a block: δ_j = min(min(δ_j, 0, pacing_j) + m, 0) with the margin m (``parallel_lanes``,
``parallel_margin_mps2``), before the lateral evidence is added.

Not exploitable by design
-------------------------
Trust that *relaxes* constraints invites deception: a fake-yielder earns a high α, the ego commits,
and a late fall of α cannot undo it (docs/design.md §9). :meth:`RoadTrust.extra_radius` therefore lets trust
also set the **uncertainty radius** b_j: b_j += b_trust·(1 − max(ρ_j, 0)), so a car that has not
earned trust is guarded against with a larger acceleration ball, and a wrong trust can only shrink
a ball back to the measured-motion baseline instead of weakening the barrier. The ego applies it
before building the CBF rows (``RoadTrustConfig.radius_gain_mps2``; 0 disables it).

The paper's components ρ_d, ρ_θ and d are reported as NaN by this estimator, except ρ_θ, which
is the projection score ½(1 + tanh(k δ)) of docs/design.md §2 for comparison.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.estimators import TrustContext, TrustEstimator, TrustOutput
from trustcbf_highway.errors import ConfigError

__all__ = ["RoadTrustConfig", "RoadTrust"]


@dataclass(frozen=True)
class RoadTrustConfig(ConfigBase):
    """Parameters of :class:`RoadTrust` (see the module docstring for the equations)."""

    tau_s: float = param(3.0, gt=0.0, doc="leak time constant τ of the evidence [s]")
    evidence_scale: float = param(0.5, gt=0.0, doc="E₀ in ρ = tanh(E/E₀) [m/s]")
    dead_zone_mps2: float = param(0.2, ge=0.0, doc="δ₀: deviations below this are ignored [m/s²]")
    gain_positive: float = param(1.0, ge=0.0, doc="k₊, weight of cooperative evidence [-]")
    gain_negative: float = param(2.0, ge=0.0, doc="k₋, weight of adversarial evidence [-]")
    relevance_h0: float = param(4.0, gt=0.0, doc="h_w of the relevance weight [-]")
    radius_gain_mps2: float = param(
        2.0, ge=0.0, doc="b_trust: extra uncertainty radius for untrusted cars [m/s²]"
    )
    radius_for: str = param(
        "untrusted",
        choices=("untrusted", "distrusted", "deviating"),
        doc="extra radius b_trust·(1 − max(ρ,0)) for every car not yet trusted, b_trust·max(−ρ,0) "
        "only for cars with negative trust, or b_trust·|ρ| for every car that departs from the "
        "indifferent nominal either way (a yield may be a fake-yield's set-up)",
    )
    direction_gain: float = param(1.0, gt=0.0, doc="k of the reported ρ_θ = (1+tanh(kδ))/2")
    parallel_lanes: str = param(
        "pacing",
        choices=("pacing", "as-conflict"),
        doc="cars in lanes that do not meet the ego's path (``extras['parallel']``): only "
        "adversarial longitudinal evidence counts, min(min(δ, 0, ``extras['pacing_mps2']``) + "
        "parallel_margin_mps2, 0) (``vehicles/nominal.py``), or, with ``as-conflict``, the same "
        "as any other car's",
    )
    parallel_margin_mps2: float = param(
        0.3,
        ge=0.0,
        doc="extra dead zone for the adversarial evidence of cars in parallel lanes [m/s²]",
    )
    max_evidence: float = param(
        float("inf"),
        gt=0.0,
        doc="E_max: cooperative evidence is never banked beyond it, so that an attack after a "
        "trusted phase can take trust back within about E_max/(k₋|δ|) s [m/s]",
    )


class RoadTrust(TrustEstimator):
    """Counterfactual, leaky-integrated trust (see module docstring). Memory keyed by neighbour id.

    Parameters
    ----------
    config : ControllerConfig or RoadTrustConfig, optional
        A controller config contributes its ``road`` entry.
    """

    name = "road"

    def __init__(self, config=None):
        if config is None:
            config = RoadTrustConfig()
        elif not isinstance(config, RoadTrustConfig):
            config = getattr(config, "road", None) or RoadTrustConfig()
        self.config = config
        self._evidence: dict[int, float] = {}
        self._rho: dict[int, float] = {}

    def reset(self) -> None:
        self._evidence.clear()
        self._rho.clear()

    def trust_of(self, ids: np.ndarray) -> np.ndarray:
        """Last ρ for each id (0 for cars never evaluated)."""
        return np.array([self._rho.get(int(i), 0.0) for i in ids], dtype=float)

    def extra_radius(self, ids: np.ndarray) -> np.ndarray:
        """Extra uncertainty radius [m/s²] per id from the previous step's trust:
        b_trust·(1 − max(ρ, 0)) (``radius_for="untrusted"``), b_trust·max(−ρ, 0)
        (``"distrusted"``) or b_trust·|ρ| (``"deviating"``)."""
        gain = self.config.radius_gain_mps2
        if gain == 0.0:
            return np.zeros(len(ids))
        rho = self.trust_of(ids)
        if self.config.radius_for == "distrusted":
            return gain * np.maximum(-rho, 0.0)
        if self.config.radius_for == "deviating":
            return gain * np.abs(rho)
        return gain * (1.0 - np.maximum(rho, 0.0))

    def deviation(self, ctx: TrustContext) -> np.ndarray:
        """δ_j = ŝ_a · (a_j − a_j^n) [m/s²]; 0 where j's acceleration or nominal is unknown.

        ŝ_a is ∂h/∂v_j unless ``ctx.extras["direction"]`` (m, 2) gives the direction explicitly —
        on multi-lane roads the ego passes the along-lane direction away from itself (a car ahead
        that speeds up or a car behind that brakes opens the gap), because for a car in the next
        lane the ellipse's gradient is dominated by the lateral offset the ego intends to close."""
        return np.array(self._deviation(ctx), dtype=float)

    def _deviation(self, ctx: TrustContext) -> list[float]:
        """:meth:`deviation` as a list. In the plane (two columns) per car on plain floats:
        ‖s‖ = √(s₀² + s₁²) (``np.linalg.norm``), ŝ = s / max(‖s‖, 1e-12) where ‖s‖ > 1e-12 else 0,
        δ = 0 + ŝ₀d₀ + ŝ₁d₁ (``np.einsum``'s sum, which starts at +0), non-finite δ → 0 — the
        numpy expressions' values bit for bit (``tests/control/test_road_trust.py``)."""
        m = len(ctx.ids)
        if ctx.accel is None or ctx.accel_nominal is None or ctx.A.shape[1] < 4:
            return [0.0] * m
        s = ctx.A[:, 2:4]
        if ctx.extras and ctx.extras.get("direction") is not None:
            s = np.asarray(ctx.extras["direction"], dtype=float)
        dev = np.asarray(ctx.accel, float) - np.asarray(ctx.accel_nominal, float)
        if s.shape[1] != 2 or dev.shape != s.shape:
            norm = np.linalg.norm(s, axis=1)
            s_hat = np.where(norm[:, None] > 1e-12, s / np.maximum(norm, 1e-12)[:, None], 0.0)
            delta = np.einsum("mi,mi->m", s_hat, dev)
            return np.where(np.isfinite(delta), delta, 0.0).tolist()
        out = []
        for (s0, s1), (d0, d1) in zip(s.tolist(), dev.tolist()):
            norm = math.sqrt(s0 * s0 + s1 * s1)
            if norm > 1e-12:  # (then norm is no NaN and max(norm, 1e-12) is norm)
                delta = 0.0 + (s0 / norm) * d0 + (s1 / norm) * d1
            else:
                delta = 0.0 + 0.0 * d0 + 0.0 * d1
            out.append(delta if math.isfinite(delta) else 0.0)
        return out

    def evaluate(self, ctx: TrustContext) -> TrustOutput:
        """ρ_j for every neighbour (module docstring). Per car on plain floats (the same
        operations, in the same order, with numpy's ``maximum``/``minimum`` semantics:
        :func:`_np_max`, :func:`_np_min`); the tanh on arrays (numpy's tanh is not libm's)."""
        cfg = self.config
        delta = self._deviation(ctx)
        m = len(delta)
        if cfg.parallel_lanes == "pacing" and ctx.extras and ctx.extras.get("parallel") is not None:
            parallel = np.asarray(ctx.extras["parallel"], dtype=bool)
            pacing = np.asarray(ctx.extras.get("pacing_mps2", np.zeros(len(parallel))), float)
            if parallel.shape != (m,) or pacing.shape != (m,):
                raise ConfigError(
                    f"extras['parallel'] and extras['pacing_mps2'] need one entry per neighbour "
                    f"({m}); got {parallel.shape} and {pacing.shape}"
                )
            margin = cfg.parallel_margin_mps2
            delta = [
                _np_min(_np_min(_np_min(d, 0.0), q) + margin, 0.0) if par else d
                for d, q, par in zip(delta, pacing.tolist(), parallel.tolist())
            ]  # fmt: skip
        if ctx.extras and "lateral_mps2" in ctx.extras:
            lateral = np.asarray(ctx.extras["lateral_mps2"], dtype=float)
            if lateral.shape == (m,):
                delta = [d + q for d, q in zip(delta, lateral.tolist())]
            else:  # broadcast as numpy does (or raise as it does)
                delta = (np.asarray(delta, float) + lateral).tolist()
        d0, k_pos, k_neg = cfg.dead_zone_mps2, cfg.gain_positive, cfg.gain_negative
        g = [k_pos * _np_max(d - d0, 0.0) - k_neg * _np_max(-d - d0, 0.0) for d in delta]
        h0 = ctx.extras.get("h0") if ctx.extras else None
        if h0 is None:
            weight = [1.0] * len(ctx.ids)
        else:
            h_w = cfg.relevance_h0
            weight = [1.0 / (1.0 + _np_max(h, 0.0) / h_w)
                      for h in np.asarray(h0, float).reshape(-1).tolist()]  # fmt: skip
        decay = float(np.exp(-ctx.dt / cfg.tau_s))
        dt = float(ctx.dt)
        ids = [int(i) for i in np.asarray(ctx.ids).tolist()]
        if len(set(ids)) == len(ids) and len(weight) == len(g) == len(ids):  # one pass
            get, e_max = self._evidence.get, cfg.max_evidence
            e = [_np_min(get(i, 0.0) * decay + w * gk * dt, e_max)
                 for i, w, gk in zip(ids, weight, g)]  # fmt: skip
            rho = np.tanh(np.array(e, dtype=float) / cfg.evidence_scale)
            self._evidence.update(zip(ids, e))
            self._rho.update(zip(ids, rho.tolist()))
        else:  # a repeated id sees its own update
            weight_a, g_a = np.asarray(weight, float), np.asarray(g, float)
            weight_a, g_a = np.broadcast_arrays(weight_a, g_a)
            rho = np.empty(len(ids))
            for k, i in enumerate(ids):
                e = self._evidence.get(i, 0.0) * decay + weight_a[k] * g_a[k] * dt
                e = min(e, cfg.max_evidence)
                self._evidence[i] = e
                rho[k] = np.tanh(e / cfg.evidence_scale)
                self._rho[i] = float(rho[k])
        rho_theta = 0.5 * (1.0 + np.tanh(cfg.direction_gain * np.asarray(delta, float)))
        nan = np.full(len(ctx.ids), np.nan)
        return TrustOutput(rho=rho, rho_d=nan, rho_theta=rho_theta, d=nan)


def _np_max(a: float, b: float) -> float:
    """``np.maximum(a, b)`` on floats: NaN if either is NaN, else ``a`` if ``a > b`` else ``b``
    (so ``b`` on a tie, e.g. of ±0)."""
    if a > b:
        return a
    return a if a != a else b


def _np_min(a: float, b: float) -> float:
    """``np.minimum(a, b)`` on floats: NaN if either is NaN, else ``a`` if ``a < b`` else ``b``."""
    if a < b:
        return a
    return a if a != a else b
