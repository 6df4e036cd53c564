"""Every command of the README and of docs/*.md runs, so that none can rot.

Fenced ``bash`` blocks are split into commands (``\\`` continuations joined, ``&&`` chains split,
``VAR=value`` prefixes applied); ``trustcbf-highway`` and ``python`` commands run in a scratch copy
of the repository's ``docs/``, ``benchmarks/`` and ``examples/`` with ``TRUSTCBF_HIGHWAY_SMOKE=1``
(the CLI then runs the first seed of each grid with 1 s episodes; a ``bench --out`` folder of an
earlier full run is removed from the scratch copy first). ``pip install`` steps are
skipped (the package is installed), and so is the test command itself (``.ci/run`` runs it).
A line ending in ``# not run: <reason>`` is skipped and must say why. Fenced ``python`` blocks run
as scripts. A ``yaml`` block whose first line is ``# file: NAME`` is written to ``NAME`` first,
so commands can use it.
"""

from __future__ import annotations

import os
import re
import shlex
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
#: Generated reports and closing notes quote commands that reproduce long runs; they are logs.
SKIP_DIRS = ("docs/results", "docs/notes")
FENCE = re.compile(r"^```(\w*)\s*\n(.*?)^```\s*$", re.M | re.S)
NOT_RUN = re.compile(r"#\s*not run:\s*(\S.*)$")
TIMEOUT_S = 600


@dataclass(frozen=True)
class Block:
    source: str  # "README.md:19"
    lang: str
    text: str


def doc_files() -> list[Path]:
    files = [ROOT / "README.md"]
    for path in sorted((ROOT / "docs").rglob("*.md")):
        rel = path.relative_to(ROOT).as_posix()
        if not rel.startswith(SKIP_DIRS):
            files.append(path)
    return files


def blocks() -> list[Block]:
    out = []
    for path in doc_files():
        text = path.read_text(encoding="utf-8")
        for m in FENCE.finditer(text):
            line = text.count("\n", 0, m.start()) + 1
            out.append(Block(f"{path.relative_to(ROOT).as_posix()}:{line}", m.group(1), m.group(2)))
    return out


def commands(block: Block) -> list[str]:
    """The shell commands of a bash block, continuations joined, comments dropped."""
    joined = re.sub(r"\s*\\\n\s*", " ", block.text)
    out = []
    for line in joined.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        if NOT_RUN.search(line):
            continue
        out.append(re.sub(r"\s+#.*$", "", line))
    return out


def runnable(command: str) -> list[tuple[dict[str, str], list[str]]]:
    """``(env, argv)`` for each part of an ``&&`` chain that the test runs."""
    parts = []
    for part in command.split("&&"):
        words = shlex.split(part)
        env = {}
        while words and re.fullmatch(r"[A-Z_][A-Z0-9_]*=.*", words[0]):
            key, _, value = words.pop(0).partition("=")
            env[key] = value
        if not words:
            continue
        if words[0] == "pip" or words[:3] == ["python", "-m", "pip"]:
            continue  # the package is installed
        if words[:3] == ["python", "-m", "pytest"]:
            continue  # this is the test suite itself (.ci/run runs it)
        if words[0] == "trustcbf-highway":
            words = [sys.executable, "-m", "trustcbf_highway", *words[1:]]
        elif words[0] in ("python", "python3"):
            words = [sys.executable, *words[1:]]
        else:
            raise AssertionError(
                f"unknown program {words[0]!r} in a documented command: {command!r}; "
                "add it to tests/test_docs_commands.py or mark the line '# not run: <why>'"
            )
        parts.append((env, words))
    return parts


BLOCKS = blocks()
SHELL = [b for b in BLOCKS if b.lang in ("bash", "sh", "console", "shell")]
PYTHON = [b for b in BLOCKS if b.lang == "python" and "\n>>> " not in "\n" + b.text]
FILES = [b for b in BLOCKS if b.lang in ("yaml", "yml") and b.text.startswith("# file:")]


@pytest.fixture(scope="module")
def scratch(tmp_path_factory):
    """A working directory like the repository root, with copies of what commands read."""
    work = tmp_path_factory.mktemp("docs_commands")
    for name in ("docs", "benchmarks", "examples"):
        if (ROOT / name).exists():
            shutil.copytree(ROOT / name, work / name)
    for block in FILES:
        name = block.text.splitlines()[0].partition(":")[2].strip()
        (work / name).write_text(block.text, encoding="utf-8")
    return work


def _env(extra: dict[str, str]) -> dict[str, str]:
    env = dict(os.environ)
    env.update({"TRUSTCBF_HIGHWAY_SMOKE": "1", "SDL_VIDEODRIVER": "dummy", "MPLBACKEND": "Agg"})
    env["PYTHONPATH"] = os.pathsep.join([str(ROOT), env.get("PYTHONPATH", "")]).rstrip(os.pathsep)
    env.update(extra)
    return env


def test_the_docs_have_commands():
    assert any(b.source.startswith("README.md") for b in SHELL)
    assert any(b.source.startswith("README.md") for b in PYTHON)


def _fresh_out(argv: list[str], work: Path) -> None:
    """A smoke ``bench`` into a folder of an earlier (full) run would be refused as a different
    spec: the scratch copy of that folder is removed first."""
    if "bench" in argv and "--out" in argv:
        target = (work / argv[argv.index("--out") + 1]).resolve()
        if target.is_relative_to(work.resolve()) and target.exists():
            shutil.rmtree(target)


@pytest.mark.parametrize("block", SHELL, ids=lambda b: b.source)
def test_shell_block_runs(block, scratch):
    for command in commands(block):
        for env, argv in runnable(command):
            _fresh_out(argv, scratch)
            proc = subprocess.run(argv, cwd=scratch, env=_env(env), capture_output=True,
                                  text=True, timeout=TIMEOUT_S)  # fmt: skip
            assert proc.returncode == 0, (
                f"{block.source}: {command!r} exited {proc.returncode}\n"
                f"stdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"
            )


@pytest.mark.parametrize("block", PYTHON, ids=lambda b: b.source)
def test_python_block_runs(block, scratch):
    proc = subprocess.run([sys.executable, "-c", block.text], cwd=scratch, env=_env({}),
                          capture_output=True, text=True, timeout=TIMEOUT_S)  # fmt: skip
    assert proc.returncode == 0, (
        f"{block.source} failed\nstdout:\n{proc.stdout[-3000:]}\nstderr:\n{proc.stderr[-3000:]}"
    )


def test_command_parsing():
    block = Block("x", "bash", "A=1 trustcbf-highway envs \\\n  --ids  # list\npip install -e . && "
                  "python -m pytest -q\n# a comment\ntrustcbf-highway bench  # not run: cluster\n")  # fmt: skip
    cmds = commands(block)
    assert cmds == ["A=1 trustcbf-highway envs --ids", "pip install -e . && python -m pytest -q"]
    ((env, argv),) = runnable(cmds[0])
    assert env == {"A": "1"} and argv[1:] == ["-m", "trustcbf_highway", "envs", "--ids"]
    assert runnable(cmds[1]) == []
    with pytest.raises(AssertionError, match="unknown program 'make'"):
        runnable("make all")
