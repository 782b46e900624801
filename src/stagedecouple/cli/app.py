"""The ``stagedecouple`` command line: parse, call the library, print.

Every command takes ``--stage FILE`` (a TOML stage file; Table I when absent)
and prints JSON with ``--json``. Bad input of any kind ends in one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import numpy as np
import typer
from typer.exceptions import TyperException

from stagedecouple import _checks
from stagedecouple.drive.drives import Drive, Height, parse_drive, ratio_for_height
from stagedecouple.drive.filters import MAX_ORDER
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import building_folder, check_output_file, check_output_folder
from stagedecouple.io.inputs import check_input_file
from stagedecouple.loop.design import NominalModel
from stagedecouple.loop.design_file import Design, LoopSettings, load_design, save_design
from stagedecouple.loop.frequency import frequency_response
from stagedecouple.loop.timeresp import MAX_DURATION_S
from stagedecouple.model.parameters import STAGE_FILE_LIMIT, StageParameters, load_stage
from stagedecouple.model.plant import break_frequency_hz

if TYPE_CHECKING:  # imported lazily by the commands that use them
    from stagedecouple.experiment.identify import Identification
    from stagedecouple.loop.closed import ClosedLoop
    from stagedecouple.studies.robust import UncertaintySet

app = typer.Typer(
    name="stagedecouple",
    help="CoR/CoG hybrid-driven decoupling of x and pitch for high-precision scan stages.\n\n"
         "Units: SI inside (m, N, kg, rad, s); frequencies in Hz; option names say any other "
         "unit (--step-um, --window-ms, --noise-x-nm). A stage file may carry the design "
         "([drive], [loop]); options override it. Exit 2: bad input; exit 1: an unstable "
         "loop or a fit that did not converge.",
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        from stagedecouple import __version__

        typer.echo(f"stagedecouple {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.",
                                          callback=_version, is_eager=True)] = False,
) -> None:
    """CoR/CoG hybrid-driven decoupling of x and pitch for high-precision scan stages."""

def _checked(option: str, check: Callable[[str, Any], Any]) -> Callable[[Any], Any]:
    """A typer callback running one of :mod:`stagedecouple._checks` on an option's value."""

    def callback(value: Any) -> Any:
        return value if value is None else check(option, value)

    return callback


def _order(option: str, value: Any) -> int:
    return _checks.integer(option, value, low=1, high=MAX_ORDER)


def _chunk_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=100_000)


def _job_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=1024)


def _seed(option: str, value: Any) -> int:
    return _checks.integer(option, value, low=0, high=2**63 - 1)


def _sample_rate(option: str, value: Any) -> float:
    from stagedecouple.loop.closed import sample_rate

    return sample_rate(value, option)


def _step_um(option: str, value: Any) -> float:
    x = _checks.finite(option, value, largest=1e6)
    if x == 0.0:
        raise InputError(f"{option} must not be zero")
    return x


def _period_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=10_000)


def _duration(option: str, value: Any) -> float:
    return _checks.positive(option, value, largest=MAX_DURATION_S)


def _height(option: str, value: str | None) -> Height | None:
    """A height option: metres, or ``cor`` / ``cog``."""
    if value is None:
        return None
    if value.lower() == "cor":
        return "cor"
    if value.lower() == "cog":
        return "cog"
    try:
        number = float(value)
    except ValueError:
        raise InputError(f"{option} must be a height in m, cor or cog, got {value!r}") from None
    return _checks.finite(option, number)


CLI_DRIVE_OPTIONS = {"name": "--drive", "lfx": "--lfx", "low": "--low", "high": "--high",
                     "cutoff_hz": "--cutoff", "filter_order": "--filter-order", "form": "--form"}
"""The option of each :func:`~stagedecouple.drive.drives.parse_drive` parameter, for messages."""


SeedOption = Annotated[
    int, typer.Option("--seed", metavar="N", help="Seed of the random draws, a whole number >= 0.",
                      callback=_checked("--seed", _seed))
]
DurationOption = Annotated[
    float, typer.Option("--duration", metavar="SECONDS", help="Length of the step test, s.",
                        callback=_checked("--duration", _duration))
]
StageOption = Annotated[
    Path | None,
    typer.Option("--stage", metavar="FILE", help="Stage file (TOML, [stage]); default Table I."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
DriveOption = Annotated[
    str | None,
    typer.Option(
        "--drive", metavar="cor|cog|hybrid|exact", help="Thrust distribution; or give --lfx."
    ),
]
LfxOption = Annotated[
    float | None,
    typer.Option("--lfx", metavar="METRES", help="Fixed virtual actuation height above CoR, m.",
                 callback=_checked("--lfx", _checks.finite)),
]
CutoffOption = Annotated[
    float | None,
    typer.Option(
        "--cutoff", metavar="HZ",
        help="Hybrid cutoff in Hz; default the break frequency of g21 of the stage model.",
        callback=_checked("--cutoff", _checks.positive),
    ),
]
FilterOrderOption = Annotated[
    int | None,
    typer.Option("--filter-order", metavar="N", help="Hybrid complementary filter order, 1-4.",
                 callback=_checked("--filter-order", _order)),
]
FormOption = Annotated[
    str | None,
    typer.Option("--form", metavar="c|d", help="Hybrid: Fig. 7(c), or 7(d) (default)."),
]
LowOption = Annotated[
    str | None,
    typer.Option("--low", metavar="METRES|cor|cog",
                 help="Hybrid height below the cutoff, m above the CoR; default the CoR."),
]
HighOption = Annotated[
    str | None,
    typer.Option("--high", metavar="METRES|cor|cog",
                 help="Hybrid height above the cutoff, m above the CoR; default the CoG."),
]
NominalModelOption = Annotated[
    NominalModel | None,
    typer.Option("--nominal-model", metavar="suspended|rigid",
                 help="Axis models c1, c2 are designed on: suspended (default; "
                      "(M_x1+M_x2)s²+C_x1 s+K_x1 and J_hf s²+C_y s+K_y−M_x2 g L_g2) or rigid "
                      "((M_x1+M_x2)s² and J_y s²)."),
]
PlantOption = Annotated[
    Path | None,
    typer.Option("--plant", metavar="FILE",
                 help="Simulate this stage; controllers and drive stay designed on --stage."),
]
PoleHzOption = Annotated[
    float | None, typer.Option("--pole-hz", metavar="HZ", help="Closed-loop poles of c1, c2, Hz.",
                        callback=_checked("--pole-hz", _checks.positive))
]
SampleRateOption = Annotated[
    float | None, typer.Option("--sample-rate", metavar="HZ", help="Sampled loop rate, Hz.",
                        callback=_checked("--sample-rate", _sample_rate))
]


ForceOption = Annotated[
    bool, typer.Option("--force", help="Replace what --out names (only what this tool wrote).")
]


def _stage(path: Path | None, option: str = "--stage") -> StageParameters:
    if path is not None:  # a FIFO would block, a device never end: refused before opening
        check_input_file(path, STAGE_FILE_LIMIT, "stage file", option)
    return StageParameters() if path is None else load_stage(path)


def _design(path: Path | None) -> Design:
    """The stage file with its ``[drive]`` and ``[loop]`` (Table I and nothing else by default)."""
    if path is None:
        return Design(StageParameters())
    check_input_file(path, STAGE_FILE_LIMIT, "stage file", "--stage")
    return load_design(path)


def _design_drive(
    design: Design, name: str | None, lfx: float | None, cutoff: float | None,
    form: str | None, filter_order: int | None, low: str | None, high: str | None,
) -> Drive:
    """The drive the options name, or the design file's ``[drive]`` when they name none."""
    if name is None and lfx is None and design.drive is not None:
        options = (("--cutoff", cutoff), ("--form", form), ("--low", low), ("--high", high),
                   ("--filter-order", filter_order))
        given = [option for option, value in options if value is not None]
        if given:
            raise InputError(f"{given[0]} needs --drive hybrid (the stage file's [drive] is "
                             f"used as it is when no drive is given)")
        return design.drive
    if name is None and lfx is None:
        raise InputError("give --drive (cor, cog, hybrid, exact) or --lfx, or a stage file "
                         "with a [drive] table")
    return _drive(name, lfx, cutoff, form, filter_order, low, high)


def _loop_settings(design: Design, pole_hz: float | None, sample_rate: float | None,
                   continuous: bool, nominal_model: NominalModel | None) -> LoopSettings:
    """The loop the options give, the stage file's ``[loop]`` filling what they leave out."""
    base = design.loop or LoopSettings()
    if continuous and sample_rate is not None:
        raise InputError("give --sample-rate or --continuous, not both")
    rate = None if continuous else (sample_rate if sample_rate is not None
                                    else base.sample_rate_hz)
    return LoopSettings(base.pole_hz if pole_hz is None else pole_hz, rate,
                        nominal_model or base.nominal_model)


def _drive(
    name: str | None, lfx: float | None, cutoff: float | None = None, form: str | None = None,
    filter_order: int | None = None, low: str | None = None, high: str | None = None,
) -> Drive:
    return parse_drive(name, lfx=lfx, low=_height("--low", low), high=_height("--high", high),
                       cutoff_hz=cutoff, filter_order=filter_order, form=form,
                       options=CLI_DRIVE_OPTIONS)


def _check_out_folder(out: Path | None, force: bool) -> None:
    if out is not None:
        check_output_folder(out, force)


def _save_into(out: Path, force: bool, save: Callable[[Path], list[Path]]) -> list[Path]:
    """Build the folder ``out`` whole through ``save(folder)``; the paths as they now are."""
    with building_folder(out, force) as folder:
        written = save(folder)
    return [out / path.relative_to(folder) for path in written]


def _on_plant(
    params: StageParameters, drive: Drive, settings: LoopSettings, plant: Path | None
) -> tuple[StageParameters, Drive, Any]:
    """What runs: (true stage, drive, controllers). With ``--plant``, the drive and the
    controllers are designed on ``params`` and run on that stage; else all is ``params``."""
    if plant is None:
        return params, drive, None
    from stagedecouple.loop.design import design_axis_controllers
    from stagedecouple.studies.robust import implemented

    controllers = design_axis_controllers(params, settings.pole_hz,
                                          nominal_model=settings.nominal_model)
    return _stage(plant, "--plant"), implemented(drive, params), controllers


def _closed_loop(params: StageParameters, drive: Drive, settings: LoopSettings,
                 plant: Path | None) -> ClosedLoop:
    """The loop designed on ``params``; with ``--plant``, run on that stage instead."""
    from stagedecouple.loop.closed import closed_loop

    true, drive_run, controllers = _on_plant(params, drive, settings, plant)
    return closed_loop(true, drive_run, controllers=controllers, pole_hz=settings.pole_hz,
                       sample_rate_hz=settings.sample_rate_hz,
                       nominal_model=settings.nominal_model)


def _notes(params: StageParameters, drive: Drive) -> None:
    for note in drive.split_notes(params):
        typer.echo(f"note: {note}", err=True)


def _text(value: Any) -> str:
    """A value of a JSON result as text: numbers to 4 digits, dicts as ``key value, …``."""
    if value is None:
        return "–"
    if isinstance(value, dict):
        return ", ".join(f"{k} {_text(v)}" for k, v in value.items())
    return f"{value:.4g}" if isinstance(value, float) else str(value)


def _print_json(data: Any) -> None:
    typer.echo(json.dumps(data, indent=2))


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


@app.command(short_help="The step test of Figures 9 and 10 through the closed loop.")
def step(
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    step_um: Annotated[float, typer.Option("--step-um", help="Step in x*, µm.",
                                           callback=_checked("--step-um", _step_um))] = 100.0,
    pole_hz: PoleHzOption = None,
    sample_rate: SampleRateOption = None,
    continuous: Annotated[
        bool, typer.Option("--continuous", help="Simulate the continuous-time loop instead.")
    ] = False,
    duration: DurationOption = 0.4,
    nominal_model: NominalModelOption = None,
    plant: PlantOption = None,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR", help="Write step.png and step.csv (signals) here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """The step test of Fig. 9/10: a step in x*, θ_y* = 0, through the closed loop."""
    from stagedecouple.figures.frequency import save_figure
    from stagedecouple.figures.step import step_figure
    from stagedecouple.loop.timeresp import step_response

    design = _design(stage)
    p = design.stage
    d = _design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)
    settings = _loop_settings(design, pole_hz, sample_rate, continuous, nominal_model)
    _notes(p, d)
    _check_out_folder(out, force)
    loop = _closed_loop(p, d, settings, plant)
    stability = loop.stability()
    if not stability.stable or stability.badly_damped:
        typer.echo(f"warning: the closed loop is {stability.describe()}", err=True)
    r = step_response(loop, step_m=step_um * 1e-6, duration_s=duration,
                      output_rate_hz=settings.sample_rate_hz or 10e3)
    if out is not None:
        fig, data = step_figure(r)
        for path in _save_into(out, force, lambda folder: save_figure(fig, data, folder, "step")):
            typer.echo(f"wrote {path}", err=True)
    data_out: dict[str, Any] = {
        "drive": d.resolved(p).to_dict(),
        "drive_label": d.label,
        "nominal_model": settings.nominal_model,
        "pole_hz": settings.pole_hz,
        "plant": None if plant is None else str(plant),
        "sampled": loop.sampled,
        "sample_rate_hz": settings.sample_rate_hz,
        "loop": stability.describe(),
        **r.metrics.to_dict(),
    }
    if as_json:
        _print_json(data_out)
    else:
        for key, value in data_out.items():
            typer.echo(f"{key:<24} {_text(value)}")
    if not stability.stable:
        raise typer.Exit(1)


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


@app.command(short_help="Measure the plant FRF in the virtual closed-loop experiment.")
def measure(
    out: Annotated[Path, typer.Option("--out", metavar="FILE.csv", help="FRF file to write.")],
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    nominal_model: NominalModelOption = None,
    noise_x_nm: Annotated[
        float, typer.Option("--noise-x-nm", help="Sensor noise on x_m, nm RMS.",
                            callback=_checked("--noise-x-nm", _checks.non_negative))
    ] = 1.0,
    noise_theta_urad: Annotated[
        float, typer.Option("--noise-theta-urad", help="Sensor noise on θ_y, µrad RMS.",
                            callback=_checked("--noise-theta-urad", _checks.non_negative))
    ] = 0.1,
    seed: SeedOption = 0,
    periods: Annotated[int, typer.Option("--periods", help="Periods averaged.",
                                         callback=_checked("--periods", _period_count))] = 4,
    f_min: Annotated[float, typer.Option("--f-min", metavar="HZ", help="Band start, Hz.")] = 1.0,
    f_max: Annotated[float, typer.Option("--f-max", metavar="HZ", help="Band end, Hz.")] = 1000.0,
    resolution: Annotated[
        float, typer.Option("--resolution", metavar="HZ", help="Line spacing, Hz.")
    ] = 1.0,
    log_lines: Annotated[
        bool, typer.Option("--log-lines", help="Quasi-logarithmic line spacing.")
    ] = False,
    pole_hz: PoleHzOption = None,
    plant: PlantOption = None,
    force: ForceOption = False,
) -> None:
    """Measure the 2×2 plant FRF in closed loop (multisine, sensor noise) into a CSV file.

    An existing file is replaced only with ``--force``; a device or FIFO (``/dev/null``,
    a named pipe) is written into, like ``> FILE`` in a shell.
    """
    from stagedecouple.experiment.frf import write_frf
    from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf

    design = _design(stage)
    p = design.stage
    d = _design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)
    loop = _loop_settings(design, pole_hz, None, False, nominal_model)
    _notes(p, d)
    check_output_file(out, force)
    settings = MeasurementSettings(
        f_min_hz=f_min, f_max_hz=f_max, resolution_hz=resolution,
        spacing="log" if log_lines else "linear", periods=periods,
        noise_x_m=noise_x_nm * 1e-9, noise_theta_rad=noise_theta_urad * 1e-6, seed=seed,
    )
    true, drive_run, controllers = _on_plant(p, d, loop, plant)
    frf_data = measure_frf(true, drive_run, settings, controllers, pole_hz=loop.pole_hz,
                           nominal_model=loop.nominal_model)
    write_frf(frf_data, out)
    coherence = frf_data.coherence
    worst = "" if coherence is None else (
        f"; lowest coherence g11 {coherence[0, 0].min():.3f}, g22 {coherence[1, 1].min():.3f}"
    )
    typer.echo(f"wrote {out}: {frf_data.frequency_hz.size} lines, drive {d.label}{worst}", err=True)


@app.command(short_help="Evaluate a grid of designs, locally or on a dask cluster.")
def sweep(
    out: Annotated[Path, typer.Option("--out", metavar="FILE", help="Table to write.")],
    vary: Annotated[
        list[str],
        typer.Option("--vary", metavar="NAME=START:STOP:COUNT",
                     help="A swept axis (repeat for more): a stage parameter, cutoff, lfx, "
                          "low, high, payload_kg or pole_hz; add :log for log spacing."),
    ],
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    nominal_model: NominalModelOption = None,
    metric: Annotated[
        list[str] | None,
        typer.Option("--metric", metavar="NAME [NAME ...]",
                     help="Metrics: peak_theta_error_urad (default), x_final_um, "
                          "x_overshoot_percent, settling_time_s, peak_f_x1_n, peak_f_x2_n, "
                          "peak_motor_force_n (the larger of the two), peak_torque_nm, "
                          "peak_g21_rad_per_n."),
    ] = None,
    payload_height: Annotated[
        float, typer.Option("--payload-height", metavar="METRES", help="Payload CoG above CoR, m.",
                            callback=_checked("--payload-height", _checks.finite))
    ] = 0.0,
    pole_hz: PoleHzOption = None,
    sample_rate: SampleRateOption = None,
    continuous: Annotated[
        bool, typer.Option("--continuous", help="Continuous-time loops instead.")
    ] = False,
    duration: DurationOption = 0.4,
    chunk: Annotated[int, typer.Option("--chunk", help="Designs a chunk.",
                                       callback=_checked("--chunk", _chunk_count))] = 500,
    jobs: Annotated[int, typer.Option("--jobs", help="Local worker processes.",
                                      callback=_checked("--jobs", _job_count))] = 1,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", metavar="ADDRESS", help="dask.distributed scheduler."),
    ] = None,
    csv_out: Annotated[bool, typer.Option("--csv", help="Write CSV instead of Parquet.")] = False,
    resume: Annotated[bool, typer.Option("--resume", help="Continue an interrupted sweep.")
                      ] = False,
    force: Annotated[bool, typer.Option("--force", help="Replace an existing table (and plot)."
                                        )] = False,
    plot: Annotated[
        str | None,
        typer.Option("--plot", metavar="METRIC", help="Also plot it: <out>_<METRIC>.png."),
    ] = None,
    plot_axes: Annotated[
        str | None, typer.Option("--plot-axes", metavar="A,B", help="Axes of the plot.")
    ] = None,
    as_json: JsonOption = False,
) -> None:
    """Evaluate every design of a grid; chunks are written as they finish and can resume."""
    import time

    from rich.console import Console
    from rich.progress import (
        BarColumn,
        Progress,
        TaskID,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from stagedecouple.studies.sweep import SweepSpec, parse_axis, read_table, run_sweep

    axes = tuple(parse_axis(v) for v in vary)
    names = {a.name for a in axes}
    if drive is None and lfx is None and "lfx" in names:  # an lfx axis sweeps fixed heights
        lfx = 0.0
    design = _design(stage)
    if drive is None and lfx is None and design.drive is None:
        drive = "hybrid"  # the sweep's default base drive
    base = _design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)
    loop = _loop_settings(design, pole_hz, sample_rate, continuous, nominal_model)
    spec = SweepSpec(
        axes, tuple(metric or ("peak_theta_error_urad",)), design.stage, base,
        pole_hz=loop.pole_hz, nominal_model=loop.nominal_model, payload_height_m=payload_height,
        sample_rate_hz=loop.sample_rate_hz, duration_s=duration, chunk_size=chunk,
    )
    if plot is not None and plot not in spec.metrics:
        raise InputError(f"--plot {plot}: not one of the metrics of this sweep")
    for suffix in (".png", ".csv") if plot is not None else ():
        check_output_file(out.parent / f"{out.stem}_{plot}{suffix}", force, "--plot")
    start = time.perf_counter()
    bar = Progress(TextColumn("sweep"), BarColumn(), TextColumn("{task.completed}/{task.total}"
                   " chunks"), TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                   console=Console(stderr=True))
    task: list[TaskID] = []

    def progress(done: int, total: int) -> None:  # the bar starts once the checks have passed
        if not task:
            bar.start()
            task.append(bar.add_task("sweep", total=total))
        bar.update(task[0], completed=done, total=total)

    try:
        result = run_sweep(spec, out, fmt="csv" if csv_out else "parquet", jobs=jobs,
                           scheduler=scheduler, resume=resume, force=force, progress=progress)
    finally:
        if task:
            bar.stop()
    typer.echo(f"wrote {result.designs} designs to {out} in {time.perf_counter() - start:.1f} s "
               f"({result.chunks_reused} chunks found done)", err=True)
    if plot is not None:
        from stagedecouple.figures.frequency import save_figure  # matplotlib only for --plot
        from stagedecouple.figures.sweep import sweep_figure

        fig, data = sweep_figure(read_table(out), axes, plot,
                                 plot_axes.split(",") if plot_axes else None)
        for path in save_figure(fig, data, out.parent, f"{out.stem}_{plot}"):
            typer.echo(f"wrote {path}", err=True)
    if as_json:
        _print_json(result.to_dict())


# --- identify and tune commands (issue 4) ---------------------------------------

IDENTIFIED_KEYS = ("M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y", "L_m", "L_g2")
"""The nine Table I parameters that ``identify`` reports (fitted or known)."""
_IDENTIFIED_UNITS = {
    "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
    "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m",
}
FrfFileOption = Annotated[
    Path,
    typer.Option("--frf", metavar="FILE.csv", help="Measured FRF file (CSV, as measure writes)."),
]
ForceLfxOption = Annotated[
    bool, typer.Option("--force-lfx", help="Let --lfx replace the FRF file's own # L_fx.")
]
MeasuredLfxOption = Annotated[
    float | None,
    typer.Option(
        "--lfx", metavar="METRES",
        help="Virtual height of f_x while measuring, m; default the FRF file's '# L_fx =' line.",
    ),
]


def _check_measured_lfx(frf_file: Path, file_lfx: float | None, lfx: float | None,
                        force_lfx: bool = False) -> None:
    """The virtual height of a measurement must come from --lfx or the FRF file, not both."""
    if lfx is not None and not np.isfinite(lfx):
        raise InputError(f"--lfx must be a finite height in m, got {lfx!r}")
    if lfx is not None and file_lfx is not None and lfx != file_lfx and not force_lfx:
        raise InputError(
            f"--lfx {lfx!r} contradicts {frf_file}'s '# L_fx = {file_lfx!r}' (the height it was "
            f"measured at); leave out --lfx, or add --force-lfx if the file is wrong")
    if lfx is None and file_lfx is None:
        raise InputError(
            f"{frf_file}: no '# L_fx = <metres>' line; give the virtual height at which f_x "
            f"was applied while measuring with --lfx METRES"
        )


def _fit_progress(evaluations: int, cost: float) -> None:
    typer.echo(f"fit: {evaluations} evaluations, cost {cost:.4g}", err=True)


def _identify_frf(
    frf_file: Path, stage: Path | None, lfx: float | None, fit: str | None = None,
    force_lfx: bool = False,
) -> Identification:
    """Read the FRF file, fit the stage with progress on stderr, and say how the fit ended."""
    from stagedecouple.experiment.frf import FRF_FILE_LIMIT, read_frf
    from stagedecouple.experiment.identify import identify

    known = _stage(stage)
    check_input_file(frf_file, FRF_FILE_LIMIT, "FRF file", "--frf")
    measured = read_frf(frf_file)
    _check_measured_lfx(frf_file, measured.L_fx, lfx, force_lfx)
    result = identify(measured, known, fit=fit, L_fx=lfx, progress=_fit_progress)
    if result.converged:
        typer.echo(f"fit: converged after {result.evaluations} evaluations, residual "
                   f"{result.residual:.3g}", err=True)
    else:
        typer.echo(f"warning: the fit did not converge after {result.evaluations} "
                   f"evaluations: {result.message}", err=True)
    return result


@app.command(name="identify", short_help="Fit the stage parameters to a measured FRF file.")
def identify_command(
    frf_file: FrfFileOption,
    stage: StageOption = None,
    lfx: MeasuredLfxOption = None,
    force_lfx: ForceLfxOption = False,
    fit: Annotated[
        str | None,
        typer.Option("--fit", metavar="NAMES",
                     help="Parameters to fit, comma separated; default "
                          "M_x1,C_x1,K_x1,J_y,C_y,K_y,L_m,L_g2 (M_x2, g, L_fx1, L_fx2 known)."),
    ] = None,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.toml",
                     help="Write the fitted stage as a complete stage file."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """Fit the stage parameters to a measured FRF (exit 1 if the fit does not converge).

    The stage file gives the known values (M_x2, g, L_fx1, L_fx2) and the start of the fit.
    With --out, the fitted stage is written (motor heights and g included), also when the
    fit did not converge (the exit code says so).
    """
    if out is not None:
        check_output_file(out, force)
    result = _identify_frf(frf_file, stage, lfx, fit, force_lfx)
    if out is not None:
        save_design(out, result.parameters)
        typer.echo(f"wrote {out}", err=True)
    p = result.parameters
    data = result.to_dict()
    data["parameters"] = {name: getattr(p, name) for name in IDENTIFIED_KEYS}
    if as_json:
        _print_json(data)
    else:
        typer.echo(f"# {frf_file} at L_fx = {result.L_fx:g} m; fitted {', '.join(result.fitted)}")
        typer.echo(f"{'parameter':<10} {'value':>12} {'std. error':>11} {'relative':>10}  unit")
        for name in IDENTIFIED_KEYS:
            value = getattr(p, name)
            se = result.standard_errors.get(name)
            if se is None:
                se_text, rel_text = "known", ""
            elif not np.isfinite(se):
                se_text, rel_text = "–", "–"
            else:
                se_text = f"{se:.3g}"
                rel_text = f"{100.0 * se / abs(value):.3g} %" if value != 0.0 else "–"
            typer.echo(f"{name:<10} {value:>12.6g} {se_text:>11} {rel_text:>10}  "
                       f"{_IDENTIFIED_UNITS[name]}")
        brk = result.break_frequency_hz
        typer.echo(f"{'residual':<18} {result.residual:.4g}  (RMS weighted log error)")
        typer.echo(f"{'break_frequency_hz':<18} {'–' if brk is None else f'{brk:.6g}'}")
        typer.echo(f"{'converged':<18} {'yes' if result.converged else 'no'}")
    if not result.converged:
        raise typer.Exit(1)


@app.command(name="tune", short_help="Identify the stage from a measured FRF, tune the hybrid.")
def tune_command(
    frf_file: FrfFileOption,
    stage: StageOption = None,
    lfx: MeasuredLfxOption = None,
    force_lfx: ForceLfxOption = False,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.toml",
                     help="Write the fitted stage with the tuned hybrid as [drive] and [loop]; "
                          "then `step --stage FILE` runs it."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """Identify the stage from a measured FRF and tune the hybrid drive (exit 1 if no fit).

    Prints a_cor, a_cog, the cutoff (break frequency of g21) and the fitted CoG height.
    """
    from stagedecouple.experiment.identify import tune

    if out is not None:
        check_output_file(out, force)
    result = _identify_frf(frf_file, stage, lfx, force_lfx=force_lfx)
    try:
        tuning = tune(result)
    except InputError as err:
        if result.converged:
            raise
        typer.echo(f"stagedecouple: cannot tune the unconverged fit: {err}", err=True)
        raise typer.Exit(1) from None
    tuned = tuning.drive().resolved(result.parameters)
    data: dict[str, Any] = {**tuning.to_dict(), "drive": tuned.to_dict(),
                            "converged": result.converged}
    if out is not None and result.converged:
        save_design(out, result.parameters, tuned, LoopSettings())
        typer.echo(f"wrote {out}", err=True)
    if as_json:
        _print_json(data)
    else:
        notes = {
            "a_cor": "    (thrust ratio for L_fx = 0, CoR drive)",
            "a_cog": "    (thrust ratio for L_fx = L_g2, CoG drive)",
            "cutoff_hz": "Hz  (break frequency of g21 of the fitted stage)",
            "L_g2": "m   (fitted CoG height)",
        }
        for key, note in notes.items():
            typer.echo(f"{key:<10} {data[key]:>12.6g} {note}")
        typer.echo(f"{'drive':<10} {tuned.label}")
        typer.echo(f"{'converged':<10} {'yes' if result.converged else 'no'}")
    if not result.converged:
        raise typer.Exit(1)


# --- robust and optimize commands (issue 5) -------------------------------------

ToleranceOption = Annotated[
    float,
    typer.Option("--tolerance", metavar="REL",
                 help="Relative tolerance on every stage parameter, not g (0.1 = ±10 %)."),
]
TolOption = Annotated[
    list[str] | None,
    typer.Option("--tol", metavar="NAME=REL",
                 help="Tolerance of one parameter, overriding --tolerance (repeat; 0 = known)."),
]
PayloadShiftOption = Annotated[
    float,
    typer.Option("--payload-shift", metavar="REL",
                 help="A payload that moves the CoG by ± this fraction of L_g2 (0: none)."),
]
SamplesOption = Annotated[
    int, typer.Option("--samples", metavar="N", help="Monte Carlo draws.")
]


def _uncertainty(
    p: StageParameters, tolerance: float, tol: list[str] | None, payload_shift: float
) -> UncertaintySet:
    """The uncertainty set of --tolerance, --tol NAME=REL and --payload-shift."""
    from stagedecouple.studies.robust import PayloadRange, UncertaintySet

    if not (np.isfinite(tolerance) and 0.0 <= tolerance < 1.0):
        raise InputError(f"--tolerance must be in [0, 1), got {tolerance!r}")
    relative = dict(UncertaintySet.uniform(tolerance).relative)  # the stage's, not g
    for item in tol or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep or not name:
            raise InputError(f"--tol {item!r}: give NAME=REL, e.g. --tol L_g2=0.2")
        try:
            rel = float(value)
        except ValueError:
            raise InputError(f"--tol {item!r}: the tolerance of {name} must be a number") from None
        if name not in relative:
            UncertaintySet({name: rel})  # raises, naming the parameter (and a close match)
        relative[name] = rel
    if not (np.isfinite(payload_shift) and 0.0 <= payload_shift < 1.0):
        raise InputError(f"--payload-shift must be in [0, 1), got {payload_shift!r}")
    payload = PayloadRange.cog_shift(p, payload_shift) if payload_shift > 0.0 else None
    return UncertaintySet({k: v for k, v in relative.items() if v != 0.0}, payload)


def _evaluation(loop: LoopSettings) -> Any:
    """The robustness study's settings for a sampled loop (it has no continuous form)."""
    from stagedecouple.studies.robust import EvaluationSettings

    if loop.sample_rate_hz is None:
        raise InputError("the robustness study runs the sampled loop; the stage file's [loop] "
                         "says continuous = true (give --sample-rate)")
    return EvaluationSettings(sample_rate_hz=loop.sample_rate_hz, pole_hz=loop.pole_hz,
                              nominal_model=loop.nominal_model)


def _check_samples(samples: int) -> None:
    if samples < 1:
        raise InputError(f"--samples must be at least 1, got {samples}")


def _elapsed_echo() -> Callable[[str], None]:
    import time

    start = time.perf_counter()

    def say(message: str) -> None:
        typer.echo(f"[{time.perf_counter() - start:6.1f} s] {message}", err=True)

    return say


def _shown(value: Any) -> str:
    if value is None:
        return "unstable"
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@app.command(name="robust", short_help="Monte Carlo and worst case of one drive, model error.")
def robust_command(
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
    tolerance: ToleranceOption = 0.1,
    tol: TolOption = None,
    payload_shift: PayloadShiftOption = 0.2,
    samples: SamplesOption = 200,
    seed: SeedOption = 0,
    as_json: JsonOption = False,
) -> None:
    """One drive tuned on the stage model, tested on uncertain true stages (step test).

    Default uncertainty: ±10 % on every parameter and a payload moving the CoG by ±20 %.
    Reports the nominal peak θ_y error, Monte Carlo statistics and the worst case found
    (corners plus a local search); exit 1 if a stage of the set makes the loop unstable.
    """
    from stagedecouple.studies.robust import evaluate_drive, implemented

    design = _design(stage)
    p = design.stage
    d = _design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)
    loop = _loop_settings(design, pole_hz, sample_rate, False, nominal_model)
    evaluation = _evaluation(loop)
    _notes(p, d)
    _check_samples(samples)
    u = _uncertainty(p, tolerance, tol, payload_shift)
    say = _elapsed_echo()
    say(f"robust: {implemented(d, p).label} on {samples} stages, {u.dimension} uncertain "
        f"coordinates")
    r = evaluate_drive(d, p, u, n_samples=samples, seed=seed, settings=evaluation)
    say(f"robust: worst case after {r.worst.n_evaluations} more step tests")
    data: dict[str, Any] = {"drive": d.resolved(p).to_dict(), "drive_label": r.label,
                            "nominal_model": loop.nominal_model, "pole_hz": loop.pole_hz,
                            "uncertainty": u.to_dict(), "n_samples": samples, "seed": seed,
                            **r.to_dict()}
    data.pop("label")
    if as_json:
        _print_json(data)
    else:
        mc = data["monte_carlo"]["peak_theta_error_urad"]
        rows = {
            "drive": r.label,
            "nominal_peak_theta_urad": data["nominal_peak_theta_error_urad"],
            "nominal_peak_force_n": ", ".join(
                f"{k} {v:.4g}" for k, v in data["nominal_peak_force_n"].items()),
            "mc_mean_peak_theta_urad": mc["mean"],
            "mc_p95_peak_theta_urad": mc["p95"],
            "mc_max_peak_theta_urad": mc["max"],
            "mc_fraction_unstable": r.fraction_unstable,
            "worst_case_peak_theta_urad": data["worst_case"]["peak_theta_error_urad"],
            "worst_case_found_by": r.worst.source,
            "nominal_peak_g21_rad_per_n": r.nominal_g21_peak,
            "mc_max_peak_g21_rad_per_n": r.g21.max,
        }
        for key, value in rows.items():
            typer.echo(f"{key:<28} {_shown(value)}")
        worst = ", ".join(f"{k} {v:+.2f}" for k, v in r.worst.point.items() if v != 0.0)
        typer.echo(f"{'worst_case_point':<28} {worst or 'nominal'}")
    if not r.worst.stable:
        raise typer.Exit(1)


@app.command(name="optimize", short_help="Robust hybrid design, compared with the other drives.")
def optimize_command(
    stage: StageOption = None,
    tolerance: ToleranceOption = 0.1,
    tol: TolOption = None,
    payload_shift: PayloadShiftOption = 0.2,
    force_limit: Annotated[
        float, typer.Option("--force-limit", metavar="NEWTONS",
                            help="Peak force of each x motor in the nominal step test, N.",
                            callback=_checked("--force-limit", _checks.positive))
    ] = 50.0,
    pole_hz: PoleHzOption = None,
    sample_rate: SampleRateOption = None,
    nominal_model: NominalModelOption = None,
    samples: SamplesOption = 200,
    seed: SeedOption = 0,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR",
                     help="Write comparison.csv, comparison.md, robustness.png/.csv here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """Design the hybrid (cutoff, filter order, heights) for the worst case, and compare.

    The table: CoR, CoG, the paper's hybrid (cutoff at the break frequency, heights 0 and
    L_g2), the robust hybrid and the exact drive; nominal, Monte Carlo and worst case.
    """
    from stagedecouple.figures.frequency import save_figure
    from stagedecouple.figures.robust import comparison_figure
    from stagedecouple.io.atomic import write_text_atomic
    from stagedecouple.studies.robust_design import compare_drives

    design = _design(stage)
    p = design.stage
    _check_samples(samples)
    loop = _loop_settings(design, pole_hz, sample_rate, False, nominal_model)
    evaluation = _evaluation(loop)
    _check_out_folder(out, force)
    u = _uncertainty(p, tolerance, tol, payload_shift)
    say = _elapsed_echo()
    comparison = compare_drives(p, u, n_samples=samples, seed=seed, force_limit_n=force_limit,
                                evaluation=evaluation, progress=say)
    written: list[Path] = []
    if out is not None:
        fig, fig_data = comparison_figure(comparison)

        def save(folder: Path) -> list[Path]:
            return [write_text_atomic(folder / "comparison.csv", comparison.to_csv()),
                    write_text_atomic(folder / "comparison.md", comparison.to_markdown()),
                    *save_figure(fig, fig_data, folder, "robustness")]

        written = _save_into(out, force, save)
        for path in written:
            typer.echo(f"wrote {path}", err=True)
    say("optimize: done")
    if as_json:
        data = {"nominal_model": loop.nominal_model, "pole_hz": loop.pole_hz,
                **comparison.to_dict()}
        data["files"] = [str(path) for path in written]
        _print_json(data)
    else:
        typer.echo(comparison.to_markdown(), nl=False)


# --- scan command (issue 5) ------------------------------------------------------


@app.command(short_help="The scan test: a jerk-limited scan with feedforward; MA and MSD.")
def scan(
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    all_drives: Annotated[
        bool, typer.Option("--all-drives", help="Run CoR, CoG, hybrid and exact side by side.")
    ] = False,
    distance_mm: Annotated[
        float, typer.Option("--distance-mm", help="Length of the move, mm.")
    ] = 2.0,
    velocity_mm_s: Annotated[
        float, typer.Option("--velocity-mm-s", help="Scan velocity, mm/s.")
    ] = 20.0,
    acceleration: Annotated[
        float, typer.Option("--acceleration", metavar="M/S2", help="Acceleration bound, m/s².")
    ] = 2.0,
    jerk: Annotated[
        float, typer.Option("--jerk", metavar="M/S3", help="Jerk bound, m/s³.")
    ] = 400.0,
    window_ms: Annotated[
        float, typer.Option("--window-ms", help="Exposure window for MA and MSD, ms.")
    ] = 10.0,
    feedforward: Annotated[
        str, typer.Option("--feedforward", metavar="model|mass|none",
                          help="Feedforward at f_x*: nominal x model inverse, mass, or none.")
    ] = "model",
    pole_hz: PoleHzOption = None,
    sample_rate: SampleRateOption = None,
    nominal_model: NominalModelOption = None,
    plant: PlantOption = None,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR",
                     help="Write scan.png/.csv, scan_metrics.png/.csv and the signals here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """The scan test: MA/MSD of the x and θ_y errors over the exposure window while scanning.

    With ``--all-drives`` the JSON is a list, one object a drive; otherwise one object.
    """
    from stagedecouple.figures.frequency import FigureData, save_figure, unique_slugs
    from stagedecouple.figures.scan import scan_figure, scan_metrics_figure
    from stagedecouple.studies.scan import (
        COMPARED_DRIVES,
        FEEDFORWARD_MODES,
        ScanProfile,
        scan_tests,
    )

    design = _design(stage)
    p = design.stage
    loop = _loop_settings(design, pole_hz, sample_rate, False, nominal_model)
    rate = loop.sample_rate_hz or 10e3
    if all_drives:
        if any(v is not None for v in (drive, lfx, cutoff, filter_order, form, low, high)):
            raise InputError("--all-drives runs its own drives; leave out --drive, --lfx, "
                             "--cutoff, --low, --high, --filter-order and --form")
        drives: list[Drive] = list(COMPARED_DRIVES)
    else:
        drives = [_design_drive(design, drive, lfx, cutoff, form, filter_order, low, high)]
        _notes(p, drives[0])
    if feedforward not in FEEDFORWARD_MODES:
        raise InputError(f"--feedforward must be one of {', '.join(FEEDFORWARD_MODES)}, "
                         f"got {feedforward!r}")
    _check_out_folder(out, force)
    for flag, value in (("--distance-mm", distance_mm), ("--velocity-mm-s", velocity_mm_s),
                        ("--acceleration", acceleration), ("--jerk", jerk),
                        ("--window-ms", window_ms)):
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{flag} must be positive and finite, got {value!r}")
    profile = ScanProfile(distance_m=distance_mm * 1e-3, velocity_m_s=velocity_mm_s * 1e-3,
                          acceleration_m_s2=acceleration, jerk_m_s3=jerk)
    mode: Any = feedforward
    runs = [_on_plant(p, d, loop, plant) for d in drives]
    results = [
        scan_tests(true, [drive_run], profile, sample_rate_hz=rate, feedforward=mode,
                   exposure_window_s=window_ms * 1e-3, controllers=controllers,
                   pole_hz=loop.pole_hz, feedforward_params=p,
                   nominal_model=loop.nominal_model)[0]
        for true, drive_run, controllers in runs
    ]
    if out is not None:
        def save(folder: Path) -> list[Path]:
            written: list[Path] = []
            for name, figure in (("scan", scan_figure), ("scan_metrics", scan_metrics_figure)):
                fig, data = figure(results)
                written += save_figure(fig, data, folder, name)
            for r, slug in zip(results, unique_slugs([r.label for r in results]), strict=True):
                names, rows = r.to_rows()
                written.append(FigureData(tuple(names), rows).to_csv(
                    folder / f"scan_signals_{slug}.csv"))
            return written

        for path in _save_into(out, force, save):
            typer.echo(f"wrote {path}", err=True)
    dicts = [r.to_dict() for r in results]
    if as_json:
        for d, drv in zip(dicts, drives, strict=True):
            d["drive_label"] = d.pop("drive")
            d["drive"] = drv.resolved(p).to_dict()
            d["nominal_model"] = loop.nominal_model
        _print_json(dicts if all_drives else dicts[0])
        return
    keys = ("ma_x_nm", "msd_x_nm", "ma_theta_urad", "msd_theta_urad",
            "peak_accel_x_error_nm", "peak_accel_theta_error_urad")
    width = max(len(d["drive"]) for d in dicts) + 2
    typer.echo(f"{'drive':<{width}}" + "".join(f"{k:>{len(k) + 2}}" for k in keys))
    for d in dicts:
        typer.echo(f"{d['drive']:<{width}}" + "".join(f"{d[k]:>{len(k) + 2}.4g}" for k in keys))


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

    Ctrl-C at any moment ends in the one line ``interrupted`` and exit code 130
    (typer turns a KeyboardInterrupt inside a command into exit code 130 silently).
    """
    try:
        _main(argv)
    except KeyboardInterrupt:
        _fail("interrupted", 130)


def _main(argv: Sequence[str] | None) -> None:
    args = list(sys.argv[1:] if argv is None else argv) or ["--help"]
    command = typer.main.get_command(app)
    try:
        _refuse_underscored_numbers(args)
        code = command.main(
            args=_expand_list_option(_expand_list_option(args, "--freq"), "--metric", words=True),
            prog_name="stagedecouple",
            standalone_mode=False,
        )
    except InputError as err:
        _fail(str(err), 2)
    except typer.Abort:
        _fail("interrupted", 130)
    except TyperException as err:  # click's usage errors: unknown option, bad or missing value
        _fail(" ".join(err.format_message().split()), 2)
    except OSError as err:  # a folder or file that cannot be made or read
        where = f"{err.filename}: " if err.filename else ""
        _fail(f"{where}{err.strerror or err}", 2)
    except np.linalg.LinAlgError as err:
        _fail(f"numerical failure: {err}", 1)
    if code == 130:  # typer's answer to a KeyboardInterrupt in the command
        _fail("interrupted", 130)
    if isinstance(code, int) and code != 0:
        raise SystemExit(code)


_UNDERSCORED_NUMBER = re.compile(r"[+-]?[0-9_]*\.?[0-9_]+([eE][+-]?[0-9_]+)?")


def _refuse_underscored_numbers(args: Sequence[str]) -> None:
    """``--cutoff 1_0`` is 10 to Python's float(); to a person it is a typo: refused."""
    for option, token in zip(["", *args], args, strict=False):
        if "_" in token and _UNDERSCORED_NUMBER.fullmatch(token):
            raise InputError(f"{option} {token}: write the number without underscores")


def _fail(message: str, code: int) -> None:
    typer.echo(f"stagedecouple: error: {message}", err=True)
    raise SystemExit(code)
