"""The control core depends on numpy, the solvers and the package's errors/config only
(docs/design.md §4): no highway-env, gymnasium, vehicles, scenarios or analysis."""

import ast
from pathlib import Path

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
