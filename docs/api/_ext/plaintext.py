"""Docstrings written as plain text with formulas, read as reStructuredText.

The toolkit's docstrings write ``|g21|`` for a magnitude and indent formula
blocks under a sentence, as a person writes a formula in plain text and as
``help()`` shows it. In reST the first is a substitution reference and the
second a block quote (or a definition list), so the API reference would warn
on them. Before numpydoc parses a docstring this hook

* makes an indented block that follows a prose paragraph (not a list, a
  directive, a section or a ``::`` paragraph) a literal block, shown as written;
* escapes ``|`` in prose, outside ````literals````, roles (``:math:`…```) and
  directive, literal and doctest blocks.

Nothing else changes: directives (``.. math::``), roles and sections are reST as usual.
"""

from __future__ import annotations

import re
from typing import Any

_SPAN = re.compile(r"(``.+?``|:[\w:.+-]+:`[^`]*`|`[^`]*`_?_?)")
_LIST = re.compile(r"^(\*|-|\+|\d+\.|#\.|\(\w\)|\w\))\s")
_UNDERLINE = re.compile(r"^(-{3,}|={3,}|~{3,})$")


def _indent(line: str) -> int:
    return len(line) - len(line.lstrip())


def _escape(line: str) -> str:
    parts = _SPAN.split(line)
    return "".join(p if i % 2 else p.replace("|", r"\|") for i, p in enumerate(parts))


def _is_prose(line: str) -> bool:
    text = line.strip()
    return bool(text) and _indent(line) == 0 and not (
        text.startswith(("..", ">>>", ":")) or _LIST.match(text) or _UNDERLINE.match(text)
        or text.endswith("::"))


def plain_text(lines: list[str]) -> list[str]:
    """The docstring ``lines`` with formula blocks literal and ``|`` escaped in prose."""
    out: list[str] = []
    block: int | None = None      # indent of the directive / literal block we are in
    doctest = False
    previous = ""                 # the last non-blank line
    for i, line in enumerate(lines):
        text = line.strip()
        if block is not None:
            if not text or _indent(line) > block:
                out.append(line)
                continue
            block = None
        if doctest:
            if text:
                out.append(line)
                continue
            doctest = False
        if not text:
            out.append(line)
            continue
        if text.startswith(">>>"):
            doctest = True
            out.append(line)
            previous = line
            continue
        after_blank = i > 0 and not lines[i - 1].strip()
        if _indent(line) > 0 and after_blank and _is_prose(previous):
            out += ["::", ""]                 # the indented formula block, as written
            block = _indent(line) - 1
            out.append(line)
            previous = line
            continue
        if text.startswith(".. ") or text.endswith("::"):
            block = _indent(line)             # a directive's or a literal block's content
            out.append(line if text.startswith(".. ") else _escape(line))
            previous = line
            continue
        out.append(_escape(line))
        previous = line
    return out


def _process(app: Any, what: str, name: str, obj: Any, options: Any, lines: list[str]) -> None:
    if name.startswith("stagedecouple"):
        lines[:] = plain_text(lines)


def setup(app: Any) -> dict[str, Any]:
    app.connect("autodoc-process-docstring", _process, priority=100)  # before numpydoc
    return {"parallel_read_safe": True, "parallel_write_safe": True}
