"""The ``stagedecouple`` command line: parse, call the library, print.

The commands live beside this module, one family a module (model, loop,
experiment, studies, report); importing them registers them on
:data:`~stagedecouple.cli.common.app`. This module runs it.

Start-up (issue 11): the command modules import at the top only what their
options need, a command's library imports are inside the command, and typer's
conversions of option values (pydantic) are built only for values given
(:mod:`stagedecouple.cli._deferred`).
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
from stagedecouple.errors import InputError


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _expand_list_option(argv: Sequence[str], option: str, words: bool = False) -> list[str]:
    """``--freq 1 10 100`` → ``--freq 1 --freq 10 --freq 100`` (click takes one value a flag).

    Numbers follow ``--freq``; with ``words`` any token not starting with ``-``
    follows (metric names). A flag with no value after it is left for click to report.
    """
    def takes(token: str) -> bool:
        return not token.startswith("-") if words else _is_number(token)

    out: list[str] = []
    taking = pending = False
    for token in argv:
        if taking and takes(token):
            out += [option, token]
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


def main(argv: Sequence[str] | None = None) -> None:
    """Run the command line; bad input ends in one line on stderr and exit code 2.

    Ctrl-C (or SIGTERM, or SIGHUP) at any moment ends in the one line ``interrupted`` and
    exit code 130 (typer turns a KeyboardInterrupt inside a command into exit code 130
    silently).
    """
    previous = _on_sigterm_interrupt()
    try:
        _main(argv)
    except KeyboardInterrupt:
        _fail("interrupted", 130)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def _raise_interrupt(signum: int, frame: object) -> None:
    raise KeyboardInterrupt


def _on_sigterm_interrupt() -> dict[int, Any]:
    """SIGTERM (``kill PID``) and SIGHUP (the terminal closed) end a run like Ctrl-C:
    workers stopped, temporary files removed, ``interrupted``, exit 130 (Python's default
    would die at once, leaving a sweep's worker processes computing). The previous
    handlers, to restore afterwards."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    signals = [signal.SIGTERM, *([signal.SIGHUP] if hasattr(signal, "SIGHUP") else [])]
    return {signum: signal.signal(signum, _raise_interrupt) for signum in signals}


def _main(argv: Sequence[str] | None) -> None:
    args = list(sys.argv[1:] if argv is None else argv) or ["--help"]
    command = typer.main.get_command(_app_for(args))
    _defer_coercion(command)
    try:
        _refuse_underscored_numbers(args)
        expanded = _expand_list_option(_expand_list_option(args, "--freq"), "--metric", words=True)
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
    except OSError as err:  # a folder or file that cannot be made or read
        where = f"{err.filename}: " if err.filename else ""
        _fail(f"{where}{err.strerror or err}", 2)
    except ValueError as err:  # numpy's LinAlgError: only values given make a design singular
        if not _is_linalg_error(err):
            raise
        _fail(f"numerical failure: {err} (for the values given)", 2)
    if code == 130:  # typer's answer to a KeyboardInterrupt in the command
        _fail("interrupted", 130)
    if isinstance(code, int) and code != 0:
        raise SystemExit(code)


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


def _defer_coercion(command: Any) -> None:
    """typer's conversions built for the values given only (:mod:`stagedecouple.cli._deferred`);
    with a typer whose internals differ, its own, built up front."""
    try:
        from stagedecouple.cli._deferred import defer_coercion
    except (ImportError, AttributeError):
        return
    defer_coercion(command)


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
