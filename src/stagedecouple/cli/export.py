"""``export``: the sampled controller of a design as second-order sections and C99 code."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any

import typer

from stagedecouple import _checks
from stagedecouple.cli.common import (
    ForceOption,
    JsonOption,
    app,
    check_out_folder,
    checked,
    print_json,
    print_notes,
    save_into,
)
from stagedecouple.cli.design import CommandDesign, takes_design


def _limit(option: str, value: Any) -> float:
    return _checks.positive(option, value, largest=1e30)


ForceLimitOption = Annotated[
    float | None,
    typer.Option("--force-limit", metavar="NEWTONS", callback=checked("--force-limit", _limit),
                 help="Largest force of each x motor, N: f_x* is scaled before the split so "
                      "that both stay within it (anti-windup on c1). Overrides the stage "
                      "file's [limits] force_max_n."),
]
TorqueLimitOption = Annotated[
    float | None,
    typer.Option("--torque-limit", metavar="NM", callback=checked("--torque-limit", _limit),
                 help="Largest torque tau_y, N m (anti-windup on c2). Overrides the stage "
                      "file's [limits] torque_max_nm."),
]


@app.command(name="export",
             short_help="Write the sampled controller as second-order sections and C99 code.")
@takes_design(drive="required", loop=True, continuous=False)
def export_command(
    *,
    out: Annotated[Path, typer.Option("--out", metavar="DIR",
                                      help="Folder for controller.json and the C files.")],
    design: CommandDesign,
    force_limit: ForceLimitOption = None,
    torque_limit: TorqueLimitOption = None,
    as_json: JsonOption = False,
    force: ForceOption = False,
) -> None:
    """Write c1, c2 and the thrust distribution of a design, sampled as the simulation does.

    The design is the stage file's [drive] and [loop] (what tune --out writes), or the
    options. The folder gets controller.json (every filter as second-order sections, with
    the sample rate, signals, units, stage and drive) and stagedecouple_controller.h / .c
    (C99, no allocation, no global state; -DSD_REAL=float for a single-precision build).
    A hybrid is written in the one-filter form of Fig. 7(d). The computation delay
    (--delay-samples, [loop] delay_samples) is recorded, not built in: it is the target's.
    The code takes six inputs (x_ref, theta_ref, x_m, theta_y and the excitations r_fx,
    r_tau, added before the split), holds its outputs on a sample that is not finite (a
    fault flag), starts bumplessly (sd_controller_init), and with --force-limit /
    --torque-limit (or [limits]) keeps the actuators within them with anti-windup.

    Example:

      stagedecouple export --stage tuned.toml --out controller --force-limit 40
    """
    from stagedecouple.export.controller import sampled_controller, write_controller
    from stagedecouple.loop.design_file import Limits

    p, d, settings = design.stage, design.require_drive(), design.require_loop()
    base = design.file.limits or Limits()
    limits = Limits(force_max_n=base.force_max_n if force_limit is None else force_limit,
                    torque_max_nm=base.torque_max_nm if torque_limit is None else torque_limit)
    print_notes(p, d)
    check_out_folder(out, force)
    controller = sampled_controller(p, d, settings, limits)
    written = save_into(out, force, lambda folder: write_controller(folder, controller))
    for path in written:
        typer.echo(f"wrote {path}", err=True)
    summary: dict[str, Any] = {
        "files": [str(path) for path in written],
        "sample_rate_hz": controller.sample_rate_hz,
        "delay_samples": settings.delay_samples,
        "drive": controller.drive.to_dict(),
        "drive_label": controller.drive.label,
        "sections": {f.name: f.n_sections for f in controller.filters},
        "limits": {"force_max_n": limits.force_max_n, "torque_max_nm": limits.torque_max_nm},
    }
    if as_json:
        print_json(summary)
    else:
        typer.echo(f"{controller.drive.label} at {controller.sample_rate_hz:g} Hz: "
                   + ", ".join(f"{f.name} {f.n_sections} section{'s' * (f.n_sections != 1)}"
                               for f in controller.filters)
                   + "; " + _describe_limits(limits))


def _describe_limits(limits: Any) -> str:
    force = ("no force limit" if limits.force_max_n is None
             else f"motors within {limits.force_max_n:g} N")
    torque = ("no torque limit" if limits.torque_max_nm is None
              else f"tau_y within {limits.torque_max_nm:g} N m")
    return f"{force}, {torque}"
