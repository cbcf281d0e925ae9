"""Architecture rules: no import cycle, modules and classes of bounded size, no GUI in pihyst.

Every module under ``pihyst/`` and ``app/`` is parsed with :mod:`ast`; the import graph
counts every import of a project module, relative or absolute, at module level or inside a
function.
"""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGES = ("pihyst", "app")
MAX_MODULE_LINES = 700
MAX_CLASS_LINES = 400

#: Modules allowed over MAX_MODULE_LINES, with the reason.
LONG_MODULES = {
}

#: Classes allowed over MAX_CLASS_LINES, with the reason.
LONG_CLASSES = {
}

#: Import edges left out of the cycle check, with the reason.
IGNORED_EDGES: dict[tuple[str, str], str] = {}


def _modules() -> dict[str, Path]:
    out = {}
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            if parts[-1] == "__init__":
                parts = parts[:-1]
            out[".".join(parts)] = path
    return out


MODULES = _modules()


def _trees() -> dict[str, ast.Module]:
    return {name: ast.parse(path.read_text(), filename=str(path)) for name, path in MODULES.items()}


TREES = _trees()


def _imported(name: str, tree: ast.Module) -> set[str]:
    """Every module ``name`` imports (project or not), relative imports resolved."""
    is_pkg = MODULES[name].name == "__init__.py"
    here = name.split(".") if is_pkg else name.split(".")[:-1]
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            base = here[: len(here) - node.level + 1] if node.level else []
            mod = ".".join(base + (node.module.split(".") if node.module else []))
            for a in node.names:
                sub = f"{mod}.{a.name}"
                out.add(sub if sub in MODULES else mod)
    return out


def _graph() -> dict[str, set[str]]:
    graph = {}
    for name, tree in TREES.items():
        deps = set()
        for target in _imported(name, tree):
            # ``import pihyst.a.b`` depends on the deepest project module it names.
            parts = target.split(".")
            while parts and ".".join(parts) not in MODULES:
                parts.pop()
            dep = ".".join(parts)
            if dep and dep != name and (name, dep) not in IGNORED_EDGES:
                deps.add(dep)
        graph[name] = deps
    return graph


def _find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(n: str) -> list[str] | None:
        state[n] = 1
        stack.append(n)
        for m in sorted(graph[n]):
            if state.get(m) == 1:
                return [*stack[stack.index(m):], m]
            if m not in state and (found := visit(m)):
                return found
        stack.pop()
        state[n] = 2
        return None

    for n in sorted(graph):
        if n not in state and (found := visit(n)):
            return found
    return None


def test_the_graph_sees_relative_and_function_level_imports():
    graph = _graph()
    assert "pihyst.errors" in graph["pihyst.validate"]
    assert "pihyst.files.modelfile" in graph["pihyst.cli._commands"]  # imported inside a function


def test_no_import_cycle():
    cycle = _find_cycle(_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_no_cycle_finder_misses_a_cycle():
    assert _find_cycle({"a": {"b"}, "b": {"c"}, "c": {"a"}}) == ["a", "b", "c", "a"]


@pytest.mark.parametrize("name", sorted(MODULES))
def test_module_length(name):
    lines = len(MODULES[name].read_text().splitlines())
    if name in LONG_MODULES:
        return
    assert lines <= MAX_MODULE_LINES, f"{name} has {lines} lines (at most {MAX_MODULE_LINES})"


def test_allow_lists_name_existing_modules_and_give_reasons():
    assert set(LONG_MODULES) <= set(MODULES)
    assert {c.rsplit(".", 1)[0] for c in LONG_CLASSES} <= set(MODULES)
    assert {m for edge in IGNORED_EDGES for m in edge} <= set(MODULES)
    assert all({**LONG_MODULES, **LONG_CLASSES, **dict.fromkeys(IGNORED_EDGES, "x")}.values())


@pytest.mark.parametrize("name", sorted(MODULES))
def test_class_length(name):
    for node in ast.walk(TREES[name]):
        if isinstance(node, ast.ClassDef):
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            lines = node.end_lineno - first + 1
            if f"{name}.{node.name}" in LONG_CLASSES:
                continue
            assert lines <= MAX_CLASS_LINES, (
                f"{name}.{node.name} has {lines} lines (at most {MAX_CLASS_LINES})"
            )


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.split(".")[0] == "pihyst"))
def test_pihyst_never_imports_the_gui(name):
    bad = {t for t in _imported(name, TREES[name]) if t.split(".")[0] in ("viser", "app")}
    assert not bad, f"{name} imports {sorted(bad)}"


MAX_FUNCTION_LINES = 120
MAX_TOP_LEVEL_MODULES = 10
MAX_FOREIGN_PRIVATE_READS = 15
#: Reads of an underscore attribute that are public API of their type, not another object's
#: private state (``namedtuple._replace``).
PUBLIC_UNDERSCORE = {"_replace", "_asdict", "_fields", "_make"}


def test_few_modules_directly_in_the_library():
    flat = sorted(p.name for p in (ROOT / "pihyst").glob("*.py"))
    assert len(flat) <= MAX_TOP_LEVEL_MODULES, f"pihyst/ has {len(flat)} modules: {flat}"


@pytest.mark.parametrize("name", sorted(n for n in MODULES if n.split(".")[0] == "pihyst"))
def test_function_length(name):
    for node in ast.walk(TREES[name]):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
            first = min([node.lineno] + [d.lineno for d in node.decorator_list])
            lines = node.end_lineno - first + 1
            assert lines <= MAX_FUNCTION_LINES, f"{name}.{node.name} has {lines} lines"


def _foreign_private_reads(tree: ast.Module) -> list[str]:
    """``obj._name`` where ``obj`` is not the object itself (``self``, ``cls``, ``super()``,
    ``type(self)``): another object's private state."""
    out = []
    for node in ast.walk(tree):
        if not (isinstance(node, ast.Attribute) and node.attr.startswith("_")
                and not node.attr.startswith("__") and node.attr not in PUBLIC_UNDERSCORE):
            continue
        v = node.value
        if isinstance(v, ast.Name) and v.id in ("self", "cls"):
            continue
        if isinstance(v, ast.Call) and isinstance(v.func, ast.Name) and (
                v.func.id == "super" or (v.func.id == "type" and len(v.args) == 1
                                         and isinstance(v.args[0], ast.Name) and v.args[0].id == "self")):
            continue
        out.append(f"line {node.lineno}: {ast.unparse(node)}")
    return out


def test_the_private_read_finder_sees_a_foreign_read_and_skips_own_ones():
    tree = ast.parse("def f(m):\n    return m._n + self._k + super()._s + type(self)._t + t._replace(a=1)\n")
    assert [r.split(": ")[1] for r in _foreign_private_reads(tree)] == ["m._n"]


def test_few_reads_of_another_objects_private_fields():
    reads = {name: _foreign_private_reads(tree) for name, tree in TREES.items()
             if name.split(".")[0] == "pihyst"}
    total = sum(len(v) for v in reads.values())
    assert total <= MAX_FOREIGN_PRIVATE_READS, {k: v for k, v in reads.items() if v}


def _app_imports(name: str) -> set[str]:
    """The project modules ``name`` imports (an ``app.panels`` name resolved to its module)."""
    return {dep for dep in _graph()[name] if dep.split(".")[0] == "app"}


PANELS = sorted(n for n in MODULES if n.startswith("app.panels."))


@pytest.mark.parametrize("name", PANELS)
def test_app_panels_never_import_each_other(name):
    others = {d for d in _app_imports(name) if d.startswith("app.panels") and d != name}
    assert not others, (f"{name} imports the panel(s) {sorted(others)}: share through app/ modules "
                        "or callables the workbench passes in")


def test_the_workbench_state_and_worker_import_no_view_or_panel():
    assert not {d for d in _app_imports("app.state") if d == "app.views" or d.startswith("app.panels")}
    assert not {d for d in _app_imports("app.worker") if d.startswith("app.panels")}
