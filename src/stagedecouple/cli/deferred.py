"""How the command line's options are processed and their help printed, through public
hooks of click (as typer carries it) only.

* :func:`defer_coercion`: typer (0.29) converts an option's value through a pydantic
  ``TypeAdapter`` that it builds, importing pydantic (about 60 ms of ``stagedecouple
  params``), the first time the option is processed: also for an option left at its
  default ``None``, which it then returns unconverted. Each parameter's
  ``process_value`` (click's hook, per parameter) is wrapped so that a value not given
  goes straight to the option's callback as typer would hand it on (``None``, ``()`` for
  a list); a value given is converted by typer as before, with its messages.
* :func:`wrap_help_at_spaces`: click wraps help texts at hyphens too, splitting an option
  across two lines (``--sample-`` / ``rate``). The commands get a context whose help
  formatter (click's ``Context.formatter_class``) keeps every hyphen unbreakable.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import typer

NO_BREAK_HYPHEN = "\u2011"
"""What a hyphen is while a help text is wrapped (a character the wrapper never breaks at)."""


def _unbroken(text: str) -> str:
    return text.replace("-", NO_BREAK_HYPHEN)


_Formatter: Any = typer.Context.formatter_class


class AtSpacesFormatter(_Formatter):  # type: ignore[misc]
    """click's help formatter, wrapping lines at spaces only."""

    def write_usage(self, prog: str, args: str = "", prefix: str | None = None) -> None:
        super().write_usage(_unbroken(prog), _unbroken(args), prefix)

    def write_text(self, text: str) -> None:
        super().write_text(_unbroken(text))

    def write_dl(self, rows: Sequence[tuple[str, str]], col_max: int = 30,
                 col_spacing: int = 2) -> None:
        super().write_dl([(_unbroken(a), _unbroken(b)) for a, b in rows], col_max, col_spacing)

    def getvalue(self) -> str:
        return str(super().getvalue()).replace(NO_BREAK_HYPHEN, "-")


class AtSpacesContext(typer.Context):
    """typer's context, its help wrapped by :class:`AtSpacesFormatter`."""

    formatter_class = AtSpacesFormatter


def wrap_help_at_spaces(command: Any) -> None:
    """Give ``command`` and its subcommands the context of :class:`AtSpacesContext`.

    Examples
    --------
    >>> from stagedecouple.cli.common import app
    >>> command = typer.main.get_command(app)
    >>> wrap_help_at_spaces(command)
    >>> command.context_class.__name__
    'AtSpacesContext'
    """
    command.context_class = AtSpacesContext
    for subcommand in getattr(command, "commands", {}).values():
        wrap_help_at_spaces(subcommand)


def defer_coercion(command: Any) -> None:
    """Give every parameter of ``command`` and of its subcommands a ``process_value`` that
    converts a value given only (:mod:`stagedecouple.cli.deferred`).

    Examples
    --------
    >>> from stagedecouple.cli.common import app
    >>> command = typer.main.get_command(app)
    >>> defer_coercion(command)
    >>> command.params[0].process_value.__name__
    'on_value_only'
    """
    params = list(command.params)
    help_option = command.get_help_option(typer.Context(command))  # made once, then kept
    if help_option is not None:
        params.append(help_option)
    for param in params:
        _convert_values_only(param)
    for subcommand in getattr(command, "commands", {}).values():
        defer_coercion(subcommand)


def _convert_values_only(param: Any) -> None:
    process = param.process_value
    if getattr(process, "__name__", "") == "on_value_only":
        return

    def on_value_only(ctx: Any, value: Any) -> Any:
        if value is not None or param.required:
            return process(ctx, value)
        empty = () if param.multiple or param.nargs == -1 else None
        return empty if param.callback is None else param.callback(ctx, param, empty)

    param.process_value = on_value_only
