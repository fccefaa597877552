"""The package's layout: modules named for what they hold, no import cycle, cores free of I/O.

The import graph is drawn from the code as a type checker sees it: every
import at any level, lazy ones and ``if TYPE_CHECKING:`` blocks included.
"""

import ast
import importlib
import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "tdpc_net"
#: subpackages that read clocks, talk to Zenoh, write files, or analyse runs: not cores
NOT_CORES = ("tdpc_net.runtime", "tdpc_net.io", "tdpc_net.analysis")
#: what a core module (the package's own, outside every subpackage) may take from the controllers
CORE_MAY_IMPORT = {"tdpc_net.controllers", "tdpc_net.controllers.interface", "tdpc_net.controllers.catalog",
                   "tdpc_net.controllers.registry"}
#: the two cores step a controller through its interface only
INTERFACE_ONLY = ("tdpc_net.master", "tdpc_net.slave")
#: functions allowed past 60 lines: declarative parser builders
LONG_ALLOWED = {("tdpc_net.runtime.cli", "build_parser")}


def modules(package: Path = PACKAGE) -> dict[str, Path]:
    out = {}
    for path in sorted(package.rglob("*.py")):
        parts = path.relative_to(package.parent).with_suffix("").parts
        name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
        out[name] = path
    return out


def imports(name: str, path: Path, known: dict[str, Path]) -> set[str]:
    """The package's modules that ``name`` imports, at any level: lazy and ``TYPE_CHECKING`` imports included."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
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


def graph(package: Path = PACKAGE) -> dict[str, set[str]]:
    known = modules(package)
    return {n: imports(n, p, known) for n, p in known.items()}


def cycle(edges: dict[str, set[str]]) -> list[str] | None:
    """One cycle of the directed graph ``edges``, as the path that closes it; None if there is none."""
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        path.append(n)
        for m in sorted(edges.get(n, ())):
            if state.get(m) == 1:
                return path[path.index(m):] + [m]
            if m not in state and (found := visit(m)):
                return found
        path.pop()
        state[n] = 2
        return None

    for n in sorted(edges):
        if n not in state and (found := visit(n)):
            return found
    return None


def subpackage(module: str) -> str | None:
    """``tdpc_net.io`` for ``tdpc_net.io.spool``; None for the package's own modules (the cores)."""
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 2 or (len(parts) == 2 and (PACKAGE / parts[1]).is_dir()) else None


def package_graph(edges: dict[str, set[str]]) -> dict[str, set[str]]:
    """Which subpackage imports which: an edge wherever one of its modules imports one of the other's."""
    out: dict[str, set[str]] = {}
    for n, deps in edges.items():
        if (a := subpackage(n)) is not None:
            out.setdefault(a, set()).update(b for m in deps if (b := subpackage(m)) not in (None, a))
    return out


def test_no_module_is_named_for_nothing():
    bad = [n for n in modules() if n.rpartition(".")[2] in ("common", "utils", "helpers", "misc")]
    assert not bad


def test_the_import_graph_has_no_cycle():
    edges = graph()
    # a package's __init__ is imported with its modules; an edge into it is not a cycle of code
    assert cycle({n: {m for m in deps if not (PACKAGE.parent / m.replace(".", "/")).is_dir()}
                  for n, deps in edges.items()}) is None
    # cli is the top: only ``python -m tdpc_net`` (tdpc_net/__main__.py) runs it
    assert {n for n, deps in edges.items() if "tdpc_net.runtime.cli" in deps} == {"tdpc_net.__main__"}


def test_the_subpackages_import_each_other_without_a_circle():
    assert cycle(package_graph(graph())) is None


def test_a_circle_through_an_annotation_only_import_is_seen(tmp_path):
    copy = tmp_path / "tdpc_net"
    shutil.copytree(PACKAGE, copy, ignore=shutil.ignore_patterns("__pycache__"))
    planted = copy / "messages.py"             # the packets, imported by the cores, now naming the master core
    planted.write_text(planted.read_text(encoding="utf-8") + (
        "\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from .master import MasterCore\n"), encoding="utf-8")
    found = cycle(graph(copy))
    assert found is not None and "tdpc_net.messages" in found and "tdpc_net.master" in found
    assert "tdpc_net.io" in package_graph(graph())["tdpc_net.analysis"]    # analysis reads recordings
    spool = copy / "io" / "spool.py"           # a circle of subpackages: io ↔ analysis, for annotations only
    spool.write_text(spool.read_text(encoding="utf-8") + (
        "\nfrom typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from ..analysis.verdict import judge\n"),
        encoding="utf-8")
    assert cycle(package_graph(graph(copy))) is not None


def test_the_cores_import_no_controller_but_through_its_interface():
    for name, deps in graph().items():
        if subpackage(name) is not None or name == "tdpc_net.__main__":
            continue
        taken = {m for m in deps if m.startswith("tdpc_net.controllers")}
        assert taken <= CORE_MAY_IMPORT, (name, taken - CORE_MAY_IMPORT)
        if name in INTERFACE_ONLY:
            assert taken == {"tdpc_net.controllers.interface"}, (name, taken)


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
        bad = {m for m in imports(name, path, modules()) if m.startswith(NOT_CORES)}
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
