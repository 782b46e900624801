"""Every public function and method documents its parameters (numpydoc).

In the spirit of python-control's ``control/tests/docstrings_test.py``: walk
every public module of :mod:`stagedecouple` (not ``_private`` ones, not the
command line ``stagedecouple.cli``), take every public function and every
public method of a public class defined there (``__all__`` where a module has
one, else every name without a leading underscore), parse its docstring with
:mod:`numpydoc.docscrape` and require

(a) a docstring;
(b) every parameter of the signature (not ``self``/``cls``; ``*args`` and
    ``**kwargs`` by their names) in its "Parameters" (or "Other Parameters")
    section, where ``a, b : float`` documents both;
(c) no documented parameter that the signature lacks;
(d) for functions (not methods) an "Examples" section with a ``>>>`` line.

Properties and the methods a dataclass generates are not checked; a
dataclass's class docstring documents every field instead, in "Parameters"
or "Attributes" (and documents nothing that is neither a field nor an
attribute). The ``__init__`` of a class that is not a dataclass is not
checked. A method without a docstring of its own is judged by the one it
inherits (:func:`inspect.getdoc`). All offenders go into one assertion, so one
run shows them all.

``PENDING`` lists the offenders in modules being rewritten elsewhere; each
entry is skipped while it still fails, and fails as soon as it passes (or
disappears), so the list can only shrink.

Run as ``python tests/test_docstrings.py`` to print what is checked.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
import inspect
import pkgutil
import sys
import warnings
from collections.abc import Callable, Iterator
from types import ModuleType
from typing import Any

import pytest
from numpydoc.docscrape import NumpyDocString

import stagedecouple

# Offenders waiting to be documented, as `module.qualname`; empty now that loop/batch.py,
# loop/timeresp.py, model/lti.py and studies/sweep.py are documented. Kept as a mechanism:
# an entry is skipped while it fails and fails once it passes, so the set can only shrink.
PENDING: frozenset[str] = frozenset()

_SKIP_PACKAGES = ("stagedecouple.cli",)


def _public_modules() -> Iterator[ModuleType]:
    """Every importable public module of the package, the package itself first."""
    yield stagedecouple
    for info in pkgutil.walk_packages(stagedecouple.__path__, prefix="stagedecouple."):
        name = info.name
        if any(part.startswith("_") for part in name.split(".")):
            continue
        if any(name == p or name.startswith(p + ".") for p in _SKIP_PACKAGES):
            continue
        yield importlib.import_module(name)


def _defined_in_package(obj: Any) -> bool:
    module = getattr(obj, "__module__", None) or ""
    return module == "stagedecouple" or module.startswith("stagedecouple.")


def _public_names(module: ModuleType) -> list[tuple[str, Any]]:
    """The module's public (name, object) pairs: ``__all__``, else defined-here names."""
    names = getattr(module, "__all__", None)
    if names is not None:
        return [(name, getattr(module, name)) for name in names]
    return [
        (name, obj)
        for name, obj in vars(module).items()
        if not name.startswith("_") and getattr(obj, "__module__", None) == module.__name__
    ]


def _routines() -> Iterator[tuple[str, Callable[..., Any], bool]]:
    """(``module.qualname``, callable, is_method) for every checked routine, and classes.

    Dataclasses are yielded as (name, class, False) and checked for their fields.
    """
    seen: set[int] = set()
    for module in _public_modules():
        for _name, obj in _public_names(module):
            if not _defined_in_package(obj) or id(obj) in seen:
                continue
            seen.add(id(obj))
            if inspect.isclass(obj):
                yield from _class_members(obj, seen)
            elif inspect.isfunction(inspect.unwrap(obj)):
                yield f"{obj.__module__}.{obj.__qualname__}", obj, False


def _class_members(
    cls: type, seen: set[int]
) -> Iterator[tuple[str, Callable[..., Any], bool]]:
    if dataclasses.is_dataclass(cls):
        yield f"{cls.__module__}.{cls.__qualname__}", cls, False
    generated = _dataclass_generated(cls)
    for name, attr in vars(cls).items():
        if name.startswith("_") or name in generated:
            continue
        if isinstance(attr, (property, functools.cached_property)):
            continue
        if isinstance(attr, (staticmethod, classmethod)):
            attr = attr.__func__
        if not inspect.isfunction(inspect.unwrap(attr)) or id(attr) in seen:
            continue
        seen.add(id(attr))
        yield f"{cls.__module__}.{cls.__qualname__}.{name}", attr, True


def _dataclass_generated(cls: type) -> set[str]:
    """Names of the methods ``@dataclass`` wrote into *cls* (all dunders today)."""
    if not dataclasses.is_dataclass(cls):
        return set()
    return {
        name
        for name, attr in vars(cls).items()
        if inspect.isfunction(attr) and attr.__qualname__.startswith("__create_fn__")
    }


def _documented(doc: NumpyDocString, sections: tuple[str, ...]) -> list[str]:
    """The names a docstring documents in *sections*; ``a, b : float`` gives both."""
    names: list[str] = []
    for section in sections:
        for param in doc[section]:
            for name in param.name.split(","):
                name = name.strip().replace("\\", "").lstrip("*")
                if name:
                    names.append(name)
    return names


def _parse(obj: Any) -> NumpyDocString | str:
    """The parsed docstring of *obj*, or the reason it has none that parses."""
    text = inspect.getdoc(obj)
    if not text or not text.strip():
        return "no docstring"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return NumpyDocString(text)
    except Exception as err:  # numpydoc raises ValueError on a malformed section
        return f"docstring does not parse ({err})"


def _problems(obj: Any, is_method: bool) -> list[str]:
    """What is wrong with *obj*'s docstring; empty when nothing is."""
    doc = _parse(obj)
    if isinstance(doc, str):
        return [doc]
    if inspect.isclass(obj):  # a dataclass: its fields
        fields = [f.name for f in dataclasses.fields(obj)]
        documented = _documented(doc, ("Parameters", "Attributes", "Other Parameters"))
        problems = []
        missing = [f for f in fields if f not in documented]
        if missing:
            problems.append("missing " + ", ".join(missing))
        extra = [d for d in documented if d not in fields and not hasattr(obj, d)]
        if extra:
            problems.append("documents absent " + ", ".join(extra))
        return problems

    params = [
        name
        for i, (name, _p) in enumerate(inspect.signature(obj).parameters.items())
        if not (i == 0 and is_method and name in ("self", "cls"))
    ]
    documented = _documented(doc, ("Parameters", "Other Parameters"))
    problems = []
    missing = [p for p in params if p not in documented]
    if missing:
        problems.append("missing " + ", ".join(missing))
    extra = [d for d in documented if d not in params]
    if extra:
        problems.append("documents absent " + ", ".join(extra))
    if not is_method and not any(">>>" in line for line in doc["Examples"]):
        problems.append("no Examples with >>>")
    return problems


@functools.cache
def _offenders() -> dict[str, str]:
    """``module.qualname`` → what is wrong, for every checked routine that fails."""
    return {
        name: "; ".join(problems)
        for name, obj, is_method in _routines()
        if (problems := _problems(obj, is_method))
    }


@functools.cache
def _checked() -> frozenset[str]:
    return frozenset(name for name, _obj, _m in _routines())


def test_something_is_checked() -> None:
    """The walk finds the package's routines (a broken walk would pass vacuously)."""
    checked = _checked()
    assert len(checked) > 100
    assert "stagedecouple.model.parameters.load_stage" in checked


def test_docstrings() -> None:
    """Every public function and method documents its parameters (and has examples)."""
    offenders = {k: v for k, v in _offenders().items() if k not in PENDING}
    assert not offenders, f"{len(offenders)} docstring offenders:\n" + "\n".join(
        f"{name}: {why}" for name, why in sorted(offenders.items())
    )


@pytest.mark.parametrize("name", sorted(PENDING))
def test_pending(name: str) -> None:
    """A PENDING entry is skipped while it fails; fixed or gone, it must leave the list."""
    assert name in _checked(), f"{name} no longer exists: remove it from PENDING"
    if name not in _offenders():
        pytest.fail(f"{name} is documented now: remove it from PENDING")
    # One reason for all, so that -ra folds the skips into one line.
    pytest.skip("PENDING: being rewritten; document when it lands")


if __name__ == "__main__":
    offenders = _offenders()
    for name in sorted(_checked()):
        print(("FAIL " if name in offenders else "ok   ") + name, offenders.get(name, ""))
    print(f"{len(_checked())} checked, {len(offenders)} offenders, {len(PENDING)} pending",
          file=sys.stderr)


def test_the_namespace_lists_each_name_once_from_its_home() -> None:
    """``stagedecouple.__all__`` is the curated namespace: every name resolves, from its home."""
    import importlib

    assert stagedecouple.__all__ == sorted(stagedecouple._HOME)
    for name, home in stagedecouple._HOME.items():
        assert getattr(stagedecouple, name) is getattr(importlib.import_module(home), name)
