"""The API reference's sources: every package listed, docstrings read as they are written.

The build itself (Sphinx, warnings as errors) runs in .ci/run; these checks need no Sphinx.
"""

from __future__ import annotations

import importlib.util
import pkgutil
import re
import sys
from pathlib import Path
from types import ModuleType

import stagedecouple

DOCS = Path(__file__).resolve().parents[1] / "docs" / "api"


def _plaintext() -> ModuleType:
    spec = importlib.util.spec_from_file_location("plaintext", DOCS / "_ext" / "plaintext.py")
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules.setdefault("plaintext", module)
    spec.loader.exec_module(module)
    return module


def test_every_public_package_is_in_the_reference() -> None:
    index = (DOCS / "index.rst").read_text(encoding="utf-8")
    listed = set(re.findall(r"^   (stagedecouple\.\w+)$", index, flags=re.MULTILINE))
    public = {f"stagedecouple.{m.name}" for m in pkgutil.iter_modules(stagedecouple.__path__)
              if not m.name.startswith("_") and m.name != "cli"}
    assert listed == public


def test_formula_blocks_become_literal_and_bars_are_escaped() -> None:
    plain_text = _plaintext().plain_text
    lines = [
        "The peak |g21| of ``|x|`` and :math:`|y|`, Lagrange's equations give",
        "",
        "    M q̈ + C q̇ + K q = B u",
        "    |a| stays",
        "",
        "* a list item",
        "  continued |b|",
        "",
        ".. math::",
        "",
        "    |z|",
        "",
        ">>> print('| a |')",
        "| a |",
    ]
    out = plain_text(lines)
    assert out[0] == r"The peak \|g21\| of ``|x|`` and :math:`|y|`, Lagrange's equations give"
    assert out[2:6] == ["::", "", "    M q̈ + C q̇ + K q = B u", "    |a| stays"]
    assert r"  continued \|b\|" in out           # a list's continuation is prose
    assert "    |z|" in out                        # math as written
    assert out[-2:] == [">>> print('| a |')", "| a |"]   # doctest as written


def test_a_paragraph_ending_in_a_literal_marker_is_left_alone() -> None:
    plain_text = _plaintext().plain_text
    lines = ["Build::", "", "    python -m sphinx |x|"]
    assert plain_text(lines) == lines
