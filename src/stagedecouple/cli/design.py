"""The design a command runs, declared once: the stage, drive, loop and plant options.

:func:`takes_design` adds the typed options of that group to a command's signature in
place of its ``design`` parameter, and hands the command one :class:`CommandDesign`:
the stage file read (``--stage``, ``--force-units``), the drive and the loop the options
give over the file's ``[drive]`` and ``[loop]``, and the ``--plant`` file with its effects,
all resolved before the command's own work. The loop is one
:class:`~stagedecouple.loop.settings.LoopSettings` that every library call takes as
``loop=``; :meth:`CommandDesign.closed_loop` and :meth:`CommandDesign.controllers` are the
loop and controllers designed on the stage (run on ``--plant``'s where given).
"""

from __future__ import annotations

import functools
import inspect
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import typer

from stagedecouple.cli import common
from stagedecouple.cli.common import (
    CLI_DRIVE_OPTIONS,
    SLOW_SAMPLE_RATE_HZ,
    CutoffOption,
    DelaySamplesOption,
    DriveOption,
    FilterOrderOption,
    FittedDelaySamplesOption,
    FittedPoleHzOption,
    FittedSampleRateOption,
    FormOption,
    HighOption,
    LfxOption,
    LowOption,
    NominalModelName,
    NominalModelOption,
    PlantOption,
    PointOption,
    PoleHzOption,
    SampleRateOption,
    StageOption,
    frequency_doubts,
    one_cutoff,
    parse_drive_options,
)
from stagedecouple.errors import InputError

if TYPE_CHECKING:  # imported by the functions that use them: the options need none of them
    from stagedecouple.drive.drives import Drive
    from stagedecouple.drive.virtual_point import PointDriveLike
    from stagedecouple.loop.closed import ClosedLoop
    from stagedecouple.loop.design_file import Limits
    from stagedecouple.loop.settings import LoopSettings
    from stagedecouple.model.effects import PlantEffects
    from stagedecouple.model.parameters import StageParameters
    from stagedecouple.model.rigid_body import RigidStage

LoopMode = bool | Literal["fitted"]
"""Whether a command takes the loop options: True (over the stage file's ``[loop]``),
``"fitted"`` (a loop for a stage fitted, not read: no ``[loop]`` under the options, their
help says so), False (none)."""
DriveMode = Literal["required", "optional", "options"]
"""How a command takes its drive: ``required`` (the options, else the stage file's
``[drive]``, else refused), ``optional`` (the same, else None: also when only the hybrid's
options are given, left to the command's default drive), ``options`` (the options alone,
the file's ``[drive]`` not read)."""

ForceUnitsOption = Annotated[
    bool, typer.Option("--force-units",
                       help="Read a stage file's heights beyond ±1 m of the CoR as they are "
                            "(a warning each), not refuse them (a file in mm).")
]
ContinuousOption = Annotated[
    bool, typer.Option("--continuous", help="The continuous-time loop instead of the sampled one.")
]


@dataclass(frozen=True)
class DesignOptions:
    """The design options as typed (None: not given). Examples: ``DesignOptions().lfx`` is None.

    Examples
    --------
    >>> DesignOptions(drive="cor").names_drive, DesignOptions(cutoff=10.0).given_drive
    (True, ['--cutoff'])
    """

    stage: Path | None = None
    force_units: bool = False
    drive: str | None = None
    lfx: float | None = None
    cutoff: float | tuple[float, float, float] | None = None
    low: str | None = None
    high: str | None = None
    form: str | None = None
    filter_order: int | None = None
    pole_hz: float | None = None
    sample_rate: float | None = None
    continuous: bool = False
    nominal_model: NominalModelName | None = None
    delay_samples: int | None = None
    plant: Path | None = None
    point: str | None = None

    @property
    def names_drive(self) -> bool:
        """Whether ``--drive`` or ``--lfx`` was given."""
        return self.drive is not None or self.lfx is not None

    @property
    def given_drive(self) -> list[str]:
        """The drive options given, as typed (``--drive``, ``--lfx``, ``--cutoff``, ...)."""
        return [CLI_DRIVE_OPTIONS[key] for key, value in self._drive_values().items()
                if value is not None]

    def _drive_values(self) -> dict[str, Any]:
        return {"name": self.drive, "height": self.lfx, "cutoff_hz": self.cutoff, "low": self.low,
                "high": self.high, "form": self.form, "filter_order": self.filter_order}


@dataclass(frozen=True)
class StageFile:
    """What a stage file gives: its ``[stage]``, and its ``[drive]``, ``[loop]`` and
    ``[limits]`` where read and present (the fields of
    :class:`~stagedecouple.loop.design_file.Design`, without importing it where only the
    stage is read: its import costs the start of ``params``).

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> StageFile(StageParameters()).drive is None
    True
    """

    stage: StageParameters
    drive: Drive | None = None
    loop: LoopSettings | None = None
    limits: Limits | None = None


@dataclass(frozen=True)
class CommandDesign:
    """The design one run of a command works on, resolved from its options.

    ``file`` is the stage file (Table I and nothing else without ``--stage``), ``drive``
    and ``loop`` what the options give over its ``[drive]`` and ``[loop]`` (None where the
    command takes no drive or no loop), ``plant`` the ``--plant`` file's stage and effects.
    For a 6-DOF stage file (a command of ``takes_design(six_dof=True)``), ``rigid`` is the
    stage and ``point_drive`` the drive of the options (``file`` then stands for nothing),
    ``rigid_plant`` the 6-DOF ``--plant`` stage the loop runs on (None: ``rigid`` itself).

    Examples
    --------
    >>> design = resolve(DesignOptions(drive="cor"), drive="required", loop=True)
    >>> design.drive.label, design.require_loop().pole_hz
    ('CoR', 20.0)
    """

    options: DesignOptions
    file: StageFile
    drive: Drive | None = None
    loop: LoopSettings | None = None
    plant: tuple[StageParameters, PlantEffects] | None = field(default=None, repr=False)
    rigid: RigidStage | None = field(default=None, repr=False)
    point_drive: PointDriveLike | None = None
    rigid_plant: RigidStage | None = field(default=None, repr=False)

    @property
    def stage(self) -> StageParameters:
        """The stage model the drive and controllers are designed on (``--stage``)."""
        return self.file.stage

    @property
    def true_stage(self) -> StageParameters:
        """The stage the loop runs on: ``--plant``'s, else :attr:`stage`."""
        return self.stage if self.plant is None else self.plant[0]

    @property
    def effects(self) -> PlantEffects | None:
        """The effects of the ``--plant`` file's ``[plant]`` table (None: none, or no plant)."""
        return None if self.plant is None or self.plant[1].none else self.plant[1]

    def require_drive(self) -> Drive:
        """:attr:`drive`, refused in one line when neither the options nor the file give one."""
        if self.drive is None:
            raise InputError(NO_DRIVE)
        return self.drive

    def require_loop(self) -> LoopSettings:
        """:attr:`loop` (a command of the loop options always has one)."""
        if self.loop is None:
            raise TypeError("this command takes no loop options")
        return self.loop

    def sampled_loop(self, what: str) -> LoopSettings:
        """The loop, refused when the stage file's ``[loop]`` makes it continuous: ``what``
        (``the experiment``) runs the sampled loop only."""
        loop = self.require_loop()
        if loop.sample_rate_hz is None:
            raise InputError(f"{what} runs the sampled loop; the stage file's [loop] says "
                             f"continuous = true (give --sample-rate)")
        return loop

    def drive_with(self, *, name: str | None = None, lfx: float | None = None) -> Drive:
        """The drive of the options with ``name`` or ``lfx`` standing in for ``--drive`` and
        ``--lfx`` where not given (a command's own default drive: sweep's)."""
        options = replace(self.options, drive=self.options.drive or name,
                          lfx=self.options.lfx if self.options.lfx is not None else lfx)
        return resolve_drive(self.file, options, "required")  # type: ignore[return-value]

    def controllers(self, loop: LoopSettings | None = None) -> Any:
        """c1 and c2 designed on :attr:`stage` for the loop."""
        from stagedecouple.loop.design import design_axis_controllers

        settings = self.require_loop() if loop is None else loop
        return design_axis_controllers(self.stage, pole_hz=settings.pole_hz,
                                       nominal_model=settings.nominal_model)

    def on_plant(self, drive: Drive, loop: LoopSettings | None = None,
                 ) -> tuple[StageParameters, Drive, Any]:
        """What runs: (true stage, drive, controllers). With ``--plant``, the drive and the
        controllers are designed on :attr:`stage` and run on that stage; else all is the
        stage's (controllers None: designed by the library)."""
        if self.plant is None:
            return self.stage, drive, None
        from stagedecouple.drive.implemented import implemented

        return self.plant[0], implemented(drive, self.stage), self.controllers(loop)

    def closed_loop(self, drive: Drive, loop: LoopSettings | None = None, *,
                    on_plant: bool = True) -> ClosedLoop:
        """The loop designed on :attr:`stage` under ``drive``; with ``--plant`` (unless not
        ``on_plant``), run on that stage instead. ``loop``: another than :attr:`loop`."""
        from stagedecouple.loop.closed import closed_loop

        settings = self.require_loop() if loop is None else loop
        if not on_plant or self.plant is None:
            return closed_loop(self.stage, drive, loop=settings)
        true, drive_run, controllers = self.on_plant(drive, settings)
        effects = self.effects
        if effects is not None and effects.sensor_delay_samples and \
                settings.sample_rate_hz is None:
            raise InputError(f"--plant {self.options.plant}: [plant] sensor_delay_samples "
                             f"needs the sampled loop; leave out --continuous")
        return closed_loop(true, drive_run, controllers=controllers, effects=effects,
                           loop=settings)


NO_DRIVE = ("give --drive (cor, cog, hybrid, exact) or --lfx, or a stage file with a [drive] "
            "table")
"""The message of a command that needs a drive and was given none."""
NO_SIX_DOF_DRIVE = "give --drive (cor, cog, combined, hybrid, exact) or --point X,Y,Z"
"""The message of a command that needs a drive for a 6-DOF stage and was given none."""
NOT_YET = {"identify": "identified", "tune": "tuned", "measure": "measured",
           "optimize": "optimized", "export": "exported",
           "scan": "scanned"}
"""How a command that takes no 6-DOF stage yet says so (else: ``supported``)."""


def is_six_dof_file(path: Path, option: str = "--stage") -> bool | None:
    """Whether a stage file is a 6-DOF one (a ``[body]`` table); None for a file its own
    reader will refuse (not UTF-8, malformed TOML), after the checks of a file the user names
    (a FIFO, a directory, a file too large: one line naming ``option``).

    Parameters
    ----------
    path : Path
        The stage file.
    option : str, optional
        The option that named it, for the message (default ``--stage``).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = Path(d) / "s.toml"
    ...     _ = f.write_text("[body]\\nmass_kg = 5.3\\n")
    ...     is_six_dof_file(f)
    True
    """
    from stagedecouple.model.rigid_file import is_six_dof

    data = _stage_tables(path, option)
    return None if data is None else is_six_dof(data)


def _stage_tables(path: Path, option: str) -> dict[str, Any] | None:
    """The tables of a stage file the user names, after the checks of a named file; None
    where its own reader will say what is wrong with it."""
    import tomllib

    from stagedecouple.io.inputs import check_input_file
    from stagedecouple.model.parameters import STAGE_FILE_LIMIT

    check_input_file(path, STAGE_FILE_LIMIT, what="stage file", option=option)
    try:
        return tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError, RecursionError):
        return None


class _Reader:
    """Reads this run's stage files, each height warning printed once (a file read twice)."""

    def __init__(self, force_units: bool) -> None:
        self.force_units = force_units
        self.warned: set[str] = set()

    def warn(self, stage: StageParameters, where: Path) -> None:
        """With ``--force-units``, a ``warning:`` line for each height read as it is."""
        from stagedecouple.model.parameters import height_doubts

        self.warn_lines(height_doubts(stage.to_dict(), str(where)))

    def warn_lines(self, lines: list[str]) -> None:
        """A ``warning:`` line for each of ``lines`` not printed yet (read as it is)."""
        for line in lines:
            if line not in self.warned:
                self.warned.add(line)
                typer.echo(f"warning: {line} (read as it is: --force-units)", err=True)

    def design(self, path: Path | None, whole: bool) -> StageFile:
        """The stage file with (``whole``) its ``[drive]``, ``[loop]`` and ``[limits]``."""
        from stagedecouple.io.inputs import check_input_file
        from stagedecouple.model.parameters import STAGE_FILE_LIMIT, StageParameters

        if path is None:
            return StageFile(StageParameters())
        check_input_file(path, STAGE_FILE_LIMIT, what="stage file", option="--stage")
        if not whole:
            stage = common.load_stage(path, force_units=self.force_units)  # a test replaces it
            self.warn(stage, path)
            return StageFile(stage)
        from stagedecouple.loop.design_file import load_design

        design = load_design(path, force_units=self.force_units)
        self.warn(design.stage, path)
        return StageFile(design.stage, design.drive, design.loop, design.limits)

    def rigid(self, path: Path | None, option: str = "--stage") -> RigidStage | None:
        """The 6-DOF stage of a stage file with a ``[body]`` table; None for another file
        (its own reader says what is wrong with it, if anything)."""
        from stagedecouple.model.rigid_file import (
            is_six_dof,
            length_doubts,
            rigid_stage_from_tables,
        )

        data = None if path is None else _stage_tables(path, option)
        if path is None or data is None or not is_six_dof(data):
            return None
        # the tables read once: load_rigid_stage would read and parse the file again
        stage = rigid_stage_from_tables(data, where=str(path), force_units=self.force_units)
        self.warn_lines(length_doubts(stage, str(path)))
        return stage

    def plant(self, path: Path) -> tuple[StageParameters, PlantEffects]:
        """A ``--plant`` file: its stage and the effects of its ``[plant]`` table."""
        from stagedecouple.io.inputs import check_input_file
        from stagedecouple.model.effects import load_plant
        from stagedecouple.model.parameters import STAGE_FILE_LIMIT

        check_input_file(path, STAGE_FILE_LIMIT, what="stage file", option="--plant")
        plant = load_plant(path, force_units=self.force_units)
        self.warn(plant[0], path)
        return plant


def resolve_drive(design: StageFile, options: DesignOptions, mode: DriveMode) -> Drive | None:
    """The drive the options name, else (unless ``mode`` is ``options``) the stage file's
    ``[drive]`` when they name none; None for an ``optional`` drive neither gives."""
    given = options.given_drive
    if mode == "optional" and not options.names_drive and design.drive is None:
        return None  # the hybrid's options alone wait for the command's default drive
    if mode != "options" and not options.names_drive and design.drive is not None:
        if given:
            raise InputError(f"{given[0]} needs --drive hybrid (the stage file's [drive] is "
                             f"used as it is when no drive is given)")
        return design.drive
    if mode != "options" and not options.names_drive:
        raise InputError(NO_DRIVE)
    cutoff = one_cutoff(options.cutoff)
    drive = parse_drive_options(options.drive, options.lfx, cutoff, options.form,
                                options.filter_order, options.low, options.high)
    frequency_doubts(design.stage, cutoff=cutoff)
    return drive


def loop_settings(design: StageFile, options: DesignOptions) -> LoopSettings:
    """The loop the options give, the stage file's ``[loop]`` filling what they leave out.

    A continuous loop has no computation delay: ``--delay-samples`` with
    ``--continuous`` is refused, a stage file's ``delay_samples`` is dropped.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> loop_settings(StageFile(StageParameters()), DesignOptions(continuous=True)).sampled
    False
    """
    from stagedecouple.loop.settings import LoopSettings

    base = design.loop or LoopSettings()
    sample_rate, delay_samples = options.sample_rate, options.delay_samples
    if options.continuous and sample_rate is not None:
        raise InputError("give --sample-rate or --continuous, not both")
    if options.continuous and delay_samples:
        raise InputError("--delay-samples needs the sampled loop; leave out --continuous")
    rate = None if options.continuous else (sample_rate if sample_rate is not None
                                            else base.sample_rate_hz)
    delay = base.delay_samples if delay_samples is None else delay_samples
    if rate is None and delay:
        if delay_samples:
            raise InputError("--delay-samples needs the sampled loop; the stage file's [loop] "
                             "has continuous = true (give --sample-rate)")
        delay = 0
    settings = LoopSettings(pole_hz=base.pole_hz if options.pole_hz is None else options.pole_hz,
                            sample_rate_hz=rate,
                            nominal_model=options.nominal_model or base.nominal_model,
                            delay_samples=delay)
    frequency_doubts(design.stage, pole_hz=options.pole_hz)
    if rate is not None and rate < SLOW_SAMPLE_RATE_HZ:
        given = (f"--sample-rate {rate:g}" if sample_rate is not None
                 else f"the stage file's [loop] sample_rate_hz = {rate:g}")
        below = (f"; below twice the {settings.pole_hz:g} Hz poles the sampled loop cannot "
                 f"hold them" if rate < 2.0 * settings.pole_hz else "")
        typer.echo(f"warning: {given} Hz: is it in kHz? {rate * 1e3:g} Hz (write "
                   f"{rate:g}kHz){below}", err=True)
    return settings


def check_cutoff_nyquist(options: DesignOptions, loop: LoopSettings | None) -> None:
    """Refuse a ``--cutoff`` at or above the sampled loop's Nyquist frequency (half its rate):
    the Tustin map puts the hybrid filter's pole at z ≈ −1 there, a badly damped or unstable
    loop. The continuous loop (``loop.sample_rate_hz`` None) takes any cutoff.

    Examples
    --------
    >>> from stagedecouple.loop.settings import LoopSettings
    >>> check_cutoff_nyquist(DesignOptions(cutoff=16.0), LoopSettings())
    >>> try:
    ...     check_cutoff_nyquist(DesignOptions(cutoff=1e5), LoopSettings())
    ... except InputError as err:
    ...     print(str(err).split(";")[0])
    --cutoff 100000 Hz: at or above the sampled loop's Nyquist frequency (5000 Hz)
    """
    if loop is None or loop.sample_rate_hz is None or options.cutoff is None:
        return
    nyquist = loop.sample_rate_hz / 2.0
    cutoffs = options.cutoff if isinstance(options.cutoff, tuple) else (options.cutoff,)
    if any(c >= nyquist for c in cutoffs):
        typed = ",".join(f"{c:g}" for c in cutoffs)
        raise InputError(f"--cutoff {typed} Hz: at or above the sampled loop's Nyquist "
                         f"frequency ({nyquist:g} Hz); give a cutoff below it, a higher "
                         f"--sample-rate, or --continuous")


def six_dof_drive(options: DesignOptions, mode: DriveMode) -> PointDriveLike | None:
    """The drive of a 6-DOF stage the options give: ``--drive cor|cog|combined|hybrid|exact``
    (a hybrid's ``--low``, ``--high`` as cor, cog, combined or X,Y,Z; ``--cutoff`` HZ or
    HZ,HZ,HZ; ``--filter-order``, ``--form``) or ``--point X,Y,Z``; None for an ``optional``
    or ``options`` drive not given.

    Examples
    --------
    >>> six_dof_drive(DesignOptions(drive="hybrid", cutoff=(16.0, 16.0, 60.0)), "required")
    HybridPointDrive(low='cor', high='cog', cutoff_hz=(16.0, 16.0, 60.0), order=1, form='d')
    >>> six_dof_drive(DesignOptions(point="0,0,-0.05"), "required")
    PointDrive(point=(0.0, 0.0, -0.05))
    """
    from stagedecouple.drive.virtual_point import (
        POINT_NAMES,
        ExactPointDrive,
        HybridPointDrive,
        PointDrive,
        parse_point,
    )

    if options.lfx is not None:
        raise InputError("--lfx is a 2-DOF height; a 6-DOF stage takes --point X,Y,Z (m from "
                         "the CoR)")
    hybrid = [option for option, value in (
        ("--cutoff", options.cutoff), ("--low", options.low), ("--high", options.high),
        ("--form", options.form), ("--filter-order", options.filter_order)) if value is not None]
    name = None if options.drive is None else options.drive.strip().lower()
    if options.point is not None:
        if name is not None:
            raise InputError("give --drive or --point, not both")
        if hybrid:
            raise InputError(f"{hybrid[0]} needs --drive hybrid")
        return PointDrive(parse_point(options.point, "--point"))
    if name is None:
        if mode == "optional" or (mode == "options" and not hybrid):
            return None  # "options" (frf): the command says what it needs
        if mode == "options":
            raise InputError(f"{hybrid[0]} needs --drive hybrid")
        raise InputError(NO_SIX_DOF_DRIVE)
    if name != "hybrid" and hybrid:
        raise InputError(f"{hybrid[0]} needs --drive hybrid")
    if name in POINT_NAMES:
        return PointDrive(name)
    if name == "exact":
        return ExactPointDrive()
    if name != "hybrid":
        raise InputError(f"--drive must be cor, cog, combined, hybrid or exact for a 6-DOF "
                         f"stage, got {options.drive!r}")
    form = options.form or "d"
    if form not in ("c", "d"):
        raise InputError(f"--form must be c or d, got {options.form!r}")
    return HybridPointDrive(
        low="cor" if options.low is None else parse_point(options.low, "--low"),
        high="cog" if options.high is None else parse_point(options.high, "--high"),
        cutoff_hz=options.cutoff, order=options.filter_order or 1,
        form="c" if form == "c" else "d")


def _six_dof_design(options: DesignOptions, rigid: RigidStage, drive: DriveMode | None,
                    loop: LoopMode, reader: _Reader) -> CommandDesign:
    """The design of a 6-DOF stage file: the stage, the drive and the loop of the options,
    and the 6-DOF ``--plant`` stage (same actuators and sensors) the loop runs on."""
    from stagedecouple.model.parameters import StageParameters
    from stagedecouple.model.protocol import signal_names

    rigid_plant = None
    if options.plant is not None:
        rigid_plant = reader.rigid(options.plant, "--plant")
        if rigid_plant is None:
            reader.plant(options.plant)  # its own reader says what is wrong, if anything
            raise InputError(f"--plant {options.plant}: a 6-DOF --stage runs on a 6-DOF "
                             f"plant (a stage file with a [body] table)")
        for what in ("actuators", "sensors"):
            mine = signal_names(getattr(rigid, what))
            theirs = signal_names(getattr(rigid_plant, what))
            if mine != theirs:
                raise InputError(f"--plant {options.plant}: its {what} ({', '.join(theirs)}) "
                                 f"are not --stage's ({', '.join(mine)})")
    placeholder = StageFile(StageParameters())  # a 6-DOF file has no [loop]: the defaults
    settings = None if not loop else loop_settings(placeholder, options)
    point_drive = None if drive is None else six_dof_drive(options, drive)
    check_cutoff_nyquist(options, settings)
    return CommandDesign(options, placeholder, loop=settings, rigid=rigid,
                         point_drive=point_drive, rigid_plant=rigid_plant)


def resolve(options: DesignOptions, *, drive: DriveMode | None = None, loop: LoopMode = False,
            plant: bool = False, whole_file: bool = False, six_dof: bool = False,
            command: str = "this command") -> CommandDesign:
    """The design of ``options``: the stage file read (whole, its ``[drive]``, ``[loop]`` and
    ``[limits]`` checked, where the command takes a drive or a loop from it, or
    ``whole_file``), the ``--plant`` file, the drive, the loop. Bad input raises
    :class:`~stagedecouple.errors.InputError` naming the option or the file and key.

    Examples
    --------
    >>> resolve(DesignOptions(lfx=-0.033), drive="required").drive.label
    'L_fx = -33.0 mm'
    """
    from stagedecouple.model.parameters import StageParameters

    reader = _Reader(options.force_units)
    rigid = reader.rigid(options.stage)
    if rigid is not None:
        if not six_dof:
            raise InputError(f"{command}: 6-DOF stages are not {NOT_YET.get(command, 'supported')}"
                             f" yet")
        return _six_dof_design(options, rigid, drive, loop, reader)
    if plant and options.plant is not None and reader.rigid(options.plant, "--plant"):
        raise InputError(f"--plant {options.plant} is a 6-DOF stage (a [body] table); it "
                         f"needs a 6-DOF --stage")
    if options.point is not None:
        raise InputError("--point is a 6-DOF stage's virtual point (a stage file with a [body] "
                         "table); a 2-DOF stage takes --lfx")
    file = reader.design(options.stage, whole=whole_file or loop is True
                         or drive in ("required", "optional"))
    plant_file = reader.plant(options.plant) if plant and options.plant is not None else None
    fitted = StageFile(StageParameters())  # the loop of a stage fitted: Table I's doubts only
    resolved = None if drive is None else resolve_drive(file, options, drive)
    settings = (None if not loop
                else loop_settings(fitted if loop == "fitted" else file, options))
    check_cutoff_nyquist(options, settings)
    return CommandDesign(
        options, file,
        drive=resolved,
        loop=settings,
        plant=plant_file,
    )


_STAGE_GROUP: tuple[tuple[str, Any, Any], ...] = (
    ("stage", StageOption, None), ("force_units", ForceUnitsOption, False))
_DRIVE_GROUP: tuple[tuple[str, Any, Any], ...] = (
    ("drive", DriveOption, None), ("lfx", LfxOption, None), ("cutoff", CutoffOption, None),
    ("low", LowOption, None), ("high", HighOption, None), ("form", FormOption, None),
    ("filter_order", FilterOrderOption, None))
_LOOP_GROUP: tuple[tuple[str, Any, Any], ...] = (
    ("pole_hz", PoleHzOption, None), ("sample_rate", SampleRateOption, None),
    ("continuous", ContinuousOption, False), ("nominal_model", NominalModelOption, None),
    ("delay_samples", DelaySamplesOption, None))
_FITTED_LOOP_GROUP: tuple[tuple[str, Any, Any], ...] = (
    ("pole_hz", FittedPoleHzOption, None), ("sample_rate", FittedSampleRateOption, None),
    ("continuous", ContinuousOption, False), ("nominal_model", NominalModelOption, None),
    ("delay_samples", FittedDelaySamplesOption, None))
_PLANT_GROUP: tuple[tuple[str, Any, Any], ...] = (("plant", PlantOption, None),)
_POINT_GROUP: tuple[tuple[str, Any, Any], ...] = (("point", PointOption, None),)


def design_parameters(*, drive: DriveMode | None = None, loop: LoopMode = False,
                      continuous: bool = True, plant: bool = False,
                      six_dof: bool = False) -> list[inspect.Parameter]:
    """The options of the design group, as the parameters a command's signature gets.

    Examples
    --------
    >>> [p.name for p in design_parameters(plant=True)]
    ['stage', 'force_units', 'plant']
    """
    group = list(_STAGE_GROUP)
    if drive is not None:
        group += _DRIVE_GROUP
        if six_dof:
            group += _POINT_GROUP
    if loop:
        group += [g for g in (_FITTED_LOOP_GROUP if loop == "fitted" else _LOOP_GROUP)
                  if continuous or g[0] != "continuous"]
    if plant:
        group += _PLANT_GROUP
    return [inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default,
                              annotation=annotation) for name, annotation, default in group]


def takes_design(*, drive: DriveMode | None = None, loop: LoopMode = False, continuous: bool = True,
                 plant: bool = False, whole_file: bool = False, six_dof: bool = False,
                 refuse: Callable[[DesignOptions, dict[str, Any]], None] | None = None,
                 ) -> Callable[[Callable[..., None]], Callable[..., None]]:
    """A command of the design group: its ``design`` parameter becomes the group's options
    (:func:`design_parameters`, in their place), and the command is called with the
    :class:`CommandDesign` they resolve to (:func:`resolve`) before it runs.

    ``drive``: how the command takes a drive (:data:`DriveMode`; None: no drive options);
    ``loop``: it takes the loop options (:data:`LoopMode`; ``continuous``: ``--continuous``
    among them);
    ``plant``: it takes ``--plant``; ``whole_file``: the stage file's other tables are
    checked too (a command that reads only its ``[stage]`` still refuses a bad ``[loop]``);
    ``six_dof``: it takes a 6-DOF stage file (``[body]``; with a drive, ``--point`` too),
    which every other command refuses in one line (``identify: 6-DOF stages are not
    identified yet``); ``refuse``: called with the options and the command's own values
    before they are resolved, to refuse a combination in one line (it raises InputError).

    Examples
    --------
    >>> @takes_design(drive="required")
    ... def show(design: CommandDesign, as_json: bool = False) -> None:
    ...     print(design.drive.label)
    >>> list(inspect.signature(show).parameters)[:4]
    ['stage', 'force_units', 'drive', 'lfx']
    >>> show(drive="cog")
    CoG
    """
    group = design_parameters(drive=drive, loop=loop, continuous=continuous, plant=plant,
                              six_dof=six_dof)
    names = [p.name for p in group]

    def decorate(command: Callable[..., None]) -> Callable[..., None]:
        name = command.__name__.removesuffix("_command")
        signature = inspect.signature(command)
        own = list(signature.parameters.values())
        at = [p.name for p in own].index("design")
        parameters = [p.replace(kind=inspect.Parameter.KEYWORD_ONLY)
                      for p in (*own[:at], *group, *own[at + 1:])]

        @functools.wraps(command)
        def run(**given: Any) -> None:
            values = {name: given.pop(name, p.default) for name, p in zip(names, group,
                                                                          strict=True)}
            if refuse is not None:
                refuse(DesignOptions(**values), given)
            design = resolve(DesignOptions(**values), drive=drive, loop=loop, plant=plant,
                             whole_file=whole_file, six_dof=six_dof, command=name)
            command(design=design, **given)

        annotations = dict(getattr(command, "__annotations__", {}))
        annotations.pop("design", None)
        run.__annotations__ = {**annotations, **{p.name: p.annotation for p in group}}
        run.__signature__ = signature.replace(parameters=parameters)  # type: ignore[attr-defined]
        return run

    return decorate
