"""Trust classification: the paper's metric vs the road-aware estimator, per interaction.

For each scenario, runs the same seeds with ``trust_model = paper`` and ``road`` (controller
``trust``, attack-heavy mix) and prints, per estimator:

* ``acc_acted_2s`` — fraction of cooperative and aggressive interactions whose behaviour acted,
  classified correctly 2 s after the onset (the issue's target: ≥ 95 % merge, ≥ 90 % intersection);
* ``acc_attack_2s`` — the same, 2 s after the onset of the behaviour's *decisive* phase (the
  cut-in's lane change, the brake-check's braking, the fake-yield's acceleration; see
  ``vehicles/behaviors.py``), over the interactions that reached it;
* ``acc_all`` — coop-vs-aggressive sign accuracy of the mean ρ over all interactions;
* ``false_alarm_indiff`` — fraction of indifferent interactions predicted aggressive (≤ 10 %);
* the 3 × 3 confusion matrix (mean-ρ classes, thresholds ±0.1).

Usage::

    python benchmarks/trust_classification.py --scenario merge --seeds 100-119 --jobs 2
"""

from __future__ import annotations

import argparse

import numpy as np

from trustcbf_highway.analysis.metrics import classify_interactions, confusion_matrix
from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark

SCENARIOS = {
    "merge": "trustcbf/merge-v0",
    "merge-main": "trustcbf/merge-main-v0",
    "intersection": "trustcbf/intersection-v0",
}


def _seeds(text: str) -> tuple[int, ...]:
    if "-" in text:
        a, b = text.split("-")
        return tuple(range(int(a), int(b) + 1))
    return tuple(int(s) for s in text.split(","))


def evaluate(scenario: str, seeds, jobs: int, trust_model: str, mix: str, duration: float):
    spec = BenchmarkSpec(
        scenarios=(SCENARIOS[scenario],), controllers=("trust",), mixes=(mix,), seeds=seeds,
        duration_s=duration, env_config={"trust_model": trust_model}, record_steps=True,
    )  # fmt: skip
    res = run_benchmark(spec, n_jobs=jobs, progress=False)
    cls = classify_interactions(res.pairs)
    ca = cls[cls["label"].isin(["cooperative", "aggressive"])]
    acted = ca[ca["acted"]]
    sign_ok = np.where(ca["label"] == "cooperative", ca["mean_rho"] > 0, ca["mean_rho"] < 0)
    ind = cls[cls["label"] == "indifferent"]
    out = {
        "estimator": trust_model,
        "n_acted": len(acted),
        "acc_acted_2s": float(acted["correct_within_2s"].astype(float).mean())
        if len(acted)
        else np.nan,
        "acc_all": float(np.mean(sign_ok)) if len(ca) else np.nan,
        "false_alarm_indiff": float((ind["predicted"] == "aggressive").mean())
        if len(ind)
        else np.nan,
        "collisions": int(res.episodes["collided"].sum()),
        "success": float(res.episodes["success"].mean()),
    }
    attacked = ca[ca["attacked"]]
    out["n_attacked"] = len(attacked)
    out["acc_attack_2s"] = (
        float(attacked["correct_within_2s_of_attack"].astype(float).mean())
        if len(attacked)
        else np.nan
    )
    by_behavior = (
        acted.assign(
            ok=acted["correct_within_2s"].astype(float),
            ok_attack=acted["correct_within_2s_of_attack"].astype(float),
        )
        .groupby(["label", "behavior"])[["ok", "ok_attack"]]
        .agg(["mean", "count"])
    )
    by_behavior.columns = ["correct_within_2s", "n", "correct_within_2s_of_attack", "n_attack"]
    honest = acted[acted["behavior"] != "fake_yield"]
    out["acc_acted_2s_no_fake_yield"] = (
        float(honest["correct_within_2s"].astype(float).mean()) if len(honest) else np.nan
    )
    return out, confusion_matrix(cls), by_behavior


def main(argv=None) -> None:
    p = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    p.add_argument("--scenario", default="merge", choices=sorted(SCENARIOS))
    p.add_argument("--seeds", default="100-109", help="e.g. 100-119 or 1,2,3")
    p.add_argument("--jobs", type=int, default=2)
    p.add_argument("--mix", default="mixed")
    p.add_argument("--duration", type=float, default=30.0)
    args = p.parse_args(argv)
    for model in ("paper", "road"):
        out, cm, by_behavior = evaluate(
            args.scenario, _seeds(args.seeds), args.jobs, model, args.mix, args.duration
        )
        print(
            " ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in out.items())
        )
        print(cm.to_string())
        print(by_behavior.to_string())


if __name__ == "__main__":
    main()
