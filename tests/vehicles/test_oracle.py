"""Only vehicles/oracle.py may read ground-truth labels for control (docs/tactical.md)."""

import ast
from pathlib import Path

import numpy as np

import trustcbf_highway
from trustcbf_highway.vehicles.oracle import ORACLE_TRUST, oracle_trust

PKG = Path(trustcbf_highway.__file__).parent
GROUND_TRUTH = {"label", "behavior", "acting", "attacking", "attack_phase"}


class _Car:
    def __init__(self, label):
        self.label = label


def test_oracle_maps_labels_to_trust():
    rho = oracle_trust([_Car("cooperative"), _Car("aggressive"), _Car("indifferent"), _Car("ego")])
    assert rho.tolist() == [1.0, -1.0, 0.0, 0.0]
    assert set(ORACLE_TRUST) == {"cooperative", "aggressive", "indifferent"}


def _reads(path: Path) -> set[str]:
    """Ground-truth attribute names read anywhere in a module (attribute or getattr string)."""
    tree = ast.parse(path.read_text())
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and node.attr in GROUND_TRUTH:
            found.add(node.attr)
        if (isinstance(node, ast.Call) and getattr(node.func, "id", "") == "getattr"
                and len(node.args) >= 2 and isinstance(node.args[1], ast.Constant)
                and node.args[1].value in GROUND_TRUTH):  # fmt: skip
            found.add(node.args[1].value)
    return found


def test_no_control_module_reads_labels():
    control = sorted((PKG / "control").rglob("*.py"))
    assert control
    for path in control:
        assert not _reads(path), f"{path.name} reads ground truth: {_reads(path)}"
    for name in ("paths.py", "tactical_ego.py", "nominal.py"):  # dynamics.py is in control/
        assert not _reads(PKG / "vehicles" / name), f"vehicles/{name} reads ground truth"
    assert _reads(PKG / "vehicles" / "oracle.py") == {"label"}


def test_the_guard_would_catch_a_label_read(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("def f(car):\n    return getattr(car, 'label', None) == 'aggressive'\n")
    assert _reads(bad) == {"label"}
    assert np.isfinite(oracle_trust([]).sum())
