"""Workers exit when the main process of a run dies without clean-up (SIGKILL, OOM killer)."""

import os
import signal
import subprocess
import sys
import textwrap
import time

import pytest

psutil = pytest.importorskip("psutil")

_EPISODES = textwrap.dedent(
    """
    import os, time

    def slow_episode(task):
        with open(os.environ["WT_PIDS"], "a") as fh:
            fh.write(f"{os.getpid()}\\n")
        time.sleep(120)
        return {"ego": 0, "x": 1.0}
    """
)

_MAIN = textwrap.dedent(
    """
    import sys
    from slow_episodes import slow_episode
    from trustcbf_highway.analysis.runner import BenchmarkSpec, run_benchmark

    spec = BenchmarkSpec(scenarios=("toy-v0",), controllers=("none",), episodes=4)
    run_benchmark(spec, episode_fn=slow_episode, backend="loky", n_jobs=2, progress=False,
                  out_dir=sys.argv[1])
    """
)


def _running(proc):
    try:
        return proc.status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.mark.skipif(not hasattr(signal, "SIGKILL"), reason="needs POSIX signals")
def test_loky_workers_and_trackers_exit_when_the_main_process_is_killed(tmp_path):
    (tmp_path / "slow_episodes.py").write_text(_EPISODES)
    pids_file = tmp_path / "pids.txt"
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(tmp_path), *sys.path])
    env["WT_PIDS"] = str(pids_file)
    main = subprocess.Popen([sys.executable, "-c", _MAIN, str(tmp_path / "out")], env=env)
    try:
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            if pids_file.exists() and len(pids_file.read_text().split()) >= 2:
                break
            assert main.poll() is None, "the run ended before its workers started"
            time.sleep(0.2)
        else:
            pytest.fail("the loky workers never started an episode")
        children = psutil.Process(main.pid).children(recursive=True)
        workers = {int(p) for p in pids_file.read_text().split()}
        assert workers <= {c.pid for c in children}
    finally:
        main.send_signal(signal.SIGKILL)
        main.wait()
    _, alive = psutil.wait_procs(children, timeout=30)
    alive = [p for p in alive if _running(p)]  # an exited, not yet reaped child is gone
    names = [(p.pid, p.name()) for p in alive]
    for p in alive:  # do not leave them behind if the test fails
        p.kill()
    assert not alive, f"still running 30 s after the main process was killed: {names}"
