"""``trustcbf-highway paper``: the paper's simulation (trust, fixed α = 0.8 and 5; both layouts)."""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path
from typing import Any

from trustcbf_highway.cli.common import (
    PAPER_LAYOUTS,
    PAPER_RUNS,
    SMOKE_DURATION_S,
    _smoke_seeds,
)


def _cmd_paper(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    from trustcbf_highway.analysis.files import write_text
    from trustcbf_highway.analysis.markdown import markdown_table
    from trustcbf_highway.analysis.plots import save_figure
    from trustcbf_highway.scenarios.paper import run_paper_scenario

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    figures = []
    for mode, alpha in PAPER_RUNS:
        for layout in PAPER_LAYOUTS:
            overrides: dict[str, Any] = {"mode": mode, "alpha": alpha, "layout": layout}
            if args.duration is not None:
                overrides["duration"] = args.duration
            if _smoke_seeds() is not None:
                overrides["duration"] = min(overrides.get("duration", SMOKE_DURATION_S),
                                            SMOKE_DURATION_S)  # fmt: skip
            start = time.perf_counter()
            res = run_paper_scenario(**overrides)
            wall = time.perf_counter() - start
            name = f"paper_{mode}_{alpha:g}_{layout}.png"
            fig = res.plot()
            save_figure(fig, out / name)
            plt.close(fig)
            s = res.summary()
            errors = [float(e) for e in res.final_error]
            rows.append(
                {
                    "controller": "trust" if mode == "trust" else f"fixed:{alpha:g}",
                    "alpha0_per_s": alpha,
                    "layout": layout,
                    "goals_reached": s["goals_reached"],
                    "robots": len(errors),
                    "min_h": s["min_h"],
                    **{f"final_error_m_robot{i + 1}": e for i, e in enumerate(errors)},
                    "max_alpha_per_s": s["max_alpha"],
                    "wall_time_s": wall,
                    "figure": name,
                }
            )
            figures.append((f"{rows[-1]['controller']}, {layout}", name))
    table = pd.DataFrame(rows)
    table.to_csv(out / ".paper.csv.tmp", index=False)
    os.replace(out / ".paper.csv.tmp", out / "paper.csv")
    err_cols = [c for c in table.columns if c.startswith("final_error_m_robot")]
    md_rows = [
        [
            r["controller"],
            r["layout"],
            f"{r['goals_reached']}/{r['robots']}",
            f"{r['min_h']:.3g}",
            ", ".join(f"{r[c]:.2f}" for c in err_cols),
            f"{r['max_alpha_per_s']:.3g}",
        ]
        for _, r in table.iterrows()
    ]
    header = [
        "controller",
        "layout",
        "goals reached",
        "min h [m²]",
        "final errors [m]",
        "max α [1/s]",
    ]
    lines = [
        "# Paper reproduction (Parwana, Mustafa, Panagou, CDC 2022)",
        "",
        "Three unicycle robots drive to their targets among an adversary chasing robot 1 and two "
        "uncooperative agents (`trustcbf_highway.scenarios.paper`). min h < 0 = a barrier was "
        "violated; final errors = distance of each robot to its target at the end.",
        "",
        *markdown_table(header, md_rows),
        "",
        "## Figures",
        "",
    ]
    for caption, name in figures:
        lines += [f"### {caption}", "", f"![{caption}]({name})", ""]
    path = write_text(out / "paper.md", "\n".join(lines))
    widths = [max([len(h), *(len(r[i]) for r in md_rows)]) for i, h in enumerate(header)]
    print("  ".join(h.ljust(w) for h, w in zip(header, widths)))
    for r in md_rows:
        print("  ".join(c.ljust(w) for c, w in zip(r, widths)))
    print(f"report: {path}")
    return 0
