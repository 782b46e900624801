"""``reproduce``: every figure and table of the paper, and report.html."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stagedecouple.cli.common import (
    ForceOption,
    StageOption,
    _checked,
    _job_count,
    _stage,
    app,
)


@app.command(short_help="Every figure and table of the paper, and report.html.")
def reproduce(
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Results folder.")],
    stage: StageOption = None,
    force: ForceOption = False,
    jobs: Annotated[int, typer.Option("--jobs", help="Worker processes for the sections.",
                                      callback=_checked("--jobs", _job_count))] = 2,
) -> None:
    """Every figure and table of the paper, and report.html, into one folder.

    The sections of the report are computed by --jobs worker processes side by side
    (default 2); report.html embeds every figure, links every CSV beside it and
    states the command that made it.

    Example:

      stagedecouple reproduce --out results --stage tuned.toml
    """
    import shlex
    import time

    from stagedecouple.report.reproduce import reproduce as run_reproduce

    p = _stage(stage)
    start = time.perf_counter()

    def progress(i: int, total: int, what: str) -> None:
        typer.echo(f"[{i}/{total}] {what}  ({time.perf_counter() - start:.1f} s)", err=True)

    command = shlex.join([
        "stagedecouple", "reproduce", "--out", str(out),
        *(["--stage", str(stage)] if stage is not None else []),
        *(["--force"] if force else []), *(["--jobs", str(jobs)] if jobs != 2 else []),
    ])
    source = "Table I" if stage is None else f"{stage} (stage file)"
    result = run_reproduce(p, out, force=force, progress=progress, command=command,
                           stage_source=source, jobs=jobs)
    typer.echo(f"wrote {len(result.files)} files into {result.folder}", err=True)
    typer.echo(result.table2.to_markdown(), nl=False)
