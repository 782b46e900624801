"""typer's conversion of option values, built when a value first arrives.

typer (0.29) converts every option's value through a pydantic ``TypeAdapter``
that it builds, importing pydantic (about 60 ms of ``stagedecouple params``),
before it looks at the value: also for an option left at its default ``None``,
which it then returns unconverted. :func:`defer_coercion` gives every parameter
an :class:`OnFirstValue` instead, which returns ``None`` (``()`` for a list) as
typer does and builds typer's own conversion only for a value: the same values
and the same messages, pydantic loaded only when an option is given one.

This uses typer's internals (``typer._coercion``, ``_TyperParameter._runtime_param``);
:mod:`stagedecouple.cli.app` skips it where they are not there (another typer),
and tests/test_startup.py notices when it no longer applies.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from typer import _click, _coercion, core


@dataclass(frozen=True)
class OnFirstValue(_coercion.RuntimeParam):
    """typer's conversion of one parameter, built by the first value to convert.

    :meth:`~typer._coercion.RuntimeParam.coerce` (inherited, unchanged) returns
    ``None`` or ``()`` before it calls :meth:`_coerce_value`; that builds typer's
    conversion (:func:`typer._coercion.build_runtime_param`), keeps it on the
    parameter for the values after, and converts with it.
    """

    descriptor: _coercion.TypeDescriptor

    def _coerce_value(self, value: Any, param: core._TyperParameter, ctx: _click.Context) -> Any:
        runtime = _coercion.build_runtime_param(self.descriptor)
        param._runtime_param = runtime
        return runtime._coerce_value(value, param=param, ctx=ctx)


def defer_coercion(command: _click.Command) -> None:
    """Give every parameter of ``command`` and of its subcommands, ``--help`` included,
    an :class:`OnFirstValue` in place of a conversion not built yet.

    Examples
    --------
    >>> import typer
    >>> from stagedecouple.cli.common import app
    >>> command = typer.main.get_command(app)
    >>> defer_coercion(command)
    >>> type(command.params[0]._runtime_param).__name__
    'OnFirstValue'
    """
    params = list(command.params)
    help_option = command.get_help_option(_click.Context(command))  # made once, then kept
    if help_option is not None:
        params.append(help_option)
    for param in params:
        if isinstance(param, core._TyperParameter) and getattr(param, "_runtime_param",
                                                                False) is None:
            descriptor = param.type_descriptor
            param._runtime_param = OnFirstValue(descriptor.parameter_info,
                                                descriptor.annotation, descriptor)
    for subcommand in getattr(command, "commands", {}).values():
        defer_coercion(subcommand)
