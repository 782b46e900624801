"""Many designs at once: ``sweep``, ``robust``, ``optimize``."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.errors import InputError

if TYPE_CHECKING:  # imported lazily by the commands that use them
    from stagedecouple.model.parameters import StageParameters
    from stagedecouple.studies.uncertainty import UncertaintySet

from stagedecouple.cli.common import (
    DurationOption,
    ForceOption,
    JsonOption,
    SeedOption,
    StepAxisOption,
    StepUradOption,
    app,
    as_text,
    as_typed,
    check_out_folder,
    checked,
    chunk_count,
    echo_lines,
    exit_if_unstable,
    job_count,
    key_value_lines,
    micrometre_step,
    print_json,
    print_notes,
    save_into,
    table_format,
)
from stagedecouple.cli.design import CommandDesign, takes_design


@app.command(short_help="Evaluate a grid of designs, locally or on a dask cluster.")
@takes_design(drive="optional", loop=True, six_dof=True)
def sweep(
    *,
    out: Annotated[Path, typer.Option("--out", metavar="FILE.parquet|FILE.csv",
                                      help="Table to write; its extension gives the format.")],
    vary: Annotated[
        list[str],
        typer.Option("--vary", metavar="NAME=START:STOP:COUNT",
                     help="A swept axis (repeat for more): a stage parameter, cutoff, lfx, "
                          "low, high, payload_kg or pole_hz; add :log for log spacing."),
    ],
    design: CommandDesign,
    metric: Annotated[
        list[str] | None,
        typer.Option("--metric", metavar="NAME [NAME ...]",
                     help="Metrics: peak_theta_error_urad (default), x_final_um, "
                          "x_overshoot_percent, settling_time_s, peak_f_x1_n, peak_f_x2_n, "
                          "peak_motor_force_n (the larger of the two), peak_torque_nm, "
                          "peak_g21_rad_per_n. A 6-DOF stage: the other axes' peak deviations "
                          "(theta_y_urad, y_um, ...), peak_force_NAME_n, "
                          "peak_actuator_force_n (default all)."),
    ] = None,
    axis: StepAxisOption = None,
    step_um: Annotated[float | None, typer.Option(
        "--step-um", metavar="MICROMETRES",
        help="A 6-DOF stage: the step of a translation --axis, µm (or 5mm; default 100).",
        parser=as_typed, callback=checked("--step-um", micrometre_step))] = None,
    step_urad: StepUradOption = None,
    payload_height: Annotated[
        float, typer.Option("--payload-height", metavar="METRES", help="Payload CoG above CoR, m.",
                            callback=checked("--payload-height", _checks.finite))
    ] = 0.0,
    duration: DurationOption = 0.4,
    chunk: Annotated[int, typer.Option("--chunk", metavar="N", help="Designs a chunk.",
                                       callback=checked("--chunk", chunk_count))] = 500,
    jobs: Annotated[int, typer.Option("--jobs", metavar="N", help="Local worker processes.",
                                      callback=checked("--jobs", job_count))] = 1,
    scheduler: Annotated[
        str | None,
        typer.Option("--scheduler", metavar="ADDRESS",
                     help="dask.distributed scheduler; its results are unpickled: trusted "
                          "clusters only."),
    ] = None,
    resume: Annotated[
        bool, typer.Option("--resume", help="Continue an interrupted sweep. Each part found is "
                           "checked (Parquet, columns, rows, designs, version, sha256) and, if "
                           "bad, recomputed.")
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
    """Evaluate every design of a grid; chunks are written as they finish and can resume.

    --out is one table, its format from the extension (.parquet or .csv). Unstable designs
    are rows with stable = 0, not an exit code. Killing the sweep (Ctrl-C, SIGTERM, SIGHUP:
    exit 130; kill -9) ends its worker processes, and a killed worker ends it (exit 1);
    --resume continues from the chunks done.

    A 6-DOF stage (--stage FILE with a [body] table) varies mass_kg, cog_x, cog_y, cog_z
    (m), actuator.NAME.x|y|z (m; NAME an actuator of the file), cutoff or cutoff_x,
    cutoff_y, cutoff_z (Hz; the hybrid) and pole_hz; each row is a step on --axis.

    Example:

    \b
      stagedecouple sweep --vary cutoff=5:30:6 --duration 0.1 --out sweep.csv
    """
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

    from stagedecouple.io.atomic import check_output_file
    from stagedecouple.loop.settings import StepTest
    from stagedecouple.studies.sweep import SweepSpec, parse_axis, read_table, run_sweep

    fmt: Any = table_format(out, stream=False)  # its parts folder goes beside it
    spec: Any
    if design.rigid is not None:
        spec = _six_dof_spec(design, vary, metric, axis, step_um, step_urad, payload_height,
                             duration, chunk)
        axes, metrics = spec.axes, spec.columns
    else:
        given = [o for o, v in (("--axis", axis), ("--step-um", step_um),
                                ("--step-urad", step_urad)) if v is not None]
        if given:
            raise InputError(f"{given[0]} needs a 6-DOF stage (--stage FILE with a [body] "
                             f"table); the 2-DOF sweep steps x")
        axes = tuple(parse_axis(v) for v in vary)
        names = {a.name for a in axes}
        if not design.options.names_drive and "lfx" in names:  # an lfx axis: fixed heights
            base = design.drive_with(lfx=0.0)
        else:  # the sweep's default base drive: the hybrid
            base = design.drive or design.drive_with(name="hybrid")
        spec = SweepSpec(
            axes, metrics=tuple(metric or ("peak_theta_error_urad",)), stage=design.stage,
            drive=base, loop=design.require_loop(), payload_height_m=payload_height,
            test=StepTest(duration_s=duration), chunk_size=chunk,
        )
        metrics = spec.metrics
    names = {a.name for a in axes}
    if plot is not None and plot not in metrics:
        raise InputError(f"--plot {plot}: not one of the metrics of this sweep")
    chosen = plot_axes.split(",") if plot_axes else None
    if chosen is not None and (plot is None or not 1 <= len(chosen) <= 2
                               or any(c not in names for c in chosen)
                               or len(set(chosen)) != len(chosen)):
        raise InputError(f"--plot-axes {plot_axes}: name one or two different swept axes "
                         f"({', '.join(a.name for a in axes)}), with --plot METRIC")
    for suffix in (".png", ".csv") if plot is not None else ():
        check_output_file(out.parent / f"{out.stem}_{plot}{suffix}", force, option="--plot")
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
        result = run_sweep(spec, out, fmt=fmt, jobs=jobs,
                           scheduler=scheduler, resume=resume, force=force, progress=progress)
    finally:
        if task:
            bar.stop()
    typer.echo(f"wrote {result.designs} designs to {out} in {time.perf_counter() - start:.1f} s "
               f"({result.chunks_reused} chunks found done)", err=True)
    if plot is not None:
        from stagedecouple.figures.base import save_figure  # matplotlib only for --plot
        from stagedecouple.figures.sweep import sweep_figure

        fig, data = sweep_figure(read_table(out), axes, plot, chosen)
        for path in save_figure(fig, data, out.parent, f"{out.stem}_{plot}"):
            typer.echo(f"wrote {path}", err=True)
    if as_json:
        print_json(result.to_dict())
    else:
        echo_lines(key_value_lines(result.to_dict().items(), 16))


def _six_dof_spec(design: CommandDesign, vary: list[str], metric: list[str] | None,
                  axis: str | None, step_um: float | None, step_urad: float | None,
                  payload_height: float, duration: float, chunk: int) -> Any:
    """The sweep of a 6-DOF stage (:mod:`stagedecouple.studies.six_dof_sweep`): its axes,
    the step on ``axis`` (µm or µrad as typed, default 100), the drive of the options (by
    default the hybrid)."""
    from stagedecouple.drive.virtual_point import HybridPointDrive
    from stagedecouple.loop.settings import StepTest
    from stagedecouple.model.protocol import signal_names
    from stagedecouple.studies.six_dof_sweep import SixDofSweepSpec, parse_six_dof_axis

    stage = design.rigid
    assert stage is not None
    if payload_height != 0.0:
        raise InputError("--payload-height is a 2-DOF payload's height; a 6-DOF sweep varies "
                         "mass_kg and cog_x, cog_y, cog_z")
    axes = tuple(parse_six_dof_axis(v) for v in vary)
    stepped = "x" if axis is None else axis
    task = signal_names(stage.axes)
    if stepped not in task:
        raise InputError(f"--axis must be one of {', '.join(task)}, got {stepped!r}")
    rotation = stepped.startswith("theta_")
    if rotation and step_um is not None:
        raise InputError(f"--step-um is a translation's step; --axis {stepped} takes "
                         f"--step-urad")
    if not rotation and step_urad is not None:
        raise InputError(f"--step-urad is a rotation's step; --axis {stepped} takes --step-um")
    typed = step_urad if rotation else step_um
    return SixDofSweepSpec(
        axes, stage=stage, drive=design.point_drive or HybridPointDrive(), axis=stepped,
        step=(100.0 if typed is None else typed) * 1e-6, metrics=tuple(metric or ()),
        loop=design.require_loop(), test=StepTest(duration_s=duration), chunk_size=chunk)


# --- identify and tune commands (issue 4) ---------------------------------------



def _fraction(option: str, value: Any) -> float:
    x = _checks.non_negative(option, value)
    if not x < 1.0:
        raise InputError(f"{option} must be in [0, 1), got {value!r}")
    return x


def _sample_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=100_000)


ToleranceOption = Annotated[
    float,
    typer.Option("--tolerance", metavar="REL",
                 help="Relative tolerance on every stage parameter, not g (0.1 = ±10 %).",
                 callback=checked("--tolerance", _fraction)),
]
TolOption = Annotated[
    list[str] | None,
    typer.Option("--tol", metavar="NAME=REL",
                 help="Tolerance of one parameter, overriding --tolerance (repeat; 0 = known)."),
]
PayloadShiftOption = Annotated[
    float,
    typer.Option("--payload-shift", metavar="REL",
                 help="A payload that moves the CoG by ± this fraction of L_g2 (0: none).",
                 callback=checked("--payload-shift", _fraction)),
]
SamplesOption = Annotated[
    int, typer.Option("--samples", metavar="N", help="Monte Carlo draws, 1 to 100000.",
                      callback=checked("--samples", _sample_count))
]


def _uncertainty(
    p: StageParameters, tolerance: float, tol: list[str] | None, payload_shift: float
) -> UncertaintySet:
    """The uncertainty set of --tolerance, --tol NAME=REL and --payload-shift."""
    import numpy as np

    from stagedecouple.studies.uncertainty import PayloadRange, UncertaintySet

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
            UncertaintySet(relative={name: rel})  # raises, naming the parameter (and a close match)
        relative[name] = rel
    if not (np.isfinite(payload_shift) and 0.0 <= payload_shift < 1.0):
        raise InputError(f"--payload-shift must be in [0, 1), got {payload_shift!r}")
    payload = PayloadRange.cog_shift(p, fraction=payload_shift) if payload_shift > 0.0 else None
    return UncertaintySet(relative={k: v for k, v in relative.items() if v != 0.0}, payload=payload)


def _evaluation(design: CommandDesign) -> Any:
    """The robustness study's settings for a sampled loop (it has no continuous form)."""
    from stagedecouple.studies.robust import EvaluationSettings

    design.sampled_loop("the robustness study")
    return EvaluationSettings(loop=design.require_loop())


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
@takes_design(drive="required", loop=True, continuous=False)
def robust_command(
    *,
    design: CommandDesign,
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
    The study runs the sampled loop (--sample-rate; there is no --continuous).

    Example:

    \b
      stagedecouple robust --drive hybrid --samples 50
    """
    from stagedecouple.drive.implemented import implemented
    from stagedecouple.studies.robust import evaluate_drive

    p, d, loop = design.stage, design.require_drive(), design.require_loop()
    evaluation = _evaluation(design)
    print_notes(p, d)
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
        print_json(data)
    else:
        # the JSON's own keys (nested ones dotted); no number (an unstable loop) shown so
        mc, worst_case = data["monte_carlo"], data["worst_case"]
        rows = {
            "drive_label": r.label,
            "nominal_peak_theta_error_urad": data["nominal_peak_theta_error_urad"],
            "nominal_peak_force_n": data["nominal_peak_force_n"],
            "nominal_g21_peak_rad_per_n": data["nominal_g21_peak_rad_per_n"],
            "monte_carlo.peak_theta_error_urad": mc["peak_theta_error_urad"],
            "monte_carlo.g21_peak_rad_per_n": mc["g21_peak_rad_per_n"],
            "monte_carlo.fraction_unstable": mc["fraction_unstable"],
            "worst_case.peak_theta_error_urad": worst_case["peak_theta_error_urad"],
            "worst_case.source": worst_case["source"],
            "worst_case.point": {k: v for k, v in r.worst.point.items() if v != 0.0} or "nominal",
        }
        echo_lines(key_value_lines(
            ((key, as_text(value).replace("–", "unstable") if value is not None else "unstable")
             for key, value in rows.items()), 34))
    if not r.worst.stable:
        typer.echo("warning: a stage of the uncertainty set makes the closed loop UNSTABLE "
                   "(worst_case.stable is false)", err=True)
        raise typer.Exit(1)


@app.command(name="optimize", short_help="Robust hybrid design, compared with the other drives.")
@takes_design(loop=True, continuous=False)
def optimize_command(
    *,
    design: CommandDesign,
    tolerance: ToleranceOption = 0.1,
    tol: TolOption = None,
    payload_shift: PayloadShiftOption = 0.2,
    force_limit: Annotated[
        float, typer.Option("--force-limit", metavar="NEWTONS",
                            help="Peak force of each x motor in the nominal step test, N.",
                            callback=checked("--force-limit", _checks.positive))
    ] = 50.0,
    samples: SamplesOption = 200,
    seed: SeedOption = 0,
    as_json: JsonOption = False,
    jobs: Annotated[int, typer.Option("--jobs", metavar="N",
                                      help="Processes for the design's searches (the same design).",
                                      callback=checked("--jobs", job_count))] = 2,
    out: Annotated[
        Path | None,
        typer.Option("--out", metavar="DIR",
                     help="Write comparison.csv, comparison.md, robustness.png/.csv and "
                          "robust.toml (the stage with the robust hybrid as [drive]) here."),
    ] = None,
    force: ForceOption = False,
) -> None:
    """Design the hybrid (cutoff, filter order, heights) for the worst case, and compare.

    The table: CoR, CoG, the paper's hybrid (cutoff at the break frequency, heights 0 and
    L_g2), the robust hybrid and the exact drive; nominal, Monte Carlo and worst case.
    The study runs the sampled loop (--sample-rate; there is no --continuous); the robust
    hybrid is of Fig. 7(d) form, so there is no --form. Exit 1: the nominal loop is unstable.

    Example:

    \b
      stagedecouple optimize --samples 50 --out robust
    """
    from stagedecouple.io.atomic import write_text_atomic
    from stagedecouple.loop.design_file import save_design
    from stagedecouple.studies.robust_design import compare_drives

    p, loop = design.stage, design.require_loop()
    _check_samples(samples)
    evaluation = _evaluation(design)
    check_out_folder(out, force)
    u = _uncertainty(p, tolerance, tol, payload_shift)
    from stagedecouple.drive.drives import Hybrid

    exit_if_unstable(design.closed_loop(Hybrid()), "design for robustness")
    say = _elapsed_echo()
    comparison = compare_drives(p, u, n_samples=samples, seed=seed, force_limit_n=force_limit,
                                evaluation=evaluation, progress=say, jobs=jobs)
    written: list[Path] = []
    robust_drive = comparison.design.drive.resolved(p)
    if out is not None:
        from stagedecouple.figures.base import save_figure  # matplotlib: 1 s to import
        from stagedecouple.figures.robust import comparison_figure

        fig, fig_data = comparison_figure(comparison)

        def save(folder: Path) -> list[Path]:
            return [write_text_atomic(folder / "comparison.csv", comparison.to_csv()),
                    write_text_atomic(folder / "comparison.md", comparison.to_markdown()),
                    *save_figure(fig, fig_data, folder, "robustness"),
                    Path(save_design(p, folder / "robust.toml", drive=robust_drive, loop=loop))]

        written = save_into(out, force, save)
        for path in written:
            typer.echo(f"wrote {path}", err=True)
    say("optimize: done")
    if as_json:
        data = {"nominal_model": loop.nominal_model, "pole_hz": loop.pole_hz,
                "drive": robust_drive.to_dict(), **comparison.to_dict()}
        data["files"] = [str(path) for path in written]
        print_json(data)
    else:
        typer.echo(comparison.to_markdown(), nl=False)


# --- scan command (issue 5) ------------------------------------------------------


