"""Reading a user's input file: only a regular file, and only up to a size limit.

A FIFO given as a stage file would block forever, a device could be endless,
a folder cannot be parsed: :func:`check_input_file` refuses anything but a
regular file from :func:`os.stat` alone, before the file is opened, and
:func:`read_regular_file` also opens it without blocking and checks again on
the open file, so a file swapped for a FIFO in between cannot hang the reader.

A file's size bounds the memory of reading it only where a byte is a bounded
amount of work: a CSV's cost is its rows, counted on the bytes before they are
parsed (:func:`lines_after_header`, :func:`check_rows`), and a compressed MATLAB
file's is what its variables declare (``experiment.logs.read_mat_variables``
checks their shapes, and :func:`check_elements` their sizes, before loading one).
"""

from __future__ import annotations

import os
import stat
import tomllib
from collections.abc import Mapping
from typing import Any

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
    path: str | os.PathLike[str], limit: int, *, what: str = "file", option: str | None = None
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
    ...     check_input_file(os.devnull, 1 << 20, what="stage file", option="--stage")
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
    path: str | os.PathLike[str], limit: int, *, what: str = "file", option: str | None = None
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
    ...     read_regular_file(f, 100, what="stage file")
    b'x = 1'
    """
    check_input_file(path, limit, what=what, option=option)
    label = os.fspath(path) if option is None else f"{option} {os.fspath(path)}"
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
    with open(fd, "rb") as handle:
        info = os.fstat(fd)
        _check_mode(label, info.st_mode, info.st_size, limit, what)
        # read(limit + 1) would reserve the limit (1 GiB for a log) whatever the file's size
        want = min(limit, info.st_size) + 1
        data = handle.read(want)
        if len(data) == want <= limit:  # it grew since fstat: read on, up to the limit
            data += handle.read(limit + 1 - want)
    if len(data) > limit:
        raise InputError(f"{label}: too large for a {what} (at most {_limit_text(limit)})")
    return data


def read_toml_file(path: str | os.PathLike[str], limit: int, *, what: str = "file"
                   ) -> dict[str, Any]:
    """The tables of a TOML file of at most ``limit`` bytes (:func:`read_regular_file`).

    Every failure is an :class:`InputError` of one line that names the file: missing,
    unreadable (not a regular file, too large, not UTF-8), malformed TOML (with its line),
    nested too deeply or with an integer of more digits than Python converts.

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.
    limit : int
        The largest size accepted, bytes.
    what : str, optional
        What the file is, for the message (default ``"file"``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "s.toml"
    ...     _ = f.write_text("[stage]\\nM_x1 = 0.077")
    ...     read_toml_file(f, 100, what="stage file")
    ...     _ = f.write_text("M_x1 = ")
    ...     try:
    ...         read_toml_file(f, 100, what="stage file")
    ...     except InputError as err:
    ...         print(str(err).replace(str(f), "s.toml"))
    {'stage': {'M_x1': 0.077}}
    s.toml: malformed TOML: Invalid value (at end of document)
    """
    where = os.fspath(path)
    try:
        text = read_regular_file(path, limit, what=what).decode("utf-8")
    except FileNotFoundError:
        raise InputError(f"{where}: {what} not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{where}: cannot read {what} ({err})") from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise InputError(f"{where}: malformed TOML: {err}") from None
    except RecursionError:
        raise InputError(f"{where}: malformed TOML: nested too deeply") from None
    except ValueError as err:  # an integer of more digits than Python converts
        raise InputError(f"{where}: malformed TOML: a number is too long "
                         f"({str(err).split(':')[0]})") from None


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


def lines_after_header(data: bytes) -> int:
    """The lines after the header of a CSV file's bytes, counted without parsing or copying.

    The header is the first line that is neither blank nor a ``#`` comment; every
    line after it counts (blank ones too: an upper bound of the rows). ``\\n``,
    ``\\r\\n`` and ``\\r`` line ends are understood.

    Parameters
    ----------
    data : bytes
        The file's contents.

    Returns
    -------
    int
        The lines after the header; 0 without a header.

    Examples
    --------
    >>> lines_after_header(b"# rate = 1\\n\\nf,g\\n1,2\\n3,4\\n")
    2
    >>> lines_after_header(b"f,g\\r1,2\\r3,4"), lines_after_header(b"# only a comment\\n")
    (2, 0)
    """
    end_of_line = b"\n" if b"\n" in data else b"\r"
    pos, size = 0, len(data)
    while pos < size:
        end = data.find(end_of_line, pos)
        end = size if end < 0 else end
        line = data[pos:end].strip().removeprefix(b"\xef\xbb\xbf")  # a UTF-8 byte-order mark
        pos = end + 1
        if line and not line.startswith(b"#"):
            break
    else:
        return 0
    if pos >= size:
        return 0
    return data.count(end_of_line, pos) + (0 if data.endswith(end_of_line) else 1)


def check_rows(label: str, rows: int, limit: int, what: str, advice: str) -> None:
    """Refuse ``rows`` lines of a file above ``limit``, in one line saying what to do.

    Parameters
    ----------
    label : str
        What the message starts with (the file, or ``option file``).
    rows : int
        The lines the file has (:func:`lines_after_header`).
    limit : int
        The most accepted.
    what : str
        What a line is, plural (``"lines of frequencies"``), for the message.
    advice : str
        Why the limit and what to do instead, for the message.

    Examples
    --------
    >>> try:
    ...     check_rows("frf.csv", 200_000, 100_000, "lines of frequencies", "decimate it")
    ... except InputError as err:
    ...     print(err)
    frf.csv: 200000 lines of frequencies after the header, more than the 100000 accepted; decimate it
    """  # noqa: E501
    if rows > limit:
        raise InputError(f"{label}: {rows} {what} after the header, more than the {limit} "
                         f"accepted; {advice}")


def check_elements(label: str, sizes: Mapping[str, int], limit: int, total: int,
                   what: str, advice: str) -> None:
    """Refuse variables declaring more than ``limit`` elements each, or ``total`` together.

    Called with the sizes a file declares (a MATLAB file's shapes), before any is read.

    Parameters
    ----------
    label : str
        What the message starts with (the file).
    sizes : mapping of str to int
        The elements of each variable to be read, by name.
    limit : int
        The most elements of one variable.
    total : int
        The most elements of all of them together.
    what : str
        What an element is, plural (``"samples"``), for the message.
    advice : str
        Why the limit, or what to do, for the message.

    Examples
    --------
    >>> try:
    ...     check_elements("log.mat", {"x_m": 10**9}, 5 * 10**6, 10**8, "samples", "a log's most")
    ... except InputError as err:
    ...     print(err)
    log.mat: variable x_m declares 1000000000 samples, more than the 5000000 accepted (a log's most)
    """
    for name, size in sizes.items():
        if size > limit:
            raise InputError(f"{label}: variable {name} declares {size} {what}, more than the "
                             f"{limit} accepted ({advice})")
    if sum(sizes.values()) > total:
        raise InputError(f"{label}: its variables declare {sum(sizes.values())} {what} together, "
                         f"more than the {total} accepted ({advice})")
