"""Safety filter for learning agents: the trust-tuned CBF-QP between any policy and the road.

:class:`TrustCBFSafetyFilter` is a :class:`gymnasium.Wrapper` that takes the policy's action as the
ego's reference input u_ref and lets :class:`~trustcbf_highway.vehicles.ego.TrustCBFVehicle` filter
it through its CBF-QP at **every simulation step** (the ego's ``reference_action`` replaces its own
reference; docs/design.md §2). ``info["safety_filter"]`` reports the filtered action, the size of the
intervention and trust/α per neighbour.

:func:`register_rl_envs` registers ``trustcbf/merge-rl-v0``, ``trustcbf/merge-main-rl-v0`` and
``trustcbf/intersection-rl-v0``: the scenario env in ``action_mode="reference"`` (continuous
``[a, steering]`` action) with the filter added by gymnasium's ``additional_wrappers``.

The package holds one idea per module: :mod:`.vocabulary` (the controllers it takes, defaults),
:mod:`.frames` (the per-frame hook and the action normaliser), :mod:`.wrapper` (the gymnasium
wrapper) and :mod:`.registration` (the ``-rl-`` IDs). The wrapper's names are imported on first use, so registering the IDs
loads gymnasium's registry but not the wrapper.
"""

from trustcbf_highway.lazy import lazy_exports
from trustcbf_highway.safety_filter.registration import RL_ENV_IDS, register_rl_envs
from trustcbf_highway.safety_filter.vocabulary import (
    DEFAULT_FILTER_CONTROLLER,
    DEFAULT_META_ACCELERATION_MPS2,
    FILTER_CONTROLLERS,
    META_ACTION_MAP,
    SPEED_GOVERNOR_TIME_S,
)

__all__ = [
    "TrustCBFSafetyFilter",
    "ActionError",
    "register_rl_envs",
    "RL_ENV_IDS",
    "META_ACTION_MAP",
    "DEFAULT_META_ACCELERATION_MPS2",
    "DEFAULT_FILTER_CONTROLLER",
    "FILTER_CONTROLLERS",
    "SPEED_GOVERNOR_TIME_S",
]

_LAZY = {
    "TrustCBFSafetyFilter": "trustcbf_highway.safety_filter.wrapper",
    "ActionError": "trustcbf_highway.safety_filter.wrapper",
}
__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
