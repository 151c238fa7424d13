"""The layers of DESIGN.md hold: imports only point down, and no module takes another's private names.

Read from the source (every import statement, at any depth, including those inside functions),
so that a lazy import up the layers is caught as well as a top-level one.
"""
from __future__ import annotations

import ast
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
#: The one top-level package, and its floors (named below without the ``fullfield.`` prefix).
TOP = "fullfield"
PACKAGES = ("drivers", "analysis", "sim", "acquire")

# What each part may import of fullfield (besides itself). `analysis.errors` is the layer's
# exception module, shared by its sub-packages.
ALLOWED = {
    "drivers": {"drivers"},
    "analysis.errors": {"drivers"},
    "analysis.dic": {"drivers", "analysis.errors", "analysis.dic"},
    "analysis.modal": {"drivers", "analysis.errors", "analysis.modal"},
    "analysis.fe": {"drivers", "analysis.errors", "analysis.fe"},
    "analysis.updating": {"drivers", "analysis.errors", "analysis.fe", "analysis.updating"},
    "analysis.pipeline": {"drivers", "analysis"},
    "analysis": {"drivers", "analysis"},          # the package's own __init__
    "sim": {"drivers", "analysis.fe", "sim"},
    "acquire": {"drivers", "analysis", "sim", "acquire"},
}


def _modules() -> list[tuple[str, Path]]:
    out = []
    for package in PACKAGES:
        for path in sorted((REPO / TOP / package).rglob("*.py")):
            parts = path.relative_to(REPO / TOP).with_suffix("").parts
            name = ".".join(parts[:-1] if parts[-1] == "__init__" else parts)
            out.append((name, path))
    return out


MODULES = _modules()


def _part(module: str) -> str:
    """The most specific key of ALLOWED that `module` belongs to."""
    keys = sorted((k for k in ALLOWED if module == k or module.startswith(k + ".")), key=len)
    return keys[-1]


def _imports(path: Path, module: str) -> list[tuple[int, str, list[str]]]:
    """(line, imported module, imported names) of every import in the file, relative ones resolved.

    Modules of fullfield are named without the ``fullfield.`` prefix, as `MODULES` names them.
    """
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            out.append((node.lineno, base, [alias.name for alias in node.names]))
    return [(line, _short(target), names) for line, target, names in out]


def _short(name: str) -> str:
    """`name` without the top package's prefix (``fullfield.drivers.errors`` -> ``drivers.errors``)."""
    return name[len(TOP) + 1:] if name.startswith(TOP + ".") else name


def _ours(name: str) -> bool:
    return name.split(".")[0] in PACKAGES


@pytest.mark.parametrize("module, path", MODULES, ids=[m for m, _ in MODULES])
def test_imports_point_down_the_layers(module, path):
    allowed = ALLOWED[_part(module)]
    wrong = []
    for line, target, names in _imports(path, module):
        if not _ours(target):
            continue
        # "from analysis import dic" imports the sub-package analysis.dic.
        targets = [f"{target}.{n}" for n in names] if target in PACKAGES and names else [target]
        for t in targets:
            if not any(t == a or t.startswith(a + ".") for a in allowed):
                wrong.append(f"line {line}: {t}")
    assert not wrong, f"{module} imports up or across the layers ({', '.join(sorted(allowed))} allowed): {wrong}"


@pytest.mark.parametrize("module, path", MODULES, ids=[m for m, _ in MODULES])
def test_no_module_takes_another_modules_private_names(module, path):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    wrong = []
    aliases = set()
    for line, target, names in _imports(path, module):
        if _ours(target):
            wrong += [f"line {line}: from {target} import {n}" for n in names
                      if n.startswith("_") and not n.startswith("__")]
    for node in ast.walk(tree):
        if isinstance(node, (ast.Import, ast.ImportFrom)):
            base = node.module if isinstance(node, ast.ImportFrom) else None
            for alias in node.names:
                full = _short(f"{base}.{alias.name}" if base else alias.name)
                if _ours(full):
                    aliases.add(alias.asname or alias.name.split(".")[0])
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in aliases
                and node.attr.startswith("_") and not node.attr.startswith("__")):
            wrong.append(f"line {node.lineno}: {node.value.id}.{node.attr}")
    assert not wrong, f"{module} uses private names of other modules: {wrong}"


def test_analysis_is_sub_packages_by_concept():
    top = sorted(p.stem for p in (REPO / TOP / "analysis").glob("*.py"))
    assert top == ["__init__", "errors"], f"analysis/ holds modules beside its sub-packages: {top}"
    subs = sorted(p.parent.name for p in (REPO / TOP / "analysis").glob("*/__init__.py"))
    assert subs == ["dic", "fe", "modal", "pipeline", "updating"]


def test_the_tests_read_nothing_outside_the_repository():
    # A clone with nothing beside it must pass: no test reaches for ../shared or above the repository.
    suspicious = ("../shared", '"shared"', "'shared'", ".parent.parent.parent", "parents[2].parent")
    found = []
    for path in sorted((REPO / "tests").rglob("*.py")):
        if path.name == Path(__file__).name:
            continue
        text = path.read_text(encoding="utf-8")
        found += [f"{path.relative_to(REPO)}: {s}" for s in suspicious if s in text]
    assert not found, found


def test_drivers_is_sub_packages_by_concept_and_a_few_shared_modules():
    top = sorted(p.stem for p in (REPO / TOP / "drivers").glob("*.py") if p.stem != "__init__")
    assert len(top) <= 6, f"drivers/ holds {len(top)} modules at its top: {top}"
    subs = sorted(p.parent.name for p in (REPO / TOP / "drivers").glob("*/__init__.py"))
    assert subs == ["devices", "formats", "session", "storage"]
    architecture = (REPO / "docs" / "architecture.md").read_text(encoding="utf-8")
    missing = [name for name in top + subs if f"`{name}`" not in architecture and f"drivers/{name}/" not in architecture]
    assert not missing, f"docs/architecture.md does not name {missing}"
    for sub in subs:
        doc = ast.get_docstring(ast.parse((REPO / TOP / "drivers" / sub / "__init__.py").read_text(encoding="utf-8")))
        assert doc and "What belongs here" in doc, f"drivers/{sub} does not say what belongs there"


def test_one_top_level_package_is_installed():
    # pip installs only what pyproject names: one package, fullfield; the console scripts live in it.
    text = (REPO / "pyproject.toml").read_text(encoding="utf-8")
    assert 'include = ["fullfield*"]' in text
    packages = sorted(p.parent.name for p in REPO.glob("*/__init__.py") if p.parent.name not in ("tests", "benchmarks"))
    assert packages == [TOP], packages
    import fullfield

    assert fullfield.__version__ and callable(fullfield.load_session) and callable(fullfield.run_analysis)


def _module_graph() -> dict[str, set[str]]:
    """Module -> the modules of fullfield it imports (every import statement, at any depth).

    ``from a.b import c`` is an import of ``a.b.c`` where that is a module, else of ``a.b``
    (the package's ``__init__`` when ``a.b`` is a package), as import checkers count them.
    """
    known = {name for name, _ in MODULES}
    graph: dict[str, set[str]] = {}
    for module, path in MODULES:
        edges = set()
        for _, target, names in _imports(path, module):
            if not _ours(target):
                continue
            subs = [f"{target}.{n}" for n in names if f"{target}.{n}" in known]
            edges.update(subs if subs and len(subs) == len(names) else [*subs, target])
        graph[module] = {t for t in edges if t in known and t != module}
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Every strongly connected group of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for other in sorted(graph.get(node, ())):
            if other not in index:
                visit(other)
                low[node] = min(low[node], low[other])
            elif other in on_stack:
                low[node] = min(low[node], index[other])
        if low[node] == index[node]:
            group = []
            while True:
                item = stack.pop()
                on_stack.discard(item)
                group.append(item)
                if item == node:
                    break
            if len(group) > 1:
                found.append(sorted(group))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_house_has_no_import_circle():
    # Lazy imports inside functions and `if TYPE_CHECKING:` imports count: a circle is a
    # circle whenever it closes.
    cycles = _cycles(_module_graph())
    assert not cycles, f"import circles: {cycles}"


def test_the_circle_check_finds_a_circle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert _cycles({"a": {"b"}, "b": set()}) == []


#: No module of the package is longer than this many lines (one concept, read in one sitting).
MAX_MODULE_LINES = 900


def test_no_module_is_over_the_line_limit():
    long = {module: n for module, path in MODULES
            if (n := len(path.read_text(encoding="utf-8").splitlines())) > MAX_MODULE_LINES}
    assert not long, f"modules over {MAX_MODULE_LINES} lines: {long}"


def test_stage_functions_say_what_they_take_and_give():
    # No `Any` in a stage's signature: they take the records, the settings and the earlier
    # outputs, and give their own dataclass (analysis.pipeline.outputs).
    import inspect
    import typing

    from fullfield.analysis.pipeline import outputs, stages

    for name in ("run_dic", "run_frf", "run_ema", "run_update"):
        function = getattr(stages, name)
        hints = typing.get_type_hints(function)
        assert all(hint is not typing.Any for hint in hints.values()), f"{name}: {hints}"
        assert set(inspect.signature(function).parameters) <= set(hints), name
        assert issubclass(hints["return"], outputs.StageOutput), name
        assert hints["done"] is outputs.StageOutputs, name


def test_the_plotting_backend_is_chosen_only_by_entry_points():
    # Library code draws on its own canvases (matplotlib.figure.Figure + FigureCanvasAgg); only
    # a command's entry point may pick matplotlib's backend.
    wrong = []
    for module, path in MODULES:
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if (isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) and node.func.attr == "use"
                    and isinstance(node.func.value, ast.Name) and node.func.value.id in ("matplotlib", "mpl")):
                wrong.append(f"{module}:{node.lineno}")
            if isinstance(node, ast.ImportFrom) and node.module == "matplotlib.pyplot" or (
                    isinstance(node, ast.Import) and any(a.name == "matplotlib.pyplot" for a in node.names)):
                wrong.append(f"{module}:{node.lineno} (pyplot)")
    assert not wrong, wrong
