"""Writing files and folders so that a reader never sees half of one, and nothing is lost.

Every file the toolkit writes goes to a temporary file in the target's folder,
is flushed to the disk (``fsync``) and renamed into place (:func:`os.replace`
is atomic on one file system), and the folder is synced after the rename, so
that a power cut leaves the old file or the new one, never an empty one. A
results folder is built beside its target and swapped in in one step
(``renameat2(RENAME_EXCHANGE)`` where the kernel and file system have it, else
two renames under a journal the next run completes). Temporary files and
staging folders are private (0600, 0700) and locked while in use; what is moved
into place gets the mode the umask gives (``0o666 & ~umask``, folders
``0o777 & ~umask``).

The contract, "nothing a user owns is ever lost":

* A rename only ever replaces a regular file. A character device or a FIFO
  given as the target (``--out /dev/null``, a named pipe, or a link to one) is
  written into only with ``--force``, streamed like ``> /dev/null`` in a shell,
  never renamed over, and nothing is made beside it; a folder, block device or
  socket is refused. A symbolic link given as the target is refused (a link to
  a device or FIFO is that stream): a link is never written through, so
  ``--out`` never replaces a file outside the folder it names.
* A file is replaced only with ``--force`` and only if the toolkit wrote it and
  nobody changed it since: its folder's outputs manifest lists it with the size
  and modification time it was written with (:func:`check_output_file`,
  :func:`stagedecouple.io.manifest.is_own_output`).
* A results folder gets a manifest (:mod:`stagedecouple.io.manifest`). A
  non-empty folder is replaced only if everything in it is listed in its
  manifest (:func:`check_output_folder`); without ``--force`` every listed file
  must also be unchanged (a re-run into its own folder), and then whole: no
  file of an earlier run stays beside the new ones (:func:`building_folder`).
* Whatever a killed run leaves beside its target (``.NAME.partial-*``,
  ``.NAME.old-*``, ``.NAME.done-*``, ``.NAME.*.tmp``) is removed, or its
  replacement completed, by the next run into that target (:func:`clean_stale`).
"""

from __future__ import annotations

import ctypes
import errno
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path
from typing import IO, Any

from stagedecouple._signals import signals_deferred
from stagedecouple.errors import InputError
from stagedecouple.io.lock import lock_entry
from stagedecouple.io.manifest import (
    MANIFEST_NAME,
    first_changed,
    first_foreign,
    is_own_output,
    manifest_of,
    read_manifest,
    record_output,
    write_manifest,
)

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]

_OUTPUTS: set[str] = set()
"""The files :func:`check_output_file` passed as outputs: recorded when written."""

JOURNAL_NAME = "journal.json"
"""The journal of a folder replacement, inside its ``.NAME.old-*`` holder."""


def current_umask() -> int:
    """The process's umask, read without changing it where ``/proc`` says it.

    Examples
    --------
    >>> 0 <= current_umask() <= 0o777
    True
    """
    try:
        with open("/proc/self/status", encoding="ascii") as status:
            for line in status:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)  # pragma: no cover - no /proc
    os.umask(mask)  # pragma: no cover
    return mask  # pragma: no cover


def file_mode() -> int:
    """The mode of a file moved into place: ``0o666 & ~umask``.

    Examples
    --------
    >>> file_mode() == 0o666 & ~current_umask()
    True
    """
    return 0o666 & ~current_umask()


def folder_mode() -> int:
    """The mode of a folder moved into place: ``0o777 & ~umask``.

    Examples
    --------
    >>> folder_mode() == 0o777 & ~current_umask()
    True
    """
    return 0o777 & ~current_umask()


def _fsync_folder(folder: str | os.PathLike[str]) -> None:
    """Make a rename in ``folder`` durable (some file systems refuse: then nothing to do)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def _sync_tree(folder: Path) -> None:
    """``fsync`` every regular file and folder below ``folder``, the folder last."""
    for current, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(current, name)
            if stat.S_ISREG(os.lstat(path).st_mode):
                fd = os.open(path, os.O_RDONLY)
                try:
                    os.fsync(fd)
                finally:
                    os.close(fd)
        _fsync_folder(current)


def _kind(mode: int) -> str:
    """What a file of ``mode`` is, in words."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISLNK, "a symbolic link"),
                       (stat.S_ISREG, "a regular file")):
        if test(mode):
            return name
    return "not a regular file"


def _streams(mode: int) -> bool:
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def is_stream(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is a character device or a FIFO: written by streaming, not renaming.

    Parameters
    ----------
    path : str or os.PathLike
        The path to look at (links are followed).

    Examples
    --------
    >>> import os
    >>> is_stream(os.devnull), is_stream(".")
    (True, False)
    """
    try:
        mode = os.stat(path).st_mode
    except OSError:
        return False
    return _streams(mode)


def _lstat_mode(path: Path) -> int | None:
    try:
        return os.lstat(path).st_mode
    except FileNotFoundError:
        return None


def _link_target_mode(path: Path) -> int | None:
    try:
        return os.stat(path).st_mode
    except OSError:  # a dangling link, a loop
        return None


def _locked_temporary(folder: Path, prefix: str) -> tuple[int, str]:
    """A new private temporary file in ``folder``, ``flock``-ed: (descriptor, path)."""
    while True:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=".tmp")
        if fcntl is not None:
            fcntl.flock(fd, fcntl.LOCK_EX)
        try:
            if os.lstat(tmp).st_ino == os.fstat(fd).st_ino:
                return fd, tmp
        except FileNotFoundError:  # taken for a stale one in the instant before the lock
            pass
        os.close(fd)


def _locked_folder(parent: Path, prefix: str) -> tuple[Path, int]:
    """A new private folder in ``parent``, ``flock``-ed while in use: (path, descriptor)."""
    while True:
        folder = Path(tempfile.mkdtemp(dir=parent, prefix=prefix))
        fd = lock_entry(folder)
        if fd is not None:
            return folder, fd


def write_atomic(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Write a file through ``write(handle)`` into a temporary file, then rename it into place.

    Only a regular file is ever replaced. A character device or FIFO at
    ``path`` (or a symbolic link to one) is opened and written (streamed),
    not renamed over; a symbolic link to anything else, a folder or any
    other kind of file raises :class:`InputError`. The temporary file is
    synced to the disk before the rename, the folder after it; the file gets
    the mode the umask gives (:func:`file_mode`). A file
    :func:`check_output_file` passed is recorded as the toolkit's
    (:func:`stagedecouple.io.manifest.record_output`).

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    write : callable
        Called once with the binary file handle to write into.

    Examples
    --------
    >>> import tempfile, pathlib, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_atomic(pathlib.Path(d) / "a.txt", lambda h: h.write(b"hello"))
    ...     p.read_text()
    'hello'
    >>> write_atomic(os.devnull, lambda h: h.write(b"gone")) == pathlib.Path(os.devnull)
    True
    """
    target = Path(path)
    mode = _lstat_mode(target)
    if mode is not None and stat.S_ISLNK(mode):
        followed = _link_target_mode(target)
        if followed is None or not _streams(followed):
            raise InputError(f"{target}: is a symbolic link; a link is never written through")
        mode = followed
    if mode is not None and _streams(mode):
        with open(os.open(target, os.O_WRONLY), "wb") as stream:
            write(stream)
        return target
    if mode is not None and not stat.S_ISREG(mode):
        raise InputError(f"{target}: is {_kind(mode)}; only a regular file is replaced")
    folder = target.parent
    folder.mkdir(parents=True, exist_ok=True)  # a missing folder is made, as --out DIR's
    fd, tmp = _locked_temporary(folder, f".{target.name}.")
    try:
        with os.fdopen(fd, "wb", closefd=False) as handle:
            write(handle)
            if not handle.closed:
                handle.flush()
        os.fsync(fd)
        os.fchmod(fd, file_mode())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    finally:
        os.close(fd)
    _fsync_folder(folder)
    key = os.path.abspath(target)
    if key in _OUTPUTS:
        _OUTPUTS.discard(key)
        record_output(target)
    return target


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 text atomically; see :func:`write_atomic`.

    Parameters
    ----------
    path : str or os.PathLike
        The file to write.
    text : str
        Its contents, written as UTF-8.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write_text_atomic(pathlib.Path(d) / "t.md", "# hi\\n").name
    't.md'
    """
    data = text.encode("utf-8")
    return write_atomic(path, lambda handle: handle.write(data))


def _stale_pattern(name: str) -> re.Pattern[str]:
    return re.compile(rf"^\.{re.escape(name)}\.(?:(?P<folder>partial|old|done)-"
                      rf"[A-Za-z0-9_]{{8}}|[A-Za-z0-9_]{{8}}\.tmp)$")


def clean_stale(path: str | os.PathLike[str]) -> list[str]:
    """Remove what killed runs left beside ``path``; the names removed.

    Those are the entries of ``path``'s folder named as this module names
    them for ``path``: staging folders ``.NAME.partial-*``, the holders of a
    replaced folder ``.NAME.old-*`` (and a sweep's ``.NAME.done-*``), and
    temporary files ``.NAME.*.tmp``, each only while no process holds its lock
    (a running process always does). The journal of an interrupted folder
    replacement is completed first: the new folder goes into place if its
    build was complete, else the previous one comes back.

    Parameters
    ----------
    path : str or os.PathLike
        The output file or folder (not resolved: give the real path).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     (pathlib.Path(d) / ".r.partial-ab12cd34").mkdir()   # a killed build of r
    ...     (pathlib.Path(d) / ".rx.partial-ab12cd34").mkdir()  # not r's
    ...     clean_stale(pathlib.Path(d) / "r"), sorted(os.listdir(d))
    (['.r.partial-ab12cd34'], ['.rx.partial-ab12cd34'])
    """
    target = Path(path)
    if not target.name:
        return []
    pattern = _stale_pattern(target.name)
    parent = target.parent
    try:
        names = [n for n in os.listdir(parent) if pattern.match(n)]
    except OSError:
        return []
    # the holders first: a journal there may still need the staging folder it names
    names.sort(key=lambda n: (".old-" not in n, n))
    removed: list[str] = []
    for name in names:
        entry = parent / name
        is_folder = pattern.match(name)["folder"] is not None  # type: ignore[index]
        mode = _lstat_mode(entry)
        if mode is None or not (stat.S_ISDIR(mode) if is_folder else stat.S_ISREG(mode)):
            continue
        fd = lock_entry(entry, wait=False)
        if fd is None:  # a running process holds it, or it just went
            continue
        try:
            if ".old-" in name:
                _complete(entry, target)
            if is_folder:
                shutil.rmtree(entry, ignore_errors=True)
            else:
                entry.unlink(missing_ok=True)
        finally:
            os.close(fd)
        if not os.path.lexists(entry):
            removed.append(name)
    if removed:
        _fsync_folder(parent)
    return removed


def _read_journal(holder: Path, target: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((holder / JOURNAL_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("target") != target.name:
        return None
    staging = data.get("staging")
    if not isinstance(staging, str) or not _stale_pattern(target.name).match(staging):
        return None
    return data


def _names(data: dict[str, Any], key: str) -> list[str]:
    value = data.get(key)
    if not isinstance(value, list):
        return []
    return [n for n in value if isinstance(n, str) and n and "/" not in n and n not in (".", "..")]


def _complete(holder: Path, target: Path) -> None:
    """Finish the folder replacement whose journal is in the locked ``holder``, if any."""
    journal = _read_journal(holder, target)
    if journal is None:
        return
    staging = target.parent / journal["staging"]
    previous = holder / "previous"
    fd = lock_entry(staging)  # wait for a cleaner that may be removing it
    try:
        complete = fd is not None and read_manifest(staging) is not None
        if journal.get("mode") == "rename":
            if not os.path.lexists(target):  # killed between the two renames
                if complete:
                    os.rename(staging, target)
                elif previous.is_dir():
                    os.rename(previous, target)
        elif journal.get("mode") == "contents" and target.is_dir():
            new = _names(journal, "new")
            if complete and all(os.path.lexists(staging / n) for n in new):
                for name in _names(journal, "old"):  # killed while moving the old ones out
                    if os.path.lexists(target / name) and not os.path.lexists(previous / name):
                        os.replace(target / name, previous / name)
            for name in new:  # then the rest of the new ones go in
                if os.path.lexists(staging / name):
                    os.replace(staging / name, target / name)
            _fsync_folder(target)
    finally:
        if fd is not None:
            os.close(fd)
    _fsync_folder(target.parent)


def _refuse_link(target: Path, option: str, what: str) -> None:
    try:
        to = os.readlink(target)
    except OSError:
        to = "?"
    raise InputError(f"{option} {target}: is a symbolic link (to {to}); give the {what} itself, "
                     f"a link is never written through")


def check_output_file(path: str | os.PathLike[str], force: bool, *, option: str = "--out",
                      stream: bool = True) -> Path:
    """Refuse to overwrite a file unless ``force`` and the toolkit wrote it; refuse what is
    not a file.

    A missing file is fine. A regular file is replaced only with ``force`` and
    only if the toolkit wrote it and nobody changed it since
    (:func:`stagedecouple.io.manifest.is_own_output`); a user's file is never
    replaced. A symbolic link is refused (one to a character device or FIFO is
    that stream). A character device or FIFO (``/dev/null``, a pipe) is written
    into, streamed, only with ``force`` (and never where ``stream`` is false: a
    command that keeps work beside its output); a folder, block device or
    socket is refused. What killed runs left beside ``path`` is removed first
    (:func:`clean_stale`); the file passed is recorded as the toolkit's when
    :func:`write_atomic` writes it.

    Parameters
    ----------
    path : str or os.PathLike
        The output file a command is about to write.
    force : bool
        Whether an existing file the toolkit wrote, or a stream, may be written.
    option : str, optional
        The command-line option the message names (default ``"--out"``).
    stream : bool, optional
        Whether the command can stream into a device or FIFO (default yes).

    Examples
    --------
    >>> import tempfile, pathlib, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "frf.csv"
    ...     _ = write_text_atomic(check_output_file(f, force=False), "1")  # the tool's
    ...     _ = (pathlib.Path(d) / "mine.csv").write_text("mine")
    ...     for name, force in (("frf.csv", False), ("frf.csv", True), ("mine.csv", True)):
    ...         try:
    ...             print(check_output_file(pathlib.Path(d) / name, force=force).name)
    ...         except InputError as err:
    ...             print(str(err).replace(d + "/", "").split(";")[0])
    --out frf.csv: exists
    frf.csv
    --out mine.csv: exists and stagedecouple did not write it (or it changed since)
    >>> check_output_file(os.devnull, force=True).name
    'null'
    """
    target = Path(path)
    try:
        mode = os.lstat(target).st_mode
    except FileNotFoundError:
        mode = None
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if mode is not None and stat.S_ISLNK(mode):
        followed = _link_target_mode(target)
        if followed is None or not _streams(followed):
            _refuse_link(target, option, "file")
        mode = followed
    if mode is not None and _streams(mode):
        if not stream:
            raise InputError(f"{option} {target}: is {_kind(mode)}; this command writes a "
                             f"regular file (it keeps its work beside it); give a file name")
        if not force:
            raise InputError(f"{option} {target}: is {_kind(mode)}; use --force to write "
                             f"into it")
        return target
    clean_stale(target)
    if mode is None:
        _check_parent(target, option)
        _OUTPUTS.add(os.path.abspath(target))
        return target
    if stat.S_ISDIR(mode):
        raise InputError(f"{option} {target}: is a folder; give a file name")
    if not stat.S_ISREG(mode):
        raise InputError(f"{option} {target}: is {_kind(mode)}; give a file name")
    if not is_own_output(target):
        raise InputError(f"{option} {target}: exists and stagedecouple did not write it (or it "
                         f"changed since); not replacing it, not even with --force")
    if not force:
        raise InputError(f"{option} {target}: exists; use --force to replace it")
    _OUTPUTS.add(os.path.abspath(target))
    return target


def _check_parent(target: Path, option: str) -> None:
    """Refuse a new file whose folder cannot be made: the nearest existing one above it is
    not a folder (a missing folder is made when the file is written, as ``--out DIR``'s)."""
    for above in target.absolute().parents:
        try:
            mode = os.stat(above).st_mode
        except FileNotFoundError:
            continue
        except OSError as err:
            raise InputError(f"{option} {target}: {above}: {err.strerror or err}") from None
        if not stat.S_ISDIR(mode):
            raise InputError(f"{option} {target}: {above} is {_kind(mode)}, not a folder")
        return


def check_output_folder(path: str | os.PathLike[str], force: bool, option: str = "--out") -> Path:
    """Refuse a results folder that holds anything the toolkit did not write.

    A missing or empty folder is fine, so is one whose manifest lists
    everything in it and every listed file unchanged (a re-run into its own
    folder, :func:`stagedecouple.io.manifest.first_changed`). A listed file
    changed since needs ``force``. Anything not listed
    (:func:`stagedecouple.io.manifest.first_foreign`) is refused whatever
    ``force``: the message names the first such entry. A symbolic link and the
    root folder are always refused. What killed runs left beside the folder is
    removed (or their replacement completed) first (:func:`clean_stale`).

    Parameters
    ----------
    path : str or os.PathLike
        The results folder a command is about to write.
    force : bool
        Whether a folder the toolkit wrote may be replaced though a file in it
        changed since.
    option : str, optional
        The command-line option the message names (default ``"--out"``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with building_folder(pathlib.Path(d) / "r") as f:
    ...         _ = (f / "a.csv").write_text("1")
    ...     check_output_folder(pathlib.Path(d) / "r", force=False).name  # its own: re-run
    ...     _ = (pathlib.Path(d) / "r" / "a.csv").write_text("edited")
    ...     (pathlib.Path(d) / "r" / "old.txt").write_text("x")
    ...     for force in (False, True):
    ...         try:
    ...             check_output_folder(pathlib.Path(d) / "r", force=force)
    ...         except InputError as err:
    ...             print(str(err).replace(d + "/", "").split(";")[0])
    'r'
    1
    --out r: holds old.txt, which stagedecouple did not write
    --out r: holds old.txt, which stagedecouple did not write
    """
    target = Path(path)
    try:
        if stat.S_ISLNK(os.lstat(target).st_mode):
            _refuse_link(target, option, "folder")
    except FileNotFoundError:
        pass
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    absolute = Path(os.path.realpath(target))
    if absolute.parent == absolute:
        raise InputError(f"{option} {target}: is the root folder; give a folder of its own")
    clean_stale(absolute)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if not stat.S_ISDIR(mode):
        raise InputError(f"{option} {target}: exists and is not a folder")
    try:
        empty = not any(os.scandir(target))
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if empty:
        return target
    foreign = first_foreign(target)
    if foreign is not None:
        raise InputError(f"{option} {target}: holds {foreign}, which stagedecouple did not "
                         f"write; not replacing the folder, not even with --force")
    changed = first_changed(target)
    if changed is not None and not force:
        raise InputError(f"{option} {target}: folder is not empty and {changed} changed since "
                         f"stagedecouple wrote it; use --force to replace the folder")
    return target


@lru_cache(maxsize=1)
def _renameat2() -> Any:
    """libc's ``renameat2``, or ``None`` (not Linux, or a C library without it)."""
    try:
        function = ctypes.CDLL(None, use_errno=True).renameat2
    except (OSError, AttributeError, TypeError):
        return None
    function.argtypes = (ctypes.c_int, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p,
                         ctypes.c_uint)
    function.restype = ctypes.c_int
    return function


_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Swap the entries ``a`` and ``b`` in one atomic step; false where the system cannot."""
    function = _renameat2()
    if function is None:
        return False
    if function(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE) == 0:
        return True
    code = ctypes.get_errno()
    if code in (errno.EINVAL, errno.ENOSYS, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EPERM):
        return False  # the kernel or this file system has no RENAME_EXCHANGE
    raise OSError(code, os.strerror(code), str(b))


def _journal(holder: Path, target: Path, staging: Path, mode: str,
             old: Sequence[str] = (), new: Sequence[str] = ()) -> None:
    """Write (and sync) the plan of a folder replacement into its ``holder``."""
    text = json.dumps({"target": target.name, "staging": staging.name, "mode": mode,
                       "old": list(old), "new": list(new)})
    write_text_atomic(holder / JOURNAL_NAME, text)


def _swap_contents(staging: Path, target: Path, holder: Path) -> None:
    """Replace the entries of ``target`` (the current folder) by those of ``staging``.

    The folder itself stays (a shell standing in it keeps its folder); its old
    entries go to ``holder/previous``, and come back if a move fails. A journal
    in ``holder`` lets the next run finish the swap if this one is killed.
    """
    previous = holder / "previous"
    previous.mkdir()
    old, new = sorted(os.listdir(target)), sorted(os.listdir(staging))
    _journal(holder, target, staging, "contents", old, new)
    moved_out: list[str] = []
    moved_in: list[str] = []
    try:
        for name in old:
            os.replace(target / name, previous / name)
            moved_out.append(name)
        for name in new:
            os.replace(staging / name, target / name)
            moved_in.append(name)
    except BaseException:
        for name in moved_in:
            os.replace(target / name, staging / name)
        for name in moved_out:
            os.replace(previous / name, target / name)
        raise
    finally:
        _fsync_folder(target)


def _replace_folder(staging: Path, target: Path) -> None:
    """Put the complete folder ``staging`` in the place of ``target`` (which may be missing).

    The steps run with the interrupting signals deferred
    (:func:`~stagedecouple._signals.signals_deferred`), and the holder of the previous
    results is removed only once ``target`` is in place again; otherwise it stays, with its
    journal, for the next run to complete (:func:`clean_stale`).
    """
    parent = target.parent
    with signals_deferred():
        if not target.exists():
            os.replace(staging, target)
        elif not _is_current_folder(target) and _exchange(staging, target):
            _fsync_folder(parent)  # one step: the new folder in place, the old one at staging
            shutil.rmtree(staging, ignore_errors=True)
        else:
            holder, fd = _locked_folder(parent, f".{target.name}.old-")
            try:
                if _is_current_folder(target):
                    _swap_contents(staging, target, holder)
                    os.rmdir(staging)
                else:  # two renames under a journal the next run completes
                    _journal(holder, target, staging, "rename")
                    os.replace(target, holder / "previous")
                    try:
                        os.replace(staging, target)
                    except BaseException:
                        os.replace(holder / "previous", target)  # the previous results back
                        raise
            finally:
                if os.path.lexists(target):  # in place: the holder is no longer needed
                    shutil.rmtree(holder, ignore_errors=True)
                os.close(fd)
        _fsync_folder(parent)


def _is_current_folder(folder: Path) -> bool:
    try:
        return os.path.samefile(folder, os.getcwd())
    except OSError:  # no current folder any more
        return False


@contextmanager
def building_folder(
    path: str | os.PathLike[str], *, force: bool = False, option: str = "--out"
) -> Iterator[Path]:
    """Build a folder's contents in a hidden sibling, then move it into place in one step.

    The folder is checked with :func:`check_output_folder` before and again
    just before it is replaced. On success every file built is synced to the
    disk, a manifest listing it (with its size and modification time) is
    written into the folder, which gets the mode the umask gives
    (:func:`folder_mode`), and an existing ``path`` is replaced whole: in one
    ``renameat2(RENAME_EXCHANGE)`` where the system has it, else by two
    renames under a journal that the next run into ``path`` completes
    (:func:`clean_stale`). On any error or interrupt the partial build is
    removed and ``path`` is left as it was; a killed build is removed by the
    next run. The current folder is never renamed: its entries are swapped,
    under a journal too.

    Parameters
    ----------
    path : str or os.PathLike
        The results folder to build.
    force : bool, optional
        Whether a folder the toolkit wrote may be replaced though a file in it
        changed since (default no).
    option : str, optional
        The command-line option the messages name (default ``"--out"``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     with building_folder(pathlib.Path(d) / "r") as f:
    ...         _ = (f / "a.csv").write_text("1")
    ...     sorted(p.name for p in (pathlib.Path(d) / "r").iterdir())
    ['.stagedecouple-manifest.json', 'a.csv']
    """
    check_output_folder(path, force, option)
    target = Path(os.path.realpath(path))
    target.parent.mkdir(parents=True, exist_ok=True)
    staging, lock = _locked_folder(target.parent, f".{target.name}.partial-")
    try:
        yield staging
        (staging / MANIFEST_NAME).unlink(missing_ok=True)
        _sync_tree(staging)
        write_manifest(staging, manifest_of(staging))
        os.chmod(staging, folder_mode())
        check_output_folder(path, force, option)  # nothing foreign appeared meanwhile
        _replace_folder(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    finally:
        os.close(lock)
