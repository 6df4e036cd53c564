"""Settings and order codes of the tactical layer: :class:`TacticalConfig`, EGO_FIRST / OTHER_FIRST,
the reasons of an order (docs/tactical.md)."""

from __future__ import annotations

from dataclasses import dataclass

from trustcbf_highway.config import ConfigBase, param
from trustcbf_highway.errors import ConfigError

__all__ = ["EGO_FIRST", "OTHER_FIRST", "NO_CONFLICT", "REASONS", "TacticalConfig"]

EGO_FIRST = 1
OTHER_FIRST = -1
NO_CONFLICT = 0

#: Why a conflict got its order (``OrderResult.reason``).
REASONS = (
    "other-inside", "committed", "physics", "trusted-yield", "priority", "released", "wait",
    "queued", "peer",
)  # fmt: skip


@dataclass(frozen=True)
class TacticalConfig(ConfigBase):
    """Parameters of the tactical layer (the ``"tactical"`` entry of ``controller_config``)."""

    trust_threshold: float = param(0.3, ge=-1.0, le=1.0, doc="ρ at or above it: trusted [-]")
    distrust_threshold: float = param(-0.3, ge=-1.0, le=1.0, doc="ρ at or below: distrusted [-]")
    ego_accel_mps2: float = param(3.0, gt=0.0, doc="ego acceleration assumed to clear [m/s²]")
    ego_speed_max_mps: float = param(
        9.0, gt=0.0, doc="ego speed cap when clearing (the intersection ego's desired speed) [m/s]"
    )
    other_accel_mps2: float = param(4.0, ge=0.0, doc="worst-case acceleration of a car [m/s²]")
    other_speed_max_mps: float = param(
        15.0, gt=0.0, doc="worst-case speed of a distrusted car or one above its limit [m/s]"
    )
    limit_tolerance_mps: float = param(
        1.0, ge=0.0, doc="a car faster than its lane's limit plus this is not law-abiding [m/s]"
    )
    time_margin_s: float = param(0.5, ge=0.0, doc="gap acceptance margin [s]")
    hysteresis_s: float = param(0.3, ge=0.0, doc="extra margin to switch to ego first [s]")
    distrust_margin_s: float = param(1.0, ge=0.0, doc="extra margin against distrusted cars [s]")
    yield_brake_mps2: float = param(3.0, gt=0.0, doc="braking a yielding car is assumed to use")
    yield_margin_m: float = param(0.0, ge=0.0, doc="a yielding car stops this far before [m]")
    yield_evidence_mps2: float = param(
        0.2, ge=0.0, doc="a moving trusted car yields only while braking this hard [m/s²]"
    )
    yield_needs_braking: bool = param(
        True, doc="a moving trusted car must brake (yield_evidence_mps2) for its yield to count"
    )
    stop_brake_mps2: float = param(5.0, gt=0.0, doc="b of the ego's stopping row [m/s²]")
    commit_brake_mps2: float = param(6.0, gt=0.0, doc="ego's hardest braking (commitment) [m/s²]")
    stop_margin_m: float = param(1.5, ge=0.0, doc="ego stops this far before an entry [m]")
    creep_speed_mps: float = param(0.5, gt=0.0, doc="speed used in the stopping row's gradient")
    headway_s: float = param(1.0, ge=0.0, doc="τ of the rear-end row [s]")
    standstill_gap_m: float = param(2.0, ge=0.0, doc="d₀ of the rear-end row [m]")
    backstop_range_m: float = param(15.0, gt=0.0, doc="footprint backstop for cars this near [m]")
    car_length_m: float = param(5.0, gt=0.0, doc="length of the cars and the ego [m]")
    car_width_m: float = param(2.0, gt=0.0, doc="width of the cars and the ego [m]")
    backstop_margin_m: float = param(0.5, ge=0.0, doc="clearance the backstop keeps [m]")
    backstop_corner: float = param(
        1.1, ge=1.0, doc="scale of the backstop ellipse (it cuts the corners of the footprint sum)"
    )
    backstop_kappa: float = param(2.0, gt=0.0, doc="κ of the backstop's high-order barrier [1/s]")
    backstop_kappa_reach: float | None = param(
        None, gt=0.0,
        doc="κ of the backstop against a car that could still reach a conflict before the ego "
        "clears it (None: backstop_kappa) [1/s]",
    )  # fmt: skip
    obstacle_speed_mps: float | None = param(
        None, gt=0.0,
        doc="a car slower than this whose body meets the ego's swept path gets a stopping row "
        "before it, whatever the order (path_obstacles; None: no obstacle rows) [m/s]",
    )  # fmt: skip
    obstacle_margin_m: float = param(
        0.3, ge=0.0, doc="clearance of the ego's swept footprint in the obstacle test [m]"
    )
    obstacle_lookahead_m: float = param(
        25.0, gt=0.0, doc="length of the ego's path searched for obstacles [m]"
    )
    stall_speed_mps: float = param(0.5, gt=0.0, doc="slower than this counts as standing [m/s]")
    stall_time_s: float = param(2.0, gt=0.0, doc="standing this long is a stall [s]")
    stall_release_any_s: float = param(
        6.0, gt=0.0, doc="after this long a stall also releases standing cars with priority [s]"
    )
    release_distrusted: bool = param(False, doc="the guard may also pass distrusted cars")
    peer_floor_speed_mps: float = param(
        2.0, gt=0.0, doc="speed floor of the egos' arrival times in the peer rule [m/s]"
    )
    peer_tie_s: float = param(0.5, ge=0.0, doc="arrival times this close are a tie [s]")

    def validate(self) -> None:
        if self.distrust_threshold >= self.trust_threshold:
            raise ConfigError(
                f"TacticalConfig.distrust_threshold ({self.distrust_threshold}) must be below "
                f"trust_threshold ({self.trust_threshold})"
            )
        if self.commit_brake_mps2 < self.stop_brake_mps2:
            raise ConfigError(
                f"TacticalConfig.commit_brake_mps2 ({self.commit_brake_mps2}) must be >= "
                f"stop_brake_mps2 ({self.stop_brake_mps2})"
            )
        if self.backstop_kappa_reach is not None and self.backstop_kappa_reach > self.backstop_kappa:
            raise ConfigError(
                f"TacticalConfig.backstop_kappa_reach ({self.backstop_kappa_reach}) must be <= "
                f"backstop_kappa ({self.backstop_kappa}): it is the conservative κ, used against "
                "cars still in reach of the ego's conflicts"
            )
        if self.stall_release_any_s < self.stall_time_s:
            raise ConfigError(
                f"TacticalConfig.stall_release_any_s ({self.stall_release_any_s}) must be >= "
                f"stall_time_s ({self.stall_time_s})"
            )
