"""The manifest of a folder the toolkit wrote: what in it is the tool's, and what is not.

Every output folder (``reproduce``, ``bode``, ``step``, ``scan``, ``optimize``
``--out DIR``) and the parts folder of a sweep holds a file
:data:`MANIFEST_NAME`, JSON::

    {"tool": "stagedecouple", "version": "0.1.0",
     "files": ["fig6.csv", ...], "folders": [], "patterns": []}

``files`` and ``folders`` are paths relative to the folder (``/`` separated);
``patterns`` are :mod:`fnmatch` patterns of files the tool adds as it goes (the
chunks of a sweep). ``--force`` replaces a folder only when every entry in it is
listed (:func:`first_foreign` is ``None``): a folder someone else put a file
into, or one without a manifest, is never deleted.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import stat
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

MANIFEST_NAME = ".stagedecouple-manifest.json"
"""The name of the manifest file inside a folder the toolkit wrote."""

TOOL = "stagedecouple"

_TEMPORARY = re.compile(r"^\.(?P<name>.+)\.[A-Za-z0-9_]{8}\.tmp$")
"""A temporary file of :func:`stagedecouple.io.atomic.write_atomic` for ``name``."""


def tool_version() -> str:
    """The version of the toolkit, ``stagedecouple.__version__``.

    The package's own string, not :mod:`importlib.metadata` (which costs its import
    and a search of the installed distributions); tests/test_startup.py checks that
    it is the version of pyproject.toml and of the installed distribution.

    Examples
    --------
    >>> import stagedecouple
    >>> tool_version() == stagedecouple.__version__
    True
    """
    from stagedecouple import __version__

    return __version__


@dataclass(frozen=True)
class Manifest:
    """What the toolkit wrote into a folder.

    Parameters
    ----------
    files : tuple of str
        The regular files written, ``/`` separated paths relative to the folder.
    folders : tuple of str
        The folders written, likewise.
    patterns : tuple of str
        :mod:`fnmatch` patterns of further files that are the toolkit's (chunks
        written later, for instance).
    version : str
        The toolkit version that wrote the folder (:func:`tool_version`).

    Examples
    --------
    >>> m = Manifest(files=("a.csv",), patterns=("chunk-*.parquet",))
    >>> m.owns_file("a.csv"), m.owns_file("chunk-0000001.parquet"), m.owns_file("notes.txt")
    (True, True, False)
    """

    files: tuple[str, ...] = ()
    folders: tuple[str, ...] = ()
    patterns: tuple[str, ...] = ()
    version: str = field(default_factory=tool_version)

    def owns_file(self, relative: str) -> bool:
        """Whether the regular file ``relative`` (``/`` separated) is the tool's.

        Parameters
        ----------
        relative : str
            A path relative to the folder, ``/`` separated.
        """
        if relative == MANIFEST_NAME or relative in self.files:
            return True
        if any(fnmatch.fnmatchcase(relative, p) for p in self.patterns):
            return True
        head, _, name = relative.rpartition("/")
        temporary = _TEMPORARY.match(name)  # left over by a killed run
        return temporary is not None and self.owns_file(
            f"{head}/{temporary['name']}" if head else temporary["name"]
        )

    def to_json(self) -> str:
        """The manifest as JSON text."""
        return json.dumps({"tool": TOOL, "version": self.version, "files": sorted(self.files),
                           "folders": sorted(self.folders), "patterns": list(self.patterns)},
                          indent=1) + "\n"


def _strings(value: object) -> tuple[str, ...] | None:
    if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
        return None
    return tuple(value)


def read_manifest(folder: str | os.PathLike[str]) -> Manifest | None:
    """The manifest of ``folder``, or ``None`` if it has none (or not a valid one).

    Only a regular file of at most 64 MiB is read.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder whose manifest to read.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     print(read_manifest(d))
    None
    """
    path = Path(folder) / MANIFEST_NAME
    try:
        info = os.lstat(path)
        if not stat.S_ISREG(info.st_mode) or info.st_size > 64 << 20:
            return None
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return None
    if not isinstance(data, dict) or data.get("tool") != TOOL:
        return None
    files, folders = _strings(data.get("files")), _strings(data.get("folders", []))
    patterns = _strings(data.get("patterns", []))
    if files is None or folders is None or patterns is None:
        return None
    return Manifest(files, folders, patterns, str(data.get("version", "unknown")))


def manifest_of(folder: str | os.PathLike[str], patterns: Iterable[str] = ()) -> Manifest:
    """A manifest listing every file and folder now below ``folder`` (not following links).

    Parameters
    ----------
    folder : str or os.PathLike
        The folder to list.
    patterns : iterable of str, optional
        :mod:`fnmatch` patterns to record (:attr:`Manifest.patterns`).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = (pathlib.Path(d) / "a.csv").write_text("1")
    ...     manifest_of(d).files
    ('a.csv',)
    """
    root = Path(folder)
    files: list[str] = []
    folders: list[str] = []
    for current, dirs, names in os.walk(root):
        rel = Path(current).relative_to(root).as_posix()
        prefix = "" if rel == "." else rel + "/"
        folders += [prefix + d for d in dirs]
        files += [prefix + n for n in names if prefix + n != MANIFEST_NAME]
    return Manifest(tuple(sorted(files)), tuple(sorted(folders)), tuple(patterns))


def write_manifest(folder: str | os.PathLike[str], manifest: Manifest) -> Path:
    """Write ``manifest`` into ``folder`` (atomically); returns its path.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder to write the manifest into.
    manifest : Manifest
        What to record.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = write_manifest(d, Manifest(files=("a.csv",)))
    ...     read_manifest(d).files
    ('a.csv',)
    """
    from stagedecouple.io.atomic import write_text_atomic

    return write_text_atomic(Path(folder) / MANIFEST_NAME, manifest.to_json())


def first_foreign(folder: str | os.PathLike[str]) -> str | None:
    """The first entry (sorted, depth first) below ``folder`` its manifest does not list.

    ``None`` when the toolkit wrote everything there; with no manifest the
    first entry is foreign. Symbolic links and anything but regular files and
    folders are always foreign. The walk stops at the first foreign entry, so
    asking about ``/`` is quick.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder to walk.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     _ = (pathlib.Path(d) / "thesis.tex").write_text("work")
    ...     first_foreign(d)
    'thesis.tex'
    """
    root = Path(folder)
    manifest = read_manifest(root) or Manifest(version="")
    owned_folders = set(manifest.folders)

    def walk(current: Path, prefix: str) -> str | None:
        with os.scandir(current) as entries:
            ordered = sorted(entries, key=lambda e: e.name)
        for entry in ordered:
            rel = prefix + entry.name
            if entry.is_dir(follow_symlinks=False):
                if rel not in owned_folders:
                    return rel
                inner = walk(Path(entry.path), rel + "/")
                if inner is not None:
                    return inner
            elif not (entry.is_file(follow_symlinks=False) and manifest.owns_file(rel)):
                return rel
            elif rel == MANIFEST_NAME and read_manifest(root) is None:
                return rel
        return None

    return walk(root, "")
