"""The DIC package's layout: modules of one concept, imports one way only, and one options object.

Read from the source, every import statement anywhere in a module (inside functions and
``if TYPE_CHECKING:`` blocks too), so that a lazy import back up the chain is caught as well
as a top-level one.
"""
from __future__ import annotations

import ast
import inspect
from pathlib import Path

import pytest

import fullfield.analysis.dic as dic
from fullfield.analysis.dic import columns, distributed, local, records, tracking

PACKAGE = "fullfield.analysis.dic"
ROOT = Path(dic.__file__).resolve().parent
MODULES = sorted(p.stem for p in ROOT.glob("*.py") if p.stem != "__init__")
#: The tracking driver's modules (split out of one 1 082-line tracking.py): each well under the limit.
DRIVER = ("tracking", "local", "plan", "frame_data", "records", "columns", "status", "options", "direction",
          "results", "progress")


def _imports_of(name: str) -> set[str]:
    """The modules of the package that module `name` imports, at any depth ("" for the package's __init__)."""
    tree = ast.parse((ROOT / f"{name}.py").read_text(encoding="utf-8"))
    out: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            targets = [(alias.name, []) for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:  # relative: from the package itself
                parts = PACKAGE.split(".")
                base = ".".join(parts[: len(parts) - node.level + 1] + ([base] if base else []))
            targets = [(base, [alias.name for alias in node.names])]
        else:
            continue
        for module, names in targets:
            if module == PACKAGE:
                # "from fullfield.analysis.dic import kernel": the submodule; any other name: the __init__
                out |= {n if n in MODULES else "" for n in names} if names else {""}
            elif module.startswith(PACKAGE + "."):
                out.add(module[len(PACKAGE) + 1:].split(".")[0])
    out.discard(name)
    return out


GRAPH = {name: _imports_of(name) for name in MODULES}


def test_no_module_of_the_package_imports_its_init():
    wrong = [name for name, targets in GRAPH.items() if "" in targets]
    assert not wrong, f"these modules import the package's __init__ (which imports them): {wrong}"


@pytest.mark.parametrize("a", MODULES)
def test_every_pair_of_modules_imports_one_way_only(a):
    both = sorted(b for b in GRAPH[a] if b and a in GRAPH.get(b, ()))
    assert not both, f"{a} and {both} import each other"


def test_the_import_graph_has_no_circle():
    # depth-first search for a cycle of any length
    state: dict[str, int] = {}
    path: list[str] = []

    def visit(node: str) -> list[str] | None:
        state[node] = 1
        path.append(node)
        for nxt in sorted(GRAPH.get(node, ())):
            if not nxt:
                continue
            if state.get(nxt) == 1:
                return path[path.index(nxt):] + [nxt]
            if nxt not in state:
                found = visit(nxt)
                if found:
                    return found
        state[node] = 2
        path.pop()
        return None

    for name in MODULES:
        if name not in state:
            circle = visit(name)
            assert circle is None, f"import circle: {' -> '.join(circle)}"


def test_the_former_circle_is_gone():
    # tracking dispatches to distributed; distributed's tasks run records.track_local, not track
    assert "distributed" in GRAPH["tracking"] and "tracking" not in GRAPH["distributed"]
    assert "records" in GRAPH["distributed"]
    assert distributed.track_local is records.track_local


@pytest.mark.parametrize("name", MODULES)
def test_no_module_is_over_900_lines(name):
    lines = len((ROOT / f"{name}.py").read_text(encoding="utf-8").splitlines())
    assert lines <= 900, f"{name}.py has {lines} lines"


@pytest.mark.parametrize("name", DRIVER)
def test_the_driver_s_modules_are_well_under_500_lines(name):
    lines = len((ROOT / f"{name}.py").read_text(encoding="utf-8").splitlines())
    assert lines < 400, f"{name}.py has {lines} lines"


@pytest.mark.parametrize("func", [tracking.track, columns.track_columns, distributed.track_distributed,
                                  local.start_tracking, records.track_local])
def test_the_tracking_calls_take_one_options_object_and_few_arguments(func):
    params = inspect.signature(func).parameters
    assert list(params)[:5] == ["frames", "points", "subset", "reference", "options"]
    named = [p for p in params.values() if p.kind is not p.VAR_KEYWORD]
    assert len(named) <= 9, f"{func.__name__} takes {len(named)} arguments"
    assert params["options"].default is None
