"""From the virtual stage to a real one: ``excitation`` (signals out) and ``estimate`` (logs in)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import (
    ForceOption,
    JsonOption,
    SeedOption,
    app,
    as_text,
    as_typed,
    checked,
    echo_lines,
    in_hz,
    key_value_lines,
    length_m,
    print_json,
    save_into,
    table_format,
)
from stagedecouple.cli.design import CommandDesign, takes_design
from stagedecouple.cli.experiment import (
    FMaxOption,
    FMinOption,
    ForceRmsOption,
    LinesOption,
    LogLinesOption,
    MaxForceOption,
    MaxThetaOption,
    MaxTorqueOption,
    MaxXOption,
    MeasuredDelayOption,
    PeriodsOption,
    PhasesOption,
    ResolutionOption,
    TorqueRmsOption,
    check_measured_lfx,
    excitation_summary,
    lowest_coherence,
    measurement_settings,
)
from stagedecouple.errors import InputError


@app.command(short_help="Write the FRF experiment's excitation for a real-time target.")
@takes_design(drive="optional", loop=True, continuous=False)
def excitation(
    *,
    out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                      help="Folder to write excitation.csv, .mat and .toml into.")],
    design: CommandDesign,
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
    """Write the two experiments of measure sample by sample, for a real target to play.

    Experiment 1 adds r_fx to f_x*, experiment 2 adds r_tau to τ_y*, each for one
    transient period and the averaged ones, at the sample rate (--sample-rate, else the
    stage file's [loop], else 10 kHz). The folder gets excitation.csv
    (time_s,experiment,r_fx,r_tau), excitation.mat (the same columns) and
    excitation.toml (lines, detection lines, phases, amplitudes, RMS, crest factors,
    seeds, periods, sample rate; the sizing). --max-force, --max-torque, --max-x and
    --max-theta size each experiment's RMS to the largest for which the stage file's
    model, under the drive (--drive, --lfx, or [drive]) and loop the target runs,
    predicts peaks within them; a --force-rms or --torque-rms given is checked against
    them instead. With the same options, the signals are bit for bit those measure
    adds. The target logs the records estimate --log reads.

    Example:

    \b
      stagedecouple excitation --out excitation --periods 8
      stagedecouple excitation --out sized --drive hybrid --max-force 5 --lines odd-odd
    """
    from stagedecouple.experiment.program import write_excitation
    from stagedecouple.io.atomic import check_output_folder

    limits = (max_force, max_torque, max_x, max_theta)
    d = design.require_drive() if design.options.given_drive else design.drive
    settings, sizing = measurement_settings(
        design, f_min, f_max, resolution, log_lines, periods, seed, force_rms,
        torque_rms, lines=lines, phases=phases, limits=limits, drive=d)
    check_output_folder(out, force)
    written = save_into(out, force, lambda folder: write_excitation(settings, folder, sizing))
    first = settings.multisine("f_x")
    summary: dict[str, Any] = {
        "out": str(out),
        "files": [str(path) for path in written],
        "sample_rate_hz": settings.sample_rate_hz,
        "period_samples": first.samples_per_period,
        "periods": settings.total_periods,
        "transient_periods": settings.transient_periods,
        "lines": int(first.lines.size),
        "f_min_hz": float(first.frequencies_hz[0]),
        "f_max_hz": float(first.frequencies_hz[-1]),
        "detection_lines": int(first.detection_lines.size),
        "drive_label": None if sizing is None or d is None else d.label,
        **excitation_summary(settings, sizing),
    }
    if as_json:
        print_json(summary)
        return
    for path in written:
        typer.echo(f"wrote {path}", err=True)
    typer.echo(f"2 experiments of {settings.total_periods} periods of "
               f"{first.samples_per_period} samples at {settings.sample_rate_hz:g} Hz, "
               f"{first.lines.size} lines {summary['f_min_hz']:g}-{summary['f_max_hz']:g} Hz; "
               f"skip {settings.transient_periods} period(s) when estimating", err=True)
    echo_lines(key_value_lines(((key, summary[key]) for key in (
        "lines", "detection_lines", "line_set", "phases", "rms", "crest_factor", "limited_by",
        "drive_label", "predicted_peaks")), 16))


def _skip_count(option: str, value: Any) -> int:
    return _checks.integer(option, value, low=0, high=1_000_000)


@app.command(short_help="Estimate the plant FRF from recorded logs of the two experiments.")
def estimate(
    log: Annotated[Path, typer.Option("--log", metavar="FILE.csv|FILE.mat",
                                      help="The recorded experiments (the log format).")],
    out: Annotated[Path, typer.Option("--out", metavar="FILE.csv|FILE.mat",
                                      help="FRF file to write (CSV; .mat for MATLAB).")],
    skip_periods: Annotated[
        int, typer.Option("--skip-periods", metavar="N",
                          help="Periods of each experiment discarded first (the transient).",
                          callback=checked("--skip-periods", _skip_count))
    ] = 1,
    lfx: Annotated[
        float | None,
        typer.Option("--lfx", metavar="METRES",
                     help="Virtual height of f_x while measuring, m, for a log without "
                          "'# L_fx ='.", parser=as_typed, callback=checked("--lfx", length_m)),
    ] = None,
    force_lfx: Annotated[
        bool, typer.Option("--force-lfx", help="Let --lfx replace the log's own # L_fx.")
    ] = False,
    loop_rate: Annotated[
        float | None,
        typer.Option("--loop-rate", metavar="HZ",
                     help="The controller's rate when the target logged only every k-th "
                          "sample, Hz (or 10kHz); default the log's '# loop_rate_hz', else "
                          "its sample_rate_hz.",
                     parser=as_typed, callback=checked("--loop-rate", in_hz(_checks.positive))),
    ] = None,
    delay_samples: MeasuredDelayOption = None,
    ignore_time: Annotated[
        bool, typer.Option("--ignore-time",
                           help="Do not read time_s (it may be absent or not a number): the "
                                "samples are 1/sample_rate_hz apart.")
    ] = False,
    trim: Annotated[
        bool, typer.Option("--trim",
                           help="Drop the partial period of an experiment that starts or stops "
                                "mid-period: keep its last whole periods.")
    ] = False,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Estimate the 2×2 plant FRF from the time series a target recorded.

    The log (CSV, or a .mat with one variable a column) holds
    time_s,experiment,r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y after '# sample_rate_hz',
    '# period_samples' and optionally '# L_fx' lines. The excited lines are found from
    r_fx and r_tau; G = [Y1 Y2][U1 U2]^-1 at each, averaged over the periods after
    --skip-periods, with coherence: the estimator of measure, valid in closed and open
    loop. --lfx gives the virtual height if the log has none (one that contradicts the
    log's is refused unless --force-lfx). Other columns are ignored. time_s may have an
    offset and float32 rounding; its steps must be 1/sample_rate_hz, and with
    --ignore-time it is not read. --trim drops the first len % period_samples samples
    of each experiment (the excitation is periodic: the estimate does not depend on where
    a period starts). The FRF file gets each entry's standard deviation
    from the spread over the periods (gij_std), the share f_x1/(f_x1 + f_x2) the forces
    showed, the loop's rate (the hold identify models) and the target's delay if known;
    what the log shows of distortion (periodic power at lines the excitation leaves out),
    coarse quantization or a hybrid left running is a 'warning:' line, kept in the file.

    Example:

    \b
      stagedecouple estimate --log log.csv --out estimated.csv
    """
    from stagedecouple.experiment.estimate import estimate_frf
    from stagedecouple.experiment.frf import write_frf
    from stagedecouple.experiment.logs import LOG_FILE_LIMIT, load_log
    from stagedecouple.io.atomic import check_output_file
    from stagedecouple.io.inputs import check_input_file

    check_input_file(log, LOG_FILE_LIMIT, what="log file", option="--log")
    table_format(out, formats={".csv": "csv", ".mat": "mat"})
    check_output_file(out, force)
    reading = load_log(log, ignore_time=ignore_time, trim=trim)
    records = reading.log
    check_measured_lfx(log, records.L_fx, lfx, force_lfx, required=False)
    if lfx is not None:
        records = replace(records, L_fx=lfx)
    if loop_rate is not None:
        if records.loop_rate_hz is not None and loop_rate != records.loop_rate_hz:
            raise InputError(f"--loop-rate {loop_rate:g} contradicts {log}'s '# loop_rate_hz = "
                             f"{records.loop_rate_hz:g}'; leave one out")
        records = replace(records, loop_rate_hz=loop_rate)
    if delay_samples is not None:
        if records.delay_samples is not None and delay_samples != records.delay_samples:
            raise InputError(f"--delay-samples {delay_samples:g} contradicts {log}'s "
                             f"'# delay_samples = {records.delay_samples:g}'; leave one out")
        records = replace(records, delay_samples=delay_samples)
    least = min(records.periods(1), records.periods(2))
    if skip_periods >= least:
        raise InputError(f"--skip-periods {skip_periods} leaves no period of {log} to average "
                         f"(an experiment has {least})")
    frf = estimate_frf(records, skip_periods=skip_periods)
    write_frf(frf, out)
    coherence = lowest_coherence(frf)
    averaged = [records.periods(j) - skip_periods for j in (1, 2)]
    summary = {
        "out": str(out),
        "lines": int(frf.frequency_hz.size),
        "f_min_hz": float(frf.frequency_hz[0]),
        "f_max_hz": float(frf.frequency_hz[-1]),
        "periods_averaged": averaged,
        "log_rate_hz": records.sample_rate_hz,
        "sample_rate_hz": frf.sample_rate_hz,
        "delay_samples": frf.delay_samples,
        "L_fx": frf.L_fx,
        "thrust_ratio": frf.thrust_ratio,
        "lowest_coherence": coherence,
        "warnings": list(frf.warnings),
        "trimmed_samples": list(reading.trimmed),
    }
    if as_json:
        print_json(summary)
    if trim:
        typer.echo(f"--trim: dropped the first {reading.trimmed[0]} samples of experiment 1 "
                   f"and {reading.trimmed[1]} of experiment 2 (partial periods; the periods "
                   f"are counted back from each experiment's last sample)", err=True)
    typer.echo(f"wrote {out}: {frf.frequency_hz.size} lines {frf.frequency_hz[0]:g}-"
               f"{frf.frequency_hz[-1]:g} Hz, {averaged[0]} and {averaged[1]} periods "
               f"averaged; lowest coherence {as_text(coherence)}", err=True)
    for text in frf.warnings:
        typer.echo(f"warning: {text}", err=True)
    if frf.L_fx is None:
        typer.echo("note: the log gives no L_fx; identify and tune will need --lfx METRES",
                   err=True)
