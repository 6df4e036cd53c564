"""Summarise the episode files of the merge-gaps runs (partial runs included): one markdown row per
(scenario, controller, mix) with n, successes, crashes, ego-at-fault crashes, stuck episodes,
lane-end stalls, median time to goal and the failing seeds (C crash, F at fault, S stuck), then
the success pooled over the four mixes (equal weight).

Run: ``python docs/results/merge-gaps/summarize.py [RUN_DIR ...]`` (default: every run folder
next to this file)."""

from __future__ import annotations

import csv
import glob
import json
import math
import statistics
import sys
from collections import defaultdict
from pathlib import Path

MIXES = ("coop", "indiff", "mixed", "attack")


def load(dirs: list[Path]) -> dict:
    """(scenario, controller, mix) → [(seed, row or None for an errored episode)], from each
    run folder's ``episodes.csv`` (written when a run ends), else its ``episodes/*.json``."""
    cells: dict = defaultdict(list)
    for d in dirs:
        table = d / "episodes.csv"
        if table.is_file():
            with table.open(newline="") as fh:
                for r in csv.DictReader(fh):
                    key = (r["scenario"], r["controller"], r["mix"])
                    if r.get("error"):
                        cells[key].append((int(r["seed"]), None))
                        continue
                    row = {k: _value(v) for k, v in r.items()}
                    cells[key].append((int(r["seed"]), row))
            continue
        for f in sorted(glob.glob(str(d / "episodes" / "*.json"))):
            ep = json.loads(Path(f).read_text())
            t = ep["task"]
            key = (t["scenario"], t["controller"], t["mix"])
            cells[key].append((t["seed"], None if ep.get("error") else ep["rows"][0]))
    return cells


def _value(text: str):
    if text in ("True", "False"):
        return text == "True"
    try:
        return float(text)
    except ValueError:
        return text or None


def _t(r: dict) -> float | None:
    t = r.get("time_to_goal_s")
    return None if t is None or (isinstance(t, float) and math.isnan(t)) else float(t)


def main(argv: list[str]) -> None:
    here = Path(__file__).parent
    dirs = [Path(a) for a in argv] or sorted(
        p for p in here.iterdir() if (p / "episodes.csv").is_file() or (p / "episodes").is_dir()
    )
    cells = load(dirs)
    print("| scenario | controller | mix | n | success | crash | ego at fault | stuck | stalls "
          "| median t_goal [s] | failing seeds |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    pooled: dict = defaultdict(dict)
    for (sc, ctrl, mix), rows in sorted(cells.items()):
        ok = [r for _, r in rows if r is not None]
        errors = len(rows) - len(ok)
        succ = sum(bool(r["success"]) for r in ok)
        tg = [_t(r) for r in ok if r["success"] and _t(r) is not None]
        fails = [
            f"{int(s)}{'C' if r['collided'] else ''}{'F' if r.get('ego_at_fault') else ''}"
            f"{'S' if r['stuck'] else ''}"
            for s, r in rows
            if r is not None and not r["success"]
        ]
        med = f"{statistics.median(tg):.1f}" if tg else "–"
        err = f" (+{errors} errors)" if errors else ""
        print(f"| {sc.split('/')[-1]} | {ctrl} | {mix} | {len(ok)}{err} | {succ} "
              f"| {sum(bool(r['collided']) for r in ok)} "
              f"| {sum(bool(r.get('ego_at_fault')) for r in ok)} "
              f"| {sum(bool(r['stuck']) for r in ok)} "
              f"| {sum(int(float(r.get('stalls') or 0)) for r in ok)} "
              f"| {med} | {' '.join(fails)} |")  # fmt: skip
        if ok:
            pooled[(sc, ctrl)][mix] = succ / len(ok)
    print("\nSuccess pooled over the mixes (equal weight; only cells with all four mixes):\n")
    print("| scenario | controller | pooled success |")
    print("|---|---|---|")
    for (sc, ctrl), by_mix in sorted(pooled.items()):
        if all(m in by_mix for m in MIXES):
            print(f"| {sc.split('/')[-1]} | {ctrl} | {statistics.mean(by_mix.values()):.3f} |")


if __name__ == "__main__":
    main(sys.argv[1:])
