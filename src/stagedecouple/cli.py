"""The ``stagedecouple`` command line: parse, call the library, print.

Every command takes ``--stage FILE`` (a TOML stage file; Table I when absent)
and prints JSON with ``--json``. Bad input of any kind ends in one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import typer
from typer.exceptions import TyperException

from stagedecouple.drives import Drive, named_drive, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.frequency import frequency_response
from stagedecouple.parameters import StageParameters, load_stage
from stagedecouple.plant import break_frequency_hz

app = typer.Typer(
    name="stagedecouple",
    help="CoR/CoG hybrid-driven decoupling of x and pitch for high-precision scan stages.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)

StageOption = Annotated[
    Path | None,
    typer.Option("--stage", metavar="FILE", help="Stage file (TOML, [stage]); default Table I."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
DriveOption = Annotated[
    str | None,
    typer.Option("--drive", metavar="cor|cog|hybrid", help="Thrust distribution; or give --lfx."),
]
LfxOption = Annotated[
    float | None,
    typer.Option("--lfx", metavar="METRES", help="Fixed virtual actuation height above CoR, m."),
]
CutoffOption = Annotated[
    float | None,
    typer.Option(
        "--cutoff", metavar="HZ",
        help="Hybrid cutoff in Hz; default the break frequency of g21 of the stage model.",
    ),
]
FormOption = Annotated[
    str, typer.Option("--form", metavar="c|d", help="Hybrid block diagram: Fig. 7(c) or 7(d).")
]


def _stage(path: Path | None) -> StageParameters:
    return StageParameters() if path is None else load_stage(path)


def _drive(name: str | None, lfx: float | None, cutoff: float | None, form: str) -> Drive:
    if cutoff is not None and (name or "").lower() != "hybrid":
        raise InputError("--cutoff applies to --drive hybrid only")
    if form not in ("c", "d"):
        raise InputError(f"--form must be 'c' or 'd' (Fig. 7), got {form!r}")
    hybrid_form: Literal["c", "d"] = "c" if form == "c" else "d"
    return named_drive(name, lfx, cutoff_hz=cutoff, form=hybrid_form)


def _notes(params: StageParameters, drive: Drive) -> None:
    for note in drive.split_notes(params):
        typer.echo(f"note: {note}", err=True)


def _print_json(data: Any) -> None:
    typer.echo(json.dumps(data, indent=2))


@app.command()
def params(stage: StageOption = None, as_json: JsonOption = False) -> None:
    """The stage parameters (SI units) and derived values: a_cor, a_cog, break frequency."""
    p = _stage(stage)
    data: dict[str, Any] = dict(p.to_dict())
    data["pitch_stiffness"] = p.pitch_stiffness
    data["a_cor"] = ratio_for_height(p, 0.0)
    data["a_cog"] = ratio_for_height(p, p.L_g2)
    data["break_frequency_hz"] = break_frequency_hz(p)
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
        typer.echo(f"{key:<20} {value:>12.6g} {units[key]}")


@app.command()
def frf(
    freq: Annotated[
        list[float],
        typer.Option("--freq", metavar="HZ [HZ ...]", help="Frequencies in Hz."),
    ],
    stage: StageOption = None,
    drive: DriveOption = None,
    lfx: LfxOption = None,
    cutoff: CutoffOption = None,
    form: FormOption = "d",
    as_json: JsonOption = False,
) -> None:
    """The 2×2 frequency response (x_m, θ_y) / (f_x, τ_y) under one drive."""
    p = _stage(stage)
    d = _drive(drive, lfx, cutoff, form)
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


@app.command()
def bode(
    out: Annotated[Path, typer.Option("--out", metavar="DIR", help="Folder for PNGs and CSVs.")],
    stage: StageOption = None,
    cutoff: CutoffOption = None,
) -> None:
    """Fig. 6 (g21 over L_fx) and the model's Fig. 8 (all g_ij), as PNG with CSV beside."""
    from stagedecouple.figures import figure6, figure8_model, save_figure

    p = _stage(stage)
    if out.exists() and not out.is_dir():
        raise InputError(f"--out {out}: exists and is not a folder")
    written: list[Path] = []
    for name, (fig, data) in (
        ("fig6", figure6(p)),
        ("fig8", figure8_model(p, cutoff_hz=cutoff)),
    ):
        written += save_figure(fig, data, out, name)
        typer.echo(f"wrote {name}.png and {name}.csv", err=True)
    for path in written:
        typer.echo(str(path))


def _is_number(token: str) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _expand_list_option(argv: Sequence[str], option: str) -> list[str]:
    """``--freq 1 10 100`` → ``--freq 1 --freq 10 --freq 100`` (click takes one value a flag).

    A flag with no number after it is left as it is, for click to report.
    """
    out: list[str] = []
    taking = pending = False
    for token in argv:
        if taking and _is_number(token):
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
    """Run the command line; bad input ends in one line on stderr and exit code 2."""
    args = list(sys.argv[1:] if argv is None else argv)
    command = typer.main.get_command(app)
    try:
        code = command.main(
            args=_expand_list_option(args, "--freq"),
            prog_name="stagedecouple",
            standalone_mode=False,
        )
    except InputError as err:
        _fail(str(err), 2)
    except typer.Abort:
        _fail("interrupted", 130)
    except TyperException as err:  # click's usage errors: unknown option, bad or missing value
        _fail(" ".join(err.format_message().split()), 2)
    except np.linalg.LinAlgError as err:
        _fail(f"numerical failure: {err}", 1)
    if isinstance(code, int) and code != 0:
        raise SystemExit(code)


def _fail(message: str, code: int) -> None:
    typer.echo(f"stagedecouple: error: {message}", err=True)
    raise SystemExit(code)
