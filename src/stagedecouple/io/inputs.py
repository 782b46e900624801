"""Reading a user's input file: only a regular file, and only up to a size limit.

A FIFO given as a stage file would block forever, a device could be endless,
a folder cannot be parsed: :func:`check_input_file` refuses anything but a
regular file from :func:`os.stat` alone, before the file is opened, and
:func:`read_regular_file` also opens it without blocking and checks again on
the open file, so a file swapped for a FIFO in between cannot hang the reader.
"""

from __future__ import annotations

import os
import stat

from stagedecouple.errors import InputError

MIB = 1 << 20


def _limit_text(limit: int) -> str:
    return f"{limit // MIB} MiB" if limit % MIB == 0 else f"{limit} bytes"


def _kind(mode: int) -> str:
    for test, name in ((stat.S_ISDIR, "a folder"), (stat.S_ISCHR, "a character device"),
                       (stat.S_ISFIFO, "a FIFO"), (stat.S_ISBLK, "a block device"),
                       (stat.S_ISSOCK, "a socket")):
        if test(mode):
            return name
    return "not a regular file"


def _check_mode(label: str, mode: int, size: int, limit: int, what: str) -> None:
    if not stat.S_ISREG(mode):
        raise InputError(f"{label}: cannot read {what} ({_kind(mode)}, not a regular file)")
    if size > limit:
        raise InputError(f"{label}: {size} bytes is too large for a {what} "
                         f"(at most {_limit_text(limit)})")


def check_input_file(
    path: str | os.PathLike[str], limit: int, what: str = "file", option: str | None = None
) -> None:
    """Refuse an existing input that is not a regular file, or larger than ``limit`` bytes.

    Only :func:`os.stat` is called; a missing file passes (the reader reports
    it). The message starts with ``option path`` (or just the path).

    Parameters
    ----------
    path : str or os.PathLike
        The input to check.
    limit : int
        The largest size accepted, bytes.
    what : str, optional
        What the file is, for the message (default ``"file"``).
    option : str, optional
        The command-line option the message starts with; none by default.

    Examples
    --------
    >>> import os
    >>> try:
    ...     check_input_file(os.devnull, 1 << 20, "stage file", "--stage")
    ... except InputError as err:
    ...     print(err)
    --stage /dev/null: cannot read stage file (a character device, not a regular file)
    """
    label = os.fspath(path) if option is None else f"{option} {os.fspath(path)}"
    try:
        info = os.stat(path)
    except FileNotFoundError:
        return
    except OSError as err:
        raise InputError(f"{label}: cannot read {what} ({err.strerror or err})") from None
    _check_mode(label, info.st_mode, info.st_size, limit, what)


def read_regular_file(
    path: str | os.PathLike[str], limit: int, what: str = "file", option: str | None = None
) -> bytes:
    """The bytes of a regular file of at most ``limit`` bytes; anything else is refused.

    Raises :class:`FileNotFoundError` for a missing file (the caller words it)
    and :class:`InputError` for a FIFO, device, folder or too large a file.

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    limit : int
        The largest size accepted, bytes.
    what : str, optional
        What the file is, for the message (default ``"file"``).
    option : str, optional
        The command-line option the message starts with; none by default.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "s.toml"
    ...     _ = f.write_text("x = 1")
    ...     read_regular_file(f, 100, "stage file")
    b'x = 1'
    """
    check_input_file(path, limit, what, option)
    label = os.fspath(path) if option is None else f"{option} {os.fspath(path)}"
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with open(fd, "rb") as handle:
        info = os.fstat(fd)
        _check_mode(label, info.st_mode, info.st_size, limit, what)
        data = handle.read(limit + 1)
    if len(data) > limit:
        raise InputError(f"{label}: too large for a {what} (at most {_limit_text(limit)})")
    return data


def check_comma_separated(where: str, header: str) -> None:
    """Refuse a CSV header that is separated by ``;`` or tabs (a spreadsheet's export).

    Parameters
    ----------
    where : str
        The file and line, for the message (``"frf.csv:3"``).
    header : str
        The header line as read.

    Examples
    --------
    >>> check_comma_separated("frf.csv:1", "frequency_hz,g11_re")
    >>> check_comma_separated("frf.csv:1", "frequency_hz;g11_re;g11_im")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: frf.csv:1: the columns are separated by ';' (a spreadsheet's CSV?); the file must be comma-separated, with '.' as the decimal point
    """  # noqa: E501
    if "," in header:
        return
    for mark, name in ((";", "';'"), ("\t", "tabs")):
        if mark in header:
            raise InputError(f"{where}: the columns are separated by {name} (a spreadsheet's "
                             f"CSV?); the file must be comma-separated, with '.' as the "
                             f"decimal point")
