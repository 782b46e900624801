"""The command of the adaptive hybrid: ``adapt``."""

from __future__ import annotations

import math
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import (
    Column,
    ForceOption,
    JsonOption,
    SeedOption,
    app,
    as_text,
    check_out_folder,
    checked,
    echo_lines,
    exit_if_unstable,
    print_json,
    save_into,
    table_lines,
)
from stagedecouple.cli.design import CommandDesign, takes_design
from stagedecouple.errors import InputError

if TYPE_CHECKING:
    from stagedecouple.drive.drives import Hybrid
    from stagedecouple.model.parameters import StageParameters
    from stagedecouple.studies.adaptive_scenario import AdaptiveRun


def _moves(option: str, value: Any) -> int:
    return _checks.count(option, value, low=1, high=10_000)


def _noise(option: str, value: Any) -> float:
    return _checks.non_negative(option, value)


@app.command(name="adapt", short_help="Online CoG estimation and the adaptive hybrid.")
@takes_design(loop=True, continuous=False, plant=True)
def adapt_command(
    *,
    design: CommandDesign,
    moves: Annotated[int, typer.Option("--moves", metavar="N", help="Number of moves.",
                                       callback=checked("--moves", _moves))] = 20,
    payload_at: Annotated[
        list[str] | None,
        typer.Option("--payload-at", metavar="MOVE:KG:HEIGHT_M",
                     help="Add a payload of KG kg with its CoG HEIGHT_M m above the CoR before "
                          "move MOVE (0-based); repeatable."),
    ] = None,
    noise_scale: Annotated[
        float, typer.Option("--noise-scale", metavar="FACTOR",
                            help="Factor on the sensor noise (1 nm on x_m, 0.1 µrad on θ_y).",
                            callback=checked("--noise-scale", _noise))] = 1.0,
    no_retune: Annotated[bool, typer.Option(
        "--no-retune", help="Leave out re-tuning from a fresh FRF measurement (the slow part).")
    ] = False,
    robust: Annotated[Path | None, typer.Option(
        "--robust", metavar="FILE",
        help="The robust hybrid: the [drive] of this stage file (optimize --out writes "
             "robust.toml); default: designed here on --stage as optimize does with its "
             "defaults (±10 %, ±20 % CoG, 200 stages; about 10 s).")] = None,
    no_robust: Annotated[bool, typer.Option(
        "--no-robust", help="Leave out the robust hybrid (its design is the other slow part).")
    ] = False,
    seed: SeedOption = 0,
    as_json: JsonOption = False,
    out: Annotated[Path | None, typer.Option("--out", metavar="DIR",
                                             help="Write the figures (PNG + CSV) here.")] = None,
    force: ForceOption = False,
) -> None:
    """Repeated moves (step test, scan test) while the payload changes; the drive adapts.

    The controller and every drive are designed on --stage; the moves run on --plant
    (default: --stage) with the payloads of --payload-at added before the moves named.
    Compared, the five strategies: the paper's hybrid on the model, the robust hybrid
    (--robust, or designed as optimize does), the exact drive on the model, re-tuning
    from a fresh FRF measurement after every payload change, and the adaptive hybrid,
    which estimates the CoG from each move and updates its heights and cutoff; beside
    them, as references, the paper's rule and the optimal hybrid tuned on the true
    stage. Prints the peak θ_y error of every strategy in every move (JSON:
    peak_theta_error_urad_by_strategy, one list a strategy; peak_theta_error_urad is the
    adaptive hybrid's).
    The loop is the sampled loop of every loop command: --sample-rate (default the
    stage file's [loop], else 10 kHz; there is no --continuous, the estimator runs on
    the samples), c1 and c2 designed at --pole-hz on --nominal-model, and
    --delay-samples of computation delay between controller and plant (the estimator
    is given the commands the plant receives, which the controller knows). Exit 1 if
    the first move's loop (the paper's hybrid designed on --stage, run on --plant) is
    unstable (nothing is run), or the adaptive hybrid's loop is unstable in a later
    move (the results are still printed, its peaks null).
    The estimator tests every move against the model (its equation error over the
    error the sensor noise leaves): where the model does not fit (a cable, an actuator
    lag, a sensor delay, motor gains: a --plant file's [plant] table) the adaptation
    is frozen and a warning names the likely cause (JSON: model_valid per move,
    warnings); a supervisor falls back to the last design that did better when a
    move's measured peak error is worse than the stale design's (supervisor_fallback).

    Example:

    \b
      stagedecouple adapt --moves 8 --payload-at 4:1.0:0.05 --no-retune --no-robust --out adapt
    """
    from stagedecouple.studies.adaptive_scenario import (
        ScenarioSettings,
        parse_payload_change,
        run_scenario,
    )

    nominal, true, effects = design.stage, design.true_stage, design.effects
    changes = tuple(parse_payload_change(text) for text in (payload_at or []))
    for change in changes:
        if change.move >= moves:
            raise InputError(f"--payload-at {change.move}:{change.mass_kg:g}:"
                             f"{change.height_m:g}: MOVE must be below --moves {moves}")
    if robust is not None and no_robust:
        raise InputError("give --robust FILE or --no-robust, not both")
    robust_given = _robust_file(robust, nominal) if robust is not None else None
    check_out_folder(out, force)
    loop = design.sampled_loop("adapt")
    settings = ScenarioSettings(moves=moves, payloads=changes, noise_scale=noise_scale, seed=seed,
                                loop=loop)
    try:
        for m in range(moves):
            settings.stage_at(true, m)
    except InputError as err:
        raise InputError(f"--payload-at: {err}") from None
    from stagedecouple.drive.drives import Hybrid

    exit_if_unstable(design.closed_loop(Hybrid()),
                      "run the adaptive scenario (the paper's hybrid on --stage, the first move)")
    robust_drive = robust_given
    if robust_drive is None and not no_robust:
        from stagedecouple.studies.robust_design import robust_design
        from stagedecouple.studies.uncertainty import default_uncertainty

        robust_drive = robust_design(nominal, default_uncertainty(nominal),
                                     evaluation=settings.step_test).drive.resolved(nominal)
    run = run_scenario(nominal, true, settings=settings, robust_drive=robust_drive,
                       retune=not no_retune, effects=effects)
    data = {**run.to_dict(), "nominal_model": loop.nominal_model,
            "delay_samples": loop.delay_samples,
            "plant_effects": None if effects is None else effects.to_dict(),
            "robust_drive": None if robust_drive is None else robust_drive.to_dict(),
            "robust_from": (None if robust_drive is None else str(robust) if robust is not None
                            else "designed as optimize does")}
    if out is not None:
        from stagedecouple.figures.adaptive import estimate_figure, peaks_figure
        from stagedecouple.figures.base import save_figure

        def save(folder: Path) -> list[Path]:
            written: list[Path] = []
            for name, make in (("adaptive_peaks", peaks_figure), ("adaptive_estimate",
                                                                  estimate_figure)):
                fig, fig_data = make(run)
                written += save_figure(fig, fig_data, folder, name)
            return written

        paths = save_into(out, force, save)
        if not as_json:
            for path in paths:
                typer.echo(f"wrote {path}", err=True)
    if as_json:
        print_json(data)
    else:
        _print_table(run, not no_retune, robust_drive)
        for line in run.warnings:
            typer.echo(f"warning: {line}", err=True)
    unstable = [m for m, v in enumerate(run.peak_theta_error_urad["adaptive"])
                if not math.isfinite(v)]
    if unstable:
        typer.echo(f"stagedecouple: error: the adaptive hybrid's loop is unstable in move"
                   f"{'s' if len(unstable) > 1 else ''} {', '.join(map(str, unstable))}",
                   err=True)
        raise typer.Exit(1)


def _peak(value: float) -> str:
    return "unstable" if not math.isfinite(value) else f"{value:.4g}"


def _robust_file(path: Path, nominal: StageParameters) -> Hybrid:
    """The robust hybrid of ``--robust FILE``: a hybrid [drive] designed for --stage's model."""
    from stagedecouple.drive.drives import Hybrid
    from stagedecouple.io.inputs import check_input_file
    from stagedecouple.loop.design_file import load_design
    from stagedecouple.model.parameters import STAGE_FILE_LIMIT

    check_input_file(path, STAGE_FILE_LIMIT, what="stage file", option="--robust")
    design = load_design(path)
    if not isinstance(design.drive, Hybrid):
        raise InputError(f"--robust {path}: needs a [drive] table with a hybrid "
                         f"(optimize --out writes robust.toml)")
    other = [k for k, v in design.stage.to_dict().items() if v != getattr(nominal, k)]
    if other:
        raise InputError(f"--robust {path}: designed for another stage than --stage "
                         f"({', '.join(other)} differ)")
    return design.drive.resolved(nominal)


def _print_table(run: AdaptiveRun, retuned: bool, robust: Hybrid | None) -> None:
    settings = run.settings
    names = list(run.peak_theta_error_urad)
    columns = (Column(4, ">"), Column(4, before="  "), Column(12, ">", ".3f", "  "),
               Column(16, ">", ".3f", "  "), *(Column(len(n), ">", _peak, "  ") for n in names))
    header, *rows = table_lines(columns, [
        ("move", "kind", "true_L_g2_mm", "L_g2_estimate_mm", *names),
        *((m, settings.kind(m), run.true_L_g2_m[m] * 1e3, run.L_g2_estimate_m[m] * 1e3,
           *(run.peak_theta_error_urad[n][m] for n in names)) for m in range(settings.moves))])
    echo_lines([header + "   (peak θ_y error, µrad; true-* are references, tuned on the true "
                "stage)", *rows])
    typer.echo(f"converged_after_moves {as_text(run.converged_after_moves)} "
               f"({as_text(run.converged_after_s)} s of motion)")
    typer.echo(f"drive {run.final_drive.label}")
    if robust is not None:
        typer.echo(f"robust {robust.label}")
    if retuned:
        typer.echo(f"re-tuning spent {run.retune_seconds:.4g} s of FRF experiments")
