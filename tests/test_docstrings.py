"""Every public callable documents its parameters and what it returns (numpydoc).

In the style of python-control's docstring test: each module of each package is imported and
its public API is checked, which is what ``__all__`` names together with every public (name not
starting with ``_``) function and class defined in the module, numba-jitted functions included
(through their ``py_func``). For each of them and for each public method of such a class
(classmethods and staticmethods too):

* every parameter is listed in a numpydoc ``Parameters`` section (a class may list its
  constructor's parameters under ``Attributes`` too, as the dataclass records do). Names may
  share an entry (``E, height : float``); ``*args`` and ``**kwargs`` are written with their
  stars;
* a function that returns a value -- its own body (not a nested function or class) has a
  ``return <expr>`` other than ``return None``, or its return annotation is something other
  than None / NoReturn -- has a non-empty ``Returns`` section; a generator (a ``yield`` in its
  own body) has a ``Yields`` section instead. ``__init__``, ``__post_init__`` and the other
  dunder methods are exempt;
* a property's getter has a docstring (its summary says what it is: no Parameters / Returns).

A failure names the module and every problem in it.
"""
from __future__ import annotations

import ast
import functools
import importlib
import inspect
import pkgutil
import textwrap
import warnings

import pytest
from numpydoc.docscrape import NumpyDocString

PACKAGES = ("fullfield",)


def _module_names() -> list[str]:
    names = []
    for package in PACKAGES:
        module = importlib.import_module(package)
        names.append(package)
        for info in pkgutil.walk_packages(module.__path__, package + "."):
            names.append(info.name)
    return sorted(names)


MODULES = _module_names()


def _defined_here(module, obj) -> bool:
    return getattr(obj, "__module__", None) == module.__name__ and (inspect.isclass(obj) or callable(obj))


def _is_function(obj) -> bool:
    """A plain function or a numba-jitted one (which has ``py_func``)."""
    return inspect.isfunction(obj) or inspect.isfunction(getattr(obj, "py_func", None))


def _own_public_names(module) -> list[str]:
    """Functions and classes defined in `module` whose names are public."""
    return [name for name, obj in vars(module).items()
            if not name.startswith("_") and (_is_function(obj) or inspect.isclass(obj))
            and _defined_here(module, obj)]


def _parse(doc: str | None) -> NumpyDocString | None:
    if not doc:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unusual section title is not this test's business
        return NumpyDocString(inspect.cleandoc(doc))


def _documented(doc: str | None, sections=("Parameters", "Other Parameters")) -> set[str] | None:
    """Names listed in the given numpydoc sections of `doc`, or None without a docstring."""
    parsed = _parse(doc)
    if parsed is None:
        return None
    names = set()
    for section in sections:
        for entry in parsed[section]:
            for name in entry.name.split(","):
                names.add(name.strip())
    return names


def _parameter_names(func) -> list[str]:
    try:
        signature = inspect.signature(func)
    except (TypeError, ValueError):
        return []
    out = []
    for p in signature.parameters.values():
        if p.name in ("self", "cls"):
            continue
        if p.kind is p.VAR_POSITIONAL:
            out.append("*" + p.name)
        elif p.kind is p.VAR_KEYWORD:
            out.append("**" + p.name)
        else:
            out.append(p.name)
    return out


def _missing(params: list[str], documented: set[str] | None) -> list[str]:
    if not params:
        return []
    if documented is None:
        return ["(no docstring)"]
    plain = {d.lstrip("*") for d in documented}
    return [p for p in params if p not in documented and p.lstrip("*") not in plain]


_NOTHING = {"None", "NoneType", "NoReturn", "Never", "typing.NoReturn", "typing.Never",
            "typing_extensions.NoReturn", "typing_extensions.Never"}


def _annotated_value(func) -> bool:
    """The return annotation names something other than None / NoReturn."""
    try:
        annotation = inspect.signature(func).return_annotation
    except (TypeError, ValueError):
        return False
    if annotation is inspect.Signature.empty or annotation is None or annotation is type(None):
        return False
    text = annotation if isinstance(annotation, str) else getattr(annotation, "_name", None) or repr(annotation)
    return text.strip().strip("'\"") not in _NOTHING


def _function_node(func) -> ast.FunctionDef | ast.AsyncFunctionDef | None:
    """The syntax tree of `func`'s definition, or None when its source is not to be had."""
    try:
        source = inspect.getsource(func)
    except (OSError, TypeError):
        return None
    for text in (textwrap.dedent(source), "if True:\n" + source):  # the latter: an indented def
        try:                                                       # whose strings hold column-0 lines
            tree = ast.parse(text)
        except SyntaxError:
            continue
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name == func.__name__:
                return node
        return None
    return None


def _own_body(node) -> list[ast.AST]:
    """Every node of a function's body outside nested functions, lambdas and classes."""
    out, todo = [], list(node.body)
    while todo:
        item = todo.pop()
        if isinstance(item, (ast.FunctionDef, ast.AsyncFunctionDef, ast.Lambda, ast.ClassDef)):
            continue
        out.append(item)
        todo.extend(ast.iter_child_nodes(item))
    return out


def _result_section(func) -> str | None:
    """``"Returns"`` or ``"Yields"``: the section `func`'s docstring needs; None for neither."""
    if func.__name__ == "<lambda>":
        return "Returns"
    node = _function_node(func)
    if node is not None:
        body = _own_body(node)
        if any(isinstance(n, (ast.Yield, ast.YieldFrom)) for n in body):
            return "Yields"
        if any(isinstance(n, ast.Return) and n.value is not None
               and not (isinstance(n.value, ast.Constant) and n.value.value is None) for n in body):
            return "Returns"
    return "Returns" if _annotated_value(func) else None


def _missing_result(func, name: str) -> list[str]:
    """Problems with `func`'s Returns / Yields section (named `name` in the messages)."""
    bare = name.rsplit(".", 1)[-1]
    if bare.startswith("__") and bare.endswith("__"):
        return []  # __init__, __post_init__, __call__ ...: documented by the class or the protocol
    section = _result_section(func)
    if section is None:
        return []
    parsed = _parse(func.__doc__)
    if parsed is None:
        return [f"{name}: no docstring ({section})"]
    if not parsed[section]:
        return [f"{name}: no {section}"]
    return []


def _check_function(func, name: str) -> list[str]:
    func = getattr(func, "py_func", func)
    problems = [f"{name}({p})" for p in _missing(_parameter_names(func), _documented(func.__doc__))]
    return problems + _missing_result(func, name)


def _check_class(module, cls) -> list[str]:
    problems = []
    if not issubclass(cls, BaseException):
        init = cls.__dict__.get("__init__")
        own_init = init is not None and getattr(init, "__module__", None) == module.__name__
        if own_init or hasattr(cls, "__dataclass_fields__"):
            documented = _documented(cls.__doc__, ("Parameters", "Other Parameters", "Attributes"))
            init_doc = _documented(getattr(init, "__doc__", None)) if own_init else None
            if init_doc:
                documented = (documented or set()) | init_doc
            problems += [f"{cls.__name__}({p})" for p in _missing(_parameter_names(cls), documented)]
    for name, member in vars(cls).items():
        if name.startswith("_"):
            continue
        qualified = f"{cls.__name__}.{name}"
        if isinstance(member, (property, functools.cached_property)):
            getter = member.fget if isinstance(member, property) else member.func
            if getter is not None and not inspect.getdoc(getter):
                problems.append(f"{qualified}: property without a docstring")
            continue
        func = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
        if _is_function(func):
            problems += _check_function(func, qualified)
    return problems


def _public_api(module) -> dict[str, object]:
    """What `_undocumented` checks: ``__all__``'s names and the public ones defined in `module`."""
    names = list(getattr(module, "__all__", [])) + _own_public_names(module)
    return {name: getattr(module, name) for name in dict.fromkeys(names)}


def _undocumented(module) -> list[str]:
    problems = []
    for name, obj in _public_api(module).items():
        if not _defined_here(module, obj):
            continue  # re-exported: checked where it is defined
        if inspect.isclass(obj):
            problems += _check_class(module, obj)
        elif _is_function(obj):
            problems += _check_function(obj, name)
    return problems


@pytest.mark.parametrize("name", MODULES)
def test_every_module_with_a_public_api_has_all(name):
    module = importlib.import_module(name)
    public = _own_public_names(module)
    if public:
        assert hasattr(module, "__all__"), f"{name} defines {', '.join(sorted(public))} but has no __all__"
    for item in getattr(module, "__all__", []):
        assert hasattr(module, item), f"{name}.__all__ names {item!r}, which the module does not have"


@pytest.mark.parametrize("name", MODULES)
def test_every_public_callable_is_documented(name):
    module = importlib.import_module(name)
    problems = _undocumented(module)
    assert not problems, (f"{name}: {len(problems)} documentation problems "
                          f"(undocumented parameters, missing Returns / Yields): {', '.join(problems)}")


def test_the_check_finds_an_undocumented_parameter():
    # The checker itself: a function documenting one of its two parameters is caught.
    def half(a, b):
        """Half documented.

        Parameters
        ----------
        a : int
            The first.
        """

    def grouped(a, b, *args, **kwargs):
        """All documented.

        Parameters
        ----------
        a, b : int
            Two at once.
        *args
            More.
        **kwargs
            Named.
        """

    assert _missing(_parameter_names(half), _documented(half.__doc__)) == ["b"]
    assert _missing(_parameter_names(grouped), _documented(grouped.__doc__)) == []
    assert _missing(_parameter_names(lambda x: x), None) == ["(no docstring)"]


def test_the_check_finds_a_missing_returns_or_yields():
    def value(a):
        """Returns a value but does not say so.

        Parameters
        ----------
        a : int
            Anything.
        """
        def inner():
            return None
        return a + 1

    def annotated() -> int:
        """Annotated to return an int; the body only raises."""
        raise NotImplementedError

    def generator():
        """A generator documented with Returns, not Yields.

        Returns
        -------
        int
            Wrong section.
        """
        yield 1

    def documented(a):
        """Both documented.

        Parameters
        ----------
        a : int
            Anything.

        Returns
        -------
        int
            ``a + 1``.
        """
        return a + 1

    def documented_generator() -> "Iterator[int]":
        """Documented.

        Yields
        ------
        int
            1, then 2.
        """
        yield 1
        yield 2

    def nothing(a) -> None:
        """Returns nothing: no Returns needed.

        Parameters
        ----------
        a : list
            Appended to.
        """
        def helper():
            return 1  # a nested function's return is not the outer one's
        a.append(helper())
        if not a:
            return
        return None

    class Record:
        """A class.

        Parameters
        ----------
        x : int
            Anything.
        """

        def __init__(self, x):
            self.x = x

        def __len__(self):
            return 1  # dunder: exempt

        @property
        def undocumented(self):
            return self.x

        @property
        def documented(self) -> int:
            """The value (no Returns needed for a property)."""
            return self.x

        @staticmethod
        def make(x):
            """Make one.

            Parameters
            ----------
            x : int
                Anything.
            """
            return Record(x)

    assert _check_function(value, "value") == ["value: no Returns"]
    assert _check_function(annotated, "annotated") == ["annotated: no Returns"]
    assert _check_function(generator, "generator") == ["generator: no Yields"]
    assert _check_function(documented, "documented") == []
    assert _check_function(documented_generator, "documented_generator") == []
    assert _check_function(nothing, "nothing") == []
    assert _check_function(lambda: 1, "f") == ["f: no docstring (Returns)"]

    module = inspect.getmodule(Record)
    assert _check_class(module, Record) == ["Record.undocumented: property without a docstring",
                                            "Record.make: no Returns"]
