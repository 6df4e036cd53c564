"""Summarise the episode files of the merge-gaps runs (partial runs included): one line per
(scenario, controller, mix) with n, successes, ego-at-fault crashes, stuck, stalls, median
time to merge. Run: python docs/results/merge-gaps/summarize.py"""

import glob
import json
import math
import statistics
from collections import defaultdict
from pathlib import Path

here = Path(__file__).parent
cells = defaultdict(list)
for f in sorted(glob.glob(str(here / "*" / "episodes" / "*.json"))):
    ep = json.loads(Path(f).read_text())
    if ep.get("error"):
        continue
    t = ep["task"]
    for r in ep["rows"][:1]:
        cells[(t["scenario"], t["controller"], t["mix"])].append((t["seed"], r))
print(f"{'scenario':<24}{'controller':<22}{'mix':<8}{'n':>3}{'succ':>6}{'fault':>6}{'crash':>6}"
      f"{'stuck':>6}{'stalls':>7}{'t_goal':>8}  seeds")
for (sc, ctrl, mix), rows in sorted(cells.items()):
    rs = [r for _, r in rows]
    tg = [r["time_to_goal_s"] for r in rs if r["success"] and not math.isnan(r["time_to_goal_s"])]
    print(f"{sc:<24}{ctrl:<22}{mix:<8}{len(rs):>3}{sum(r['success'] for r in rs):>6}"
          f"{sum(bool(r['ego_at_fault']) for r in rs):>6}{sum(r['collided'] for r in rs):>6}"
          f"{sum(r['stuck'] for r in rs):>6}{sum(r.get('stalls', 0) for r in rs):>7}"
          f"{statistics.median(tg) if tg else float('nan'):>8.1f}  "
          f"{','.join(str(s) for s, _ in rows)}")
