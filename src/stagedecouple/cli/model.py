"""The commands that read the model alone: ``params``, ``frf``, ``bode``."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import (
    Column,
    CutoffOption,
    FilterOrderOption,
    ForceOption,
    FormOption,
    HighOption,
    JsonOption,
    LowOption,
    app,
    as_typed,
    check_out_folder,
    checked,
    echo_lines,
    frequency_doubts,
    heights_m,
    one_cutoff,
    parse_drive_options,
    print_json,
    print_notes,
    save_into,
    table_format,
    table_lines,
)
from stagedecouple.cli.design import CommandDesign, DesignOptions, is_six_dof_file, takes_design
from stagedecouple.errors import InputError

if TYPE_CHECKING:  # imported lazily by the commands that use them
    from matplotlib.figure import Figure

    from stagedecouple.figures.base import FigureData
    from stagedecouple.loop.frequency import FrequencyResponse


def drive_frequency_response(*args: Any, **kwargs: Any) -> FrequencyResponse:
    """:func:`stagedecouple.loop.frequency.drive_frequency_response`, imported when ``frf`` or
    ``bode`` calls it (a name of this module, so that a test can replace it)."""
    from stagedecouple.loop.frequency import drive_frequency_response as response

    return response(*args, **kwargs)


@app.command(short_help="The stage parameters and derived values (a_cor, a_cog, break frequency).")
@takes_design(six_dof=True)
def params(
    *,
    design: CommandDesign,
    six_dof: Annotated[
        bool, typer.Option("--six-dof", help="The example 6-DOF stage (Fig. 1: 8 actuators, "
                                             "6 sensors); with --out, its stage file.")
    ] = False,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.toml",
                     help="Write the stage as a stage file (Table I by default), to edit."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """The stage parameters (SI units) and derived values: a_cor, a_cog, break frequency.

    With --out, the stage file of these parameters (every key of [stage]). With --six-dof
    (or a 6-DOF --stage file), the 6-DOF stage and its derived values (combined CoG, break
    frequency per force axis); --out writes its stage file ([body], [[actuator]], ...).

    Example:

    \b
      stagedecouple params --json
    """
    from stagedecouple.drive.drives import ratio_for_height
    from stagedecouple.model.plant import break_frequency_hz

    if six_dof and design.options.stage is not None and design.rigid is None:
        raise InputError("--six-dof writes the example 6-DOF stage; leave out --stage (a 6-DOF "
                         "--stage file is shown without it)")
    if out is not None:
        from stagedecouple.io.atomic import check_output_file

        table_format(out, formats={".toml": "toml"})
        check_output_file(out, force)
    if six_dof or design.rigid is not None:
        _six_dof_params(design, as_json, out)
        return
    p = design.stage
    if out is not None:
        from stagedecouple.loop.design_file import save_design

        save_design(p, out)
        typer.echo(f"wrote {out}", err=True)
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
        print_json(data)
        return
    units = {
        "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
        "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m", "L_fx1": "m",
        "L_fx2": "m", "g": "m/s²", "pitch_stiffness": "N·m/rad  (K_y − M_x2 g L_g2)",
        "a_cor": "    (ratio for L_fx = 0, CoR drive)",
        "a_cog": "    (ratio for L_fx = L_g2, CoG drive)",
        "break_frequency_hz": "Hz  (|g21| of CoR drive = |g21| of CoG drive)",
    }
    echo_lines(table_lines((Column(20), Column(12, ">", ".6g", " "), Column(before=" ")),
                           [(key, value, units[key]) for key, value in data.items()]))


def _six_dof_params(design: CommandDesign, as_json: bool, out: Path | None) -> None:
    """``params`` of a 6-DOF stage (the example stage without ``--stage``)."""
    from stagedecouple.drive.virtual_point import break_frequencies_hz
    from stagedecouple.model.rigid_file import example_stage, rigid_stage_text

    stage = example_stage() if design.rigid is None else design.rigid
    if out is not None:
        from stagedecouple.io.atomic import write_text_atomic

        title = ("the example 6-DOF stage (stagedecouple)" if design.rigid is None
                 else f"the 6-DOF stage of {design.options.stage}")
        write_text_atomic(out, rigid_stage_text(stage, title))
        typer.echo(f"wrote {out}", err=True)
    try:
        breaks: Any = break_frequencies_hz(stage).tolist()
    except InputError as err:  # a valid stage without break frequencies
        breaks = None
        typer.echo(f"note: {err}", err=True)
    data: dict[str, Any] = {
        "mass_kg": stage.mass_kg, "cog_m": stage.cog_m.tolist(),
        "inertia_kg_m2": stage.inertia_kg_m2.tolist(),
        "carrier_mass_kg": stage.carrier_mass_kg.tolist(),
        "carrier_stiffness_n_per_m": stage.carrier_stiffness_n_per_m.tolist(),
        "carrier_damping_n_s_per_m": stage.carrier_damping_n_s_per_m.tolist(),
        "rotation_stiffness_nm_per_rad": stage.rotation_stiffness_nm_per_rad.tolist(),
        "rotation_damping_nm_s_per_rad": stage.rotation_damping_nm_s_per_rad.tolist(),
        "control_point_m": stage.control_point_m.tolist(), "g": stage.g,
        "actuators": [a.name for a in stage.actuators],
        "sensors": [x.name for x in stage.sensors],
        "combined_cog_m": stage.combined_cog().tolist(),
        "break_frequencies_hz": breaks,
    }
    if as_json:
        print_json(data)
        return
    echo_lines(f"{key:<30} {value}" for key, value in data.items())


def _refuse_non_finite(values: Any, what: str, options: tuple[tuple[str, Any], ...]) -> None:
    """A finite input that still gives a non-finite result: refused naming the options given."""
    import numpy as np

    if np.all(np.isfinite(values)):
        return
    given = [option for option, value in options if value is not None] or ["--stage"]
    raise InputError(f"{what} is not finite for the values given ({', '.join(given)}); "
                     f"use values of a physical size")


def _frequency_grid(freq: list[float] | None, f_min: float | None, f_max: float | None,
                    points: int | None, require: bool = False) -> Any:
    """``--freq`` as given, or ``--points`` log-spaced over ``--f-min`` to ``--f-max``."""
    import numpy as np

    if freq is not None:
        if any(v is not None for v in (f_min, f_max, points)):
            raise InputError("give --freq or --f-min/--f-max/--points, not both")
        for value in freq:
            if not 0.0 < value <= MAX_FREQUENCY_HZ:  # False for nan
                raise InputError(f"--freq {value!r}: a frequency must be positive and finite, "
                                 f"at most {MAX_FREQUENCY_HZ:g} Hz")
        return np.asarray(freq, dtype=float)
    if require and all(v is None for v in (f_min, f_max, points)):
        raise InputError("Missing option: give --freq HZ [HZ ...], or --f-min, --f-max and "
                         "--points")
    lo = 1.0 if f_min is None else f_min
    hi = 1000.0 if f_max is None else f_max
    if hi <= lo:
        raise InputError(f"--f-max {hi:g} must be above --f-min {lo:g}")
    return np.geomspace(lo, hi, 1000 if points is None else points)


MAX_FREQUENCY_HZ = 1e9
"""The highest frequency a command takes, Hz (a stage's dynamics end far below it)."""


def _frequency(option: str, value: Any) -> float:
    return _checks.positive(option, value, largest=MAX_FREQUENCY_HZ)


def _points(option: str, value: Any) -> int:
    return _checks.count(option, value, low=2, high=100_000)


FMinOption = Annotated[
    float | None, typer.Option("--f-min", metavar="HZ", help="Lowest frequency, Hz (default 1).",
                               callback=checked("--f-min", _frequency))
]
FMaxOption = Annotated[
    float | None, typer.Option("--f-max", metavar="HZ",
                               help="Highest frequency, Hz (default 1000).",
                               callback=checked("--f-max", _frequency))
]
PointsOption = Annotated[
    int | None, typer.Option("--points", metavar="N",
                             help="Frequencies, log-spaced from --f-min to --f-max (default 1000).",
                             callback=checked("--points", _points))
]


def _hz_list(option: str, values: list[Any]) -> list[float]:
    """Frequencies as typed (``10``, ``10Hz``, ``1kHz``), in Hz; checked by the grid."""
    return [_checks.quantity(option, v, "Hz") for v in values]


def _refuse_actuator_plant(options: DesignOptions, given: dict[str, Any]) -> None:
    """``frf --actuator-plant``: a 6-DOF ``--stage`` and no drive option, else one line."""
    if not given.get("actuator_plant"):
        return
    drive = options.given_drive + (["--point"] if options.point is not None else [])
    if drive:
        raise InputError(f"--actuator-plant is the plant of the actuators, under no drive; "
                         f"drop {drive[0]}")
    if options.stage is None or is_six_dof_file(options.stage) is False:
        raise InputError("--actuator-plant needs a 6-DOF stage (--stage FILE with a [body] "
                         "table); a 2-DOF stage's frf is its 2×2 plant under a drive")


@app.command(short_help="The 2×2 frequency response under one drive; or an FRF file.")
@takes_design(drive="options", six_dof=True, refuse=_refuse_actuator_plant)
def frf(
    *,
    freq: Annotated[
        list[float] | None,
        typer.Option("--freq", metavar="HZ [HZ ...]",
                     help="Frequencies in Hz (a list: 1 10 100, or 1,10,100; 1kHz "
                          "converted); or give --f-min, --f-max, --points.",
                     parser=as_typed, callback=checked("--freq", _hz_list)),
    ] = None,
    design: CommandDesign,
    f_min: FMinOption = None,
    f_max: FMaxOption = None,
    points: PointsOption = None,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.csv",
                     help="Write an FRF file (the CSV that identify and tune read)."),
    ] = None,
    force: ForceOption = False,
    actuator_plant: Annotated[
        bool,
        typer.Option("--actuator-plant",
                     help="A 6-DOF stage: the actuator plant, every actuator's force (N) to "
                          "every sensor's reading (m or rad), no drive."),
    ] = False,
) -> None:
    """The 2×2 frequency response (x_m, θ_y) / (f_x, τ_y) of the model under one drive.

    With --out, an FRF file as measure writes it (with '# L_fx' for a fixed height), of the
    continuous-time model, no noise.

    A 6-DOF stage (--stage FILE with a [body] table): the 6×6 task plant, the virtual wrench
    (f_x … tau_z, N and N·m) to the control point's pose (x … theta_z, m and rad), one
    "OUTPUT/INPUT" entry a pair; drives --drive cor|cog|combined|hybrid|exact or --point;
    --out an FRF file of every entry, its signals named with their units. With
    --actuator-plant (no drive): the M×N actuator plant instead, each actuator's force (N) to
    each sensor's reading (m or rad), one "SENSOR/ACTUATOR" entry a pair.

    Example:

    \b
      stagedecouple frf --drive cor --freq 1 10 100
    """
    from stagedecouple.io.atomic import check_output_file

    if design.rigid is not None:
        grid = _frequency_grid(freq, f_min, f_max, points, require=True)
        if actuator_plant:
            _actuator_frf(design, grid, as_json, out, force)
        else:
            _six_dof_frf(design, grid, as_json, out, force)
        return
    p, d, given = design.stage, design.require_drive(), design.options
    f = _frequency_grid(freq, f_min, f_max, points, require=True)
    if out is not None:
        table_format(out, formats={".csv": "csv"})
        check_output_file(out, force)
    print_notes(p, d)
    r = drive_frequency_response(p, [d], f)
    _refuse_non_finite(r.response, "the frequency response", (
        ("--stage", given.stage), ("--lfx", given.lfx), ("--cutoff", given.cutoff),
        ("--low", given.low), ("--high", given.high), ("--freq", freq), ("--f-min", f_min),
        ("--f-max", f_max)))
    if out is not None:
        from stagedecouple.drive.drives import FixedHeight
        from stagedecouple.experiment.frf import FRF, write_frf

        resolved = d.resolved(p)
        height = resolved.height if isinstance(resolved, FixedHeight) else None
        write_frf(FRF(r.frequency_hz, r.response[0],
                      L_fx=None if height is None else float(height),
                      comments=(f"model of stagedecouple frf, drive {d.label}",)), out)
        typer.echo(f"wrote {out}", err=True)
    data = r.to_dict()
    if as_json:
        data.pop("label")
        print_json(data)
        return
    typer.echo(f"# {r.labels[0]}; magnitudes in m/N, rad/N, m/(N·m), rad/(N·m); phases in deg")
    names = ("g11", "g12", "g21", "g22")
    columns = (Column(12, ">", ".6g"), *(c for _ in names for c in (Column(12, ">", ".4e"),
                                                                      Column(10, ">", ".2f"))))
    header = ("frequency_hz", *(f"{n} {part}" for n in names for part in ("mag", "deg")))
    echo_lines(table_lines(columns, [header, *(
        (fk, *(data[n][part][k] for n in names for part in ("magnitude", "phase_deg")))
        for k, fk in enumerate(r.frequency_hz))]))


def _six_dof_frf(design: CommandDesign, f: Any, as_json: bool, out: Path | None,
                 force: bool) -> None:
    """``frf`` of a 6-DOF stage: :func:`~stagedecouple.drive.virtual_point.task_response`;
    ``--out`` an FRF file of named signals (every ``OUTPUT/INPUT`` entry, SI units)."""
    from stagedecouple.drive.virtual_point import task_response

    _check_frf_out(out, force)
    stage, drive = design.rigid, design.point_drive
    if drive is None:
        from stagedecouple.cli.design import NO_SIX_DOF_DRIVE

        raise InputError(NO_SIX_DOF_DRIVE)
    assert stage is not None
    r = task_response(stage, drive, f)
    _named_frf_out(design, r, [a.unit for a in stage.axes], [w.unit for w in stage.wrench],
                   out=out, as_json=as_json, json_units=False,
                   what=f"6-DOF stage {design.options.stage}, drive {drive.label}",
                   header=f"{drive.label}; magnitudes in m/N, rad/N, m/(N·m), rad/(N·m)")


def _actuator_frf(design: CommandDesign, f: Any, as_json: bool, out: Path | None,
                  force: bool) -> None:
    """``frf --actuator-plant`` of a 6-DOF stage:
    :func:`~stagedecouple.drive.virtual_point.actuator_response`, the forces of the actuators
    (N) to the sensors' readings (m, rad), no drive; printed, ``--json`` and ``--out`` as the
    task plant's (:func:`_six_dof_frf`), with the signals' units."""
    from stagedecouple.drive.virtual_point import actuator_response
    from stagedecouple.model.protocol import ratio_unit

    _check_frf_out(out, force)
    stage = design.rigid
    assert stage is not None
    r = actuator_response(stage, f)
    output_units = [s.unit for s in stage.sensors]
    input_units = [a.unit for a in stage.actuators]
    units = ", ".join(dict.fromkeys(ratio_unit(o, i) for o in output_units
                                    for i in input_units))
    _named_frf_out(design, r, output_units, input_units, out=out, as_json=as_json,
                   json_units=True, what=f"--actuator-plant, 6-DOF stage {design.options.stage}",
                   header=f"actuator plant, {len(r.outputs)} sensors × {len(r.inputs)} "
                          f"actuators; magnitudes in {units}")


def _check_frf_out(out: Path | None, force: bool) -> None:
    """``--out`` of a 6-DOF frf: a ``.csv`` that may be written (before any work)."""
    from stagedecouple.io.atomic import check_output_file

    if out is not None:
        table_format(out, formats={".csv": "csv"})
        check_output_file(out, force)


def _named_frf_out(design: CommandDesign, r: Any, output_units: list[str],
                   input_units: list[str], *, out: Path | None, as_json: bool,
                   json_units: bool, what: str, header: str) -> None:
    """A 6-DOF response (a ``TaskResponse``) written (``--out``: an FRF file of its named
    signals and units), then printed as JSON (its units too if ``json_units``) or as a
    table of every ``OUTPUT/INPUT`` entry under the ``header`` line."""
    _refuse_non_finite(r.response, "the frequency response", (("--stage", design.options.stage),))
    if out is not None:
        from stagedecouple.experiment.frf import FRF, write_frf

        write_frf(FRF(r.frequency_hz, r.response, outputs=r.outputs, inputs=r.inputs,
                      output_units=output_units, input_units=input_units,
                      comments=(f"model of stagedecouple frf, {what}",)), out)
        typer.echo(f"wrote {out}", err=True)
    data = r.to_dict()
    if as_json:
        print_json({**data, "output_units": output_units, "input_units": input_units}
                   if json_units else data)
        return
    typer.echo(f"# {header}; phases in deg")
    columns = (Column(12, ">", ".6g"), Column(16, ">"), Column(12, ">", ".4e"),
               Column(10, ">", ".2f"))
    rows: list[tuple[Any, ...]] = [("frequency_hz", "entry", "mag", "deg")]
    for k, fk in enumerate(r.frequency_hz):
        rows += [(fk, f"{o}/{i}", data[f"{o}/{i}"]["magnitude"][k],
                  data[f"{o}/{i}"]["phase_deg"][k]) for o in r.outputs for i in r.inputs]
    echo_lines(table_lines(columns, rows))


@app.command(short_help="Bode plots of drives, or Figures 6 and 8 of the paper, as PNG and CSV.")
@takes_design()
def bode(
    *,
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder for PNGs and CSVs.")],
    design: CommandDesign,
    drive: Annotated[
        list[str] | None,
        typer.Option("--drive", metavar="cor|cog|hybrid|exact [...]",
                     help="Drives to compare (repeat, or a list); default Figures 6 and 8."),
    ] = None,
    lfx: Annotated[
        list[float] | None,
        typer.Option("--lfx", metavar="METRES [...]",
                     help="Fixed virtual heights to compare too, m above the CoR (a list, "
                          "or repeat; -33mm converted).",
                     parser=as_typed, callback=checked("--lfx", heights_m)),
    ] = None,
    cutoff: CutoffOption = None,
    low: LowOption = None,
    high: HighOption = None,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    f_min: FMinOption = None,
    f_max: FMaxOption = None,
    points: PointsOption = None,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Bode plots of the 2×2 model response under the drives given (bode.png, bode.csv).

    Without --drive or --lfx: Fig. 6 (g21 over L_fx) and the model's Fig. 8 (all g_ij,
    the hybrid at --cutoff), as PNG with CSV beside. --low, --high, --cutoff, --form and
    --filter-order set every hybrid among the drives.

    Example:

    \b
      stagedecouple bode --drive cor cog hybrid --f-min 1 --f-max 300 --points 200 --out bode
    """
    from stagedecouple.figures.base import save_figure
    from stagedecouple.figures.frequency import bode_figure, figure6, figure8_model

    p = design.stage
    f = _frequency_grid(None, f_min, f_max, points)
    check_out_folder(out, force)
    cutoff = one_cutoff(cutoff)
    frequency_doubts(p, cutoff=cutoff)
    drives = [parse_drive_options(name, None, cutoff, form, filter_order, low, high)
              if name.lower() == "hybrid" else parse_drive_options(name, None)
              for name in drive or []]
    drives += [parse_drive_options(None, height) for height in lfx or []]
    if drives:
        hybrid_only = [o for o, v in (("--low", low), ("--high", high), ("--form", form),
                                      ("--filter-order", filter_order), ("--cutoff", cutoff))
                       if v is not None]
        if hybrid_only and not any(name.lower() == "hybrid" for name in drive or []):
            raise InputError(f"{hybrid_only[0]} needs --drive hybrid among the drives")
        for d in drives:
            print_notes(p, d)
        response = drive_frequency_response(p, drives, f)
        _refuse_non_finite(response.response, "the frequency response", (
            ("--stage", design.options.stage), ("--lfx", lfx), ("--cutoff", cutoff),
            ("--low", low), ("--high", high), ("--f-min", f_min), ("--f-max", f_max)))
        figures: tuple[tuple[str, tuple[Figure, FigureData]], ...] = (
            ("bode", bode_figure(response)),)
    else:
        figures = (("fig6", figure6(p, f)), ("fig8", figure8_model(p, cutoff_hz=cutoff,
                                                                   frequency_hz=f)))
    written = save_into(out, force, lambda folder: [
        path for name, (fig, data) in figures for path in save_figure(fig, data, folder, name)])
    for name, _ in figures:
        typer.echo(f"wrote {name}.png and {name}.csv", err=True)
    if as_json:
        print_json({"files": [str(path) for path in written],
                     "drives": [d.resolved(p).to_dict() for d in drives],
                     "frequency_hz": {"min": float(f[0]), "max": float(f[-1]),
                                      "points": int(f.size)}})
        return
    for path in written:
        typer.echo(str(path))
