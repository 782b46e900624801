"""The virtual experiment and what follows it: ``measure``, ``identify``, ``tune``."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer

from stagedecouple import _checks
from stagedecouple.errors import InputError

if TYPE_CHECKING:  # imported lazily by the commands that use them
    from stagedecouple.drive.drives import Drive
    from stagedecouple.experiment.frf import FRF
    from stagedecouple.experiment.identify import Identification
    from stagedecouple.experiment.measurement import MeasurementSettings
    from stagedecouple.experiment.program import ExcitationSizing
    from stagedecouple.model.parameters import StageParameters

from stagedecouple.cli.common import (
    CLI_DRIVE_OPTIONS,
    Column,
    FilterOrderOption,
    ForceOption,
    FormOption,
    JsonOption,
    SeedOption,
    app,
    as_text,
    as_typed,
    checked,
    echo_lines,
    exit_if_unstable,
    key_value_lines,
    length_m,
    period_count,
    print_json,
    print_notes,
    table_format,
    table_lines,
)
from stagedecouple.cli.design import (
    CommandDesign,
    takes_design,
)


def _band(option: str, value: Any) -> float:
    return _checks.positive(option, value, largest=1e9)


PeriodsOption = Annotated[
    int, typer.Option("--periods", metavar="N",
                      help="Periods averaged (one transient period is played first).",
                      callback=checked("--periods", period_count))
]
FMinOption = Annotated[float, typer.Option("--f-min", metavar="HZ", help="Band start, Hz.",
                                           callback=checked("--f-min", _band))]
FMaxOption = Annotated[float, typer.Option("--f-max", metavar="HZ", help="Band end, Hz.",
                                           callback=checked("--f-max", _band))]
ResolutionOption = Annotated[
    float, typer.Option("--resolution", metavar="HZ", help="Line spacing, Hz (1 / period).",
                        callback=checked("--resolution", _band))
]
LogLinesOption = Annotated[
    bool, typer.Option("--log-lines", help="Quasi-logarithmic line spacing.")
]
ForceRmsOption = Annotated[
    float | None,
    typer.Option("--force-rms", metavar="NEWTONS",
                 help="RMS of the multisine on f_x*, N; default 1, or with --max-* the largest "
                      "they allow (a given RMS is checked against them).",
                 callback=checked("--force-rms", _checks.positive))
]
TorqueRmsOption = Annotated[
    float | None,
    typer.Option("--torque-rms", metavar="NM",
                 help="RMS of the multisine on τ_y*, N·m; default 1, or with --max-* the "
                      "largest they allow (a given RMS is checked against them).",
                 callback=checked("--torque-rms", _checks.positive))
]
MaxForceOption = Annotated[
    float | None,
    typer.Option("--max-force", metavar="NEWTONS",
                 help="Size the excitation: peak |f_x1| and |f_x2| (each x motor) the model "
                      "may predict in either experiment, N.",
                 callback=checked("--max-force", _checks.positive))
]
MaxTorqueOption = Annotated[
    float | None,
    typer.Option("--max-torque", metavar="NM",
                 help="Size the excitation: peak |τ_y| the model may predict, N·m.",
                 callback=checked("--max-torque", _checks.positive))
]
MaxXOption = Annotated[
    float | None,
    typer.Option("--max-x", metavar="METRES",
                 help="Size the excitation: peak |x_m| the model may predict, m.",
                 callback=checked("--max-x", _checks.positive))
]
MaxThetaOption = Annotated[
    float | None,
    typer.Option("--max-theta", metavar="RAD",
                 help="Size the excitation: peak |θ_y| the model may predict, rad.",
                 callback=checked("--max-theta", _checks.positive))
]
LineSetName = Literal["all", "odd", "odd-odd"]
"""The values of ``--lines``: :data:`stagedecouple.experiment.excitation.LineSet`, written here
so that the options import no numpy (tests/test_excitation_sizing.py checks they agree)."""
PhasesName = Literal["low-crest", "random", "schroeder"]
"""The values of ``--phases``: :data:`stagedecouple.experiment.excitation.Phases`."""
LinesOption = Annotated[
    LineSetName,
    typer.Option("--lines", metavar="all|odd|odd-odd",
                 help="Lines excited: every one; the odd ones (even lines free); or k = 4m+1 "
                      "(even and 4m+3 lines free, to detect nonlinear distortion)."),
]
PhasesOption = Annotated[
    PhasesName,
    typer.Option("--phases", metavar="low-crest|random|schroeder",
                 help="Multisine phases: crest factor minimized (Schroeder's, then clipping "
                      "iterations), random (--seed), or Schroeder's."),
]
_SETTING_OPTIONS = {"f_min_hz": "--f-min", "f_max_hz": "--f-max", "resolution_hz": "--resolution",
                    "sample_rate_hz": "--sample-rate"}
_LIMIT_OPTIONS = {"f_x1": ("--max-force", "N"), "f_x2": ("--max-force", "N"),
                  "tau_y": ("--max-torque", "N m"), "x_m": ("--max-x", "m"),
                  "theta_y": ("--max-theta", "rad")}
"""The option limiting each signal, and the signal's unit."""


def measurement_settings(
    design: CommandDesign, f_min: float, f_max: float, resolution: float,
    log_lines: bool, periods: int, seed: int, force_rms: float | None, torque_rms: float | None,
    noise_x_m: float = 0.0, noise_theta_rad: float = 0.0, *, lines: str = "all",
    phases: str = "low-crest", limits: tuple[float | None, ...] = (None, None, None, None),
    drive: Drive | None = None,
) -> tuple[MeasurementSettings, ExcitationSizing | None]:
    """The experiment the options describe, at the loop's rate (``--sample-rate``, else the
    stage file's ``[loop]``, else 10 kHz).

    ``measure`` and ``excitation`` build it alike, so the signals are the same. With
    ``limits`` (--max-force, --max-torque, --max-x, --max-theta) the RMS of each
    experiment is sized on the stage file's model under ``drive`` and the loop: an RMS
    not given is the largest the limits allow, a given one must keep them (else one
    line naming both options). Returns the settings and the sizing (None without limits).
    """
    from stagedecouple.experiment.measurement import MeasurementSettings

    rate = design.require_loop().sample_rate_hz or 10e3
    if not f_max <= 1e5 * resolution:
        raise InputError(f"--f-max {f_max:g} at --resolution {resolution:g} is "
                         f"{f_max / resolution:.3g} lines; at most 100000")
    _checks.memory(f"an experiment of --periods {periods} at --resolution {resolution:g} Hz "
                   f"and --sample-rate {rate:g} Hz", 8.0 * 16 * (periods + 1) * rate / resolution)
    try:
        settings = MeasurementSettings(
            f_min_hz=f_min, f_max_hz=f_max, resolution_hz=resolution,
            sample_rate_hz=rate,
            force_rms=1.0 if force_rms is None else force_rms,
            torque_rms=1.0 if torque_rms is None else torque_rms,
            spacing="log" if log_lines else "linear", periods=periods,
            noise_x_m=noise_x_m, noise_theta_rad=noise_theta_rad, seed=seed,
            line_set=lines, phases=phases,  # type: ignore[arg-type]
        )
    except InputError as err:
        message = str(err)
        for name, option in _SETTING_OPTIONS.items():
            message = message.replace(name, option)
        message = message.replace("line_set", "--lines")
        raise InputError(message) from None
    if all(limit is None for limit in limits):
        return settings, None
    return _sized(settings, design, force_rms, torque_rms, limits, drive)


def _sized(
    settings: MeasurementSettings, design: CommandDesign, force_rms: float | None,
    torque_rms: float | None, limits: tuple[float | None, ...], drive: Drive | None,
) -> tuple[MeasurementSettings, ExcitationSizing]:
    """The settings with each RMS sized (or checked) against the limits on the model's loop."""
    from dataclasses import replace

    from stagedecouple.experiment.program import ExcitationLimits, size_excitation

    if drive is None:
        raise InputError("--max-force, --max-torque, --max-x and --max-theta size the "
                         "excitation on the loop the target runs: give --drive or --lfx (or "
                         "a stage file with a [drive] table)")
    force_n, torque_nm, x_m, theta_rad = limits
    bounds = ExcitationLimits(force_n=force_n, torque_nm=torque_nm, x_m=x_m, theta_rad=theta_rad)
    loop = replace(design.require_loop(), sample_rate_hz=settings.sample_rate_hz)
    exit_if_unstable(design.closed_loop(drive, loop, on_plant=False), "size the excitation")
    sizing = size_excitation(design.stage, drive, settings, bounds, loop=loop)
    chosen = []
    for j, (given, option, unit) in enumerate(((force_rms, "--force-rms", "N"),
                                               (torque_rms, "--torque-rms", "N m"))):
        allowed = sizing.rms[j]
        if given is not None and given > allowed:
            name = sizing.limited_by[j]
            limit_option, limit_unit = _LIMIT_OPTIONS[name]
            raise InputError(
                f"{option} {given:g} makes a peak |{name}| of "
                f"{sizing.peaks(j + 1, given)[name]:.4g} {limit_unit} in the model, above "
                f"{limit_option} {bounds.by_signal()[name]:g}; at most {allowed:.4g} {unit} "
                f"RMS (leave out {option} to size it)")
        chosen.append(allowed if given is None else given)
    return replace(settings, force_rms=chosen[0], torque_rms=chosen[1]), sizing


def excitation_summary(settings: MeasurementSettings,
                        sizing: ExcitationSizing | None) -> dict[str, Any]:
    """The excitation's figures for ``--json`` and the tables: per experiment (``r_fx``,
    ``r_tau``) the RMS, crest factor, and with a sizing the limiting signal and the peaks the
    model predicts."""
    rms = {"r_fx": settings.force_rms, "r_tau": settings.torque_rms}
    data: dict[str, Any] = {
        "phases": settings.phases, "line_set": settings.line_set, "rms": rms,
        "crest_factor": {column: settings.multisine(channel).crest_factor  # type: ignore[arg-type]
                         for column, channel in (("r_fx", "f_x"), ("r_tau", "tau_y"))},
        "limited_by": None, "predicted_peaks": None,
    }
    if sizing is not None:
        data["limited_by"] = {"r_fx": sizing.limited_by[0], "r_tau": sizing.limited_by[1]}
        data["predicted_peaks"] = {column: sizing.peaks(j, rms[column])
                                   for j, column in ((1, "r_fx"), (2, "r_tau"))}
    return data


@app.command(short_help="Measure the plant FRF in the virtual closed-loop experiment.")
@takes_design(drive="required", loop=True, continuous=False, plant=True)
def measure(
    *,
    out: Annotated[
        Path | None, typer.Option("--out", metavar="FILE.csv",
                                  help="FRF file to write (CSV; or a device/FIFO).")
    ] = None,
    log_out: Annotated[
        Path | None,
        typer.Option("--log-out", metavar="FILE.csv|FILE.mat",
                     help="Also write the raw records of both experiments, in the log format "
                          "estimate --log reads (what a real target records)."),
    ] = None,
    design: CommandDesign,
    noise_x_nm: Annotated[
        float, typer.Option("--noise-x-nm", metavar="NANOMETRES",
                            help="Sensor noise on x_m, nm RMS.",
                            callback=checked("--noise-x-nm", _checks.non_negative))
    ] = 1.0,
    noise_theta_urad: Annotated[
        float, typer.Option("--noise-theta-urad", metavar="MICRORADIANS",
                            help="Sensor noise on θ_y, µrad RMS.",
                            callback=checked("--noise-theta-urad", _checks.non_negative))
    ] = 0.1,
    seed: SeedOption = 0,
    periods: PeriodsOption = 4,
    f_min: FMinOption = 1.0,
    f_max: FMaxOption = 1000.0,
    resolution: ResolutionOption = 1.0,
    log_lines: LogLinesOption = False,
    lines: LinesOption = "all",
    phases: PhasesOption = "low-crest",
    force_rms: ForceRmsOption = None,
    torque_rms: TorqueRmsOption = None,
    max_force: MaxForceOption = None,
    max_torque: MaxTorqueOption = None,
    max_x: MaxXOption = None,
    max_theta: MaxThetaOption = None,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Measure the 2×2 plant FRF in closed loop (multisine, sensor noise) into a CSV file.

    With --log-out, the raw records of both experiments (excitation, plant inputs,
    measured outputs, transient period included) are written too, in the format
    estimate --log reads. An existing file is replaced only with --force; a device or FIFO
    (/dev/null, a named pipe) is written into, like > FILE in a shell. The experiment
    runs the sampled loop (--sample-rate, default the stage file's [loop], else 10 kHz;
    there is no --continuous). The excitation is the excitation command's, bit for bit
    with the same options: --max-force, --max-torque, --max-x, --max-theta size its RMS on
    the stage file's model (not on --plant). Exit 1: the closed loop is unstable (nothing
    is measured).

    Example:

    \b
      stagedecouple measure --lfx 0 --f-max 300 --resolution 2 --periods 2 --out frf.csv
      stagedecouple measure --lfx 0 --max-force 5 --periods 2 --log-out log.csv
    """
    from stagedecouple.drive.drives import design_label
    from stagedecouple.experiment.frf import write_frf
    from stagedecouple.experiment.logs import write_log
    from stagedecouple.experiment.measurement import frf_of_run, run_experiment
    from stagedecouple.io.atomic import check_output_file

    if out is None and log_out is None:
        raise InputError("give --out FILE.csv (the FRF), --log-out FILE (the records), or both")
    p, d = design.stage, design.require_drive()
    loop = design.sampled_loop("the experiment")
    print_notes(p, d)
    if out is not None:
        table_format(out, formats={".csv": "csv"})
    if log_out is not None:
        table_format(log_out, "--log-out", formats={".csv": "csv", ".mat": "mat"})
    settings, sizing = measurement_settings(
        design, f_min, f_max, resolution, log_lines, periods, seed,
        force_rms, torque_rms, noise_x_nm * 1e-9, noise_theta_urad * 1e-6, lines=lines,
        phases=phases, limits=(max_force, max_torque, max_x, max_theta), drive=d)
    for path, option in ((out, "--out"), (log_out, "--log-out")):
        if path is not None:
            check_output_file(path, force, option=option)
    if out is not None and log_out is not None and out.resolve() == log_out.resolve():
        raise InputError(f"--out and --log-out name the same file {out}")
    true, drive_run, controllers = design.on_plant(d)
    exit_if_unstable(design.closed_loop(d), "measure")
    log = run_experiment(true, drive_run, settings=settings, controllers=controllers, loop=loop,
                         effects=design.effects)
    frf_data = frf_of_run(log, drive_run, settings=settings, loop=loop)
    if log_out is not None:
        write_log(log, log_out)
        typer.echo(f"wrote {log_out}: 2 experiments of {log.periods(1)} periods of "
                   f"{log.period_samples} samples at {settings.sample_rate_hz:g} Hz", err=True)
    coherence = lowest_coherence(frf_data)
    if out is not None:
        write_frf(frf_data, out)
        worst = "" if coherence is None else f"; lowest coherence {as_text(coherence)}"
        typer.echo(f"wrote {out}: {frf_data.frequency_hz.size} lines, "
                   f"drive {design_label(d, p)}{worst}", err=True)
    data: dict[str, Any] = {
        "out": None if out is None else str(out),
        "log_out": None if log_out is None else str(log_out),
        "lines": int(frf_data.frequency_hz.size),
        "drive": d.resolved(p).to_dict(), "drive_label": design_label(d, p),
        "nominal_model": loop.nominal_model, "pole_hz": loop.pole_hz,
        "sample_rate_hz": loop.sample_rate_hz, "delay_samples": loop.delay_samples,
        "plant": None if design.options.plant is None else str(design.options.plant),
        "lowest_coherence": coherence,
        **excitation_summary(settings, sizing),
    }
    if as_json:
        print_json(data)
    else:
        echo_lines(key_value_lines(data.items(), 18))




IDENTIFIED_KEYS = ("M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y", "L_m", "L_g2")
"""The nine Table I parameters that ``identify`` reports (fitted or known)."""
_IDENTIFIED_COLUMNS = (Column(10), Column(12, ">", ".6g", " "), Column(11, ">", before=" "),
                       Column(10, ">", before=" "), Column(before="  "))
"""The columns of identify's table: parameter, value, standard error, relative, unit."""
_IDENTIFIED_UNITS = {
    "M_x1": "kg", "C_x1": "N/(m/s)", "K_x1": "N/m", "M_x2": "kg", "J_y": "kg·m²",
    "C_y": "N·m/(rad/s)", "K_y": "N·m/rad", "L_m": "m", "L_g2": "m",
}
FrfFileOption = Annotated[
    Path,
    typer.Option("--frf", metavar="FILE.csv|FILE.mat",
                 help="Measured FRF file: CSV (re/im or mag/phase columns, any subset of "
                      "g11..g22) or MATLAB."),
]
ForceLfxOption = Annotated[
    bool, typer.Option("--force-lfx", help="Let --lfx replace the FRF file's own # L_fx.")
]
MeasuredLfxOption = Annotated[
    float | None,
    typer.Option(
        "--lfx", metavar="METRES",
        help="Virtual height of f_x while measuring, m; default the FRF file's '# L_fx =' line.",
        parser=as_typed, callback=checked("--lfx", length_m),
    ),
]


def _measured_delay(option: str, value: Any) -> float:
    return _checks.non_negative(option, value, largest=100.0)


MeasuredDelayOption = Annotated[
    float | None,
    typer.Option("--delay-samples", metavar="N",
                 help="The target's delay from its logged commands to its sensors, samples of "
                      "the loop; default the file's '# delay_samples', else 0 (fit it with "
                      "--fit ...,delay).",
                 callback=checked("--delay-samples", _measured_delay)),
]
FitOption = Annotated[
    str | None,
    typer.Option("--fit", metavar="NAMES",
                 help="Parameters to fit, comma separated; default "
                      "M_x1,C_x1,K_x1,J_y,C_y,K_y,L_m,L_g2 (M_x2, g, L_fx1, L_fx2 known); "
                      "add 'delay' to fit the target's delay too."),
]
PlotOption = Annotated[
    Path | None,
    typer.Option("--plot", metavar="FILE.png",
                 help="Draw the measured FRF with its ±2σ band beside the fitted model."),
]
AcceptInconsistentOption = Annotated[
    bool, typer.Option("--accept-inconsistent-fit",
                       help="Go on (exit 0) with a fit its FRF's noise does not explain.")
]


def lowest_coherence(frf: FRF) -> dict[str, float] | None:
    """The lowest coherence of every measured entry over the lines (None without coherence)."""
    if frf.coherence is None:
        return None
    return {name: float(frf.coherence[int(name[1]) - 1, int(name[2]) - 1].min())
            for name in frf.entries}


def check_measured_lfx(path: Path, file_lfx: float | None, lfx: float | None,
                        force_lfx: bool = False, required: bool = True) -> None:
    """The virtual height of a measurement: --lfx or the file's ``# L_fx``; a contradiction
    between them is refused unless --force-lfx (every command reading FRF files or logs)."""
    import numpy as np

    if lfx is not None and not np.isfinite(lfx):
        raise InputError(f"--lfx must be a finite height in m, got {lfx!r}")
    if lfx is not None and file_lfx is not None and lfx != file_lfx and not force_lfx:
        raise InputError(
            f"--lfx {lfx!r} contradicts {path}'s '# L_fx = {file_lfx!r}' (the height it was "
            f"measured at); leave out --lfx, or add --force-lfx if the file is wrong")
    if required and lfx is None and file_lfx is None:
        raise InputError(
            f"{path}: no '# L_fx = <metres>' line; give the virtual height at which f_x "
            f"was applied while measuring with --lfx METRES"
        )


def _fit_progress(evaluations: int, cost: float) -> None:
    typer.echo(f"fit: {evaluations} evaluations, cost {cost:.4g}", err=True)


def _identify_frf(
    frf_file: Path, known: StageParameters, lfx: float | None, fit: str | None = None,
    force_lfx: bool = False, delay_samples: float | None = None,
) -> tuple[Identification, FRF]:
    """Read the FRF file, fit the stage with progress on stderr, and say how the fit ended:
    converged or not, and whether its FRF's noise explains it (each warning a line)."""
    from stagedecouple.experiment.frf import FRF_FILE_LIMIT, read_frf
    from stagedecouple.experiment.identify import identify
    from stagedecouple.io.inputs import check_input_file

    check_input_file(frf_file, FRF_FILE_LIMIT, what="FRF file", option="--frf")
    measured = read_frf(frf_file)
    check_measured_lfx(frf_file, measured.L_fx, lfx, force_lfx)
    result = identify(measured, known, fit=fit, L_fx=lfx, progress=_fit_progress,
                      delay_samples=delay_samples, source=str(frf_file))
    if result.note:
        typer.echo(f"note: {result.note}", err=True)
    if result.converged:
        typer.echo(f"fit: converged after {result.evaluations} evaluations, residual "
                   f"{result.residual:.3g}", err=True)
    else:
        typer.echo(f"warning: the fit did not converge after {result.evaluations} "
                   f"evaluations: {result.message}", err=True)
    verdict = result.fit
    if verdict is not None and verdict.consistent is not None:
        typer.echo(f"fit: cost {verdict.cost_per_line:.4g} a line, {verdict.ratio:.3g} times "
                   f"what the FRF's noise explains ({verdict.expected_cost_per_line:.4g}): "
                   f"{'consistent' if verdict.consistent else 'NOT consistent'}", err=True)
    for text in result.warnings:
        typer.echo(f"warning: {text}", err=True)
    return result, measured


def _check_plot(plot: Path | None, force: bool) -> None:
    """Refuse a --plot that is not a new .png file (or one --force may replace), before work."""
    if plot is not None:
        from stagedecouple.io.atomic import check_output_file

        table_format(plot, formats={".png": "png"}, option="--plot")
        check_output_file(plot, force)


def _plot_fit(plot: Path | None, measured: FRF, result: Identification) -> None:
    """Draw the fit beside the measurement into ``plot`` (the figure of figures/fit.py)."""
    if plot is not None:
        from stagedecouple.figures.base import save_png
        from stagedecouple.figures.fit import fit_figure

        save_png(fit_figure(measured, result), plot)
        typer.echo(f"wrote {plot}", err=True)


def _refuse_inconsistent(result: Identification, accept: bool, what: str) -> None:
    """Exit 1 for a fit its FRF's noise does not explain, unless the user accepts it."""
    if result.consistent is False and not accept:
        typer.echo(f"stagedecouple: error: will not {what} from a fit that its FRF's noise "
                   f"does not explain (see the warnings above); fix the cause, or add "
                   f"--accept-inconsistent-fit", err=True)
        raise typer.Exit(1)


@app.command(name="identify", short_help="Fit the stage parameters to a measured FRF file.")
@takes_design()
def identify_command(
    *,
    frf_file: FrfFileOption,
    design: CommandDesign,
    lfx: MeasuredLfxOption = None,
    force_lfx: ForceLfxOption = False,
    fit: FitOption = None,
    delay_samples: MeasuredDelayOption = None,
    accept_inconsistent: AcceptInconsistentOption = False,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.toml",
                     help="Write the fitted stage as a complete stage file."),
    ] = None,
    plot: PlotOption = None,
    force: ForceOption = False,
) -> None:
    """Fit the stage parameters to a measured FRF (exit 1 if the fit does not converge).

    The stage file gives the known values (M_x2, g, L_fx1, L_fx2) and the start of the fit.
    The fit is weighted by the FRF's standard deviations (gij_std, from the spread over
    periods) and judged against them: a cost per line well above what that noise explains
    means the model misses something, and each likely cause is a 'warning:' line (a delay,
    distortion, a resonance, ...). The logged forces' share must realize '# L_fx' with the
    stage file's motor heights. With --out, the fitted stage is written (motor heights and g
    included), also when the fit did not converge or is not consistent (the exit code says
    so). Exit 1: the fit did not converge, or its FRF's noise does not explain it (unless
    --accept-inconsistent-fit).

    Example:

    \b
      stagedecouple identify --frf frf.csv --out fitted.toml
    """
    import numpy as np

    from stagedecouple.io.atomic import check_output_file
    from stagedecouple.loop.design_file import save_design

    if out is not None:
        table_format(out, formats={".toml": "toml"})
        check_output_file(out, force)
    _check_plot(plot, force)
    result, measured = _identify_frf(frf_file, design.stage, lfx, fit, force_lfx,
                                     delay_samples)
    if out is not None:
        save_design(result.parameters, out)
        typer.echo(f"wrote {out}", err=True)
    _plot_fit(plot, measured, result)
    p = result.parameters
    data = result.to_dict()
    data["parameters"] = {name: getattr(p, name) for name in IDENTIFIED_KEYS}
    if as_json:
        print_json(data)
    else:
        typer.echo(f"# {frf_file} at L_fx = {result.L_fx:g} m; fitted {', '.join(result.fitted)}")
        rows: list[tuple[Any, ...]] = [("parameter", "value", "std. error", "relative", "unit")]
        for name in IDENTIFIED_KEYS:
            value = getattr(p, name)
            se = result.standard_errors.get(name)
            if se is None:
                se_text, rel_text = ("held" if name in result.held else "known"), ""
            elif not np.isfinite(se):
                se_text, rel_text = "–", "–"
            else:
                se_text = f"{se:.3g}"
                rel_text = f"{100.0 * se / abs(value):.3g} %" if value != 0.0 else "–"
            rows.append((name, value, se_text, rel_text, _IDENTIFIED_UNITS[name]))
        echo_lines(table_lines(_IDENTIFIED_COLUMNS, rows))
        brk = result.break_frequency_hz
        consistent = {True: "yes", False: "no", None: "– (no noise floor)"}[result.consistent]
        echo_lines(key_value_lines([
            ("delay_samples", f"{result.delay_samples:.4g}"
             + (f" ± {result.standard_errors['delay']:.2g} (fitted)"
                if "delay" in result.standard_errors else " (known)")),
            ("residual", f"{result.residual:.4g}  (RMS weighted log error)"),
            ("break_frequency_hz", "–" if brk is None else f"{brk:.6g}"),
            ("converged", "yes" if result.converged else "no"),
            ("consistent", consistent),
        ], 18))
    if not result.converged:
        raise typer.Exit(1)
    _refuse_inconsistent(result, accept_inconsistent, "go on")


@app.command(name="tune", short_help="Identify the stage from a measured FRF, tune the hybrid.")
@takes_design(loop="fitted")
def tune_command(
    *,
    frf_file: FrfFileOption,
    design: CommandDesign,
    lfx: MeasuredLfxOption = None,
    force_lfx: ForceLfxOption = False,
    fit: FitOption = None,
    accept_inconsistent: AcceptInconsistentOption = False,
    form: FormOption = None,
    filter_order: FilterOrderOption = None,
    as_json: JsonOption = False,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="FILE.toml",
                     help="Write the fitted stage with the tuned hybrid as [drive] and [loop]; "
                          "then step --stage FILE runs it."),
    ] = None,
    plot: PlotOption = None,
    force: ForceOption = False,
) -> None:
    """Identify the stage from a measured FRF and tune the hybrid drive (exit 1 if no fit).

    Prints a_cor, a_cog, the cutoff (break frequency of g21) and the fitted CoG height.
    --form and --filter-order shape the tuned hybrid; --pole-hz, --sample-rate (or
    --continuous) and --nominal-model are the loop written as [loop] with --out.
    --delay-samples is the target's delay: the fit's (between the logged commands and
    sensors) and the [loop]'s; with --fit ...,delay the fitted delay, rounded, goes to
    [loop]. A fit its FRF's noise does not explain is not tuned (exit 1, the warnings
    name the likely cause) unless --accept-inconsistent-fit.

    Example:

    \b
      stagedecouple tune --frf frf.csv --out tuned.toml
    """
    from stagedecouple.drive.drives import parse_drive
    from stagedecouple.experiment.identify import tune
    from stagedecouple.io.atomic import check_output_file
    from stagedecouple.loop.design_file import save_design

    if out is not None:
        table_format(out, formats={".toml": "toml"})
        check_output_file(out, force)
    settings, delay_samples = design.require_loop(), design.options.delay_samples
    _check_plot(plot, force)
    result, measured = _identify_frf(frf_file, design.stage, lfx, fit, force_lfx,
                                     delay_samples)
    _plot_fit(plot, measured, result)
    if delay_samples is None and settings.sample_rate_hz is not None and (
            "delay" in result.fitted or measured.delay_samples is not None):
        settings = replace(settings, delay_samples=round(result.delay_samples))
    if result.converged:
        _refuse_inconsistent(result, accept_inconsistent, "tune")
    try:
        tuning = tune(result)
    except InputError as err:
        if result.converged:
            raise
        typer.echo(f"stagedecouple: cannot tune the unconverged fit: {err}", err=True)
        raise typer.Exit(1) from None
    tuned = parse_drive(name="hybrid", low=0.0, high=tuning.L_g2, cutoff_hz=tuning.cutoff_hz,
                        filter_order=filter_order, form=form,
                        options=CLI_DRIVE_OPTIONS).resolved(result.parameters)
    data: dict[str, Any] = {**tuning.to_dict(), "drive": tuned.to_dict(),
                            "drive_label": tuned.label, "loop": settings.to_dict(),
                            "converged": result.converged,
                            "fit": None if result.fit is None else result.fit.to_dict(),
                            "warnings": list(result.warnings)}
    if out is not None and result.converged:
        save_design(result.parameters, out, drive=tuned, loop=settings)
        typer.echo(f"wrote {out}", err=True)
    if as_json:
        print_json(data)
    else:
        notes = {
            "a_cor": "    (thrust ratio for L_fx = 0, CoR drive)",
            "a_cog": "    (thrust ratio for L_fx = L_g2, CoG drive)",
            "cutoff_hz": "Hz  (break frequency of g21 of the fitted stage)",
            "L_g2": "m   (fitted CoG height)",
        }
        echo_lines(table_lines((Column(10), Column(12, ">", ".6g", " "), Column(before=" ")),
                               [(key, data[key], note) for key, note in notes.items()]))
        echo_lines(key_value_lines([("drive", data["drive"]), ("drive_label", tuned.label),
                                    ("loop", data["loop"]),
                                    ("converged", "yes" if result.converged else "no")], 10))
    if not result.converged:
        raise typer.Exit(1)


