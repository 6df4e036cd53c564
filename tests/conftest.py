"""Shared test setup: headless rendering, no GUI backend, deterministic hypothesis profile."""

import os

os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("MPLBACKEND", "Agg")

from hypothesis import HealthCheck, settings  # noqa: E402

settings.register_profile(
    "ci", deadline=None, max_examples=60, suppress_health_check=[HealthCheck.too_slow]
)
settings.load_profile("ci")


def run_fresh_python(code: str) -> str:
    """stdout of ``code`` run in a fresh interpreter that sees only this checkout (import checks)."""
    import subprocess
    import sys
    from pathlib import Path

    root = str(Path(__file__).resolve().parents[1])
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
        env={"PYTHONPATH": root, "PATH": "/usr/bin:/bin"}, check=False,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


import pytest  # noqa: E402


@pytest.fixture
def fresh_python():
    """:func:`run_fresh_python`, for tests that check what an import loads."""
    return run_fresh_python
