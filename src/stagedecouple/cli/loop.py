"""The commands that close the loop of Fig. 9: ``step`` and ``scan``."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import (
    Column,
    DurationOption,
    ForceOption,
    JsonOption,
    StepAxisOption,
    StepUradOption,
    app,
    as_text,
    as_typed,
    check_out_folder,
    checked,
    echo_lines,
    exit_if_unstable,
    key_value_lines,
    micrometre_step,
    print_json,
    print_notes,
    save_into,
    table_lines,
)
from stagedecouple.cli.design import CommandDesign, takes_design
from stagedecouple.errors import InputError

if TYPE_CHECKING:
    from stagedecouple.drive.drives import Drive


SIX_DOF_AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
"""The task axes ``--axis`` names (a 6-DOF stage's; the 2-DOF step test steps x)."""


@app.command(short_help="The step test of Figures 9 and 10 through the closed loop.")
@takes_design(drive="required", loop=True, plant=True, six_dof=True)
def step(
    ctx: typer.Context,
    *,
    design: CommandDesign,
    step_um: Annotated[float, typer.Option("--step-um", metavar="MICROMETRES",
                                           help="Step in x* (a 6-DOF stage: in the translation "
                                                "--axis), µm (or 5mm).", parser=as_typed,
                                           callback=checked("--step-um", micrometre_step))] = 100.0,
    axis: StepAxisOption = None,
    step_urad: StepUradOption = None,
    duration: DurationOption = 0.4,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR", help="Write step.png and step.csv (signals) here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """The step test of Fig. 9/10: a step in x*, θ_y* = 0, through the closed loop.

    Exit 1: the closed loop is unstable (the metrics are still printed).

    A 6-DOF stage (--stage FILE with a [body] table; params --six-dof --out six.toml writes
    one): a step on --axis, the peak deviation of every other axis and every actuator's
    peak force, the margins of every loop (broken at its controller, the other loops
    closed; DM the balanced disk margin); drives --drive cor|cog|combined|hybrid|exact or
    --point X,Y,Z; --plant a 6-DOF true stage with the same actuators and sensors; --out DIR
    holds step.png and step.csv (every named signal).

    Example:

    \b
      stagedecouple step --drive hybrid --cutoff 16 --json
    """
    from stagedecouple.drive.drives import design_label
    from stagedecouple.figures.base import save_figure
    from stagedecouple.figures.step import step_figure
    from stagedecouple.loop.margins import loop_margins
    from stagedecouple.loop.settings import StepTest
    from stagedecouple.loop.timeresp import loop_step_response

    if design.rigid is not None:
        um_given = ctx.get_parameter_source("step_um")
        _six_dof_step(design, axis, None if um_given is None or um_given.name != "COMMANDLINE"
                      else step_um, step_urad, duration, as_json, out, force)
        return
    if axis not in (None, "x") or step_urad is not None:
        raise InputError(f"{'--axis' if step_urad is None else '--step-urad'} needs a 6-DOF "
                         f"stage (--stage FILE with a [body] table); the 2-DOF step test "
                         f"steps x")
    p, d, settings = design.stage, design.require_drive(), design.require_loop()
    given = design.options
    print_notes(p, d)
    check_out_folder(out, force)
    loop = design.closed_loop(d)
    stability = loop.stability()
    if not stability.stable or stability.badly_damped:
        typer.echo(f"warning: the closed loop is {stability.describe()}", err=True)
    r = loop_step_response(loop, test=StepTest(step_m=step_um * 1e-6, duration_s=duration))
    numbers = [v for v in r.metrics.to_dict().values() if isinstance(v, float)]
    if stability.stable and not all(math.isfinite(v) for v in numbers):
        named = [o for o, v in (("--stage", given.stage), ("--plant", given.plant),
                                ("--lfx", given.lfx), ("--cutoff", given.cutoff),
                                ("--low", given.low), ("--high", given.high),
                                ("--step-um", step_um), ("--pole-hz", given.pole_hz),
                                ("--sample-rate", given.sample_rate)) if v is not None]
        raise InputError(f"the step test is not finite for the values given ({', '.join(named)})"
                         f"; use values of a physical size")
    if out is not None:
        fig, data = step_figure(r)
        for path in save_into(out, force, lambda folder: save_figure(fig, data, folder, "step")):
            typer.echo(f"wrote {path}", err=True)
    data_out: dict[str, Any] = {
        "drive": d.resolved(p).to_dict(),
        "drive_label": design_label(d, p),
        "nominal_model": settings.nominal_model,
        "pole_hz": settings.pole_hz,
        "plant": None if given.plant is None else str(given.plant),
        "sampled": loop.sampled,
        "sample_rate_hz": settings.sample_rate_hz,
        "loop": stability.describe(),
        **r.metrics.to_dict(),
        **loop_margins(loop),
    }
    if as_json:
        print_json(data_out)
    else:
        rows: list[tuple[str, Any]] = []
        for key, value in data_out.items():
            if key.startswith("margins"):
                rows += [(f"{key} {axis}", _margins_text(m)) for axis, m in (value or {}).items()]
            else:
                rows.append((key, value))
        echo_lines(key_value_lines(rows, 24))
    if not stability.stable:
        raise typer.Exit(1)




def _six_dof_step(design: CommandDesign, axis: str | None, step_um: float | None,
                  step_urad: float | None, duration: float, as_json: bool,
                  out: Path | None, force: bool) -> None:
    """``step`` of a 6-DOF stage (``step_um`` None: not given), the loop of
    :mod:`stagedecouple.loop.stage_loop` designed on ``--stage`` and run on ``--plant``'s
    stage where given, its margins per loop (:mod:`stagedecouple.loop.stage_margins`)."""
    from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
    from stagedecouple.loop.settings import StepTest
    from stagedecouple.loop.stage_loop import axis_step
    from stagedecouple.loop.stage_margins import plant_stage_loop, stage_loop_margins

    axis = "x" if axis is None else axis
    if axis not in SIX_DOF_AXES:
        raise InputError(f"--axis must be one of {', '.join(SIX_DOF_AXES)}, got {axis!r}")
    check_out_folder(out, force)
    rotation = axis.startswith("theta_")
    if rotation and step_um is not None:
        raise InputError(f"--step-um is a translation's step; --axis {axis} takes --step-urad")
    if not rotation and step_urad is not None:
        raise InputError(f"--step-urad is a rotation's step; --axis {axis} takes --step-um")
    given = step_urad if rotation else step_um
    typed = 100.0 if given is None else given
    step = typed * 1e-6
    stage, drive, settings = design.rigid, design.point_drive, design.require_loop()
    assert stage is not None and drive is not None
    distribution = distribution_system(stage, drive)
    true = design.rigid_plant
    sl = plant_stage_loop(stage, distribution, plant=true, loop=settings)
    stability = sl.stability()
    if not stability.stable or stability.badly_damped:
        typer.echo(f"warning: the closed loop is {stability.describe()}", err=True)
    test = StepTest(duration_s=duration)
    r = axis_step(sl, axis, step, test=test)
    if out is not None:
        _six_dof_step_files(sl, axis, step, test, out, force)
    shown = drive.to_dict()
    if isinstance(drive, HybridPointDrive) and drive.cutoff_hz is None:  # the numbers run
        shown["cutoff_hz"] = drive.cutoffs(stage).tolist()
    data_out: dict[str, Any] = {
        "axis": axis,
        ("step_urad" if rotation else "step_um"): typed,
        "drive": shown,
        "drive_label": drive.label,
        "nominal_model": settings.nominal_model,
        "pole_hz": settings.pole_hz,
        "plant": None if design.options.plant is None else str(design.options.plant),
        "sampled": settings.sample_rate_hz is not None,
        "sample_rate_hz": settings.sample_rate_hz,
        "delay_samples": settings.delay_samples,
        "loop": stability.describe(),
        **r,
        **stage_loop_margins(stage, distribution, plant=true, loop=settings),
    }
    if as_json:
        print_json(data_out)
    else:
        rows: list[tuple[str, Any]] = []
        for key, value in data_out.items():
            if key in ("margins", "margins_sampled"):
                rows += [(f"{key} {k}", _margins_text(m) + _disk_text(m))
                         for k, m in (value or {}).items()]
            elif isinstance(value, dict) and key != "drive":
                rows += [(f"{key} {k}", v) for k, v in value.items()]
            else:
                rows.append((key, value))
        echo_lines(key_value_lines(rows, 30))
    if not stability.stable:
        raise typer.Exit(1)


def _six_dof_step_files(sl: Any, axis: str, step: float, test: Any, out: Path,
                        force: bool) -> None:
    """``--out`` of a 6-DOF step: step.png and step.csv (every named loop output, SI)."""
    from stagedecouple.figures.base import save_figure
    from stagedecouple.figures.stage_step import stage_step_figure
    from stagedecouple.loop.timeresp import step_signals

    names = sl.system.outputs
    time_s, y, ok = step_signals(sl.system[None], step, test.duration_s,
                                 output_rate_hz=test.output_rate_hz, outputs=names,
                                 step_input=f"{axis}_ref")
    if not ok[0]:
        typer.echo("warning: the closed loop is unstable; step.csv holds no signals",
                   err=True)
    fig, data = stage_step_figure(time_s, {n: y[n][0] for n in names}, model=sl.model,
                                  axis=axis, step=step)
    for path in save_into(out, force, lambda folder: save_figure(fig, data, folder, "step")):
        typer.echo(f"wrote {path}", err=True)


def _disk_text(m: dict[str, Any]) -> str:
    """The balanced disk margin of a 6-DOF loop's margins, ``, DM α at F Hz`` (none: ``""``)."""
    if "disk_margin" not in m:
        return ""
    at = "" if m.get("disk_margin_hz") is None else f" at {as_text(m['disk_margin_hz'])} Hz"
    return f", DM {as_text(m['disk_margin'])}{at}"


def _margins_text(m: dict[str, Any]) -> str:
    """One line of margins: phase margin at the gain crossover, gain margin, modulus margin.

    A margin without its crossover is infinite and says why: ``GM ∞ (no phase crossover)``
    (``L`` never reaches the negative real axis), ``PM ∞ (no gain crossover)``.
    """
    pm = ("PM ∞ (no gain crossover)" if m["gain_crossover_hz"] is None else
          f"PM {as_text(m['phase_margin_deg'])}° at {as_text(m['gain_crossover_hz'])} Hz")
    gm = ("GM ∞ (no phase crossover)" if m["phase_crossover_hz"] is None else
          f"GM {as_text(m['gain_margin_db'])} dB at {as_text(m['phase_crossover_hz'])} Hz")
    return f"{pm}, {gm}, MM {as_text(m['modulus_margin'])}"


@app.command(short_help="The scan test: a jerk-limited scan with feedforward; MA and MSD.")
@takes_design(drive="optional", loop=True, continuous=False, plant=True)
def scan(
    *,
    design: CommandDesign,
    all_drives: Annotated[
        bool, typer.Option("--all-drives", help="Run CoR, CoG, hybrid and exact side by side.")
    ] = False,
    distance_mm: Annotated[
        float, typer.Option("--distance-mm", metavar="MILLIMETRES", help="Length of the move, mm.")
    ] = 2.0,
    velocity_mm_s: Annotated[
        float, typer.Option("--velocity-mm-s", metavar="MM/S", help="Scan velocity, mm/s.")
    ] = 20.0,
    acceleration: Annotated[
        float, typer.Option("--acceleration", metavar="M/S2", help="Acceleration bound, m/s².")
    ] = 2.0,
    jerk: Annotated[
        float, typer.Option("--jerk", metavar="M/S3", help="Jerk bound, m/s³.")
    ] = 400.0,
    window_ms: Annotated[
        float, typer.Option("--window-ms", metavar="MILLISECONDS",
                                    help="Exposure window for MA and MSD, ms.")
    ] = 10.0,
    feedforward: Annotated[
        str, typer.Option("--feedforward", metavar="model|mass|none",
                          help="Feedforward at f_x*: nominal x model inverse, mass, or none.")
    ] = "model",
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR",
                     help="Write scan.png/.csv, scan_metrics.png/.csv and the signals here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """The scan test: MA/MSD of the x and θ_y errors over the exposure window while scanning.

    With --all-drives the JSON is a list, one object a drive; otherwise one object.
    The scan runs the sampled loop (--sample-rate, default the stage file's [loop], else
    10 kHz; there is no --continuous). Exit 1: a closed loop is unstable (nothing is run).

    Example:

    \b
      stagedecouple scan --all-drives
    """
    from stagedecouple.figures.base import FigureData, save_figure, unique_slugs
    from stagedecouple.figures.scan import scan_figure, scan_metrics_figure
    from stagedecouple.loop.settings import MAX_DURATION_S
    from stagedecouple.studies.scan import (
        COMPARED_DRIVES,
        FEEDFORWARD_MODES,
        ScanProfile,
        scan_tests,
    )

    p, loop = design.stage, design.require_loop()
    rate = loop.sample_rate_hz or 10e3
    if all_drives:
        if design.options.given_drive:
            raise InputError("--all-drives runs its own drives; leave out --drive, --lfx, "
                             "--cutoff, --low, --high, --filter-order and --form")
        drives: list[Drive] = list(COMPARED_DRIVES)
    else:
        drives = [design.require_drive()]
        print_notes(p, drives[0])
    if feedforward not in FEEDFORWARD_MODES:
        raise InputError(f"--feedforward must be one of {', '.join(FEEDFORWARD_MODES)}, "
                         f"got {feedforward!r}")
    check_out_folder(out, force)
    for flag, value in (("--distance-mm", distance_mm), ("--velocity-mm-s", velocity_mm_s),
                        ("--acceleration", acceleration), ("--jerk", jerk),
                        ("--window-ms", window_ms)):
        if not (math.isfinite(value) and value > 0.0):
            raise InputError(f"{flag} must be positive and finite, got {value!r}")
    try:
        profile = ScanProfile(distance_m=distance_mm * 1e-3, velocity_m_s=velocity_mm_s * 1e-3,
                              acceleration_m_s2=acceleration, jerk_m_s3=jerk)
    except InputError as err:  # the library names its fields; say which options they are
        raise InputError(f"--distance-mm {distance_mm:g}, --velocity-mm-s {velocity_mm_s:g}, "
                         f"--acceleration {acceleration:g}, --jerk {jerk:g}: {err}") from None
    seconds = profile.move_time_s + profile.settle_s
    if not seconds <= MAX_DURATION_S:
        raise InputError(f"--distance-mm {distance_mm:g} at --velocity-mm-s {velocity_mm_s:g} "
                         f"is a move of {seconds:.4g} s; at most {MAX_DURATION_S:g} s")
    if not window_ms * 1e-3 <= seconds:
        raise InputError(f"--window-ms {window_ms:g} is longer than the move ({seconds:.4g} s)")
    _checks.memory(f"a scan test of {seconds:.4g} s (--distance-mm / --velocity-mm-s) at "
                   f"{rate:g} Hz", 8.0 * 24 * len(drives) * seconds * rate)
    mode: Any = feedforward
    for each in drives:
        exit_if_unstable(design.closed_loop(each, replace(loop, sample_rate_hz=rate)),
                         f"run the scan test of {each.label}")
    runs = [design.on_plant(d) for d in drives]
    try:  # the exposure window is checked against the scan before any simulation
        results = [
            scan_tests(true, [drive_run], profile=profile, loop=replace(loop, sample_rate_hz=rate),
                       feedforward=mode, exposure_window_s=window_ms * 1e-3,
                       controllers=controllers, feedforward_params=p,
                       effects=design.effects)[0]
            for true, drive_run, controllers in runs
        ]
    except InputError as err:  # name the options that set what the library refused
        raise InputError(f"--window-ms {window_ms:g}, --distance-mm {distance_mm:g}, "
                         f"--velocity-mm-s {velocity_mm_s:g}: {err}") from None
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

        for path in save_into(out, force, save):
            typer.echo(f"wrote {path}", err=True)
    dicts = [r.to_dict() for r in results]
    if as_json:
        for d, drv in zip(dicts, drives, strict=True):
            d["drive_label"] = d.pop("drive")
            d["drive"] = drv.resolved(p).to_dict()
            d["nominal_model"] = loop.nominal_model
        print_json(dicts if all_drives else dicts[0])
        return
    keys = ("drive", "ma_x_nm", "msd_x_nm", "ma_theta_urad", "msd_theta_urad",
            "peak_accel_x_error_nm", "peak_accel_theta_error_urad")
    columns = (Column(max(len(d["drive"]) for d in dicts) + 2),
               *(Column(len(k) + 2, ">", ".4g") for k in keys[1:]))
    echo_lines(table_lines(columns, [keys, *([d[k] for k in keys] for d in dicts)]))
