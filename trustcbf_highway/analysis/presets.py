"""Named benchmark grids and short scenario names for the CLI.

* :data:`PRESETS` — ``"quick"`` (the README quickstart) and ``"standard"`` (the benchmark of the
  docs), each a function returning its :class:`~trustcbf_highway.analysis.runner.BenchmarkSpec` as a
  plain mapping (so that a config file and command-line flags can override single keys);
  :func:`preset_spec` builds the spec.
* :data:`SCENARIO_ALIASES` — ``merge``, ``merge-main``, ``intersection`` → gymnasium env IDs;
  :func:`resolve_scenario` accepts an alias, one of our IDs or any registered gymnasium ID.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from trustcbf_highway.config import did_you_mean
from trustcbf_highway.errors import ConfigError

__all__ = [
    "SCENARIO_ALIASES",
    "PRESETS",
    "quick",
    "standard",
    "preset_dict",
    "preset_spec",
    "resolve_scenario",
]

SCENARIO_ALIASES: dict[str, str] = {
    "merge": "trustcbf/merge-v0",
    "merge-main": "trustcbf/merge-main-v0",
    "intersection": "trustcbf/intersection-v0",
}


def quick() -> dict[str, Any]:
    """The README quickstart: the package's point in about a minute on 2 cores.

    {``trustcbf/merge-v0``, ``trustcbf/intersection-v0``} × {none, fixed:5, trust-road, tactical}
    × {mostly_aggressive} × seeds 5–7 = 24 episodes of at most 20 s with 8 traffic vehicles, in
    traffic where 70 % of the cars attack. What the table shows: the unfiltered ego (``none``)
    crashes into attackers where the CBF egos do not; the road-aware trust tells the aggressive
    cars from the others (``trust acc.``: coop-vs-aggressive accuracy over the interactions where a
    car acted on its intent); the tactical layer is safe at the intersection but often waits.
    Seeds 5–7 are seeds of the standard preset where the unfiltered merge ego was hit (chosen to
    show the contrast, not a benchmark: the benchmark tables use held-out seeds).
    """
    return {
        "scenarios": ["trustcbf/merge-v0", "trustcbf/intersection-v0"],
        "controllers": ["none", "fixed:5", "trust-road", "tactical"],
        "mixes": ["mostly_aggressive"],
        "seeds": [5, 6, 7],
        "duration_s": 20.0,
        "vehicles_count": 8,
        "record_steps": True,
    }


def standard() -> dict[str, Any]:
    """The standard benchmark: every scenario, controller family and mix, 10 seeds.

    {merge-v0, merge-main-v0, intersection-v0} × {tactical, trust, trust-road, fixed:0.5,
    fixed:5, none, idm} × {mostly_cooperative, mixed, mostly_aggressive} × seeds 0–9 = 630
    episodes of at most 25 s with 8 traffic vehicles; per-step records kept. ``tactical`` (the
    tactical layer: path conflicts at the intersection, gap choice on the merges) is the CBF ego
    this release recommends; the Euclidean rows stay beside it so that earlier tables can be
    compared (the preset had 540 episodes without it until 2026-12-22).

    Why 25 s and 8 vehicles: an episode ends when the ego reaches its goal, so the duration only
    bounds the episodes that do not; 25 s is the merge-main default and covers the slowest
    intersection crossings seen (time to goal up to ≈ 24 s; at 20 s most trust-tuned crossings
    would be cut off), and 8 vehicles is the merge default.

    Measured with ``python benchmarks/sweep.py --standard`` (loky, 2 workers). The 2 cores were
    shared with other jobs throughout (load average 4–8), so wall times are upper bounds; the
    episodes' CPU time is the load-independent figure:

    * 630 episodes (2026-12-22, with ``tactical``): 38.6 min wall with ``--jobs 2`` while two
      held-out runs shared the 2 cores (load 4–5: an upper bound, not a speed figure); episode
      wall times per controller 3.9 s (none) to 10.4 s (trust-road), tactical 7.2 s, under that
      load.
    * 540 episodes: 1160 s = 19.3 min wall, 0 failed, report 13.5 s; CPU 829 s in total,
      1.54 s per episode (merge-v0 1.20 s, merge-main-v0 1.58 s, intersection-v0 1.82 s;
      trust-road's decisions take ≈ 2–6 ms against ≈ 1.5 ms for trust), i.e. ≈ 6.9 min of work
      per core on 2 idle cores — about 7.5 min with worker start-up and report.
    * the earlier 450-episode grid (without trust-road): 852 s and 617 s wall in two runs; CPU
      549 s (1.22 s per episode).
    """
    return {
        "scenarios": list(SCENARIO_ALIASES.values()),
        "controllers": ["tactical", "trust", "trust-road", "fixed:0.5", "fixed:5", "none", "idm"],
        "mixes": ["mostly_cooperative", "mixed", "mostly_aggressive"],
        "episodes": 10,
        "duration_s": 25.0,
        "vehicles_count": 8,
        "record_steps": True,
    }


#: name -> function returning the preset's BenchmarkSpec mapping.
PRESETS: dict[str, Callable[[], dict[str, Any]]] = {"quick": quick, "standard": standard}


def preset_dict(name: str) -> dict[str, Any]:
    """The BenchmarkSpec mapping of preset ``name``; :class:`ConfigError` for an unknown name."""
    if name not in PRESETS:
        raise ConfigError(f"unknown preset {name!r}{did_you_mean(name, PRESETS)}")
    return PRESETS[name]()


def preset_spec(name: str) -> Any:
    """The :class:`~trustcbf_highway.analysis.runner.BenchmarkSpec` of preset ``name``."""
    from trustcbf_highway.analysis.runner import BenchmarkSpec

    return BenchmarkSpec.from_dict(preset_dict(name))


def _registered(env_id: str) -> bool:
    import gymnasium as gym

    return env_id in gym.registry


def resolve_scenario(name: str) -> str:
    """The gymnasium env ID for ``name``: a short name (:data:`SCENARIO_ALIASES`), one of our IDs
    (with or without its ``trustcbf/`` namespace), or any ID registered with gymnasium (``"module:id"`` is passed through for gymnasium to import).

    Raises :class:`ConfigError` naming the closest short name or ID.
    """
    name = name.strip()
    if name in SCENARIO_ALIASES:
        return SCENARIO_ALIASES[name]
    if name in SCENARIO_ALIASES.values() or ":" in name:
        return name
    if f"trustcbf/{name}" in SCENARIO_ALIASES.values():  # "intersection-v0" for ours
        return f"trustcbf/{name}"
    _register()
    if _registered(name):
        return name
    valid = [*SCENARIO_ALIASES, *SCENARIO_ALIASES.values()]
    hint = did_you_mean(name, valid)
    if "did you mean" not in hint:
        hint = f"; valid scenarios are: {', '.join(valid)}"
    raise ConfigError(f"unknown scenario {name!r}{hint}")


def _register() -> None:
    """Register our env IDs (idempotent)."""
    from trustcbf_highway import register_envs

    register_envs()
