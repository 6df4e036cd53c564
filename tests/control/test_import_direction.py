"""The control core depends on numpy, the solvers and the package's errors/config only
(docs/design.md §4): no highway-env, gymnasium, vehicles, scenarios or analysis — in its source
(AST) and at run time (a fresh interpreter); env registration stays explicit and idempotent."""

import ast
from pathlib import Path

import pytest

import trustcbf_highway.control as control

ALLOWED_OWN = ("trustcbf_highway.control", "trustcbf_highway.errors", "trustcbf_highway.config")
FORBIDDEN = ("gymnasium", "highway_env", "pandas", "matplotlib")


def imported_modules(path: Path) -> list[str]:
    out = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            out.append(node.module)
    return out


def test_control_imports_point_down_only():
    root = Path(control.__file__).parent
    files = sorted(root.rglob("*.py"))
    assert files
    bad = []
    for path in files:
        for name in imported_modules(path):
            own = name.startswith("trustcbf_highway")
            if (own and not name.startswith(ALLOWED_OWN)) or name.split(".")[0] in FORBIDDEN:
                bad.append(f"{path.relative_to(root.parent)}: {name}")
    assert not bad, "control/ imports upward:\n" + "\n".join(bad)


# -- the same rule at run time, in a fresh interpreter -------------------------------------------
NOT_LOADED = (
    "gymnasium", "highway_env", "pandas", "matplotlib", "trustcbf_highway.vehicles",
    "trustcbf_highway.scenarios", "trustcbf_highway.analysis", "trustcbf_highway.safety_filter",
)  # fmt: skip



@pytest.mark.parametrize(
    "module",
    ["trustcbf_highway", "trustcbf_highway.control", "trustcbf_highway.control.controller"],
)
def test_importing_the_control_core_loads_nothing_above_it(module, fresh_python):
    loaded = fresh_python(
        f"import sys, {module}\n"
        f"print(' '.join(m for m in {NOT_LOADED!r} if any(k == m or k.startswith(m + '.') "
        "for k in sys.modules)))"
    )
    assert loaded == "", f"import {module} loaded {loaded}"


@pytest.mark.parametrize(
    "code",
    [
        "import gymnasium as gym\nimport trustcbf_highway",
        "import trustcbf_highway\nimport gymnasium as gym",  # the import hook registers
        "import gymnasium as gym\nimport trustcbf_highway.control",
        "import gymnasium as gym\ngym.make('trustcbf_highway:trustcbf/merge-v0')",
    ],
)
def test_gym_make_works_after_importing_the_package(code, fresh_python):
    out = fresh_python(
        code + "\nimport gymnasium as gym\n"
        "print(sorted(i for i in gym.registry if i.startswith('trustcbf/')))\n"
        "env = gym.make('trustcbf/merge-v0'); env.reset(seed=0); env.close(); print('ok')"
    )
    ids, ok = out.splitlines()[-2:]
    assert ok == "ok"
    assert "trustcbf/merge-v0" in ids and "trustcbf/intersection-rl-v0" in ids


def test_register_envs_is_idempotent(fresh_python):
    out = fresh_python(
        "import trustcbf_highway, gymnasium as gym\n"
        "n = len(gym.registry); trustcbf_highway.register_envs(); trustcbf_highway.register_envs()\n"
        "print(len(gym.registry) - n, sum(i.startswith('trustcbf/') for i in gym.registry))"
    )
    assert out == "0 6"
