"""Render one ``trustcbf/merge-v0`` episode with the trust controller: a GIF and a 4-frame strip.

Without ``--seed`` the seed is chosen among ``0..--search-1`` (episodes run without rendering):
the ego must reach its goal (merged) without crashing, and of those the seed with the most
traffic cars within ``--near`` metres (rectangle gap, ``info["trustcbf"]``) on the step it merges
wins (ties: the smaller seed). That episode is then rendered (``render_mode="rgb_array"``, one
frame per policy step incl. the reset, headless; a legend strip naming the vehicle colours
under each frame) and saved as

* ``docs/img/merge.gif``: every 2nd frame at real-time speed, downscaled until it is ≤ 2 MB;
* ``docs/img/merge_strip.png``: the frames at 0 %, 33 %, 66 % and 100 % of the episode, stacked,
  each titled with its time [s] and the ego's speed.

Usage::

    python benchmarks/render_merge.py [--seed N] [--out docs/img]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")

import gymnasium as gym  # noqa: E402
import imageio.v2 as imageio  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from PIL import Image  # noqa: E402

import trustcbf_highway  # noqa: E402, F401  (registers the env IDs)
from trustcbf_highway.analysis.frames import add_legend  # noqa: E402

ENV_ID = "trustcbf/merge-v0"
CONFIG: dict[str, Any] = {"controller": "trust"}
VIEW: dict[str, Any] = {  # a taller view than highway-env's 600x150, so both roads stay in frame
    "screen_width": 800,
    "screen_height": 200,
    "scaling": 5.0,
    "centering_position": [0.3, 0.55],
}
NOTE = "colours: the strip under each frame; yellow square: end of the merge lane"
MAX_GIF_BYTES = 2 * 1024 * 1024
ROOT = Path(__file__).resolve().parents[1]


def merge_score(seed: int, near: float) -> tuple[bool, int, float]:
    """(merged without crash, cars within ``near`` m on the merge step, merge time [s])."""
    env = gym.make(ENV_ID, config=dict(CONFIG))
    env.reset(seed=seed)
    done, crashed, merged_near, merged_at = False, False, 0, float("nan")
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        done = term or trunc
        ego = info["trustcbf"]["egos"][0]
        crashed = crashed or ego["crashed"]
        if ego["goal_reached"] and np.isnan(merged_at):
            merged_at = info["trustcbf"]["time_s"]
            merged_near = sum(1 for n in ego["neighbours"] if n["gap_m"] < near)
    env.close()
    ok = not crashed and not np.isnan(merged_at)
    return ok, merged_near, merged_at


def choose_seed(search: int, near: float) -> int:
    best: tuple[int, int] | None = None
    for seed in range(search):
        ok, count, t = merge_score(seed, near)
        print(f"seed {seed}: merged={ok} at {t:.1f} s, {count} cars within {near:g} m")
        if ok and (best is None or count > best[1]):
            best = (seed, count)
    if best is None:
        raise SystemExit(f"no seed in 0..{search - 1} merges without a crash")
    return best[0]


def render_episode(seed: int) -> tuple[list[np.ndarray], list[float], list[float]]:
    """Frames (reset + every policy step), their times [s] and the ego's speed [m/s]."""
    env = gym.make(ENV_ID, config={**CONFIG, **VIEW}, render_mode="rgb_array")
    env.reset(seed=seed)
    ego = env.unwrapped.controlled_vehicles[0]
    frames, times, speeds = [env.render()], [0.0], [float(ego.speed)]
    done = False
    while not done:
        _, _, term, trunc, info = env.step(np.zeros(env.action_space.shape))
        done = term or trunc
        frames.append(env.render())
        times.append(float(info["trustcbf"]["time_s"]))
        speeds.append(float(info["trustcbf"]["egos"][0]["speed_mps"]))
    policy_hz = env.unwrapped.config["policy_frequency"]
    env.close()
    frames = [add_legend(np.asarray(f)) for f in frames]  # the colour legend under each frame
    if max(float(f.mean()) for f in frames) < 5.0:
        raise SystemExit("rendered frames are black (no drawing under the dummy video driver?)")
    print(
        f"seed {seed}: {len(frames)} frames of {frames[0].shape}, {times[-1]:.1f} s, {policy_hz} Hz"
    )
    return frames, times, speeds


def save_gif(frames: list[np.ndarray], path: Path, frame_s: float) -> None:
    picked = frames[::2]
    if picked[-1] is not frames[-1]:
        picked.append(frames[-1])
    scale = 1.0
    while True:
        if scale < 1.0:
            h, w = picked[0].shape[:2]
            size = (max(1, int(w * scale)), max(1, int(h * scale)))
            out = [np.asarray(Image.fromarray(f).resize(size, Image.LANCZOS)) for f in picked]
        else:
            out = picked
        imageio.mimsave(path, out, duration=round(frame_s * 1000), loop=0)  # ms (pillow)
        size_b = path.stat().st_size
        if size_b <= MAX_GIF_BYTES or scale < 0.2:
            break
        scale *= 0.75
    print(
        f"{path}: {len(out)} frames of {out[0].shape[1]}x{out[0].shape[0]}, {size_b / 1e6:.2f} MB"
    )


def save_strip(
    frames: list[np.ndarray], times: list[float], speeds: list[float], path: Path, seed: int
) -> None:
    n = len(frames) - 1
    picks = [round(q * n) for q in (0.0, 1 / 3, 2 / 3, 1.0)]
    h, w = frames[0].shape[:2]
    fig, axes = plt.subplots(4, 1, figsize=(8.0, 4 * (8.0 * h / w) + 1.6))
    for ax, k in zip(axes, picks):
        ax.imshow(frames[k])
        ax.set_title(f"t = {times[k]:.1f} s  (ego {speeds[k]:.1f} m/s)", fontsize=10)
        ax.set_axis_off()
    fig.suptitle(f"{ENV_ID}, controller trust, seed {seed}", fontsize=11)
    fig.text(0.5, 0.005, NOTE, ha="center", va="bottom", fontsize=8)
    fig.tight_layout(rect=(0, 0.025, 1, 1))
    fig.savefig(path, dpi=100)
    plt.close(fig)
    print(f"{path}: frames {picks} of 0..{n}")


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seed", type=int, help="episode seed (default: searched)")
    parser.add_argument("--search", type=int, default=12, help="seeds tried without --seed")
    parser.add_argument("--near", type=float, default=20.0, help="[m] 'among traffic' radius")
    parser.add_argument("--out", default=str(ROOT / "docs" / "img"), help="output directory")
    args = parser.parse_args(argv)
    seed = args.seed if args.seed is not None else choose_seed(args.search, args.near)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    frames, times, speeds = render_episode(seed)
    frame_s = 2.0 * (times[-1] - times[0]) / max(1, len(times) - 1)  # every 2nd: real time
    save_gif(frames, out / "merge.gif", frame_s)
    save_strip(frames, times, speeds, out / "merge_strip.png", seed)


if __name__ == "__main__":
    main()
