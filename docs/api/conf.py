"""Sphinx configuration of the stagedecouple API reference (built from the docstrings).

Build (offline, warnings are errors; about 13 s of CPU)::

    python -m sphinx -W --keep-going -q -b html docs/api build/docs/api

autodoc reads the docstrings, numpydoc renders their sections (the same parser
tests/test_docstrings.py checks them with), autosummary writes one page a
module into ``generated/`` (not kept in git). No intersphinx: the build never
touches the network; references to numpy, scipy and python-control stay text.
"""

from __future__ import annotations

import importlib
import os
import shutil
import sys
import types
import warnings
from typing import Any

_HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(_HERE, "..", "..", "src"))
sys.path.insert(0, os.path.join(_HERE, "_ext"))

from plaintext import plain_text  # noqa: E402

import stagedecouple  # noqa: E402

project = "stagedecouple"
author = "stagedecouple developers"
release = version = stagedecouple.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "plaintext",          # _ext/plaintext.py: |g21| and indented formula blocks as written
]

templates_path = ["_templates"]
exclude_patterns = ["_build"]
root_doc = "index"

# one page a module, written into generated/ (not in git) afresh on every build, so a
# page of a module that no longer exists cannot linger
shutil.rmtree(os.path.join(_HERE, "generated"), ignore_errors=True)
autosummary_generate = True
autosummary_imported_members = False
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_member_order = "bysource"
autodoc_typehints = "none"          # numpydoc's Parameters sections say the types
autoclass_content = "class"

numpydoc_show_class_members = False  # autodoc documents the members, once
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# a reference to one of our own names that does not resolve is an error; references to
# numpy, scipy, python-control, matplotlib and the standard library stay plain text
nitpicky = True
nitpick_ignore_regex = [(r"py:.*", r"(?!stagedecouple\b).*")]
nitpick_ignore = [("py:data", "stagedecouple.studies.sweep.Rows")]  # see _skip_generic_alias

highlight_language = "none"         # formula blocks are text; doctests are still Python

html_theme = "alabaster"
html_title = f"stagedecouple {release}"
html_static_path: list[str] = []
html_theme_options = {"page_width": "1100px", "sidebar_width": "260px"}


def _namespace_table() -> str:
    """The curated namespace as a table: each name, its home and its docstring's first line."""
    rows = [".. list-table::", "   :header-rows: 1", "   :widths: 30 70", "",
            "   * - name", "     - what it is"]
    for name in stagedecouple.__all__:
        home = stagedecouple._HOME[name]
        obj = getattr(importlib.import_module(home), name)
        doc = (obj.__doc__ or "").strip().splitlines()
        summary = plain_text([doc[0].strip()])[0] if doc else ""
        rows += [f"   * - :py:obj:`{name} <{home}.{name}>`", f"     - {summary}"]
    return "\n".join(rows) + "\n"


def _fill_namespace(app: Any, docname: str, source: list[str]) -> None:
    if docname == "index":
        source[0] = source[0].replace(".. stagedecouple-namespace::", _namespace_table())


def _skip_generic_alias(app: Any, what: str, name: str, obj: Any, skip: bool,
                        options: Any) -> bool | None:
    """Leave out module-level aliases such as ``Rows = dict[str, NDArray[Any]]``.

    ``isinstance(dict[str, int], type)`` is true on Python 3.11, so autodoc (9.0) takes
    such an alias for a class and fails to format its signature: a warning, hence an
    error here. There is one (:mod:`stagedecouple.studies.sweep`'s ``Rows``).
    """
    return True if isinstance(obj, types.GenericAlias) else None


# numpydoc reads the docstrings of imported third-party objects too (sympy's own
# "Explanation" sections); that is not ours to fix, and not a Sphinx warning
warnings.filterwarnings("ignore", message="Unknown section", category=UserWarning)


def _one_numpydoc_template() -> None:
    """numpydoc compiles its Jinja template anew for every docstring (1,500 here, a fifth
    of the build); its ``get_doc_object`` is replaceable (numpydoc's own ``setup`` takes
    one), so give it the same one compiled once."""
    import numpydoc.numpydoc as extension
    from numpydoc import docscrape_sphinx as sphinx_doc

    cache: dict[str, Any] = {}

    def get_doc_object(obj: Any, what: str | None = None, doc: str | None = None,
                       config: dict[str, Any] | None = None, builder: Any = None) -> Any:
        config = {} if config is None else config
        if "template" not in cache:
            folder = [os.path.join(os.path.dirname(sphinx_doc.__file__), "templates")]
            loader = sphinx_doc.FileSystemLoader(folder)
            cache["template"] = sphinx_doc.SandboxedEnvironment(loader=loader).get_template(
                "numpydoc_docstring.rst")
        config["template"] = cache["template"]
        return sphinx_doc.get_doc_object_orig(
            obj, what=what, doc=doc, config=config, class_doc=sphinx_doc.SphinxClassDoc,
            func_doc=sphinx_doc.SphinxFunctionDoc, obj_doc=sphinx_doc.SphinxObjDoc)

    extension.get_doc_object = get_doc_object


def setup(app: Any) -> None:
    _one_numpydoc_template()
    app.connect("source-read", _fill_namespace)
    app.connect("autodoc-skip-member", _skip_generic_alias)
