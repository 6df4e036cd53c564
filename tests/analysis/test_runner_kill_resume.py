"""What held in the reliability pass, kept tested: a run killed at a random point (SIGKILL or
SIGINT) resumes with no lost, duplicated or corrupt episode; names cannot traverse paths."""

import json
import os
import random
import signal
import subprocess
import sys
import textwrap
import time

import pandas as pd
import pytest

from trustcbf_highway.analysis.runner import BenchmarkResult, BenchmarkSpec, run_benchmark
from trustcbf_highway.errors import ConfigError

_EPISODES = textwrap.dedent(
    """
    import time, zlib

    def paced_episode(task):
        time.sleep(0.05)
        u = zlib.crc32(task.key.encode()) / 2**32
        return {"ego": 0, "collided": u < 0.3, "min_ttc_s": 1.0 + 4.0 * u}
    """
)

_MAIN = textwrap.dedent(
    """
    import sys
    from paced_episodes import paced_episode
    from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark

    spec = BenchmarkSpec(scenarios=("toy-v0",), controllers=("none", "fixed:1"), episodes=40)
    run_benchmark(spec, episode_fn=paced_episode, backend=sys.argv[2], n_jobs=2, progress=False,
                  out_dir=sys.argv[1])
    """
)


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
@pytest.mark.parametrize("sig, backend", [(signal.SIGKILL, "loky"), (signal.SIGINT, "sequential")])
def test_a_killed_run_resumes_without_lost_duplicated_or_corrupt_episodes(tmp_path, sig, backend):
    (tmp_path / "paced_episodes.py").write_text(_EPISODES)
    sys.path.insert(0, str(tmp_path))
    try:
        from paced_episodes import paced_episode
    finally:
        sys.path.remove(str(tmp_path))
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(tmp_path), *sys.path]))
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, "-c", _MAIN, str(out), backend], env=env,
                            stderr=subprocess.DEVNULL)  # fmt: skip
    wanted = random.Random(int(sig)).randint(3, 30)  # a random point of the run
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and proc.poll() is None:
        if out.joinpath("episodes").is_dir() and len(list(out.glob("episodes/*.json"))) >= wanted:
            break
        time.sleep(0.02)
    proc.send_signal(sig)
    proc.wait(timeout=120)
    done = list(out.glob("episodes/*.json"))
    assert 0 < len(done) < 80, "the kill did not land mid-run"
    for path in done:  # every finished file is complete JSON
        json.loads(path.read_text(encoding="utf-8"))
    spec = BenchmarkSpec(scenarios=("toy-v0",), controllers=("none", "fixed:1"), episodes=40)
    resumed = run_benchmark(spec, episode_fn=paced_episode, backend="sequential", out_dir=out,
                            progress=False)  # fmt: skip
    assert resumed.resumed >= len(done) - 2  # a loky worker may finish one more after the kill
    reference = run_benchmark(spec, episode_fn=paced_episode, backend="sequential",
                              progress=False)  # fmt: skip
    pd.testing.assert_frame_equal(resumed.episodes, reference.episodes)
    assert resumed.episodes["episode"].is_unique and len(resumed.episodes) == 80
    pd.testing.assert_frame_equal(BenchmarkResult.load(out).episodes, reference.episodes)


@pytest.mark.parametrize("name", ["../up", "a/b", "..", "mixed\n", ".hidden", "x\\y"])
def test_mix_names_cannot_traverse_paths(name):
    with pytest.raises(ConfigError, match="must be letters, digits"):
        BenchmarkSpec(scenarios=("toy-v0",), controllers=("none",), mixes={name: "mixed"},
                      episodes=1)  # fmt: skip


def test_scenario_ids_with_path_parts_give_file_names_inside_the_folder(tmp_path):
    spec = BenchmarkSpec(scenarios=("../../etc/passwd", "a/../b"), controllers=("none",),
                         episodes=1)  # fmt: skip
    for task in spec.tasks():
        path = (tmp_path / "episodes" / f"{task.key}.json").resolve()
        assert path.parent == (tmp_path / "episodes").resolve()
        assert "/" not in task.key and not task.key.startswith(".")
