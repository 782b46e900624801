"""A lock file with the pid of its holder, so two runs never write the same output.

The lock is a file holding the pid of the process that holds it, locked with
:func:`fcntl.flock` while the process runs. The operating system drops the
``flock`` when the process ends however it ends (even ``kill -9``), so a lock
file left by a dead process is stale and simply taken over; the pid is there
to name the holder in the message. Where ``flock`` is not available the pid
alone decides (a lock whose pid is not running is stale).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

try:
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None  # type: ignore[assignment]


class LockHeld(Exception):
    """The lock is held by a running process, ``pid`` (``None`` if its file names none)."""

    def __init__(self, path: Path, pid: int | None) -> None:
        super().__init__(f"{path} is held by pid {pid}")
        self.path = path
        self.pid = pid


def _pid_in(fd: int) -> int | None:
    os.lseek(fd, 0, os.SEEK_SET)
    text = os.read(fd, 64).decode("ascii", "replace").strip()
    return int(text) if text.isdigit() else None


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def try_lock(path: str | os.PathLike[str], create: bool = True) -> int | None:
    """Take the lock file ``path`` for this process; its open descriptor, kept until released.

    Returns ``None`` if ``path`` went away meanwhile (or is missing and not
    ``create``); raises :class:`LockHeld` if a running process holds it. A
    stale lock (its holder dead) is taken over and gets this process's pid.

    Parameters
    ----------
    path : str or os.PathLike
        The lock file.
    create : bool, optional
        Whether to create a missing lock file (default yes).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     fd = try_lock(pathlib.Path(d) / ".lock")
    ...     try:
    ...         try_lock(pathlib.Path(d) / ".lock")
    ...     except LockHeld as held:
    ...         print(held.pid == os.getpid())
    ...     release(pathlib.Path(d) / ".lock", fd, remove=True)
    True
    """
    where = Path(path)
    flags = os.O_RDWR | (os.O_CREAT if create else 0)
    try:
        fd = os.open(where, flags, 0o666)  # the umask decides
    except FileNotFoundError:
        return None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                raise LockHeld(where, _pid_in(fd)) from None
        else:  # pragma: no cover - Windows
            pid = _pid_in(fd)
            if pid is not None and pid != os.getpid() and _alive(pid):
                raise LockHeld(where, pid)
        try:
            same = os.fstat(fd).st_ino == os.stat(where).st_ino
        except FileNotFoundError:
            same = False
        if not same:  # removed by its holder as it finished: not ours to take
            os.close(fd)
            return None
        os.ftruncate(fd, 0)
        os.lseek(fd, 0, os.SEEK_SET)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
    except BaseException:
        with contextlib.suppress(OSError):
            os.close(fd)
        raise
    return fd


def release(path: str | os.PathLike[str], fd: int, remove: bool = False) -> None:
    """Release a lock taken by :func:`try_lock`; with ``remove`` delete its file first.

    Parameters
    ----------
    path : str or os.PathLike
        The lock file.
    fd : int
        The descriptor :func:`try_lock` returned; it is closed.
    remove : bool, optional
        Whether to delete the lock file (default no).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     lock = pathlib.Path(d) / ".lock"
    ...     release(lock, try_lock(lock), remove=True)
    ...     lock.exists()
    False
    """
    try:
        if remove:
            Path(path).unlink(missing_ok=True)
    finally:
        os.close(fd)


def lock_entry(path: str | os.PathLike[str], wait: bool = True) -> int | None:
    """Lock the file or folder ``path`` itself (``flock`` on it); its descriptor, or ``None``.

    ``None`` when ``path`` is gone (or was replaced while the lock was awaited)
    or, with ``wait`` false, when another process holds it. A run holds the lock
    on each temporary file and staging folder it makes; whatever it leaves
    unlocked (killed) is stale and is removed by the next run
    (:func:`stagedecouple.io.atomic.clean_stale`). Release with :func:`os.close`.
    Where ``flock`` is missing every entry counts as unlocked.

    Parameters
    ----------
    path : str or os.PathLike
        The file or folder to lock.
    wait : bool, optional
        Wait for a process that holds it (default) instead of returning ``None``.

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     fd = lock_entry(d)
    ...     held = lock_entry(d, wait=False)
    ...     os.close(fd)
    ...     again = lock_entry(d, wait=False)
    ...     os.close(again)
    ...     held is None, again is not None
    (True, True)
    """
    try:
        fd = os.open(path, os.O_RDONLY)
    except (FileNotFoundError, NotADirectoryError):
        return None
    try:
        if fcntl is not None:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
            except BlockingIOError:
                os.close(fd)
                return None
        try:
            same = os.fstat(fd).st_ino == os.lstat(path).st_ino
        except FileNotFoundError:
            same = False
    except BaseException:
        os.close(fd)
        raise
    if not same:
        os.close(fd)
        return None
    return fd
