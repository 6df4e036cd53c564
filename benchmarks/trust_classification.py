"""Trust classification per interaction, led by the decisive-phase figure.

Runs (or resumes, with ``--out``) a grid of one or more controllers with per-step records and
prints, per scenario and controller:

* ``decisive_2s`` — **the primary figure**: fraction of cooperative and aggressive interactions
  classified correctly (mean-ρ thresholds ±0.1 applied to ρ) 2 s after the first ``attacking``
  step, the behaviour's *decisive* phase (the cut-in's lane change, the brake-check's braking,
  the fake-yield's acceleration; ``vehicles/behaviors.py``). Targets, held out: ≥ 95 % merge,
  ≥ 90 % intersection;
* ``onset_2s`` — the same 2 s after the behaviour first acted (set-up phases included);
* ``flagged_before_harm`` — aggressive interactions with ρ < −0.1 before the attack first made
  the ego brake harder than 2 m/s² or reached its closest approach, whichever came first
  (``analysis/metrics.py:harm_table``);
* ``false_alarm_indiff`` — indifferent interactions predicted aggressive (target ≤ 10 %);
* ``acc_all`` — cooperative-vs-aggressive sign accuracy of the mean ρ over all interactions;
* per behaviour, the decisive and onset figures, and the 3 × 3 confusion matrix.

Each proportion comes with its Wilson 95 % interval (``analysis/stats.py``) and count, and the
targets are checked against the point estimate and the interval.

Usage::

    python benchmarks/trust_classification.py --scenario merge,intersection --seeds 1000-1039 \\
        --mixes mixed,mostly_aggressive --jobs 1 --out runs/cls-heldout

``--controllers trust --env trust_model=paper`` scores the paper's estimator instead.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence

import numpy as np
import pandas as pd
import yaml

from trustcbf_highway.analysis.metrics import confusion_matrix
from trustcbf_highway.analysis.reports import trust_classification
from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark
from trustcbf_highway.analysis.seeds import parse_seeds
from trustcbf_highway.analysis.stats import wilson_interval

SCENARIOS = {
    "merge": "trustcbf/merge-v0",
    "merge-main": "trustcbf/merge-main-v0",
    "intersection": "trustcbf/intersection-v0",
}
#: Held-out targets: scenario short name -> minimum decisive-phase accuracy.
DECISIVE_TARGET = {"merge": 0.95, "merge-main": 0.95, "intersection": 0.90}
FALSE_ALARM_TARGET = 0.10


def _rate(flags: pd.Series) -> tuple[float, float, float, int]:
    """Proportion, Wilson 95 % interval and count of a boolean series (NA left out)."""
    values = flags.dropna().astype(bool)
    n = int(values.size)
    if not n:
        return np.nan, np.nan, np.nan, 0
    iv = wilson_interval(float(values.sum()), n)
    return iv.estimate, iv.low, iv.high, n


def _fmt(rate: tuple[float, float, float, int]) -> str:
    p, lo, hi, n = rate
    return "– (n=0)" if not n else f"{p:.3f} [{lo:.3f}, {hi:.3f}] (n={n})"


def score(classified: pd.DataFrame) -> dict[str, tuple[float, float, float, int]]:
    """The figures of the module docstring for one scenario and controller."""
    ca = classified[classified["label"].isin(["cooperative", "aggressive"])]
    sign_ok = pd.Series(
        np.where(ca["label"] == "cooperative", ca["mean_rho"] > 0, ca["mean_rho"] < 0),
        index=ca.index,
    )
    indiff = classified[classified["label"] == "indifferent"]
    harm = classified.get("flagged_before_harm", pd.Series([], dtype="boolean"))
    return {
        "decisive_2s": _rate(ca["correct_within_2s_of_attack"]),
        "onset_2s": _rate(ca["correct_within_2s"]),
        "flagged_before_harm": _rate(harm),
        "false_alarm_indiff": _rate(indiff["predicted"] == "aggressive"),
        "acc_all": _rate(sign_ok),
    }


def by_behavior(classified: pd.DataFrame) -> pd.DataFrame:
    """Decisive and onset figures per (label, behaviour)."""
    acted = classified[classified["acted"].astype(bool)]
    table = acted.assign(
        decisive_2s=acted["correct_within_2s_of_attack"].astype(float),
        onset_2s=acted["correct_within_2s"].astype(float),
    ).groupby(["label", "behavior"])[["decisive_2s", "onset_2s"]]
    out = table.agg(["mean", "count"])
    out.columns = ["decisive_2s", "n_decisive", "onset_2s", "n_onset"]
    return out


def main(argv: Sequence[str] | None = None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--scenario", default="merge", help="comma list of " + ", ".join(SCENARIOS))
    p.add_argument("--seeds", default="1000-1009", help="e.g. 1000-1039 or 1,2,3")
    p.add_argument("--controllers", default="trust-road", help="comma list (default trust-road)")
    p.add_argument("--mixes", default="mixed", help="comma list of traffic mixes")
    p.add_argument("--duration", type=float, default=30.0, help="episode length [s]")
    p.add_argument("--env", action="append", default=[], metavar="KEY=VALUE", help="env key")
    p.add_argument("--jobs", type=int, default=1)
    p.add_argument("--out", help="run folder (resumes; default: in memory)")
    args = p.parse_args(argv)
    names = [s.strip() for s in args.scenario.split(",") if s.strip()]
    unknown = [s for s in names if s not in SCENARIOS]
    if unknown:
        p.error(f"unknown scenario(s) {unknown}; choose from {sorted(SCENARIOS)}")
    env = {k: yaml.safe_load(v) for k, _, v in (e.partition("=") for e in args.env)}
    spec = BenchmarkSpec(
        scenarios=tuple(SCENARIOS[s] for s in names),
        controllers=tuple(c.strip() for c in args.controllers.split(",") if c.strip()),
        mixes=tuple(m.strip() for m in args.mixes.split(",") if m.strip()),
        seeds=tuple(parse_seeds(args.seeds)), duration_s=args.duration, env_config=env,
        record_steps=True,
    )  # fmt: skip
    result = run_benchmark(spec, out_dir=args.out, n_jobs=args.jobs, progress=False)
    classified = trust_classification(result)
    if classified is None or not len(classified):
        print("no interaction with a finite trust rho")
        return
    print(f"seeds {args.seeds}, mixes {args.mixes}, {args.duration:g} s episodes")
    for short in names:
        for ctrl, sub in classified[classified["scenario"] == SCENARIOS[short]].groupby(
            "controller", sort=False
        ):
            fig = score(sub)
            print(f"\n== {short} / {ctrl}")
            for key, value in fig.items():
                print(f"{key:>20} = {_fmt(value)}")
            decisive, false_alarm = fig["decisive_2s"], fig["false_alarm_indiff"]
            need = DECISIVE_TARGET[short]
            print(
                f"target decisive >= {need:.0%}: {'met' if decisive[0] >= need else 'NOT met'}"
                f" (interval low {decisive[1]:.3f}); false alarms <= {FALSE_ALARM_TARGET:.0%}: "
                f"{'met' if false_alarm[0] <= FALSE_ALARM_TARGET else 'NOT met'}"
                f" (interval high {false_alarm[2]:.3f})"
            )
            print(confusion_matrix(sub).to_string())
            print(by_behavior(sub).to_string())


if __name__ == "__main__":
    main()
