"""The ``stagedecouple`` command line: parse, call the library, print.

The commands live beside this module, one family a module (model, loop,
experiment, studies, report); importing them registers them on
:data:`~stagedecouple.cli.common.app`. This module runs it.

Start-up (issue 11): the command modules import at the top only what their
options need, a command's library imports are inside the command, and typer's
conversions of option values (pydantic) are built only for values given
(:mod:`stagedecouple.cli.deferred`).
"""

from __future__ import annotations

import copy
import os
import re
import signal
import sys
import threading
from collections.abc import Sequence
from typing import Any

import typer
from typer.exceptions import TyperException

from stagedecouple._forked import WorkerDied
from stagedecouple.cli import (  # noqa: F401  (register)
    adapt,
    bridge,
    experiment,
    explore,
    export,
    loop,
    model,
    report,
    studies,
)
from stagedecouple.cli.common import app
from stagedecouple.cli.deferred import defer_coercion, wrap_help_at_spaces
from stagedecouple.errors import InputError


def _is_number(token: str) -> bool:
    """A number, or a number with its unit (``10Hz``, ``-51mm``)."""
    try:
        float(token)
    except ValueError:
        return re.match(r"[+-]?\.?[0-9]", token) is not None
    return True


def _expand_list_option(argv: Sequence[str], option: str, words: bool = False) -> list[str]:
    """``--freq 1 10 100`` or ``--freq 1,10,100`` → ``--freq 1 --freq 10 --freq 100`` (click
    takes one value a flag).

    Numbers follow ``--freq``; with ``words`` any token not starting with ``-``
    follows (metric names). A flag with no value after it is left for click to report.
    """
    def takes(token: str) -> bool:
        first = token.split(",")[0]  # a list's other items are checked as its values
        return not first.startswith("-") if words else _is_number(first)

    out: list[str] = []
    taking = pending = False
    for token in argv:
        if taking and takes(token):
            out += [word for item in token.split(",") for word in (option, item)]
            pending = False
            continue
        if pending:
            out.append(option)
        taking = pending = token == option
        if not taking:
            out.append(token)
    if pending:
        out.append(option)
    return out


REPEATED_OPTIONS = ("--vary", "--tol", "--payload-at")
"""Options given once a value and repeated for more, which also take a comma list (no value
of theirs holds a comma): ``--tol M_x2=0.1,K_y=0.2`` is ``--tol M_x2=0.1 --tol K_y=0.2``."""


def _split_commas(argv: Sequence[str], options: Sequence[str] = REPEATED_OPTIONS) -> list[str]:
    """The comma lists after ``options`` as the option repeated, one value each."""
    out: list[str] = []
    for before, token in zip(["", *argv], argv, strict=False):
        if before in options and out and out[-1] == before and "," in token:
            out += [word for item in token.split(",") for word in (before, item)][1:]
        else:
            out.append(token)
    return out


CLOSED_PIPE_EXIT = 141
"""The exit code when the reader of stdout went away (``stagedecouple frf | head -1``): 128 +
SIGPIPE, what a shell reports of ``seq`` or ``cat`` in the same place, so ``set -o pipefail``
still sees that the output was cut short; nothing is printed."""


class _ClosedPipe(Exception):
    """A write to stdout failed with EPIPE; not an OSError, so click lets it through."""


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line; bad input ends in one line on stderr and exit code 2.

    Ctrl-C (or SIGTERM, or SIGHUP, unless started to ignore it: ``nohup``) at any moment
    ends in the one line ``interrupted`` and exit code 130 (typer turns a KeyboardInterrupt
    inside a command into exit code 130 silently). A reader of stdout that closes it
    (``| head``) ends the run quietly: no message, no traceback, exit code
    :data:`CLOSED_PIPE_EXIT` (click's own answer is exit 1).
    """
    previous = _on_sigterm_interrupt()
    try:
        _main(argv)
        sys.stdout.flush()
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    except (_ClosedPipe, BrokenPipeError):
        _quiet_closed_pipe()
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _quiet_closed_pipe() -> None:
    """Point stdout at the null device (Python's last flush of what is left in its buffer
    would fail again and print "Exception ignored") and exit with :data:`CLOSED_PIPE_EXIT`."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):  # a stdout without a file descriptor (captured)
        pass
    raise SystemExit(CLOSED_PIPE_EXIT)


def _guard_stdout(command: Any) -> None:
    """Let a closed stdout reach :func:`main` as :class:`_ClosedPipe`: click turns an EPIPE
    inside a command into exit 1 with nothing said. Another broken pipe (a socket to a
    cluster) stays what it was."""
    invoke = command.invoke

    def guarded(ctx: Any) -> Any:
        try:
            return invoke(ctx)
        except BrokenPipeError as err:
            if not _stdout_closed():
                raise
            raise _ClosedPipe from err

    command.invoke = guarded


def _stdout_closed() -> bool:
    """Whether stdout is a pipe (or socket) whose reader went away: poll says so (a flush
    does not: the failed write dropped its buffer). Without poll (Windows), assumed."""
    try:
        fd = sys.stdout.fileno()
    except (OSError, ValueError):  # a stdout without a file descriptor (captured)
        return False
    import select

    if not hasattr(select, "poll"):
        return True
    poller = select.poll()
    poller.register(fd, select.POLLOUT)
    return any(events & (select.POLLERR | select.POLLHUP) for _, events in poller.poll(0))


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _on_sigterm_interrupt() -> dict[int, Any]:
    """SIGTERM (``kill PID``) and SIGHUP (the terminal closed) end a run like Ctrl-C:
    workers stopped, temporary files removed, ``interrupted``, exit 130 (Python's default
    would die at once, leaving a sweep's worker processes computing). A signal the run
    was started to ignore stays ignored (``nohup``: SIGHUP; the workers keep it so,
    :func:`~stagedecouple._forked.worker_signals`). The previous handlers of those
    replaced, to restore afterwards."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    signals = [signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])]
    return {signum: signal.signal(signum, _raise_interrupt) for signum in signals
            if signal.getsignal(signum) is not signal.SIG_IGN}


def _main(argv: Sequence[str] | None) -> None:
    args = list(sys.argv[1:] if argv is None else argv) or ["--help"]
    command = typer.main.get_command(_app_for(args))
    defer_coercion(command)
    wrap_help_at_spaces(command)
    _guard_stdout(command)
    try:
        _refuse_underscored_numbers(args)
        expanded = _expand_list_option(_expand_list_option(_split_commas(args), "--freq"),
                                       "--metric", words=True)
        if args[0] == "bode":  # bode compares drives: --drive cor cog hybrid, --lfx 0 -0.02
            expanded = _expand_list_option(_expand_list_option(expanded, "--drive", words=True),
                                           "--lfx")
        code = command.main(
            args=expanded,
            prog_name="stagedecouple",
            standalone_mode=False,
        )
    except InputError as err:
        _fail(str(err), 2)
    except WorkerDied as err:  # a worker process killed (kill -9, out of memory)
        _fail(str(err), 1)
    except typer.Abort:
        _fail("interrupted", 130)
    except TyperException as err:  # click's usage errors: unknown option, bad or missing value
        _fail(" ".join(err.format_message().split()), 2)
    except OSError as err:  # a folder or file that cannot be made, read or written
        where = err.filename or _file_written(err)
        _fail(f"{where}: {err.strerror or err}" if where else f"{err.strerror or err}", 2)
    except ValueError as err:  # numpy's LinAlgError: only values given make a design singular
        if not _is_linalg_error(err):
            raise
        _fail(f"numerical failure: {err} (for the values given)", 2)
    if code == 130:  # typer's answer to a KeyboardInterrupt in the command
        _fail("interrupted", 130)
    if isinstance(code, int) and code != 0:
        raise SystemExit(code)


def _file_written(err: OSError) -> str | None:
    """The file being written when ``err`` (which names none: a full disk, ENOSPC) struck.

    A write's error carries no file name; the innermost frame of the writer says which:
    ``stdout`` for click's echo, the ``path`` of :mod:`stagedecouple.io.atomic`'s writers
    (every file the tool writes goes through them).
    """
    frames = []
    tb = err.__traceback__
    while tb is not None:
        frames.append(tb.tb_frame)
        tb = tb.tb_next
    for frame in reversed(frames):
        module = frame.f_globals.get("__name__")
        if module in ("click.utils", "typer._click.utils") and frame.f_code.co_name == "echo":
            return "stdout"
        if module == "stagedecouple.io.atomic" and "path" in frame.f_locals:
            return str(os.fspath(frame.f_locals["path"]))
    return None


def _app_for(args: Sequence[str]) -> typer.Typer:
    """The app with only the command ``args`` run, when they start with its name; else all.

    typer builds every command's options from its signature (about 30 ms for all of
    them) before it parses anything; a run of one command needs its own only, and
    ``--version`` first none (it prints and exits before a command is looked up). The
    root's help, its other options, a name that is no command (click's "did you
    mean") and shell completion (``_STAGEDECOUPLE_COMPLETE``) get every command.
    A copy: :data:`~stagedecouple.cli.common.app` itself is never changed.
    """
    if not args or "_STAGEDECOUPLE_COMPLETE" in os.environ:
        return app
    chosen = [info for info in app.registered_commands if _command_name(info) == args[0]]
    if not chosen and args[0] != "--version":
        return app
    single = copy.copy(app)
    single.registered_commands = chosen
    return single


def _command_name(info: Any) -> str | None:
    """The name typer gives a registered command (its own, else the function's)."""
    if info.name is not None:
        return str(info.name)
    callback = info.callback
    return None if callback is None else typer.main.get_command_name(callback.__name__)


def _is_linalg_error(err: BaseException) -> bool:
    """``err`` is numpy's ``LinAlgError`` (there is none before numpy is imported)."""
    numpy = sys.modules.get("numpy")
    return numpy is not None and isinstance(err, numpy.linalg.LinAlgError)


_UNDERSCORED_NUMBER = re.compile(r"[+-]?[0-9_]*\.?[0-9_]+([eE][+-]?[0-9_]+)?")


def _refuse_underscored_numbers(args: Sequence[str]) -> None:
    """``--cutoff 1_0`` is 10 to Python's float(); to a person it is a typo: refused."""
    for option, token in zip(["", *args], args, strict=False):
        if "_" in token and _UNDERSCORED_NUMBER.fullmatch(token):
            raise InputError(f"{option} {token}: write the number without underscores")


def _fail(message: str, code: int) -> None:
    typer.echo(f"stagedecouple: error: {message}", err=True)
    raise SystemExit(code)
