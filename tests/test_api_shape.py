"""The shape of the public API: options keyword-only, one name per function (issue 22, item 5).

Every public function or method (of a public module, outside the command line) with more than
one option (a parameter with a default) takes its options keyword-only, so a call reads its
options by name and a new option can never shift the meaning of a positional argument.
The constructors ``dataclass`` generates follow the same rule (their fields after a
``KW_ONLY`` marker), apart from :data:`FIRST_OPTION_POSITIONAL`.
"""

from __future__ import annotations

import importlib
import inspect
import pkgutil
from collections.abc import Callable, Iterator
from typing import Any

import pytest

import stagedecouple

P = inspect.Parameter

# Owned by other branches of round 22b (they apply the same rule there); remove on merge.
PENDING: set[str] = set()

# Constructors whose first option is the value itself, kept positional: UncertaintySet({...}).
FIRST_OPTION_POSITIONAL = {"stagedecouple.studies.uncertainty.UncertaintySet.__init__"}


def _public_modules() -> Iterator[Any]:
    for info in pkgutil.walk_packages(stagedecouple.__path__, "stagedecouple."):
        parts = info.name.split(".")[1:]
        if parts[0] == "cli" or any(p.startswith("_") for p in parts):
            continue
        yield importlib.import_module(info.name)


def _generated(f: Any) -> bool:
    code = getattr(inspect.unwrap(f), "__code__", None)
    return code is not None and code.co_filename == "<string>"


def public_constructors() -> dict[str, Callable[..., Any]]:
    """The generated ``__init__`` of every public dataclass of the package."""
    found: dict[str, Callable[..., Any]] = {}
    for module in _public_modules():
        for name, obj in vars(module).items():
            if (not name.startswith("_") and inspect.isclass(obj)
                    and obj.__module__ == module.__name__ and "__init__" in vars(obj)
                    and _generated(obj.__init__)):
                found[f"{module.__name__}.{name}.__init__"] = obj.__init__
    return found


def _written(f: Any) -> Callable[..., Any] | None:
    """The function as written (unwrapped), or None when generated (a dataclass __init__)."""
    f = inspect.unwrap(f.__func__ if isinstance(f, (classmethod, staticmethod)) else f)
    code = getattr(f, "__code__", None)
    return None if code is None or code.co_filename == "<string>" else f


def public_functions() -> dict[str, Callable[..., Any]]:
    """Every public function and method of the package, by qualified name."""
    found: dict[str, Callable[..., Any]] = {}
    for module in _public_modules():
        for name, obj in vars(module).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            if inspect.isfunction(obj):
                members = {name: obj}
            elif inspect.isclass(obj):
                members = {f"{name}.{m}": v for m, v in vars(obj).items()
                           if not m.startswith("_") or m == "__init__"}
            else:
                continue
            for qual, member in members.items():
                f = _written(member) if callable(member) or isinstance(
                    member, (classmethod, staticmethod)) else None
                if f is not None:
                    found.setdefault(f"{module.__name__}.{qual}", f)
    return found


def positional_options(f: Callable[..., Any]) -> list[str]:
    """The options of ``f`` it takes by position, when it has more than one option."""
    params = inspect.signature(f).parameters.values()
    options = [p for p in params if p.default is not P.empty]
    if len(options) < 2:
        return []
    return [p.name for p in options if p.kind in (P.POSITIONAL_ONLY, P.POSITIONAL_OR_KEYWORD)]


def test_the_walk_finds_the_api() -> None:
    found = public_functions()
    assert "stagedecouple.loop.batch.evaluate" in found
    assert "stagedecouple.loop.closed.ClosedLoop.to_control" in found
    assert "stagedecouple.io.atomic.building_folder" in found  # a context manager, unwrapped
    assert len(found) > 300


def test_the_rule_sees_a_positional_option() -> None:
    def two(a: int, b: int = 1, c: int = 2) -> int:
        return a + b + c

    def one(a: int, b: int = 1, *, c: int = 2) -> int:
        return a + b + c

    def keyword(a: int, *, b: int = 1, c: int = 2) -> int:
        return a + b + c

    def single(a: int, b: int = 1) -> int:
        return a + b

    assert positional_options(two) == ["b", "c"]
    assert positional_options(one) == ["b"]
    assert positional_options(keyword) == []
    assert positional_options(single) == []


def test_options_are_keyword_only() -> None:
    bad = {name: opts for name, f in public_functions().items()
           if name not in PENDING and (opts := positional_options(f))}
    assert not bad, "options taken by position (put them after a bare *): " + "; ".join(
        f"{name}({', '.join(opts)})" for name, opts in sorted(bad.items()))


def test_dataclass_options_are_keyword_only() -> None:
    found = public_constructors()
    assert "stagedecouple.drive.hybrid.Hybrid.__init__" in found
    bad = {}
    for name, f in found.items():
        opts = positional_options(f)
        if name in FIRST_OPTION_POSITIONAL:
            opts = opts[1:]
        if name not in PENDING and opts:
            bad[name] = opts
    assert not bad, "dataclass options by position (add `_: KW_ONLY`): " + "; ".join(
        f"{name}({', '.join(opts)})" for name, opts in sorted(bad.items()))


@pytest.mark.parametrize("name", ["frequency_response", "step_response", "step_responses"])
def test_python_control_names_are_not_ours(name: str) -> None:
    """Ours take a stage and drives, or a closed loop: named apart from python-control's."""
    assert name not in stagedecouple.__all__
    with pytest.raises(AttributeError):
        getattr(stagedecouple, name)


def test_one_ratio_for_height() -> None:
    """One public ``ratio_for_height`` (the stage's), the array kernel named apart."""
    homes = sorted(name for name in public_functions() if name.endswith(".ratio_for_height"))
    assert homes == ["stagedecouple.drive.base.ratio_for_height"]
