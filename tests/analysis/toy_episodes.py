"""Toy, picklable episode functions for report, plot and CLI tests.

:func:`toy_episode` builds contract-shaped ``info["trustcbf"]`` dicts (docs/contracts.md) whose
values depend on the task alone and runs them through the real metric pipeline, so the frames
look like a real run: positions, speeds, a cooperative, an aggressive and an indifferent
neighbour with trust ρ (NaN for the ``idm``/``none`` controllers).
"""

from __future__ import annotations

import math
import zlib

from trustcbf_highway.analysis.metrics import episode_metrics, step_records
from trustcbf_highway.analysis.runner import EpisodeOutcome

DT_S = 0.5
N_STEPS = 12
FAIL_SEED = 99


def unit(task, salt) -> float:
    """A deterministic number in [0, 1) from the task (crc32: str hashes differ per process)."""
    return zlib.crc32(f"{task.key}/{salt}".encode()) / 2**32


def toy_infos(task):
    kind = task.controller.partition(":")[0]
    has_trust = kind.startswith("trust") or kind == "fixed"
    crash_step = 8 if unit(task, "crash") < 0.3 else None
    infos = []
    for k in range(1, N_STEPS + 1):
        t = DT_S * k
        crashed = crash_step is not None and k >= crash_step
        neighbours = []
        for nid, label, sign in (
            (1, "cooperative", 1.0),
            (2, "aggressive", -1.0),
            (3, "indifferent", 0.0),
        ):
            wobble = unit(task, (nid, k)) - 0.5
            rho = sign * min(1.0, 0.1 * k) + 0.2 * wobble
            neighbours.append(
                {
                    "id": nid,
                    "label": label,
                    "h": 2.0 - 0.1 * k * (1 + unit(task, nid)),
                    "alpha": (1.0 + 0.5 * rho * k) if kind.startswith("trust") else 5.0,
                    "rho": rho if has_trust else math.nan,
                    "rho_d": 0.5,
                    "rho_theta": rho,
                    "d": 1.0,
                    "gap_m": 10.0 - 0.5 * k + nid,
                    "ttc_s": math.inf if label == "cooperative" else 5.0 - 0.2 * k,
                    "acting": label != "indifferent" and k >= 3,
                }
            )
        infos.append(
            {
                "time_s": t,
                "egos": [
                    {
                        "ego": 0,
                        "controller": kind,
                        "x_m": 20.0 * t,
                        "y_m": 4.0 * math.sin(0.3 * t),
                        "heading_rad": 0.0,
                        "speed_mps": 20.0 - k + 3 * unit(task, "v"),
                        "u": [0.1 * k, 0.0],
                        "u_ref": [0.0, 0.0],
                        "qp_status": "optimal",
                        "solve_time_us": 100.0 + 50 * unit(task, ("us", k)),
                        "goal_reached": crash_step is None and k >= 10,
                        "crashed": crashed,
                        "collision_with": 2 if crashed else None,
                        "collision_label": "aggressive" if crashed else None,
                        "ego_at_fault": (unit(task, "fault") < 0.5) if crashed else None,
                        "neighbours": neighbours,
                    }
                ],
            }
        )
    return infos


def toy_episode(task):
    """Metrics and per-step frames of a fabricated episode (see the module docstring)."""
    if task.seed == FAIL_SEED:
        raise RuntimeError(f"toy failure at seed {task.seed}")
    ego_steps, pair_steps = step_records(toy_infos(task), task.key)
    rows = episode_metrics(ego_steps, pair_steps, DT_S).drop(columns="episode").to_dict("records")
    return EpisodeOutcome(task, rows=rows, ego_steps=ego_steps, pair_steps=pair_steps)


def rows_only_episode(task):
    """Metrics without per-step frames (as with record_steps=False)."""
    return toy_episode(task).rows
