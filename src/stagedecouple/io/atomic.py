"""Writing files and folders so that a reader never sees half of one.

Every file the toolkit writes goes to a temporary file in the target's folder
and is renamed into place (:func:`os.replace` is atomic on one file system);
a results folder is built beside its target and moved in whole. Temporary
files are created private (mode 0600); what is moved into place is made
readable like any ordinary file (0644, folders 0755).
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO

from stagedecouple.errors import InputError

FILE_MODE = 0o644
FOLDER_MODE = 0o755


def write_atomic(path: str | os.PathLike[str], write: Callable[[IO[bytes]], object]) -> Path:
    """Write a file through ``write(handle)`` into a temporary file, then rename it into place.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_atomic(pathlib.Path(d) / "a.txt", lambda h: h.write(b"hello"))
    ...     p.read_text()
    'hello'
    """
    target = Path(path)
    fd, tmp = tempfile.mkstemp(dir=target.parent, prefix=f".{target.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            write(handle)
        os.chmod(tmp, FILE_MODE)
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return target


def write_text_atomic(path: str | os.PathLike[str], text: str) -> Path:
    """Write UTF-8 text atomically; see :func:`write_atomic`.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     write_text_atomic(pathlib.Path(d) / "t.md", "# hi\\n").name
    't.md'
    """
    data = text.encode("utf-8")
    return write_atomic(path, lambda handle: handle.write(data))


def check_output_folder(path: str | os.PathLike[str], force: bool, option: str = "--out") -> Path:
    """Refuse a results folder that holds something already, unless ``force``.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     (pathlib.Path(d) / "old.txt").write_text("x")
    ...     try:
    ...         check_output_folder(d, force=False)
    ...     except InputError as err:
    ...         print("refused")
    1
    refused
    """
    target = Path(path)
    if target.exists() and not target.is_dir():
        raise InputError(f"{option} {target}: exists and is not a folder")
    if target.is_dir() and any(target.iterdir()) and not force:
        raise InputError(
            f"{option} {target}: folder is not empty; use --force to replace its contents"
        )
    return target


@contextmanager
def building_folder(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Build a folder's contents in a hidden sibling, then move it into place in one step.

    On success an existing ``path`` is replaced; on any error or interrupt the
    partial build is removed and ``path`` is left as it was.
    """
    target = Path(path).absolute()
    target.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.partial-"))
    try:
        yield staging
        os.chmod(staging, FOLDER_MODE)
        if target.exists():
            old = Path(tempfile.mkdtemp(dir=target.parent, prefix=f".{target.name}.old-"))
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
