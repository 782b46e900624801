"""``reproduce``: every figure and table of the paper, and report.html."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from stagedecouple.cli.common import (
    ForceOption,
    JsonOption,
    app,
    checked,
    job_count,
    print_json,
)
from stagedecouple.cli.design import CommandDesign, takes_design


@app.command(short_help="Every figure and table of the paper, and report.html.")
@takes_design()
def reproduce(
    *,
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Results folder.")],
    design: CommandDesign,
    as_json: JsonOption = False,
    force: ForceOption = False,
    jobs: Annotated[int, typer.Option("--jobs", metavar="N",
                                      help="Worker processes for the sections.",
                                      callback=checked("--jobs", job_count))] = 2,
) -> None:
    """Every figure and table of the paper, and report.html, into one folder.

    The sections of the report are computed by --jobs worker processes side by side
    (default 2); report.html embeds every figure, links every CSV beside it and
    states the command that made it. The loop is the paper's (poles at 20 Hz; the step
    tests sampled at 10 kHz, the frequency figures of the continuous model), so there
    are no loop options; Table II is written for both nominal models (suspended and
    rigid axis models of c1, c2) side by side. Prints Table II (suspended) as
    Markdown; --json prints the files too.

    Example:

    \b
      stagedecouple reproduce --out results
    """
    import shlex
    import time

    from stagedecouple.report.reproduce import reproduce as run_reproduce

    p, stage = design.stage, design.options.stage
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
    if as_json:
        print_json({"folder": str(result.folder), "files": [str(f) for f in result.files],
                     "table2": result.table2.to_dict()})
        return
    typer.echo(result.table2.to_markdown(), nl=False)
