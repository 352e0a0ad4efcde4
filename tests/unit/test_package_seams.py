"""The house plan's seams: what each package may import (every import in its source, function-level
ones included), so a shortcut across a seam fails here instead of being found in review."""
import ast
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
STDLIB = set(sys.stdlib_module_names) | {"__future__"}
MAY_IMPORT = {
    "dbc": {"cantools"},
    "mcu_emulator": {"dbc", "numpy", "numba"},
    "pdu_model": {"numpy", "numba"},
    # sim also: scipy (the foot sensor's Butterworth design) and pdu_model (the joint test stand is a
    # plant around one actuator); both physics below the bench, neither reaches into hil.
    "sim": {"numpy", "numba", "mujoco", "scipy", "pdu_model"},
}


def _imports(path: Path):
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name.split(".")[0]
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            yield node.lineno, node.module.split(".")[0]


@pytest.mark.parametrize("package", sorted(MAY_IMPORT))
def test_a_package_imports_only_what_the_plan_allows(package):
    allowed = MAY_IMPORT[package] | {package} | STDLIB
    crossings = [f"{path.relative_to(ROOT)}:{line} imports {name}"
                 for path in sorted((ROOT / package).rglob("*.py"))
                 for line, name in _imports(path) if name not in allowed]
    assert not crossings, "\n".join(crossings)


def test_the_scan_sees_a_crossing(tmp_path):
    bad = tmp_path / "m.py"
    bad.write_text("def f():\n    import hil.bus\n")
    assert list(_imports(bad)) == [(2, "hil")]
