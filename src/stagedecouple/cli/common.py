"""The pieces every command shares: the typer app, option types and their checks,
and the steps from a stage file to a drive, a loop and an output folder.

Every command takes ``--stage FILE`` (a TOML stage file; Table I when absent)
and prints JSON with ``--json``. Bad input of any kind ends in one line on
stderr and exit code 2, never a traceback.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer

from stagedecouple import _checks
from stagedecouple.errors import InputError

if TYPE_CHECKING:  # imported by the functions that use them: the options need none of them
    from stagedecouple.drive.drives import Drive, Height
    from stagedecouple.loop.closed import ClosedLoop
    from stagedecouple.model.parameters import StageParameters

NominalModelName = Literal["suspended", "rigid"]
"""The values of ``--nominal-model``: :data:`stagedecouple.loop.design.NominalModel`, written
here so that the options do not import the loop design (tests/test_startup.py checks they agree)."""

app = typer.Typer(
    name="stagedecouple",
    help="CoR/CoG hybrid-driven decoupling of x and pitch for high-precision scan stages.\n\n"
         "Units: SI (m, N, kg, rad, s) wherever an option does not say otherwise; frequencies "
         "in Hz; an option in another unit says it in its name (--step-um, --window-ms, "
         "--noise-x-nm), and every metavar names the unit (METRES, HZ, NEWTONS); a length "
         "or frequency may carry its own (-33mm, 13.4Hz, 10kHz, 84.4rad/s), a height "
         "beyond ±1 m is refused (a stage file's too, unless --force-units). A 2-DOF stage "
         "file may carry the design ([drive], [loop]); options override it (a 6-DOF one, "
         "[body], takes them from the options). --json prints one "
         "strict JSON document (null for a non-finite number); --out is a file where a "
         "command writes one table (the format from its extension) and a folder where it "
         "writes several. Exit 2: bad input; exit 1: an unstable loop or a fit that did not "
         "converge, or a worker process killed; exit 130: interrupted (Ctrl-C, SIGTERM, "
         "SIGHUP).\n\n"
         "Example:\n\n\b\n  stagedecouple step --drive hybrid --json",
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)


def _version(value: bool) -> None:
    if value:
        from stagedecouple import __version__
        from stagedecouple._compiled import in_use  # finds the kernels; imports no numpy

        typer.echo("\n".join((f"stagedecouple {__version__}", *in_use())))
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[bool, typer.Option("--version", help="Print the version and exit.",
                                          callback=_version, is_eager=True)] = False,
) -> None:
    """CoR/CoG hybrid-driven decoupling of x and pitch for high-precision scan stages."""

def checked(option: str, check: Callable[[str, Any], Any]) -> Callable[[Any], Any]:
    """A typer callback running one of :mod:`stagedecouple._checks` on an option's value."""

    def callback(value: Any) -> Any:
        return value if value is None else check(option, value)

    return callback


def _order(option: str, value: Any) -> int:
    from stagedecouple.drive.filters import MAX_ORDER

    return _checks.integer(option, value, low=1, high=MAX_ORDER)


def chunk_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=100_000)


def job_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=1024)


def _seed(option: str, value: Any) -> int:
    return _checks.integer(option, value, low=0, high=2**63 - 1)


def _sample_rate(option: str, value: Any) -> float:
    from stagedecouple.loop.closed import sample_rate

    return sample_rate(value, option)


def delay_samples_count(option: str, value: Any) -> int:
    from stagedecouple.loop.closed import delay_samples

    return delay_samples(value, option)


_ANGLES = {"rad": 1e6, "mrad": 1e3, "urad": 1.0, "µrad": 1.0, "μrad": 1.0, "nrad": 1e-3,
           "deg": math.pi / 180.0 * 1e6}
"""What one unit of an angle typed with its unit is in µrad (``--step-urad 20urad``)."""


def micrometre_step(option: str, value: Any) -> float:
    """A step option's value in µm (``--step-um``) or µrad (``--step-urad``): a number in that
    unit, or one with its own (``5mm`` is 5000 µm, ``0.1mrad`` 100 µrad); zero refused.

    Examples
    --------
    >>> micrometre_step("--step-um", "5mm"), micrometre_step("--step-urad", "20urad")
    (5000.0, 20.0)
    """
    if isinstance(value, str) and not _plain(value):
        if option.endswith("urad"):
            text = value.strip()
            unit = text.lstrip("+-.0123456789eE ")
            number = text[:len(text) - len(unit)].strip()
            if unit not in _ANGLES or not _plain(number):
                raise InputError(f"{option} {value}: an angle, in µrad (e.g. 20 or 20urad; "
                                 f"rad, mrad, deg are converted)")
            value = float(number) * _ANGLES[unit]
        else:
            try:
                value = _checks.quantity(option, value, "m") * 1e6
            except InputError:
                raise InputError(f"{option} {value}: a length, in µm (e.g. 5 or 5um; m, mm, "
                                 f"nm are converted)") from None
    elif isinstance(value, str):
        value = float(value)
    x = _checks.finite(option, value, largest=1e6)
    if x == 0.0:
        raise InputError(f"{option} must not be zero")
    return x


def period_count(option: str, value: Any) -> int:
    return _checks.count(option, value, high=10_000)


def _duration(option: str, value: Any) -> float:
    from stagedecouple.loop.settings import MAX_DURATION_S

    return _checks.positive(option, value, largest=MAX_DURATION_S)


def _height(option: str, value: str | None) -> Height | None:
    """A height option: metres (or a length with its unit, ``-51mm``), or ``cor`` / ``cog``."""
    if value is None:
        return None
    if value.lower() == "cor":
        return "cor"
    if value.lower() == "cog":
        return "cog"
    try:
        float(value)
    except ValueError:
        if not any(c.isdigit() for c in value):
            raise InputError(f"{option} must be a height in m, cor or cog, "
                             f"got {value!r}") from None
    return length_m(option, value)


def length_m(option: str, value: Any) -> float:
    """A height option's value in metres: a number (m) or a length with its unit (``-51mm``);
    beyond ±1 m of the CoR refused, naming the unit that fits (a height in mm typed as m)."""
    x = _checks.finite(option, _checks.quantity(option, value, "m"))
    if abs(x) > _checks.HEIGHT_LIMIT_M:
        doubt = _checks.height_doubt(x)
        unit = _checks.height_unit(x)
        hint = f"; {doubt}" if doubt else ""
        if unit is not None and _plain(value):
            hint += f" (write {x * unit[1]:g} or {value}{unit[0].replace('µ', 'u')})"
        raise InputError(f"{option} {value}: a height in metres beyond "
                         f"±{_checks.HEIGHT_LIMIT_M:g} m of the CoR{hint}")
    return x


def _plain(value: Any) -> bool:
    """``value`` is a bare number (no unit typed)."""
    try:
        float(value)
    except (TypeError, ValueError):
        return False
    return True


def in_hz(check: Callable[[str, Any], Any]) -> Callable[[str, Any], Any]:
    """``check`` of a frequency option, its value first in Hz (``10kHz``, ``84.4rad/s``)."""

    def checked(option: str, value: Any) -> Any:
        return check(option, _checks.quantity(option, value, "Hz"))

    return checked


def as_typed(value: str) -> str:
    """typer's conversion of a value with a unit: none (the option's callback converts it)."""
    return value


def heights_m(option: str, values: list[str]) -> list[float]:
    """A list of heights (``--lfx 0 -0.02`` on bode), each as :func:`length_m`."""
    return [length_m(option, v) for v in values]


def frequency_doubts(params: StageParameters, **given: float | None) -> None:
    """A ``warning:`` line for each frequency option given that looks typed in rad/s: its
    value / 2π within 2 % of the stage's break frequency or of the paper's 20 Hz poles."""
    from stagedecouple.model.plant import break_frequency_hz

    plausible = [20.0]
    try:
        plausible.insert(0, break_frequency_hz(params))
    except InputError:  # a stage without a break frequency: the 20 Hz poles only
        pass
    for option, value in given.items():
        hz = None if value is None else _checks.rad_per_s_doubt(value, plausible)
        if value is not None and hz is not None:
            name = "--" + option.replace("_", "-")
            typer.echo(f"warning: {name} {value:g} Hz: is it in rad/s? {hz:.4g} Hz (write "
                       f"{hz:.4g} or {value:g}rad/s); read as {value:g} Hz", err=True)


CLI_DRIVE_OPTIONS = {"name": "--drive", "height": "--lfx", "low": "--low", "high": "--high",
                     "cutoff_hz": "--cutoff", "filter_order": "--filter-order", "form": "--form"}
"""The option of each :func:`~stagedecouple.drive.drives.parse_drive` parameter, for messages."""


SeedOption = Annotated[
    int, typer.Option("--seed", metavar="N", help="Seed of the random draws, a whole number >= 0.",
                      callback=checked("--seed", _seed))
]
DurationOption = Annotated[
    float, typer.Option("--duration", metavar="SECONDS", help="Length of the step test, s.",
                        callback=checked("--duration", _duration))
]
StageOption = Annotated[
    Path | None,
    typer.Option("--stage", metavar="FILE",
                 help="Stage file (TOML, [stage], or [body] for a 6-DOF stage); default Table I."),
]
JsonOption = Annotated[bool, typer.Option("--json", help="Print JSON instead of a table.")]
StepAxisOption = Annotated[str | None, typer.Option(
    "--axis", metavar="x|y|z|theta_x|theta_y|theta_z",
    help="A 6-DOF stage: the axis stepped (default x).")]
StepUradOption = Annotated[float | None, typer.Option(
    "--step-urad", metavar="MICRORADIANS",
    help="A 6-DOF stage: the step of a rotation --axis, µrad (or 0.1mrad; default 100).",
    parser=as_typed, callback=checked("--step-urad", micrometre_step))]
DriveOption = Annotated[
    str | None,
    typer.Option(
        "--drive", metavar="cor|cog|combined|hybrid|exact",
        help="Thrust distribution; or give --lfx (combined: a 6-DOF stage's point)."
    ),
]
LfxOption = Annotated[
    float | None,
    typer.Option("--lfx", metavar="METRES",
                 help="Fixed virtual actuation height above CoR, m (or -33mm; within ±1 m).",
                 parser=as_typed, callback=checked("--lfx", length_m)),
]
def _cutoffs(option: str, value: Any) -> float | tuple[float, float, float]:
    """One cutoff in Hz, or three (``HZ,HZ,HZ``: one a force axis of a 6-DOF stage)."""
    one = in_hz(_checks.positive)
    if not (isinstance(value, str) and "," in value):
        return float(one(option, value))
    parts = value.split(",")
    if len(parts) != 3:
        raise InputError(f"{option} must be one frequency or three (HZ,HZ,HZ, one a force "
                         f"axis of a 6-DOF stage), got {value!r}")
    a, b, c = (float(one(option, part.strip())) for part in parts)
    return (a, b, c)


CutoffOption = Annotated[
    float | None,
    typer.Option(
        "--cutoff", metavar="HZ",
        help="Hybrid cutoff in Hz (or 13.4Hz, 84.4rad/s); default the break frequency of g21 "
             "of the stage model. A 6-DOF stage: HZ or HZ,HZ,HZ (one a force axis).",
        parser=as_typed, callback=checked("--cutoff", _cutoffs),
    ),
]
PointOption = Annotated[
    str | None,
    typer.Option("--point", metavar="X,Y,Z",
                 help="A 6-DOF stage: the fixed virtual point, m from the CoR (or cor, cog, "
                      "combined)."),
]
FilterOrderOption = Annotated[
    int | None,
    typer.Option("--filter-order", metavar="N", help="Hybrid complementary filter order, 1-4.",
                 callback=checked("--filter-order", _order)),
]
FormOption = Annotated[
    str | None,
    typer.Option("--form", metavar="c|d", help="Hybrid: Fig. 7(c), or 7(d) (default)."),
]
LowOption = Annotated[
    str | None,
    typer.Option("--low", metavar="METRES|cor|cog",
                 help="Hybrid height below the cutoff, m above the CoR (or -33mm); default "
                      "the CoR. A 6-DOF stage: cor, cog, combined or X,Y,Z (m)."),
]
HighOption = Annotated[
    str | None,
    typer.Option("--high", metavar="METRES|cor|cog",
                 help="Hybrid height above the cutoff, m above the CoR (or -51mm); default "
                      "the CoG. A 6-DOF stage: cor, cog, combined or X,Y,Z (m)."),
]
NominalModelOption = Annotated[
    NominalModelName | None,
    typer.Option("--nominal-model", metavar="suspended|rigid",
                 help="Axis models c1, c2 are designed on: suspended (default; "
                      "(M_x1+M_x2)s²+C_x1 s+K_x1 and J_hf s²+C_y s+K_y−M_x2 g L_g2) or rigid "
                      "((M_x1+M_x2)s² and J_y s²)."),
]
PlantOption = Annotated[
    Path | None,
    typer.Option("--plant", metavar="FILE",
                 help="Simulate this stage; controllers and drive stay designed on --stage. "
                      "Its [plant] table may add what the model lacks: cable_stiffness_n_per_m, "
                      "cable_damping_n_s_per_m, cable_height_m, actuator_lag_hz, "
                      "sensor_delay_samples, motor_gain = [g1, g2]."),
]
POLE_HZ_LARGEST = 1e74
"""The highest pole frequency a design can place, Hz: its polynomials hold (2π f)⁴, which must
stay below 1e300 (studies.sweep.pole_range gives the same bound for a sweep's axis)."""


def _pole_hz(option: str, value: Any) -> float:
    return _checks.positive(option, value, largest=POLE_HZ_LARGEST)


DEFAULT_POLE_HZ = 20.0
"""``--pole-hz`` when neither the option nor a stage file's ``[loop]`` gives it, Hz: the default
of :class:`stagedecouple.loop.design_file.LoopSettings`, written here for the help texts so that
the options do not import the loop design (tests/test_cli_help.py checks they agree)."""
DEFAULT_SAMPLE_RATE_HZ = 10e3
"""``--sample-rate`` when neither the option nor a stage file's ``[loop]`` gives it, Hz (as
:data:`DEFAULT_POLE_HZ`, the default of ``LoopSettings``)."""
_POLE_HZ_HELP = "Closed-loop poles of c1, c2, Hz (or 20Hz, 125.7rad/s); default {}."
_SAMPLE_RATE_HELP = "Sampled loop rate, Hz (or 10kHz); default {}."
_FROM_LOOP = "the stage file's [loop] {}, else {:g} {}"


def _pole_hz_option(default: str) -> Any:
    return typer.Option("--pole-hz", metavar="HZ", help=_POLE_HZ_HELP.format(default),
                        parser=as_typed, callback=checked("--pole-hz", in_hz(_pole_hz)))


def _sample_rate_option(default: str) -> Any:
    return typer.Option("--sample-rate", metavar="HZ", help=_SAMPLE_RATE_HELP.format(default),
                        parser=as_typed, callback=checked("--sample-rate", in_hz(_sample_rate)))


PoleHzOption = Annotated[
    float | None, _pole_hz_option(_FROM_LOOP.format("pole_hz", DEFAULT_POLE_HZ, "Hz"))
]
SampleRateOption = Annotated[
    float | None, _sample_rate_option(_FROM_LOOP.format("sample_rate_hz",
                                                        DEFAULT_SAMPLE_RATE_HZ / 1e3, "kHz"))
]
FittedPoleHzOption = Annotated[float | None, _pole_hz_option(f"{DEFAULT_POLE_HZ:g} Hz")]
"""``--pole-hz`` of a command whose stage is fitted, not read (tune): no stage file's ``[loop]``."""
FittedSampleRateOption = Annotated[
    float | None, _sample_rate_option(f"{DEFAULT_SAMPLE_RATE_HZ / 1e3:g} kHz")
]
"""``--sample-rate`` of a command whose stage is fitted, not read (tune)."""
DelaySamplesOption = Annotated[
    int | None, typer.Option("--delay-samples", metavar="N",
                             help="Computation delay of the sampled loop, samples (z^-N between "
                                  "controller and plant; 1 is typical); default the stage "
                                  "file's [loop] delay_samples, else 0.",
                             callback=checked("--delay-samples", delay_samples_count))
]

FittedDelaySamplesOption = Annotated[
    int | None, typer.Option("--delay-samples", metavar="N",
                             help="The target's delay, samples: the fit's (from its logged "
                                  "commands to its sensors) and the [loop]'s (z^-N between "
                                  "controller and plant); default the FRF's '# delay_samples', "
                                  "or the fitted delay rounded (--fit ...,delay), else 0.",
                             callback=checked("--delay-samples", delay_samples_count))
]
"""``--delay-samples`` of a command whose stage is fitted (tune): the fit's and the loop's."""

ForceOption = Annotated[
    bool, typer.Option("--force", help="Replace what --out names though edited since (only what "
                                       "this tool wrote); write into a device or pipe.")
]


def load_stage(path: Path, *, force_units: bool = False) -> StageParameters:
    """:func:`stagedecouple.model.parameters.load_stage`, imported when a stage file is read
    (a name of this module, so that a test can replace it)."""
    from stagedecouple.model.parameters import load_stage as load

    return load(path, force_units=force_units)


SLOW_SAMPLE_RATE_HZ = 100.0
"""A loop sampled below this (Hz) is a warning: a stage's loops run at kHz, so the rate was
likely typed in kHz (it is still run: a rate too slow for its poles is an unstable loop, exit 1)."""


def one_cutoff(cutoff: Any) -> float | None:
    """``--cutoff`` of a 2-DOF stage: one frequency (three are a 6-DOF stage's), Hz."""
    if isinstance(cutoff, tuple):
        raise InputError("--cutoff HZ,HZ,HZ (one a force axis) needs a 6-DOF stage (a stage "
                         "file with a [body] table); give one frequency")
    return cutoff if cutoff is None else float(cutoff)


def parse_drive_options(
    name: str | None, lfx: float | None, cutoff: float | None = None, form: str | None = None,
    filter_order: int | None = None, low: str | None = None, high: str | None = None,
) -> Drive:
    from stagedecouple.drive.drives import parse_drive

    cutoff = one_cutoff(cutoff)
    return parse_drive(name=name, height=lfx, low=_height("--low", low),
                       high=_height("--high", high),
                       cutoff_hz=cutoff, filter_order=filter_order, form=form,
                       options=CLI_DRIVE_OPTIONS)


FILE_SUFFIXES = (".c", ".h", ".csv", ".json", ".toml", ".png", ".mat", ".parquet", ".html",
                 ".md", ".txt")
"""Extensions of files: an ``--out`` folder named so is a file name given by mistake."""


def check_out_folder(out: Path | None, force: bool) -> None:
    """Refuse an --out folder the user cannot mean (a file's name, a folder of theirs)."""
    from stagedecouple.io.atomic import check_output_folder

    if out is not None:
        if out.suffix.lower() in FILE_SUFFIXES and not out.is_dir():
            raise InputError(f"--out {out}: this command writes a folder, and {out.name!r} "
                             f"names a file; give a folder name")
        check_output_folder(out, force)


def save_into(out: Path, force: bool, save: Callable[[Path], list[Path]]) -> list[Path]:
    """Build the folder ``out`` whole through ``save(folder)``; the paths as they now are."""
    from stagedecouple.io.atomic import building_folder

    with building_folder(out, force=force) as folder:
        written = save(folder)
    return [out / path.relative_to(folder) for path in written]


def print_notes(params: StageParameters, drive: Drive) -> None:
    for note in drive.split_notes(params):
        typer.echo(f"note: {note}", err=True)


def as_text(value: Any) -> str:
    """A value of a JSON result as text: numbers to 4 digits, dicts as ``key value, …``."""
    if value is None:
        return "–"
    if isinstance(value, dict):
        return ", ".join(f"{k} {as_text(v)}" for k, v in value.items())
    return f"{value:.4g}" if isinstance(value, float) else str(value)


@dataclass(frozen=True)
class Column:
    """One column of a text table: its width, its alignment (``<`` or ``>``), how a value
    is shown, and the text before it (its separator from the column on its left).

    ``spec`` is a format spec for numbers (``.4g``, ``>12.4e`` without the width), or a
    function of the value; by default, and for a value that is no number,
    :func:`as_text`. A string is shown as it is.
    """

    width: int = 0
    align: Literal["<", ">"] = "<"
    spec: str | Callable[[Any], str] | None = None
    before: str = ""

    def cell(self, value: Any) -> str:
        """``value`` as this column shows it, padded to its width."""
        if isinstance(value, str):
            shown = value
        elif callable(self.spec):
            shown = self.spec(value)
        elif self.spec and isinstance(value, (int, float)) and not isinstance(value, bool):
            shown = format(value, self.spec)
        else:
            shown = as_text(value)
        return f"{self.before}{shown:{self.align}{self.width}}"


def table_lines(columns: Sequence[Column], rows: Iterable[Sequence[Any]]) -> list[str]:
    """The lines of a text table: each row's values in ``columns`` (a header is a row of
    strings). The one formatter of every command's text tables.

    Examples
    --------
    >>> columns = (Column(6), Column(8, ">", ".3g", " "))
    >>> print("\\n".join(table_lines(columns, [("name", "value"), ("pi", 3.14159)])))
    name      value
    pi         3.14
    """
    return ["".join(column.cell(value) for column, value in zip(columns, row, strict=True))
            for row in rows]


def key_value_lines(items: Iterable[tuple[str, Any]], width: int) -> list[str]:
    """A table of two columns, ``key value``: keys left-aligned in ``width``, values as
    :func:`as_text` shows them (a string as it is).

    Examples
    --------
    >>> key_value_lines([("pole_hz", 20.0), ("sampled", True), ("plant", None)], 8)
    ['pole_hz  20', 'sampled  True', 'plant    –']
    """
    return table_lines((Column(width), Column(before=" ")), items)


def echo_lines(lines: Iterable[str]) -> None:
    """Print ``lines`` on stdout, one a line."""
    for line in lines:
        typer.echo(line)


def print_json(data: Any) -> None:
    """One strict JSON document: non-finite numbers as ``null`` (never ``NaN``/``Infinity``)."""
    typer.echo(json.dumps(_strict(data), indent=2, allow_nan=False))


def _strict(value: Any) -> Any:
    """``value`` with every non-finite float replaced by ``None`` (numpy values as Python's)."""
    if hasattr(value, "tolist"):  # a numpy array or scalar
        value = value.tolist()
    if isinstance(value, dict):
        return {key: _strict(item) for key, item in value.items()}
    if isinstance(value, (list, tuple)):
        return [_strict(item) for item in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


TABLE_SUFFIXES = {".csv": "csv", ".parquet": "parquet"}
"""The table formats ``--out FILE`` writes, by the file's extension."""


def table_format(out: Path, option: str = "--out",
                  formats: dict[str, str] | None = None, stream: bool = True) -> str:
    """The format of the table file ``out`` from its extension; any other refused, naming
    the option and the extension, before any work starts. A device or FIFO (``/dev/null``,
    a named pipe) is a stream of the first of ``formats``; refused where ``stream`` is false
    (a command that keeps work beside its output: nothing is ever made beside a device)."""
    allowed = TABLE_SUFFIXES if formats is None else formats
    if out.exists() and not out.is_file():  # a device or FIFO (a stream), or a folder
        if not stream and out.is_dir():
            raise InputError(f"{option} {out}: is a folder; give a file name")
        if not stream:
            from stagedecouple.io.atomic import check_output_file

            check_output_file(out, True, option=option, stream=False)
        return next(iter(allowed.values()))
    suffix = out.suffix.lower()
    if suffix not in allowed:
        shown = f"extension {out.suffix!r}" if out.suffix else "no extension"
        raise InputError(f"{option} {out}: {shown}; the file's extension gives its format, "
                         f"one of {', '.join(allowed)}")
    return allowed[suffix]



def exit_if_unstable(loop: ClosedLoop, what: str) -> None:
    """An unstable loop is exit 1 (a documented outcome, not bad input), one line saying so."""
    stability = loop.stability()
    if not stability.stable:
        typer.echo(f"stagedecouple: error: cannot {what}: the closed loop is "
                   f"{stability.describe()}", err=True)
        raise typer.Exit(1)
