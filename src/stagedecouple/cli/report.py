"""``reproduce``: every figure and table of the paper, and report.html."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stagedecouple.cli.common import (
    ForceOption,
    StageOption,
    _stage,
    app,
)


@app.command(short_help="Every figure and table of the paper, and report.html.")
def reproduce(
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Results folder.")],
    stage: StageOption = None,
    force: ForceOption = False,
) -> None:
    """Every figure and table of the paper, and report.html, into one folder."""
    import time

    from stagedecouple.report.reproduce import reproduce as run_reproduce

    p = _stage(stage)
    start = time.perf_counter()

    def progress(i: int, total: int, what: str) -> None:
        typer.echo(f"[{i}/{total}] {what}  ({time.perf_counter() - start:.1f} s)", err=True)

    result = run_reproduce(p, out, force=force, progress=progress)
    typer.echo(f"wrote {len(result.files)} files into {result.folder}", err=True)
    typer.echo(result.table2.to_markdown(), nl=False)


