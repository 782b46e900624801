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
    SampleRateOption,
    SeedOption,
    StageOption,
    _checked,
    _design,
    _print_json,
    _save_into,
    _table_format,
    app,
)
from stagedecouple.cli.experiment import (
    FMaxOption,
    FMinOption,
    ForceRmsOption,
    LogLinesOption,
    PeriodsOption,
    ResolutionOption,
    TorqueRmsOption,
    _check_measured_lfx,
    _measurement_settings,
)
from stagedecouple.errors import InputError


@app.command(short_help="Write the FRF experiment's excitation for a real-time target.")
def excitation(
    out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                      help="Folder to write excitation.csv, .mat and .toml into.")],
    stage: StageOption = None,
    seed: SeedOption = 0,
    periods: PeriodsOption = 4,
    f_min: FMinOption = 1.0,
    f_max: FMaxOption = 1000.0,
    resolution: ResolutionOption = 1.0,
    log_lines: LogLinesOption = False,
    force_rms: ForceRmsOption = 1.0,
    torque_rms: TorqueRmsOption = 1.0,
    sample_rate: SampleRateOption = None,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Write the two experiments of `measure` sample by sample, for a real target to play.

    Experiment 1 adds r_fx to f_x*, experiment 2 adds r_tau to τ_y*, each for one
    transient period and the averaged ones, at the sample rate (--sample-rate, else the
    stage file's [loop], else 10 kHz). The folder gets excitation.csv
    (time_s,experiment,r_fx,r_tau), excitation.mat (the same columns) and
    excitation.toml (lines, phases, amplitudes, RMS, seeds, periods, sample rate). With
    the same options, the signals are bit for bit those `measure` adds. The target logs
    the records `estimate --log` reads.

    Example:

    \b
      stagedecouple excitation --out excitation --periods 8
    """
    from stagedecouple.experiment.program import write_excitation
    from stagedecouple.io.atomic import check_output_folder

    design = _design(stage)
    settings = _measurement_settings(design, sample_rate, f_min, f_max, resolution, log_lines,
                                     periods, seed, force_rms, torque_rms)
    check_output_folder(out, force)
    written = _save_into(out, force, lambda folder: write_excitation(settings, folder))
    first = settings.multisine("f_x")
    summary = {
        "out": str(out),
        "files": [str(path) for path in written],
        "sample_rate_hz": settings.sample_rate_hz,
        "period_samples": first.samples_per_period,
        "periods": settings.total_periods,
        "transient_periods": settings.transient_periods,
        "lines": int(first.lines.size),
        "f_min_hz": float(first.frequencies_hz[0]),
        "f_max_hz": float(first.frequencies_hz[-1]),
    }
    if as_json:
        _print_json(summary)
    else:
        for path in written:
            typer.echo(f"wrote {path}", err=True)
        typer.echo(f"2 experiments of {settings.total_periods} periods of "
                   f"{first.samples_per_period} samples at {settings.sample_rate_hz:g} Hz, "
                   f"{first.lines.size} lines {summary['f_min_hz']:g}-{summary['f_max_hz']:g} Hz; "
                   f"skip {settings.transient_periods} period(s) when estimating", err=True)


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
                          callback=_checked("--skip-periods", _skip_count))
    ] = 1,
    lfx: Annotated[
        float | None,
        typer.Option("--lfx", metavar="METRES",
                     help="Virtual height of f_x while measuring, m, for a log without "
                          "'# L_fx ='."),
    ] = None,
    force_lfx: Annotated[
        bool, typer.Option("--force-lfx", help="Let --lfx replace the log's own # L_fx.")
    ] = False,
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
    --skip-periods, with coherence: the estimator of `measure`, valid in closed and open
    loop. --lfx gives the virtual height if the log has none (one that contradicts the
    log's is refused unless --force-lfx). Other columns are ignored. time_s may have an
    offset and float32 rounding; its steps must be 1/sample_rate_hz, and with
    --ignore-time it is not read. --trim drops the first len % period_samples samples
    of each experiment (the excitation is periodic: the estimate does not depend on where
    a period starts).

    Example:

    \b
      stagedecouple estimate --log log.csv --out estimated.csv
    """
    from stagedecouple.experiment.estimate import estimate_frf
    from stagedecouple.experiment.frf import write_frf
    from stagedecouple.experiment.logs import LOG_FILE_LIMIT, load_log
    from stagedecouple.io.atomic import check_output_file
    from stagedecouple.io.inputs import check_input_file

    check_input_file(log, LOG_FILE_LIMIT, "log file", "--log")
    _table_format(out, formats={".csv": "csv", ".mat": "mat"})
    check_output_file(out, force)
    reading = load_log(log, ignore_time=ignore_time, trim=trim)
    records = reading.log
    _check_measured_lfx(log, records.L_fx, lfx, force_lfx, required=False)
    if lfx is not None:
        records = replace(records, L_fx=lfx)
    least = min(records.periods(1), records.periods(2))
    if skip_periods >= least:
        raise InputError(f"--skip-periods {skip_periods} leaves no period of {log} to average "
                         f"(an experiment has {least})")
    frf = estimate_frf(records, skip_periods)
    write_frf(frf, out)
    assert frf.coherence is not None
    coherence = {f"coh_{i + 1}{j + 1}": float(frf.coherence[i, j].min())
                 for i in range(2) for j in range(2)}
    averaged = [records.periods(j) - skip_periods for j in (1, 2)]
    summary = {
        "out": str(out),
        "lines": int(frf.frequency_hz.size),
        "f_min_hz": float(frf.frequency_hz[0]),
        "f_max_hz": float(frf.frequency_hz[-1]),
        "periods_averaged": averaged,
        "sample_rate_hz": frf.sample_rate_hz,
        "L_fx": frf.L_fx,
        "lowest_coherence": coherence,
        "trimmed_samples": list(reading.trimmed),
    }
    if as_json:
        _print_json(summary)
    if trim:
        typer.echo(f"--trim: dropped the first {reading.trimmed[0]} samples of experiment 1 "
                   f"and {reading.trimmed[1]} of experiment 2 (partial periods; the periods "
                   f"are counted back from each experiment's last sample)", err=True)
    typer.echo(f"wrote {out}: {frf.frequency_hz.size} lines {frf.frequency_hz[0]:g}-"
               f"{frf.frequency_hz[-1]:g} Hz, {averaged[0]} and {averaged[1]} periods "
               f"averaged; lowest coherence g11 "
               f"{coherence['coh_11']:.3f}, g22 {coherence['coh_22']:.3f}", err=True)
    if frf.L_fx is None:
        typer.echo("note: the log gives no L_fx; identify and tune will need --lfx METRES",
                   err=True)
