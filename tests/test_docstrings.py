"""Every public function, class and method documents every parameter (numpydoc ``Parameters``).

In the style of python-control's docstring test: each module of each package is imported, its
public API is what ``__all__`` names, and every function, class constructor and public method
defined there must list each of its parameters in a numpydoc ``Parameters`` section (a class
may list its constructor's parameters under ``Attributes`` too, as the dataclass records do).
Names may share an entry (``E, height : float``); ``*args`` and ``**kwargs`` are written with
their stars. A failure names every undocumented parameter of the module.
"""
from __future__ import annotations

import importlib
import inspect
import pkgutil
import warnings

import pytest
from numpydoc.docscrape import NumpyDocString

PACKAGES = ("acquire", "analysis", "drivers", "sim")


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


def _own_public_names(module) -> list[str]:
    """Functions and classes defined in `module` whose names are public."""
    return [name for name, obj in vars(module).items()
            if not name.startswith("_") and (inspect.isfunction(obj) or inspect.isclass(obj))
            and _defined_here(module, obj)]


def _documented(doc: str | None, sections=("Parameters", "Other Parameters")) -> set[str] | None:
    """Names listed in the given numpydoc sections of `doc`, or None without a docstring."""
    if not doc:
        return None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # an unusual section title is not this test's business
        parsed = NumpyDocString(inspect.cleandoc(doc))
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
        func = member.__func__ if isinstance(member, (classmethod, staticmethod)) else member
        if not inspect.isfunction(func):
            continue  # properties and plain attributes take no parameters
        problems += [f"{cls.__name__}.{name}({p})" for p in _missing(_parameter_names(func),
                                                                       _documented(func.__doc__))]
    return problems


def _undocumented(module) -> list[str]:
    problems = []
    for name in getattr(module, "__all__", []):
        obj = getattr(module, name)
        if not _defined_here(module, obj):
            continue  # re-exported: checked where it is defined
        if inspect.isclass(obj):
            problems += _check_class(module, obj)
        elif inspect.isfunction(obj) or hasattr(obj, "py_func"):
            func = getattr(obj, "py_func", obj)
            problems += [f"{name}({p})" for p in _missing(_parameter_names(func), _documented(func.__doc__))]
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
def test_every_public_parameter_is_documented(name):
    module = importlib.import_module(name)
    problems = _undocumented(module)
    assert not problems, f"{name}: undocumented parameters: {', '.join(problems)}"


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
