"""The commands that read the model alone: ``params``, ``frf``, ``bode``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from stagedecouple.cli.common import (
    CutoffOption,
    DriveOption,
    FilterOrderOption,
    ForceOption,
    FormOption,
    HighOption,
    JsonOption,
    LfxOption,
    LowOption,
    StageOption,
    _check_out_folder,
    _drive,
    _notes,
    _print_json,
    _save_into,
    _stage,
    app,
)
from stagedecouple.drive.drives import ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.loop.frequency import frequency_response
from stagedecouple.model.plant import break_frequency_hz


@app.command(short_help="The stage parameters and derived values (a_cor, a_cog, break frequency).")
def params(stage: StageOption = None, as_json: JsonOption = False) -> None:
    """The stage parameters (SI units) and derived values: a_cor, a_cog, break frequency."""
    p = _stage(stage)
    data: dict[str, Any] = dict(p.to_dict())
    data["pitch_stiffness"] = p.pitch_stiffness
    data["a_cor"] = ratio_for_height(p, 0.0)
    data["a_cog"] = ratio_for_height(p, p.L_g2)
    try:
        data["break_frequency_hz"] = break_frequency_hz(p)
    except InputError as err:  # the stage is valid, it just has no break frequency
        data["break_frequency_hz"] = None
        typer.echo(f"note: {err}", err=True)
    if as_json:
        _print_json(data)
        return
    units = {
        "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
        "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m", "L_fx1": "m",
        "L_fx2": "m", "g": "m/s²", "pitch_stiffness": "N·m/rad  (K_y − M_x2 g L_g2)",
        "a_cor": "    (ratio for L_fx = 0, CoR drive)",
        "a_cog": "    (ratio for L_fx = L_g2, CoG drive)",
        "break_frequency_hz": "Hz  (|g21| of CoR drive = |g21| of CoG drive)",
    }
    for key, value in data.items():
        shown = "–" if value is None else f"{value:.6g}"
        typer.echo(f"{key:<20} {shown:>12} {units[key]}")


@app.command(short_help="The 2×2 frequency response under one drive.")
def frf(
    freq: Annotated[
        list[float],
        typer.Option("--freq", metavar="HZ [HZ ...]", help="Frequencies in Hz."),
    ],
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    as_json: JsonOption = False,
) -> None:
    """The 2×2 frequency response (x_m, θ_y) / (f_x, τ_y) under one drive."""
    p = _stage(stage)
    d = _drive(drive, lfx, cutoff, form, filter_order, low, high)
    _notes(p, d)
    r = frequency_response(p, [d], freq)
    data = r.to_dict()
    if as_json:
        data.pop("label")
        _print_json(data)
        return
    typer.echo(f"# {r.labels[0]}; magnitudes in m/N, rad/N, m/(N·m), rad/(N·m); phases in deg")
    names = ("g11", "g12", "g21", "g22")
    header = "".join(f"{n + ' mag':>12}{n + ' deg':>10}" for n in names)
    typer.echo(f"{'frequency_hz':>12}{header}")
    for k, f in enumerate(r.frequency_hz):
        cells = "".join(
            f"{data[n]['magnitude'][k]:>12.4e}{data[n]['phase_deg'][k]:>10.2f}" for n in names
        )
        typer.echo(f"{f:>12.6g}{cells}")


@app.command(short_help="Figures 6 and 8 of the paper from the model, as PNG and CSV.")
def bode(
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder for PNGs and CSVs.")],
    stage: StageOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    force: ForceOption = False,
) -> None:
    """Fig. 6 (g21 over L_fx) and the model's Fig. 8 (all g_ij), as PNG with CSV beside."""
    from stagedecouple.figures.frequency import figure6, figure8_model, save_figure

    p = _stage(stage)
    _check_out_folder(out, force)
    figures = (("fig6", figure6(p)), ("fig8", figure8_model(p, cutoff_hz=cutoff)))
    written = _save_into(out, force, lambda folder: [
        path for name, (fig, data) in figures for path in save_figure(fig, data, folder, name)])
    for name, _ in figures:
        typer.echo(f"wrote {name}.png and {name}.csv", err=True)
    for path in written:
        typer.echo(str(path))


