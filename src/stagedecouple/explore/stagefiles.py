"""The stage files the explorer's page may read: those inside one folder, and nothing else.

The folder is named when the server starts (``explore --stage-dir DIR``, the
working folder by default) and resolved then. A name typed in the page's
stage-file box is taken relative to it; it is refused *before any file is
touched* when it holds a NUL, a ``..`` component, or is an absolute path that
does not start with the folder (``~`` is no home folder here, just a name).
What is left is resolved (:func:`os.path.realpath`, which reads link targets,
never a file) and must still lie inside the folder, so a symbolic link out of
it is refused; the file is then opened one component at a time from the folder
with ``O_NOFOLLOW`` (a link swapped in after the check is refused too) and read
through that descriptor. Whatever is refused (outside the folder, missing, a
link out, unreadable) gives one message, :data:`NOT_FOUND`, naming only what
was typed: nothing about a file outside the folder reaches the page.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path, PurePath

from stagedecouple.errors import InputError
from stagedecouple.loop.design_file import Design, load_design

__all__ = ["NOT_FOUND", "load_stage_in", "stage_folder", "stage_name_in"]

NOT_FOUND = "no such stage file in the explorer's stage folder"
"""The one message for every name refused (outside the folder, missing, a link out)."""

MAX_NAME = 1024
"""The longest name the box takes, characters."""

_DIRECTORY = getattr(os, "O_DIRECTORY", 0)
_NOFOLLOW = getattr(os, "O_NOFOLLOW", 0)
_NONBLOCK = getattr(os, "O_NONBLOCK", 0)  # a FIFO opens at once (and is refused)


def _shown(name: str) -> str:
    """The name as typed, quoted, shortened to 80 characters (it names a refusal)."""
    return repr(name if len(name) <= 80 else name[:77] + "...")


def _refused(name: str) -> InputError:
    return InputError(f"stage file {_shown(name)}: {NOT_FOUND}")


def stage_folder(path: str | os.PathLike[str], option: str = "--stage-dir") -> Path:
    """The folder stage files are read from, resolved (an existing folder, or InputError).

    Parameters
    ----------
    path : str or os.PathLike
        The folder as the user named it.
    option : str, optional
        The command-line option the message names (default ``--stage-dir``).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     stage_folder(d) == Path(d).resolve()
    True
    """
    real = Path(os.path.realpath(os.fspath(path)))
    if not real.is_dir():
        raise InputError(f"{option} {os.fspath(path)}: not a folder")
    return real


def _inside(folder: Path, name: str) -> PurePath:
    """``name`` relative to ``folder`` after resolving links, or the refusal."""
    if not name or "\x00" in name or len(name) > MAX_NAME:
        raise _refused(name)
    typed = PurePath(name)
    if typed.is_absolute():
        try:
            typed = typed.relative_to(folder)
        except ValueError:
            raise _refused(name) from None
    if ".." in typed.parts or not typed.parts:
        raise _refused(name)
    real = PurePath(os.path.realpath(folder / typed))
    try:
        inside = real.relative_to(folder)
    except ValueError:
        raise _refused(name) from None
    if not inside.parts:
        raise _refused(name)
    return inside


def _open_inside(folder: Path, inside: PurePath, name: str) -> int:
    """A descriptor of the file, opened from the folder down without following a link."""
    try:
        fd = os.open(folder, os.O_RDONLY | _DIRECTORY)
    except OSError:
        raise _refused(name) from None
    try:
        for part in inside.parts[:-1]:
            below = os.open(part, os.O_RDONLY | _DIRECTORY | _NOFOLLOW, dir_fd=fd)
            os.close(fd)
            fd = below
        return os.open(inside.parts[-1], os.O_RDONLY | _NOFOLLOW | _NONBLOCK, dir_fd=fd)
    except OSError:
        raise _refused(name) from None
    finally:
        os.close(fd)


def stage_name_in(folder: Path, path: str | os.PathLike[str], option: str = "--stage") -> str:
    """The name, relative to ``folder``, of a stage file given on the command line.

    Parameters
    ----------
    folder : pathlib.Path
        The stage folder (as :func:`stage_folder` gives it).
    path : str or os.PathLike
        The file as the user named it (relative to the working folder).
    option : str, optional
        The command-line option the message names (default ``--stage``).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     stage_name_in(stage_folder(d), Path(d) / "tuned.toml")
    'tuned.toml'
    """
    real = PurePath(os.path.realpath(os.fspath(path)))
    try:
        inside = real.relative_to(folder)
        if not inside.parts:
            raise ValueError(inside)
    except ValueError:
        raise InputError(f"{option} {os.fspath(path)}: not inside the stage folder {folder} "
                         f"(the page reads stage files from that folder only: name it with "
                         f"--stage-dir)") from None
    return str(inside)


def load_stage_in(folder: Path, name: str) -> Design:
    """The design file ``name`` inside ``folder`` (empty: Table I); refusals say :data:`NOT_FOUND`.

    Parameters
    ----------
    folder : pathlib.Path
        The stage folder, resolved (as :func:`stage_folder` gives it).
    name : str
        The name typed in the page's box: relative to the folder, or an absolute path
        inside it.

    Raises
    ------
    InputError
        :data:`NOT_FOUND` for a name outside the folder, missing, or a link out of it;
        the design file's own messages (naming ``name``) for a file inside it.

    Examples
    --------
    >>> import tempfile
    >>> from stagedecouple.model.parameters import StageParameters, save_stage
    >>> with tempfile.TemporaryDirectory() as d:
    ...     save_stage(StageParameters(), Path(d) / "tuned.toml")
    ...     load_stage_in(stage_folder(d), "tuned.toml").stage == StageParameters()
    True
    >>> try:
    ...     load_stage_in(Path("/tmp"), "../etc/shadow")
    ... except InputError as err:
    ...     print(err)
    stage file '../etc/shadow': no such stage file in the explorer's stage folder
    """
    if not name:
        from stagedecouple.model.parameters import StageParameters

        return Design(StageParameters())
    fd = _open_inside(folder, _inside(folder, name), name)
    try:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            raise InputError(f"stage file {_shown(name)}: not a regular file")
        via = f"/proc/self/fd/{fd}"  # the file opened, not the name again (Linux)
        if not os.path.exists(via):
            via = os.fspath(folder / _inside(folder, name))
        try:
            return load_design(via)
        except InputError as err:
            shown = name if len(name) <= 80 else name[:77] + "..."
            raise InputError(str(err).replace(via, shown)) from None
    finally:
        os.close(fd)
