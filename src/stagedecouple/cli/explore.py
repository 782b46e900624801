"""The command that serves the live explorer: ``explore`` (Bokeh, the optional extra)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import app, checked
from stagedecouple.cli.design import CommandDesign, takes_design
from stagedecouple.errors import InputError


def _port(option: str, value: Any) -> int:
    return _checks.integer(option, value, low=0, high=65535)


@app.command(short_help="A local web app: change a design, see g_ij, the step and forces live.")
@takes_design(whole_file=True)
def explore(
    *,
    design: CommandDesign,
    stage_dir: Annotated[
        Path | None, typer.Option("--stage-dir", metavar="DIR",
                                  help="The only folder the page's stage-file box reads from "
                                       "(and --stage must be in); default the working folder.")
    ] = None,
    port: Annotated[
        int, typer.Option("--port", metavar="N",
                          help="TCP port on 127.0.0.1 (0: any free port).",
                          callback=checked("--port", _port))
    ] = 5006,
    open_browser: Annotated[
        bool, typer.Option("--open", help="Open the page in the system's browser.")
    ] = False,
) -> None:
    """Serve the explorer on 127.0.0.1 only: controls for the drive (kind, heights, cutoff,
    filter order, form), the payload (mass, height), the pole frequency and the stage file;
    live g11…g22 Bode plots, the step test of Fig. 9/10 with its peak θ_y error, and the
    motor forces, all computed by the package (as stagedecouple step computes them).
    The stage file's [drive] and [loop] set the starting values. The page reads stage
    files from --stage-dir only (no link out of it, nothing else on the machine). The
    address printed carries a token made at start: a request without it is refused, so
    another user of this machine cannot connect; at most 8 tabs at once. Ctrl-C stops it.

    Needs the optional extra: pip install 'stagedecouple[explore]'.

    Example:

    \b
      stagedecouple explore --stage tuned.toml --port 5006 --open
    """
    from stagedecouple.explore.stagefiles import stage_folder, stage_name_in

    folder = stage_folder(Path.cwd() if stage_dir is None else stage_dir)
    stage = design.options.stage  # a bad stage file was one line, not an error page later
    name = "" if stage is None else stage_name_in(folder, stage)
    try:
        from stagedecouple.explore.server import serve
    except ImportError as err:
        if (err.name or "").split(".")[0] not in ("bokeh", "tornado"):
            raise
        raise InputError("explore needs Bokeh: pip install 'stagedecouple[explore]'") from None

    def ready(url: str) -> None:
        typer.echo(f"stagedecouple explore: serving {url} (Ctrl-C stops it)", err=True)
        sys.stderr.flush()

    try:
        serve(stage_path=name, port=port, stage_dir=folder, open_browser=open_browser, ready=ready)
    except OSError as err:
        if err.filename is None and err.errno is not None:
            raise InputError(f"--port {port}: {err.strerror}") from None
        raise
