"""Skipping highway-env's observation (``compute_observation=False``): a zero observation of the right space."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from highway_env.envs.common.observation import ObservationType

from trustcbf_highway.errors import ConfigError


def zero_observation(space: spaces.Space) -> Any:
    """The all-zero element of an observation space (zeros clipped into a Box's bounds).

    Box → ``zeros`` of its shape and dtype clipped to ``[low, high]``; Discrete → ``start``;
    MultiBinary → zeros; MultiDiscrete → ``start`` (zeros); Tuple / Dict → element-wise.
    """
    if isinstance(space, spaces.Box):
        return np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
    if isinstance(space, spaces.Discrete):
        return np.int64(space.start)
    if isinstance(space, spaces.MultiBinary):
        return np.zeros(space.shape, dtype=space.dtype)
    if isinstance(space, spaces.MultiDiscrete):
        return np.array(getattr(space, "start", np.zeros_like(space.nvec)), dtype=space.dtype)
    if isinstance(space, spaces.Tuple):
        return tuple(zero_observation(s) for s in space.spaces)
    if isinstance(space, spaces.Dict):
        return {k: zero_observation(s) for k, s in space.spaces.items()}
    raise ConfigError(f"compute_observation=False: no zero observation for space {space!r}")


class SkippedObservation(ObservationType):
    """Stands in for highway-env's observation when ``compute_observation=False``.

    ``space()`` is the configured observation's space (so ``observation_space`` is unchanged);
    ``observe()`` computes nothing and returns a fresh copy of :func:`zero_observation` of that
    space — never a stale real observation. ``inner`` is the configured observation type (not
    used for observing). The simulation does not depend on the observation, so trajectories and
    ``info`` are identical either way (tested).
    """

    def __init__(self, env: Any, inner: ObservationType) -> None:
        super().__init__(env)
        self.inner = inner
        self._space = inner.space()
        self._zero = zero_observation(self._space)

    def space(self) -> spaces.Space:
        return self._space

    def observe(self) -> Any:
        return _copy_zero(self._zero)


def _copy_zero(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return value.copy()
    if isinstance(value, tuple):
        return tuple(_copy_zero(v) for v in value)
    if isinstance(value, dict):
        return {k: _copy_zero(v) for k, v in value.items()}
    return value
