"""Behaviour-preserving check for refactors: a fixed small grid whose tables must stay identical.

Runs every scenario × a few controllers × 2 seeds for a short duration (sequential, one process),
and writes the episode table and the per-step ego and pair tables, minus the timing columns
(``solve_time_us*``, the only values not determined by the seed), as CSV with full float
precision. ``record`` writes the reference; ``compare`` runs the grid again and reports whether
every table is byte-for-byte identical (exit status 1 and the first differing lines if not).

Usage (from the repository root)::

    PYTHONPATH=$PWD python benchmarks/bit_for_bit.py record  docs/notes/bit_for_bit_ref
    PYTHONPATH=$PWD python benchmarks/bit_for_bit.py compare docs/notes/bit_for_bit_ref

One grid takes about a minute on an idle core. ``--tactical`` adds the tactical layer's other
controllers (:data:`TACTICAL_EXTRA`: its trust ablations, the oracle and constant α; on the merge
scenarios each is the merge's gap-choice layer) and more seeds; pass it to both ``record`` and
``compare``. ``--long`` runs 20 s episodes of mixed and attack-heavy traffic on 4 seeds with the
IDM ego too, so that merges, goals, the junction and the attacks are reached (the default 6 s
grid ends before the merge lane and the junction); about 3 minutes on an idle core.
"""

from __future__ import annotations

import argparse
import difflib
import hashlib
import sys
import tempfile
from pathlib import Path

import pandas as pd

SCENARIOS = ("trustcbf/merge-v0", "trustcbf/merge-main-v0", "trustcbf/intersection-v0")
CONTROLLERS = ("trust", "trust-road", "fixed:5", "tactical", "none")
SEEDS = (0, 1)
#: with ``--tactical``: the tactical layer's other controllers and seeds
TACTICAL_EXTRA = ("tactical-optimistic", "tactical-pessimistic", "tactical-oracle",
                  "tactical-fixed:2")  # fmt: skip
TACTICAL_SEEDS = (0, 1, 2, 3)
DURATION_S = 6.0
#: with ``--long``: episodes that reach the merge, the junction, the goals and the attacks
LONG_EXTRA = ("idm",)
LONG_MIXES = ("mixed", "mostly_aggressive")
LONG_SEEDS = (0, 1, 2, 3)
LONG_DURATION_S = 20.0
TABLES = ("episodes", "steps", "pairs")


def _drop_timing(frame: pd.DataFrame) -> pd.DataFrame:
    return frame[[c for c in frame.columns if not c.startswith("solve_time_us")]]


def run_grid(out: Path, tactical: bool = False, long: bool = False) -> dict[str, Path]:
    """Run the grid and write ``<table>.csv`` for each of :data:`TABLES` into ``out``
    (``tactical``: with :data:`TACTICAL_EXTRA` and :data:`TACTICAL_SEEDS`; ``long``: with
    :data:`LONG_EXTRA`, :data:`LONG_MIXES`, :data:`LONG_SEEDS`, :data:`LONG_DURATION_S`)."""
    from trustcbf_highway.analysis.runner import run_benchmark

    seeds = LONG_SEEDS if long else TACTICAL_SEEDS if tactical else SEEDS
    spec = {
        "scenarios": list(SCENARIOS),
        "controllers": list(CONTROLLERS) + (list(TACTICAL_EXTRA) if tactical else [])
        + (list(LONG_EXTRA) if long else []),
        "mixes": list(LONG_MIXES) if long else ["mixed"],
        "seeds": list(seeds),
        "duration_s": LONG_DURATION_S if long else DURATION_S,
        "record_steps": True,
    }
    result = run_benchmark(spec, backend="sequential", progress=False)
    errors = result.errors
    if len(errors):
        raise SystemExit(f"{len(errors)} episode(s) failed:\n{errors['error'].iloc[0]}")
    out.mkdir(parents=True, exist_ok=True)
    paths = {}
    for name in TABLES:
        frame = getattr(result, name) if name != "episodes" else result.episodes
        paths[name] = out / f"{name}.csv"
        # float_format=None writes repr(float): the shortest string that reads back exactly
        _drop_timing(frame).to_csv(paths[name], index=False)
    return paths


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()[:16]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("mode", choices=("record", "compare"))
    parser.add_argument("reference", type=Path, help="folder of the reference tables")
    parser.add_argument("--tactical", action="store_true",
                        help="add the tactical layer's ablations, oracle and fixed α, 4 seeds")
    parser.add_argument("--long", action="store_true",
                        help="20 s episodes, mixed and attack-heavy traffic, the IDM ego, 4 seeds")
    args = parser.parse_args(argv)
    if args.mode == "record":
        for name, path in run_grid(args.reference, args.tactical, args.long).items():
            rows = sum(1 for _ in path.open()) - 1
            print(f"{name}: {rows} rows, sha256 {_digest(path)}  -> {path}")
        return 0
    with tempfile.TemporaryDirectory() as tmp:
        same = True
        for name, path in run_grid(Path(tmp), args.tactical, args.long).items():
            ref = args.reference / f"{name}.csv"
            if path.read_bytes() == ref.read_bytes():
                print(f"{name}: identical (sha256 {_digest(path)})")
                continue
            same = False
            diff = difflib.unified_diff(
                ref.read_text().splitlines(), path.read_text().splitlines(), "reference", "now",
                n=0, lineterm="",
            )  # fmt: skip
            print(f"{name}: DIFFERENT\n" + "\n".join(list(diff)[:12]))
    print("bit-for-bit: identical" if same else "bit-for-bit: DIFFERENT")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
