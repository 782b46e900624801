"""The command line (typer).

:func:`main` imports the command line (numpy, typer, ...) only when called, so
that Ctrl-C while it loads ends like Ctrl-C at any later moment: the one line
``interrupted`` on stderr and exit code 130, no traceback. Before numpy loads
it limits BLAS to one thread (:mod:`stagedecouple._threads`; the variable
``STAGEDECOUPLE_THREADS`` overrides it), for this process and its sweep workers.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence


def main(argv: Sequence[str] | None = None) -> None:
    """Run the ``stagedecouple`` command line (see :func:`stagedecouple.cli.app.main`)."""
    from stagedecouple._threads import limit_blas_threads

    try:
        limit_blas_threads()
    except ValueError as error:
        sys.stderr.write(f"stagedecouple: error: {error}\n")
        raise SystemExit(2) from None
    try:
        from stagedecouple.cli.app import main as run
    except KeyboardInterrupt:
        sys.stderr.write("stagedecouple: error: interrupted\n")
        raise SystemExit(130) from None
    run(argv)


__all__ = ["main"]
