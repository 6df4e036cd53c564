"""Reproduction of the paper's simulation (Section "Simulation Results", docs/design.md §1).

Three intact unicycles (inputs v, ω) navigate to their targets along straight nominal paths; one
adversary (a single integrator) chases robot 1 at 1 m/s and two uncooperative agents move
horizontally at constant speed, ignoring everyone. Every intact robot runs Algorithm 1
(:class:`~trustcbf_highway.control.controller.TrustCBFController`) against all five others.

Parameters follow the paper where it gives them: α_0 = 0.8, Δt = 0.05 s, f_d = tanh(d),
f_θ = tanh(2x), k_s = k_ω = 2, uncertainty 10 % of the previous |ẋ_j|. Where it does not, or
where it cannot be followed:

* ρ̄_d: the paper prints 1.0, outside its own range (0, 1) (with tanh that makes ρ ≤ 0 always);
  we use 0.5.
* unicycle barrier point: look-ahead ℓ = 0.25 m; disc radius r = 0.5 m; |v| ≤ 2 m/s,
  |ω| ≤ 3 rad/s (the LP needs input bounds); d normalised by ‖A‖.
* α̇ = k_α ρ with k_α = 5 1/s² (docs/design.md §1: at k_α = 1 the head-on layout fails), α ∈ [0.05, 20].
* each robot knows the others' targets (the paper: "suppose i has knowledge of j's target"):
  n̂_j points from j to its target (for the adversary: to robot 1; for uncooperative agents:
  along their motion).

Two layouts: ``"head_on"`` (the adversary starts 6.5 m in front of robot 1, 1.5 m to its left)
and ``"behind"`` (beside and behind it). With the adversary *exactly* in line, every CBF-QP here
deadlocks (the look-ahead unicycle backs away from a chaser that stays aligned with it; ω has no
effect on h head-on), whatever α — a known limitation of CBF-QPs, not of trust. :func:`run_paper_scenario` returns a :class:`PaperResult` with per-step
trajectories, h, α, ρ per pair and goal-reached flags; :meth:`PaperResult.plot` draws a figure
like the paper's (trajectories; ρ, α and h of robot 1 over time).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.control.barriers import DiscBarrier
from trustcbf_highway.control.controller import ControllerConfig, Neighbours, TrustCBFController
from trustcbf_highway.control.dynamics import KinematicUnicycle
from trustcbf_highway.control.estimation import MotionTracker
from trustcbf_highway.control.rates import RateConfig
from trustcbf_highway.control.trust import TrustConfig

__all__ = ["PaperConfig", "PaperResult", "run_paper_scenario", "AGENT_NAMES"]

AGENT_NAMES = ("robot 1", "robot 2", "robot 3", "adversary", "uncooperative 1", "uncooperative 2")
N_INTACT = 3


@dataclass(frozen=True)
class PaperConfig(ConfigBase):
    """Settings of the paper reproduction (defaults: docs/design.md §1)."""

    mode: Literal["trust", "fixed", "none"] = param("trust", doc="controller mode of the robots")
    alpha: float = param(0.8, gt=0.0, doc="α_0 (trust) or constant α (fixed) [1/s]")
    k_alpha: float = param(5.0, ge=0.0, doc="α̇ = k_α ρ [1/s²]")
    rho_d_bar: float = param(0.5, gt=0.0, lt=1.0, doc="ρ̄_d of Eq. (trust)")
    layout: Literal["head_on", "behind"] = param("head_on", doc="adversary start")
    duration: float = param(15.0, gt=0.0, doc="simulated time [s]")
    dt: float = param(0.05, gt=0.0, doc="control and integration step [s]")
    radius: float = param(0.5, gt=0.0, doc="collision disc radius r [m]")
    lookahead: float = param(0.25, gt=0.0, doc="unicycle look-ahead ℓ [m]")
    adversary_speed: float = param(1.0, ge=0.0, doc="[m/s]")
    uncooperative_speed: float = param(0.6, ge=0.0, doc="[m/s]")
    goal_tolerance: float = param(0.2, gt=0.0, doc="goal reached within this distance [m]")
    solver: str = param("daqp", choices=("daqp", "cvxpy"))

    def controller_config(self) -> ControllerConfig:
        return ControllerConfig(
            mode=self.mode,
            alpha=self.alpha,
            solver=self.solver,
            trust=TrustConfig(beta=1.0, rho_d_bar=self.rho_d_bar, direction="angle"),
            rates=RateConfig(k_alpha=self.k_alpha, alpha_min=0.05, alpha_max=20.0),
        )


@dataclass
class PaperResult:
    """Trajectories and per-pair diagnostics of one run.

    Attributes
    ----------
    config : PaperConfig
    t : (T,) ndarray [s]
    positions : (T, 6, 2) ndarray — all agents, order :data:`AGENT_NAMES` [m]
    h, alpha, rho : (T, 3, 6) ndarray — robot i's view of agent j (NaN on the diagonal)
    min_distance : (T, 3, 6) ndarray — distance between robot i's barrier point and agent j [m]
    goal_reached : (3,) bool ndarray
    final_error : (3,) ndarray — distance to target at the end [m]
    targets : (3, 2) ndarray
    status_counts : dict[str, int] — QP statuses over all robot decisions
    """

    config: PaperConfig
    t: np.ndarray
    positions: np.ndarray
    h: np.ndarray
    alpha: np.ndarray
    rho: np.ndarray
    min_distance: np.ndarray
    goal_reached: np.ndarray
    final_error: np.ndarray
    targets: np.ndarray
    status_counts: dict = field(default_factory=dict)

    @property
    def min_h(self) -> float:
        """Smallest barrier value over all robot–agent pairs and steps."""
        return float(np.nanmin(self.h))

    def summary(self) -> dict:
        return {
            "mode": self.config.mode,
            "alpha0": self.config.alpha,
            "layout": self.config.layout,
            "goals_reached": int(self.goal_reached.sum()),
            "min_h": self.min_h,
            "final_error_m": [round(float(e), 3) for e in self.final_error],
            "max_alpha": float(np.nanmax(self.alpha)),
        }

    def plot(self, path=None):
        """Figure like the paper's: trajectories, and ρ, α, h of robot 1 over time."""
        import matplotlib

        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt

        fig, axes = plt.subplots(2, 2, figsize=(11, 8))
        ax = axes[0, 0]
        colors = ["tab:green", "tab:blue", "tab:cyan", "tab:red", "tab:orange", "tab:brown"]
        for k, name in enumerate(AGENT_NAMES):
            ax.plot(self.positions[:, k, 0], self.positions[:, k, 1], color=colors[k], label=name)
            ax.plot(*self.positions[0, k], "o", color=colors[k])
        ax.plot(self.targets[:, 0], self.targets[:, 1], "k*", ms=10, label="targets")
        ax.set(title=f"Trajectories ({self.config.mode}, α0={self.config.alpha})",
               xlabel="x [m]", ylabel="y [m]", aspect="equal")  # fmt: skip
        ax.legend(fontsize=7, loc="best")
        for ax, data, name in (
            (axes[0, 1], self.rho, "trust ρ_1j [-]"),
            (axes[1, 0], self.alpha, "α_1j [1/s]"),
            (axes[1, 1], self.h, "h_1j [m²]"),
        ):
            for k in range(1, len(AGENT_NAMES)):
                ax.plot(self.t, data[:, 0, k], color=colors[k], label=AGENT_NAMES[k])
            ax.set(title=f"Robot 1: {name}", xlabel="time [s]", ylabel=name)
            ax.legend(fontsize=7)
        axes[1, 1].axhline(0.0, color="k", lw=0.8, ls="--")
        fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            plt.close(fig)
        return fig


def _initial_state(layout: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Robots (3, 3) as (x, y, θ), targets (3, 2), others (3, 2) positions."""
    robots = np.array([[0.0, 0.0, np.pi / 2], [1.5, 0.0, np.pi / 2], [3.0, 0.0, np.pi / 2]])
    targets = np.array([[0.0, 8.0], [1.5, 8.0], [3.0, 8.0]])
    adversary = np.array([-1.5, 6.5]) if layout == "head_on" else np.array([-1.0, -1.5])
    others = np.vstack([adversary, [-3.0, 3.0], [6.0, 5.0]])
    return robots, targets, others


def _reference(x: np.ndarray, target: np.ndarray, dyn: KinematicUnicycle) -> np.ndarray:
    """v = k_s e_s, ω = k_ω (atan2(e_y, e_x) − ψ) with k_s = k_ω = 2 (paper), clipped."""
    e = target - x[:2]
    dist = float(np.hypot(*e))
    heading_err = np.arctan2(e[1], e[0]) - x[2]
    heading_err = (heading_err + np.pi) % (2 * np.pi) - np.pi
    v = 2.0 * dist * max(np.cos(heading_err), 0.0)
    return dyn.clip(np.array([v, 2.0 * heading_err]))


def run_paper_scenario(config: PaperConfig | dict | None = None, **overrides) -> PaperResult:
    """Simulate the paper's scenario; see the module docstring.

    Examples
    --------
    >>> res = run_paper_scenario(mode="trust", duration=1.0)
    >>> res.positions.shape
    (21, 6, 2)
    """
    if config is None:
        config = PaperConfig(**overrides)
    elif not isinstance(config, PaperConfig):
        config = PaperConfig.from_dict(config, **overrides)
    elif overrides:
        config = config.replace(**overrides)
    dyn = KinematicUnicycle(lookahead=config.lookahead, v_min=-2.0, v_max=2.0, omega_max=3.0)
    shape = DiscBarrier(config.radius)
    ccfg = config.controller_config()
    controllers = [TrustCBFController(dyn, shape, ccfg) for _ in range(N_INTACT)]
    trackers = [
        MotionTracker(kind="position", c_rel=0.1, c_abs=0.0, c_new=0.0) for _ in range(N_INTACT)
    ]
    robots, targets, others = _initial_state(config.layout)
    unc_vel = np.array([[config.uncooperative_speed, 0.0], [-config.uncooperative_speed, 0.0]])
    steps = int(round(config.duration / config.dt))
    n = len(AGENT_NAMES)
    T = steps + 1
    pos = np.zeros((T, n, 2))
    H = np.full((T, N_INTACT, n), np.nan)
    AL = np.full_like(H, np.nan)
    RH = np.full_like(H, np.nan)
    DIST = np.full_like(H, np.nan)
    reached = np.zeros(N_INTACT, dtype=bool)
    status_counts: dict[str, int] = {}
    dt = config.dt

    def points() -> np.ndarray:
        p = np.zeros((n, 2))
        for i in range(N_INTACT):
            p[i] = dyn.position(robots[i])
        p[N_INTACT:] = others
        return p

    for step in range(T):
        pts = points()
        pos[step] = np.vstack([robots[:, :2], others])
        # velocities of the agents over the last step (what the robots observe)
        for i in range(N_INTACT):
            ids = np.array([j for j in range(n) if j != i])
            obs_dt = dt if step > 0 else 1.0
            est = trackers[i].update(ids, pts[ids], None, obs_dt)
            # nominal direction of each neighbour: towards its target (known to i)
            n_hat = np.zeros((len(ids), 2))
            for k, j in enumerate(ids):
                if j < N_INTACT:
                    n_hat[k] = targets[j] - pts[j]
                elif j == N_INTACT:
                    n_hat[k] = pts[0] - pts[j]
                else:
                    n_hat[k] = unc_vel[j - N_INTACT - 1]
            nb = Neighbours(ids=ids, y=pts[ids], y_hat=est.y_hat, radius=est.radius,
                            uncertain=est.uncertain, n_hat=n_hat)  # fmt: skip
            u_ref = _reference(robots[i], targets[i], dyn)
            dec = controllers[i].decide(robots[i], u_ref, nb, dt)
            status_counts[dec.status] = status_counts.get(dec.status, 0) + 1
            H[step, i, ids] = dec.h
            AL[step, i, ids] = dec.alpha
            RH[step, i, ids] = dec.rho
            DIST[step, i, ids] = np.linalg.norm(pts[ids] - pts[i], axis=1)
            if np.hypot(*(robots[i, :2] - targets[i])) < config.goal_tolerance:
                reached[i] = True
            if step < steps:
                robots[i] = dyn.step(robots[i], dec.u, dt)
        if step < steps:
            chase = pts[0] - others[0]
            dist = np.hypot(*chase)
            if dist > 1e-9:
                others[0] = others[0] + dt * config.adversary_speed * chase / dist
            others[1:] = others[1:] + dt * unc_vel
    final_err = np.linalg.norm(robots[:, :2] - targets, axis=1)
    return PaperResult(
        config=config, t=np.arange(T) * dt, positions=pos, h=H, alpha=AL, rho=RH,
        min_distance=DIST, goal_reached=reached, final_error=final_err, targets=targets,
        status_counts=status_counts,
    )  # fmt: skip
