"""The package's layout: modules named for what they hold, no import cycle, cores free of I/O."""

import ast
import importlib
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tdpc_net"
#: subpackages that read clocks, talk to Zenoh, write files, or analyse runs: not cores
NOT_CORES = ("tdpc_net.runtime", "tdpc_net.io", "tdpc_net.analysis")
#: functions allowed past 60 lines: declarative parser builders
LONG_ALLOWED = {("tdpc_net.runtime.cli", "build_parser")}


def modules() -> dict[str, Path]:
    out = {}
    for path in sorted(PACKAGE.rglob("*.py")):
        parts = path.relative_to(ROOT).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def _executed(tree: ast.AST):
    """Every node that may run: ``if TYPE_CHECKING:`` blocks (annotations only) left out."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and isinstance(child.test, ast.Name) and child.test.id == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


def imports(name: str, path: Path) -> set[str]:
    """The package's modules that ``name`` imports, at any level (lazy imports included)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    known, found = modules(), set()
    for node in _executed(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            targets = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(up + ([base] if base else []))
            targets = [f"{base}.{a.name}" if f"{base}.{a.name}" in known else base for a in node.names]
        else:
            continue
        found |= {t for t in targets if t in known and t != name}
    return found


def test_no_module_is_named_for_nothing():
    bad = [n for n in modules() if n.rpartition(".")[2] in ("common", "utils", "helpers", "misc")]
    assert not bad


def test_the_import_graph_has_no_cycle():
    graph = {n: imports(n, p) for n, p in modules().items()}
    # a package's __init__ is imported with its modules; an edge into it is not a cycle of code
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(n: str) -> None:
        state[n] = 1
        path.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                raise AssertionError("import cycle: " + " → ".join(path[path.index(m):] + [m]))
            if m not in state:
                visit(m)
        path.pop()
        state[n] = 2

    for n in sorted(graph):
        if n not in state:
            visit(n)
    # cli is the top: only ``python -m tdpc_net`` (tdpc_net/__main__.py) runs it
    assert {n for n, deps in graph.items() if "tdpc_net.runtime.cli" in deps} == {"tdpc_net.__main__"}


@pytest.mark.parametrize("name", sorted(set(modules()) - {"tdpc_net.__main__"}))   # that one runs the command
def test_each_module_imports_alone(name):
    saved = {k: v for k, v in sys.modules.items() if k == "tdpc_net" or k.startswith("tdpc_net.")}
    for k in saved:
        del sys.modules[k]
    try:
        importlib.import_module(name)
    finally:
        for k in [k for k in sys.modules if k == "tdpc_net" or k.startswith("tdpc_net.")]:
            del sys.modules[k]
        sys.modules.update(saved)


def test_the_cores_import_no_runtime_io_or_analysis():
    for name, path in modules().items():
        if name == "tdpc_net.__main__" or name.startswith(NOT_CORES):
            continue
        bad = {m for m in imports(name, path) if m.startswith(NOT_CORES)}
        assert not bad, (name, bad)


def test_no_function_is_longer_than_60_lines():
    long = []
    for name, path in modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                n = node.end_lineno - node.lineno + 1
                if n > 60 and (name, node.name) not in LONG_ALLOWED:
                    long.append(f"{name}.{node.name}: {n} lines")
    assert not long, long


def test_the_distribution_lists_every_package():
    import tomllib
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in PACKAGE.rglob("__init__.py")}
    assert found | {"tdpc_net.netem_profiles"} == listed     # netem_profiles/ is mapped in (package-dir)
