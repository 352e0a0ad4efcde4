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
    # controllers also: scipy (the LQR/LQG/EKF baselines' Riccati solver) and distributed (the
    # Executor seam's Dask cluster, imported only when one is asked for). The robot it evolves on
    # comes in through controllers.batched_robots, never by importing hil.
    "controllers": {"numpy", "numba", "sim", "scipy", "distributed"},
}
PACKAGES = ("dbc", "mcu_emulator", "pdu_model", "sim", "controllers", "hil")


def _imported_modules(path: Path):
    """(line, dotted name) of every import in ``path``, function-level ones included; ``from a
    import b`` gives ``a.b`` (a module or a name in ``a``)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            for alias in node.names:
                yield node.lineno, f"{node.module}.{alias.name}"


def _imports(path: Path):
    for line, name in _imported_modules(path):
        yield line, name.split(".")[0]


def _module_name(path: Path, root: Path = ROOT) -> str:
    parts = path.relative_to(root).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph(root: Path = ROOT) -> dict:
    """module -> {module it imports: line}, over the packages' own modules (an import of a name
    counts as one of the module defining it); a submodule's import of its own package left out."""
    paths = {_module_name(p, root): p for package in PACKAGES for p in sorted((root / package).rglob("*.py"))}
    graph = {}
    for module, path in paths.items():
        edges = {}
        for line, name in _imported_modules(path):
            while name and name not in paths:
                name = name.rpartition(".")[0]
            if name and name != module and not module.startswith(name + "."):
                edges.setdefault(name, line)
        graph[module] = edges
    return graph


def _cycles(graph: dict) -> list:
    """The strongly connected components of more than one module (Tarjan)."""
    index, low, stack, on_stack, found = {}, {}, [], set(), []

    def visit(v):
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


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


def test_no_library_module_imports_the_cli():
    """Experiment procedures live in modules the CLI calls (hil.experiments), not the other way."""
    crossings = [f"{module} imports {target} (line {line})"
                 for module, edges in sorted(_import_graph().items())
                 if not (module == "hil.cli" or module.startswith("hil.cli.") or module == "hil.__main__")
                 for target, line in edges.items() if target == "hil.cli" or target.startswith("hil.cli.")]
    assert not crossings, "\n".join(crossings)


@pytest.mark.parametrize("package", ["controllers", "hil", "mcu_emulator"])
def test_no_import_cycles_even_through_function_level_imports(package):
    cycles = [c for c in _cycles(_import_graph()) if c[0].split(".")[0] == package]
    graph = _import_graph()
    assert not cycles, "\n".join(" <-> ".join(c) + ": " + "; ".join(
        f"{m} -> {t} line {ln}" for m in c for t, ln in graph[m].items() if t in c) for c in cycles)


def test_the_cycle_scan_sees_a_cycle_hidden_in_a_function(tmp_path):
    package = tmp_path / "controllers"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from controllers.b import g\n")
    (package / "b.py").write_text("def g():\n    from controllers import a\n")
    for name in PACKAGES:
        (tmp_path / name).mkdir(exist_ok=True)
    assert _cycles(_import_graph(tmp_path)) == [["controllers.a", "controllers.b"]]
