"""Episode metrics and benchmark grids.

* :mod:`~trustcbf_highway.analysis.metrics` — one named function per episode metric
  (:data:`EPISODE_METRICS`, defined in :data:`METRIC_DOCS`), over the per-step frames of
  :mod:`~.records` (from ``info["trustcbf"]``) and the interaction tables of :mod:`~.interactions`.
* :mod:`~trustcbf_highway.analysis.runner` — scenarios × controllers × mixes × seeds, run in
  parallel (joblib loky / Dask / Ray) with streaming, resume and tidy pandas results; its parts
  are :mod:`~.grid`, :mod:`~.episode`, :mod:`~.store`, :mod:`~.execution` and :mod:`~.results`.
* :mod:`~trustcbf_highway.analysis.stats` — intervals (``mean_ci95``, Wilson, Newcombe, t).
"""

from __future__ import annotations

from trustcbf_highway.analysis.metrics import (
    EPISODE_METRICS,
    METRIC_DOCS,
    classify_interactions,
    confusion_matrix,
    episode_metrics,
    step_records,
)
from trustcbf_highway.analysis.runner import (
    MIX_PRESETS,
    BenchmarkResult,
    BenchmarkSpec,
    EpisodeOutcome,
    EpisodeTask,
    parse_controller,
    resolve_mix,
    resolve_mixes,
    run_benchmark,
    run_episode,
)

__all__ = [
    "EPISODE_METRICS",
    "METRIC_DOCS",
    "MIX_PRESETS",
    "BenchmarkResult",
    "BenchmarkSpec",
    "EpisodeOutcome",
    "EpisodeTask",
    "classify_interactions",
    "confusion_matrix",
    "episode_metrics",
    "parse_controller",
    "resolve_mix",
    "resolve_mixes",
    "run_benchmark",
    "run_episode",
    "step_records",
]
