"""Could an ego tell attack-heavy from mixed traffic early enough to pick its α? Scene-level counts.

At the intersection the best fixed α depends on the traffic (README, "The decisive test"): α = 1
when attacks dominate, α = 2 in mixed traffic. A *scene-level* rule would pick α from what the ego
has seen so far — e.g. α = 1 as soon as it has distrusted one car. This script measures the signal
such a rule would have: for each mix it runs the ``trust-road`` controller and counts, per episode,
how many neighbours the ego had rated, trusted (ρ > 0.1) and distrusted (ρ < −0.1) by time T
(:func:`~trustcbf_highway.analysis.metrics.scene_trust_counts`; ρ only, never the labels), then
prints the means and P(n_distrusted ≥ k) per mix and T.

Usage::

    python benchmarks/scene_distrust.py --scenario intersection --seeds 0-39 --jobs 2
"""

from __future__ import annotations

import argparse

import pandas as pd
from trust_classification import SCENARIOS, _seeds  # the sibling script (same seed syntax)

from trustcbf_highway.analysis.metrics import scene_trust_counts
from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark


def counts_for(scenario: str, mix: str, seeds, times, jobs: int, duration: float) -> pd.DataFrame:
    spec = BenchmarkSpec(
        scenarios=(SCENARIOS[scenario],), controllers=("trust-road",), mixes=(mix,),
        seeds=seeds, duration_s=duration, record_steps=True,
    )  # fmt: skip
    res = run_benchmark(spec, n_jobs=jobs, progress=False)
    return scene_trust_counts(res.pairs, times).assign(mix=mix)


def summary(counts: pd.DataFrame) -> pd.DataFrame:
    """Per (mix, T): mean counts and the fraction of egos with ≥ 1 and ≥ 2 distrusted cars."""
    g = counts.groupby(["mix", "t_s"])
    out = g[["n_rated", "n_trusted", "n_distrusted"]].mean()
    out["p_distrusted_ge1"] = g["n_distrusted"].apply(lambda s: float((s >= 1).mean()))
    out["p_distrusted_ge2"] = g["n_distrusted"].apply(lambda s: float((s >= 2).mean()))
    out["n_egos"] = g.size()
    return out


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--scenario", default="intersection", choices=sorted(SCENARIOS))
    p.add_argument("--seeds", default="0-39", help="e.g. 0-39 or 1,2,3")
    p.add_argument("--mixes", default="mixed,mostly_aggressive")
    p.add_argument("--times", default="3,6,10,15", help="times T [s], comma-separated")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--duration", type=float, default=30.0)
    args = p.parse_args(argv)
    times = [float(t) for t in args.times.split(",")]
    seeds = _seeds(args.seeds)
    frames = []
    for mix in args.mixes.split(","):
        print(f"running {args.scenario} × {mix} × {len(seeds)} seeds ...", flush=True)
        frames.append(counts_for(args.scenario, mix, seeds, times, args.jobs, args.duration))
    table = summary(pd.concat(frames, ignore_index=True))
    with pd.option_context("display.float_format", "{:.2f}".format, "display.width", 120):
        print(table.to_string())


if __name__ == "__main__":
    main()
