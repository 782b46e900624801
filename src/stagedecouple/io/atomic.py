"""Writing files and folders so that a reader never sees half of one, and nothing is lost.

Every file the toolkit writes goes to a temporary file in the target's folder
and is renamed into place (:func:`os.replace` is atomic on one file system);
a results folder is built beside its target and moved in whole. Temporary
files are created private (mode 0600); what is moved into place is made
readable like any ordinary file (0644, folders 0755).

The contract, "nothing a user owns is ever lost":

* A rename only ever replaces a regular file. A character device or a FIFO
  given as the target (``--out /dev/null``, a named pipe) is streamed into,
  opened and written like ``> /dev/null`` in a shell, never renamed over; a
  folder, block device or socket is refused. A symbolic link to a regular file
  is followed: the file it points to is replaced, the link stays.
* A user's file is replaced only with ``--force`` (:func:`check_output_file`).
* A results folder gets a manifest (:mod:`stagedecouple.io.manifest`); a
  non-empty folder is replaced only with ``--force`` and only if everything in
  it is listed in its manifest (:func:`check_output_folder`), and then whole:
  no file of an earlier run stays beside the new ones (:func:`building_folder`).
"""

from __future__ import annotations

import os
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from stagedecouple.errors import InputError
from stagedecouple.io.manifest import MANIFEST_NAME, first_foreign, manifest_of, write_manifest

FILE_MODE = 0o644
FOLDER_MODE = 0o755


def _kind(mode: int) -> str:
    """What a file of ``mode`` is, in words."""
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket"), (stat.S_ISREG, "a regular file")):
        if test(mode):
            return name
    return "not a regular file"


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
    return stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)


def write_atomic(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Write a file through ``write(handle)`` into a temporary file, then rename it into place.

    Only a regular file is ever replaced. A character device or FIFO at
    ``path`` is opened and written (streamed), not renamed over; a folder or
    any other kind of file there raises :class:`InputError`. A symbolic link
    to a regular file is followed.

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
    try:
        mode: int | None = os.stat(target).st_mode
    except FileNotFoundError:
        mode = None
    if mode is not None and (stat.S_ISCHR(mode) or stat.S_ISFIFO(mode)):
        with open(os.open(target, os.O_WRONLY), "wb") as stream:
            write(stream)
        return target
    if mode is not None and not stat.S_ISREG(mode):
        raise InputError(f"{target}: is {_kind(mode)}; only a regular file is replaced")
    if mode is not None and target.is_symlink():
        target = Path(os.path.realpath(target))
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(path)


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


def check_output_file(path: str | os.PathLike[str], force: bool, option: str = "--out") -> Path:
    """Refuse to overwrite an existing file unless ``force``; refuse what is not a file.

    A missing file is fine, so is a character device or FIFO (written by
    streaming, :func:`write_atomic`); a regular file needs ``force``; a
    folder, block device or socket is refused.

    Parameters
    ----------
    path : str or os.PathLike
        The output file a command is about to write.
    force : bool
        Whether an existing regular file may be replaced.
    option : str, optional
        The command-line option the message names (default ``"--out"``).

    Examples
    --------
    >>> import tempfile, pathlib, os
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "frf.csv"
    ...     _ = f.write_text("mine")
    ...     try:
    ...         check_output_file(f, force=False)
    ...     except InputError as err:
    ...         print("refused")
    ...     check_output_file(f, force=True) == f
    refused
    True
    >>> check_output_file(os.devnull, force=False).name
    'null'
    """
    target = Path(path)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if stat.S_ISCHR(mode) or stat.S_ISFIFO(mode):
        return target
    if stat.S_ISDIR(mode):
        raise InputError(f"{option} {target}: is a folder; give a file name")
    if not stat.S_ISREG(mode):
        raise InputError(f"{option} {target}: is {_kind(mode)}; give a file name")
    if not force:
        raise InputError(f"{option} {target}: exists; use --force to replace it")
    return target


def check_output_folder(path: str | os.PathLike[str], force: bool, option: str = "--out") -> Path:
    """Refuse a results folder that holds something already, unless ``force`` and it is ours.

    A missing or empty folder is fine. A non-empty one needs ``force``, and
    even then is refused if anything in it is not listed in its manifest
    (:func:`stagedecouple.io.manifest.first_foreign`): the message names the
    first such file. The root folder is always refused.

    Parameters
    ----------
    path : str or os.PathLike
        The results folder a command is about to write.
    force : bool
        Whether a non-empty folder the toolkit wrote may be replaced.
    option : str, optional
        The command-line option the message names (default ``"--out"``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     (pathlib.Path(d) / "old.txt").write_text("x")
    ...     for force in (False, True):
    ...         try:
    ...             check_output_folder(d, force=force)
    ...         except InputError as err:
    ...             print(str(err).replace(d, "DIR"))
    1
    --out DIR: folder is not empty; use --force to replace it
    --out DIR: holds old.txt, which stagedecouple did not write; not replacing the folder
    """
    target = Path(path)
    try:
        mode = os.stat(target).st_mode
    except FileNotFoundError:
        return target
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if not stat.S_ISDIR(mode):
        raise InputError(f"{option} {target}: exists and is not a folder")
    absolute = Path(os.path.realpath(target))
    if absolute.parent == absolute:
        raise InputError(f"{option} {target}: is the root folder; give a folder of its own")
    try:
        empty = not any(os.scandir(target))
    except OSError as err:
        raise InputError(f"{option} {target}: {err.strerror or err}") from None
    if empty:
        return target
    if not force:
        raise InputError(f"{option} {target}: folder is not empty; use --force to replace it")
    foreign = first_foreign(target)
    if foreign is not None:
        raise InputError(f"{option} {target}: holds {foreign}, which stagedecouple did not "
                         f"write; not replacing the folder")
    return target


def _swap_contents(staging: Path, target: Path, old: Path) -> None:
    """Replace the entries of ``target`` (the current folder) by those of ``staging``.

    The folder itself stays (a shell standing in it keeps its folder); its old
    entries go to ``old``, and come back if a move fails.
    """
    moved_out: list[str] = []
    moved_in: list[str] = []
    try:
        for name in sorted(os.listdir(target)):
            os.replace(target / name, old / name)
            moved_out.append(name)
        for name in sorted(os.listdir(staging)):
            os.replace(staging / name, target / name)
            moved_in.append(name)
    except BaseException:
        for name in moved_in:
            os.replace(target / name, staging / name)
        for name in moved_out:
            os.replace(old / name, target / name)
        raise


def _is_current_folder(folder: Path) -> bool:
    try:
        return os.path.samefile(folder, os.getcwd())
    except OSError:  # no current folder any more
        return False


@contextmanager
def building_folder(
    path: str | os.PathLike[str], force: bool = False, option: str = "--out"
) -> Iterator[Path]:
    """Build a folder's contents in a hidden sibling, then move it into place in one step.

    The folder is checked with :func:`check_output_folder` before and again
    just before it is replaced. On success a manifest listing what was built
    is written into it and an existing ``path`` is replaced whole; on any
    error or interrupt the partial build is removed and ``path`` is left as it
    was. The current folder is never renamed: its entries are swapped instead.

    Parameters
    ----------
    path : str or os.PathLike
        The results folder to build.
    force : bool, optional
        Whether a non-empty folder the toolkit wrote may be replaced (default no).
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
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.partial-"))
    try:
        yield staging
        (staging / MANIFEST_NAME).unlink(missing_ok=True)
        write_manifest(staging, manifest_of(staging))
        os.chmod(staging, FOLDER_MODE)
        check_output_folder(path, force, option)  # nothing foreign appeared meanwhile
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
            try:
                if _is_current_folder(target):
                    _swap_contents(staging, target, old)
                    os.rmdir(staging)
                else:
                    os.replace(target, old / "previous")
                    try:
                        os.replace(staging, target)
                    except BaseException:
                        os.replace(old / "previous", target)  # put the previous results back
                        raise
            finally:
                shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(staging, target)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
