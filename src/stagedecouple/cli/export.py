"""``export``: the sampled controller of a design as second-order sections and C99 code."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from stagedecouple.cli.common import (
    CutoffOption,
    DelaySamplesOption,
    DriveOption,
    FilterOrderOption,
    ForceOption,
    FormOption,
    HighOption,
    JsonOption,
    LfxOption,
    LowOption,
    NominalModelOption,
    PoleHzOption,
    SampleRateOption,
    StageOption,
    _check_out_folder,
    _design,
    _design_drive,
    _loop_settings,
    _notes,
    _print_json,
    _save_into,
    app,
)


@app.command(name="export",
             short_help="Write the sampled controller as second-order sections and C99 code.")
def export_command(
    out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                      help="Folder for controller.json and the C files.")],
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    pole_hz: PoleHzOption = None,
    sample_rate: SampleRateOption = None,
    nominal_model: NominalModelOption = None,
    delay_samples: DelaySamplesOption = None,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Write c1, c2 and the thrust distribution of a design, sampled as the simulation does.

    The design is the stage file's [drive] and [loop] (what `tune --out` writes), or the
    options. The folder gets controller.json (every filter as second-order sections, with
    the sample rate, signals, units, stage and drive) and stagedecouple_controller.h / .c
    (C99, no allocation, no global state; -DSD_REAL=float for a single-precision build).
    A hybrid is written in the one-filter form of Fig. 7(d). The computation delay
    (--delay-samples, [loop] delay_samples) is recorded, not built in: it is the target's.

    Example:

      stagedecouple export --stage tuned.toml --out controller
    """
    from stagedecouple.export.controller import sampled_controller, write_controller

    design = _design(stage)
    p = design.stage
    d = _design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)
    settings = _loop_settings(design, pole_hz, sample_rate, False, nominal_model, delay_samples)
    _notes(p, d)
    _check_out_folder(out, force)
    controller = sampled_controller(p, d, settings)
    written = _save_into(out, force, lambda folder: write_controller(folder, controller))
    for path in written:
        typer.echo(f"wrote {path}", err=True)
    summary: dict[str, Any] = {
        "files": [str(path) for path in written],
        "sample_rate_hz": controller.sample_rate_hz,
        "delay_samples": settings.delay_samples,
        "drive": controller.drive.to_dict(),
        "drive_label": controller.drive.label,
        "sections": {f.name: f.n_sections for f in controller.filters},
    }
    if as_json:
        _print_json(summary)
    else:
        typer.echo(f"{controller.drive.label} at {controller.sample_rate_hz:g} Hz: "
                   + ", ".join(f"{f.name} {f.n_sections} section{'s' * (f.n_sections != 1)}"
                               for f in controller.filters))
