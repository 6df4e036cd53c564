"""The safety filter's vocabulary: which controllers it takes, its defaults and the meta-action map.

No gymnasium here, so the ``-rl-`` registration and the CLI's ``envs`` listing read these without
importing the wrapper.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from trustcbf_highway.errors import ConfigError

#: The controller names the filter takes (the vocabulary of trustcbf_highway/controllers.py, the
#: filtering ones; ``"fixed"`` with ``alpha=`` is the mode-name spelling of ``"fixed:<α>"``).
FILTER_CONTROLLERS = ("trust-road", "trust", "fixed:<α>")
DEFAULT_FILTER_CONTROLLER = "trust-road"
SPEED_GOVERNOR_TIME_S = 0.5  # [s] time constant of the speed-limit cap of route steering
DEFAULT_META_ACCELERATION_MPS2 = 2.0

#: How a DiscreteMetaAction becomes a reference (acceleration; steering), see the class docstring.
META_ACTION_MAP: Mapping[str, str] = {
    "FASTER": "a = +meta_acceleration_mps2; steer to the target lane",
    "SLOWER": "a = -meta_acceleration_mps2; steer to the target lane",
    "IDLE": "a = 0 (hold the current speed); steer to the target lane (hold it)",
    "LANE_LEFT": "target lane id - 1 if reachable (highway-env's rule); a = 0; steer to it",
    "LANE_RIGHT": "target lane id + 1 if reachable (highway-env's rule); a = 0; steer to it",
}


def _filter_controller(controller: Any, alpha: Any) -> tuple[str, str | None, float | None]:
    """``(mode, trust_model, alpha)`` of a filter's controller name (see :data:`FILTER_CONTROLLERS`).

    ``alpha`` [1/s] is the fixed rate (``"fixed"``) or the initial rate of the trust controllers;
    None keeps the env's. :class:`ConfigError` names a bad name or a rate given twice differently.
    """
    from trustcbf_highway.controllers import parse_controller

    if alpha is not None and (
        isinstance(alpha, bool)
        or not isinstance(alpha, (int, float))
        or not math.isfinite(alpha)
        or alpha <= 0
    ):
        raise ConfigError(
            f"TrustCBFSafetyFilter alpha must be a finite number > 0 or None, got {alpha!r}"
        )
    allowed = ", ".join(repr(c) for c in FILTER_CONTROLLERS)
    if controller == "fixed":  # the mode name: the rate comes from alpha= (or the env's)
        return "fixed", None, None if alpha is None else float(alpha)
    if controller == "none":
        raise ConfigError(
            "TrustCBFSafetyFilter controller 'none' does not filter: use filter=False (the same "
            f"info fields, for A/B comparisons), or one of {allowed}"
        )
    try:
        choice = parse_controller(controller)
    except ConfigError as err:
        raise ConfigError(f"TrustCBFSafetyFilter: {err} (the filter takes {allowed})") from None
    if choice.kind not in ("trust", "trust-road", "fixed"):
        why = (
            "the tactical layer drives its own route and cannot filter a policy"
            if choice.kind.startswith("tactical")
            else "highway-env's IDM driver ignores the policy"
        )
        raise ConfigError(
            f"TrustCBFSafetyFilter controller {controller!r}: {why}; the filter takes {allowed}"
        )
    keys = choice.env_config()
    if alpha is not None and choice.alpha is not None and float(alpha) != choice.alpha:
        raise ConfigError(
            f"TrustCBFSafetyFilter controller {controller!r} sets alpha={choice.alpha!r}, but "
            f"alpha={alpha!r} is given too; drop one of them"
        )
    rate = choice.alpha if choice.alpha is not None else alpha
    trust_model = keys.get("trust_model", "paper" if choice.kind == "trust" else None)
    return keys["controller"], trust_model, None if rate is None else float(rate)
