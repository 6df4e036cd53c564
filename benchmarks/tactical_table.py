"""Outcome table of tactical-layer benchmark runs (docs/results/tactical-*): one row per
controller × mix with success, winnable episodes and success among them (``blocked_by`` empty:
no wreck on the ego's route, no gridlock), crashes, ego-at-fault crashes, median time to goal,
stuck and stalls, from the runs' ``episodes/*.json`` records (partial runs included).

Usage::

    python benchmarks/tactical_table.py RUN_DIR [RUN_DIR ...]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import pandas as pd


def load(run_dirs: list[str]) -> pd.DataFrame:
    rows = []
    for d in run_dirs:
        for f in sorted(Path(d, "episodes").glob("*.json")):
            rec = json.loads(f.read_text())
            task = rec.get("task", {})
            for r in rec.get("rows") or [{}]:
                rows.append({"controller": task.get("controller"), "mix": task.get("mix"),
                             "seed": task.get("seed"), "error": rec.get("error"), **r})  # fmt: skip
    return pd.DataFrame(rows)


def table(df: pd.DataFrame) -> str:
    lines = [
        "| controller | mix | egos | success | winnable | success of winnable | collided "
        "| ego at fault | median time to goal [s] | stuck | stalls (mean) | errors |",
        "|---|---|--:|--:|--:|--:|--:|--:|--:|--:|--:|--:|",
    ]
    for (ctrl, mix), g in df.groupby(["controller", "mix"], sort=True):
        ok = g[g["error"].isna()]
        n = len(ok)
        ok_s = ok["success"].fillna(False).astype(bool)
        succ = int(ok_s.sum())
        blocked = ok["blocked_by"] if "blocked_by" in ok else pd.Series([None] * n, index=ok.index)
        win = blocked.isna() | (blocked.astype(str).isin(["", "None", "nan"]))
        n_win, succ_win = int(win.sum()), int((ok_s & win).sum())
        coll = int(ok["collided"].fillna(False).astype(bool).sum())
        fault = int((ok["collided"].fillna(False).astype(bool)
                     & ok["ego_at_fault"].fillna(False).astype(bool)).sum())  # fmt: skip
        t = ok["time_to_goal_s"].astype(float)
        med = float(np.nanmedian(t)) if np.isfinite(t).any() else float("nan")
        stuck = int(ok["stuck"].fillna(False).astype(bool).sum())
        stalls = pd.to_numeric(ok.get("stalls"), errors="coerce")
        st = f"{stalls.mean():.2f}" if stalls is not None and stalls.notna().any() else "NA"
        lines.append(
            f"| {ctrl} | {mix} | {n} | {succ}/{n} | {n_win} | {succ_win}/{n_win} | {coll} | "
            f"{fault} | {med:.1f} | {stuck} | "
            f"{st} | {int(g['error'].notna().sum())} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("runs", nargs="+")
    args = parser.parse_args(argv)
    df = load(args.runs)
    print(table(df))
    seeds = sorted(df["seed"].dropna().unique().tolist())
    print(f"\nseeds: {seeds[0]}-{seeds[-1]} ({len(seeds)})" if seeds else "\nno episodes")


if __name__ == "__main__":
    main()
