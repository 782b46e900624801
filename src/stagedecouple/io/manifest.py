"""The manifest of a folder the toolkit wrote: what in it is the tool's, and what is not.

Every output folder (``reproduce``, ``bode``, ``step``, ``scan``, ``optimize``
``--out DIR``) and the parts folder of a sweep holds a file
:data:`MANIFEST_NAME`, JSON::

    {"tool": "stagedecouple", "version": "0.1.0",
     "files": ["fig6.csv", ...], "folders": [], "patterns": [],
     "stamps": {"fig6.csv": [20480, 1717171717123456789], ...}}

``files`` and ``folders`` are paths relative to the folder (``/`` separated);
``patterns`` are :mod:`fnmatch` patterns of files the tool adds as it goes (the
chunks of a sweep); ``stamps`` the size (bytes) and modification time (ns) of
each file as written. A folder is replaced only when every entry in it is
listed (:func:`first_foreign` is ``None``): a folder someone else put a file
into, or one without a manifest, is never deleted. Without ``--force`` every
listed file must also still carry its stamp (:func:`first_changed` is
``None``): a re-run replaces its own untouched folder, an edited one needs
``--force``.

A single file the tool writes (``--out frf.csv``) proves it is the tool's by
the outputs manifest of its folder, :data:`OUTPUTS_NAME` (one per folder, JSON
``{"tool": "stagedecouple", "outputs": {"frf.csv": [size, mtime_ns]}}``,
:func:`record_output`): ``--force`` replaces a file only while it still has the
size and modification time it was written with (:func:`is_own_output`); a
file the user wrote, or edited since, is never replaced.
"""

from __future__ import annotations

import fnmatch
import json
import os
import re
import stat
from collections.abc import Iterable
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path

MANIFEST_NAME = ".stagedecouple-manifest.json"
"""The name of the manifest file inside a folder the toolkit wrote."""

OUTPUTS_NAME = ".stagedecouple-outputs.json"
"""The name of the file listing the single-file outputs the toolkit wrote into a folder."""

Stamp = tuple[int, int]
"""A file's size (bytes) and modification time (ns), as :func:`stamp` gives them."""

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
    stamps : dict of str to (int, int)
        Each written file's size in bytes and modification time in ns
        (:func:`stamp`); a file without one is never taken as unchanged.

    Examples
    --------
    >>> m = Manifest(files=("a.csv",), patterns=("chunk-*.parquet",))
    >>> m.owns_file("a.csv"), m.owns_file("chunk-0000001.parquet"), m.owns_file("notes.txt")
    (True, True, False)
    """

    _: KW_ONLY
    files: tuple[str, ...] = ()
    folders: tuple[str, ...] = ()
    patterns: tuple[str, ...] = ()
    version: str = field(default_factory=tool_version)
    stamps: dict[str, Stamp] = field(default_factory=dict)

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
                           "folders": sorted(self.folders), "patterns": list(self.patterns),
                           "stamps": {k: list(v) for k, v in sorted(self.stamps.items())}},
                          indent=1) + "\n"


def stamp(info: os.stat_result) -> Stamp:
    """The size (bytes) and modification time (ns) of a file's :func:`os.lstat`.

    A rename keeps both, so a file moved into place whole still carries the
    stamp it had in its staging folder.

    Parameters
    ----------
    info : os.stat_result
        The file's status.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "a"
    ...     _ = f.write_bytes(b"12345")
    ...     stamp(os.lstat(f))[0]
    5
    """
    return info.st_size, info.st_mtime_ns


def _stamps(value: object) -> dict[str, Stamp] | None:
    if not isinstance(value, dict):
        return None
    out: dict[str, Stamp] = {}
    for key, item in value.items():
        if not (isinstance(item, list) and len(item) == 2
                and all(isinstance(v, int) and not isinstance(v, bool) for v in item)):
            return None
        out[str(key)] = (item[0], item[1])
    return out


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
    stamps = _stamps(data.get("stamps", {}))
    if files is None or folders is None or patterns is None or stamps is None:
        return None
    return Manifest(files=files, folders=folders, patterns=patterns,
                    version=str(data.get("version", "unknown")), stamps=stamps)


def manifest_of(folder: str | os.PathLike[str], patterns: Iterable[str] = ()) -> Manifest:
    """A manifest listing every file and folder now below ``folder`` (not following links),
    each file with its :func:`stamp`.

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
    stamps: dict[str, Stamp] = {}
    for current, dirs, names in os.walk(root):
        rel = Path(current).relative_to(root).as_posix()
        prefix = "" if rel == "." else rel + "/"
        folders += [prefix + d for d in dirs]
        for name in names:
            if prefix + name != MANIFEST_NAME:
                files.append(prefix + name)
                stamps[prefix + name] = stamp(os.lstat(os.path.join(current, name)))
    return Manifest(files=tuple(sorted(files)), folders=tuple(sorted(folders)),
                    patterns=tuple(patterns),
                    stamps=stamps)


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
    first entry is foreign. The folder's :data:`OUTPUTS_NAME` is the tool's (the
    files it lists are not, unless the manifest lists them too). Symbolic links
    and anything but regular files and folders are always foreign. The walk
    stops at the first foreign entry, so asking about ``/`` is quick.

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
            elif rel == OUTPUTS_NAME and entry.is_file(follow_symlinks=False):
                continue
            elif not (entry.is_file(follow_symlinks=False) and manifest.owns_file(rel)):
                return rel
            elif rel == MANIFEST_NAME and read_manifest(root) is None:
                return rel
        return None

    return walk(root, "")


def first_changed(folder: str | os.PathLike[str]) -> str | None:
    """The first file (sorted) the manifest of ``folder`` lists without its stamp now.

    ``None`` when every listed file still has the size and modification time
    it was written with (a listed file that is gone is fine: nothing of the
    user's is in it); a listed file without a recorded stamp (an older
    manifest) counts as changed, so does a folder without a manifest.
    Use it after :func:`first_foreign`, which vouches that nothing else is there.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder the toolkit wrote.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "a.csv"
    ...     _ = f.write_text("1")
    ...     _ = write_manifest(d, manifest_of(d))
    ...     before = first_changed(d)
    ...     _ = f.write_text("edited")
    ...     before, first_changed(d)
    (None, 'a.csv')
    """
    root = Path(folder)
    manifest = read_manifest(root)
    if manifest is None:
        return MANIFEST_NAME
    for current, _, names in os.walk(root):
        rel = Path(current).relative_to(root).as_posix()
        prefix = "" if rel == "." else rel + "/"
        for name in sorted(names):
            relative = prefix + name
            if relative in (MANIFEST_NAME, OUTPUTS_NAME) or relative not in manifest.files:
                continue  # the manifest itself, or a killed write's temporary file
            try:
                now = stamp(os.lstat(os.path.join(current, name)))
            except FileNotFoundError:
                continue
            if manifest.stamps.get(relative) != now:
                return relative
    return None


def read_outputs(folder: str | os.PathLike[str]) -> dict[str, Stamp]:
    """The single-file outputs the toolkit recorded in ``folder``: name to :func:`stamp`.

    Empty when there is no :data:`OUTPUTS_NAME`, or it is not a regular file of
    this user, or not valid.

    Parameters
    ----------
    folder : str or os.PathLike
        The folder holding the outputs.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     read_outputs(d)
    {}
    """
    path = Path(folder) / OUTPUTS_NAME
    try:
        info = os.lstat(path)
        if (not stat.S_ISREG(info.st_mode) or info.st_size > 16 << 20
                or (hasattr(os, "getuid") and info.st_uid != os.getuid())):
            return {}
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return {}
    if not isinstance(data, dict) or data.get("tool") != TOOL:
        return {}
    return _stamps(data.get("outputs")) or {}


def is_own_output(path: str | os.PathLike[str]) -> bool:
    """Whether the regular file ``path`` is one the toolkit wrote and nobody changed since.

    Its folder's :data:`OUTPUTS_NAME` must list its name with its present size
    and modification time (:func:`record_output` wrote them).

    Parameters
    ----------
    path : str or os.PathLike
        The file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "frf.csv"
    ...     _ = f.write_text("mine")
    ...     before = is_own_output(f)
    ...     record_output(f)
    ...     before, is_own_output(f)
    (False, True)
    """
    target = Path(path)
    try:
        info = os.lstat(target)
    except OSError:
        return False
    recorded = read_outputs(target.parent).get(target.name)
    return stat.S_ISREG(info.st_mode) and recorded == stamp(info)


def record_output(path: str | os.PathLike[str]) -> None:
    """Record the file ``path`` just written in its folder's :data:`OUTPUTS_NAME`.

    The folder is locked (``flock``) while the list is read and rewritten, so
    two runs writing beside each other both get recorded; entries of files that
    are gone or changed are dropped. A failure to record is silent: it only
    means a later ``--force`` refuses to replace the file.

    Parameters
    ----------
    path : str or os.PathLike
        The file written.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "frf.csv"
    ...     _ = f.write_text("1")
    ...     record_output(f)
    ...     sorted(read_outputs(d))
    ['frf.csv']
    """
    from stagedecouple.io.atomic import write_text_atomic
    from stagedecouple.io.lock import lock_entry

    target = Path(path)
    folder = target.parent
    try:
        fd = lock_entry(folder)
        if fd is None:
            return
        try:
            outputs = {}
            for name, value in read_outputs(folder).items():
                try:
                    if name != target.name and stamp(os.lstat(folder / name)) == value:
                        outputs[name] = value
                except OSError:
                    pass
            outputs[target.name] = stamp(os.lstat(target))
            text = json.dumps({"tool": TOOL, "outputs": {k: list(v) for k, v in
                                                         sorted(outputs.items())}}, indent=1)
            write_text_atomic(folder / OUTPUTS_NAME, text + "\n")
        finally:
            os.close(fd)
    except OSError:
        return
