"""The import graph of ``src/artmap``: layers, adapters that stay apart, no cycles.

An AST walk (no dependency): every ``import`` / ``from ... import`` anywhere in a
module counts, at module level and inside functions; only imports under
``if TYPE_CHECKING:`` are left out (they never run). An import names the module it
loads (``from artmap.io import map_yaml`` is an edge to ``artmap.io.map_yaml``).
Registry entries that name an adapter as a ``"module:attribute"`` string (the goal
sinks, the editor front ends, the ``instance-ids`` segmenter) are not imports: an
adapter plugs into the library without the library importing it.

The picture and the reasons: ``docs/architecture.md``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"

#: modules anything may import: the errors, the version, a leaf of io that imports only
#: ``artmap.errors`` (safe YAML parsing; config and perception read files with it), and the
#: start-up helpers (the GC pause, numba's set-up ahead: the CLI and the recording's mapping)
SHARED = {"artmap.errors", "artmap._version", "artmap.io.yamlfile", "artmap._startup"}

#: the library: each package may import itself, the shared modules and these
LIBRARY: dict[str, set[str]] = {
    "artmap.core": set(),
    "artmap.config": {"artmap.core"},
    "artmap.perception": {"artmap.core", "artmap.config"},
    # the run loop (source -> segmenter -> mapper -> sinks): protocols over the core only,
    # so the recording source in io and the adapters' sources can all drive it
    "artmap.run": {"artmap.core"},
    "artmap.io": {"artmap.core", "artmap.config", "artmap.run"},
    "artmap.editing": {"artmap.core", "artmap.config"},
    # running independent tasks (a process pool, Ray): the standard library only, so the
    # simulator's experiment and the command line share it without depending on each other
    "artmap.parallel": set(),
    # the facade: the core pipeline plus the config and map saving
    "artmap.mapper": {"artmap.core", "artmap.config", "artmap.io"},
    # the package's public API (re-exports)
    "artmap": {"artmap.core", "artmap.io", "artmap.mapper"},
}

#: the adapters may import the whole library, themselves, and one another only along
#: ALLOWED_ADAPTER_EDGES
ADAPTERS = {"artmap.ros", "artmap.ui", "artmap.sim", "artmap.eval"}

#: (importer package, imported package): why
ALLOWED_ADAPTER_EDGES: dict[tuple[str, str], str] = {
    ("artmap.sim", "artmap.eval"): "a simulated run is scored against its own ground truth "
    "(the paper's Table I: found / correct); eval never imports sim",
}

#: (importing module, imported module): why; the library's documented exceptions
ALLOWED_MODULE_EDGES: dict[tuple[str, str], str] = {
    ("artmap.io.recording.doctor", "artmap.mapper"): "the doctor builds a Mapper from the "
    "config and runs it over a recording's first frames (map_recording, i.e. artmap.run)",
}

#: packages that may import everything
ENTRY_POINTS = {"artmap.cli"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(SRC).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


MODULES = {module_name(p): p for p in sorted((SRC / "artmap").rglob("*.py"))}


def _type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"
    )


def _walk(node: ast.AST) -> Iterator[ast.AST]:
    """Every node below ``node`` except the bodies of ``if TYPE_CHECKING:``."""
    for child in ast.iter_child_nodes(node):
        if isinstance(child, ast.If) and _type_checking(child.test):
            for other in child.orelse:
                yield other
                yield from _walk(other)
            continue
        yield child
        yield from _walk(child)


def _known(name: str) -> str | None:
    """The artmap module an import of ``name`` loads (the longest known prefix)."""
    while name not in MODULES and "." in name:
        name = name.rpartition(".")[0]
    return name if name in MODULES else None


def imports_of(module: str, source: str, is_package: bool) -> list[tuple[str, int]]:
    """(imported artmap module, line) for every import in ``source`` (TYPE_CHECKING excluded)."""
    package = module if is_package else module.rpartition(".")[0]
    found: list[tuple[str, int]] = []
    for node in _walk(ast.parse(source)):
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                up = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join([*up, base] if base else up)
            names = [f"{base}.{a.name}" if f"{base}.{a.name}" in MODULES else base
                     for a in node.names]  # fmt: skip
        for name in names:
            target = _known(name) if name.split(".")[0] == "artmap" else None
            if target is not None and target != module:
                found.append((target, node.lineno))
    return found


def import_graph() -> dict[str, list[tuple[str, int]]]:
    return {
        m: imports_of(m, p.read_text(encoding="utf-8"), p.name == "__init__.py")
        for m, p in MODULES.items()
    }


def package_of(module: str) -> str:
    """``artmap.X`` for a module of artmap's sub-package or top-level module X; ``artmap``."""
    return ".".join(module.split(".")[:2])


def violations(graph: dict[str, list[tuple[str, int]]]) -> list[str]:
    """Every import that breaks a layer or adapter rule, as ``module:line -> module (rule)``."""
    out = []
    for module, deps in graph.items():
        pkg = package_of(module)
        if pkg in ENTRY_POINTS:
            continue
        for dep, line in deps:
            dep_pkg = package_of(dep)
            if dep_pkg == pkg or dep in SHARED or (module, dep) in ALLOWED_MODULE_EDGES:
                continue
            if pkg in LIBRARY:
                if dep_pkg not in LIBRARY[pkg]:
                    out.append(f"{module}:{line} -> {dep} ({pkg} may import only "
                               f"{sorted(LIBRARY[pkg] | SHARED)})")  # fmt: skip
            elif pkg in ADAPTERS:
                if dep_pkg in ENTRY_POINTS or (
                    dep_pkg in ADAPTERS and (pkg, dep_pkg) not in ALLOWED_ADAPTER_EDGES
                ):
                    out.append(f"{module}:{line} -> {dep} (adapter {pkg} imports {dep_pkg})")
            else:
                out.append(f"{module}:{line} -> {dep} ({pkg} is in no layer: add it to the test)")
    return out


def cycles(graph: dict[str, list[tuple[str, int]]]) -> list[list[str]]:
    """The import cycles: strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w, _ in graph.get(v, []):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


@pytest.fixture(scope="module")
def graph() -> dict[str, list[tuple[str, int]]]:
    return import_graph()


def test_every_package_is_in_a_layer() -> None:
    known = set(LIBRARY) | ADAPTERS | ENTRY_POINTS | {package_of(m) for m in SHARED}
    assert {package_of(m) for m in MODULES} <= known


def test_layers_and_adapters(graph) -> None:
    assert violations(graph) == []


def test_core_imports_only_core_and_errors(graph) -> None:
    outside = [(m, d) for m, deps in graph.items() if package_of(m) == "artmap.core"
               for d, _ in deps if package_of(d) != "artmap.core" and d != "artmap.errors"]  # fmt: skip
    assert outside == []


def test_no_import_cycle(graph) -> None:
    assert cycles(graph) == []


# ----------------------------------------------------------------------------- the checker


def _with(graph: dict, module: str, source: str) -> dict:
    g = dict(graph)
    g[module] = [*g.get(module, []), *imports_of(module, source, False)]
    return g


@pytest.mark.parametrize(
    ("module", "source", "expected"),
    [
        ("artmap.core.geometry", "def f():\n    from artmap.io import map_yaml\n",
         "artmap.core.geometry:2 -> artmap.io.map_yaml"),
        ("artmap.editing.editor", "import artmap.ui.server\n",
         "artmap.editing.editor:1 -> artmap.ui.server"),
        ("artmap.io.map_store", "from artmap.perception.base import Segmenter\n",
         "artmap.io.map_store:1 -> artmap.perception.base"),
        ("artmap.ui.server", "from artmap.ros.ros1_goal import Ros1GoalSink\n",
         "artmap.ui.server:1 -> artmap.ros.ros1_goal (adapter artmap.ui imports artmap.ros)"),
        ("artmap.eval.metrics", "from artmap.sim.run import RunResult\n",
         "adapter artmap.eval imports artmap.sim"),
        ("artmap.ros.live", "from artmap.cli.main import app\n",
         "adapter artmap.ros imports artmap.cli"),
    ],
)  # fmt: skip
def test_a_violation_is_found(graph, module: str, source: str, expected: str) -> None:
    assert any(expected in v for v in violations(_with(graph, module, source)))


def test_type_checking_imports_do_not_count(graph) -> None:
    source = (
        "from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    from artmap.ui import server\n"
    )
    assert violations(_with(graph, "artmap.core.geometry", source)) == []


def test_a_cycle_is_found_through_a_function_level_import(graph) -> None:
    g = _with(graph, "artmap.core.types", "def f():\n    import artmap.core.pipeline\n")
    assert any({"artmap.core.types", "artmap.core.pipeline"} <= set(c) for c in cycles(g))


def test_relative_imports_are_resolved() -> None:
    deps = imports_of("artmap.ui.server", "from .state import snapshot\nfrom ..io import map_yaml\n",
                      False)  # fmt: skip
    assert [d for d, _ in deps] == ["artmap.ui.state", "artmap.io.map_yaml"]


# ----------------------------------------------------------------------------- function length

#: the longest a function or method in src/artmap may be [lines, ``def`` to its last line]
MAX_FUNCTION_LINES = 80


def _is_njit(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """Decorated with numba's ``njit`` (``@njit``, ``@njit(...)``, ``@numba.njit(...)``)."""
    for dec in node.decorator_list:
        target = dec.func if isinstance(dec, ast.Call) else dec
        name = target.attr if isinstance(target, ast.Attribute) else getattr(target, "id", "")
        if name == "njit":
            return True
    return False


def _states_why_long(node: ast.FunctionDef | ast.AsyncFunctionDef) -> bool:
    """Its docstring says why it is over the limit (the words ``over 80 lines``)."""
    doc = ast.get_docstring(node) or ""
    return f"over {MAX_FUNCTION_LINES} lines" in " ".join(doc.split()).lower()


def long_functions(source: str, path: str) -> list[str]:
    """``path:line name (N lines)`` of each function over the limit that is no documented
    numba kernel (lines from ``def`` to the last line, decorators excluded)."""
    out = []
    for node in ast.walk(ast.parse(source)):
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            continue
        length = (node.end_lineno or node.lineno) - node.lineno + 1
        if length <= MAX_FUNCTION_LINES or (_is_njit(node) and _states_why_long(node)):
            continue
        out.append(f"{path}:{node.lineno} {node.name} ({length} lines)")
    return out


def test_no_function_is_over_80_lines() -> None:
    offenders = [
        line
        for path in MODULES.values()
        for line in long_functions(path.read_text(encoding="utf-8"), str(path.relative_to(SRC)))
    ]
    assert offenders == [], (
        f"over {MAX_FUNCTION_LINES} lines (split them into named steps; a numba kernel may be "
        f"longer when its docstring says why, 'over {MAX_FUNCTION_LINES} lines because ...'):\n"
        + "\n".join(offenders)
    )


def test_a_long_function_is_found() -> None:
    body = "".join(f"    x{i} = {i}\n" for i in range(MAX_FUNCTION_LINES))
    source = f"def f():\n{body}\n@njit\ndef g():\n    '''Fast.'''\n{body}"
    assert long_functions(source, "m.py") == [
        f"m.py:1 f ({MAX_FUNCTION_LINES + 1} lines)",
        f"m.py:{MAX_FUNCTION_LINES + 4} g ({MAX_FUNCTION_LINES + 2} lines)",
    ]
    documented = source.replace("'''Fast.'''", "'''Fast; over 80 lines because: one pass.'''")
    assert long_functions(documented, "m.py") == ["m.py:1 f (81 lines)"]
