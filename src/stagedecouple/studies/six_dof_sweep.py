"""Sweeps over 6-DOF designs: the grid of :mod:`stagedecouple.studies.sweep`, the 6-DOF step.

A 6-DOF sweep is a grid of axes ``NAME=START:STOP:COUNT`` over a
:class:`~stagedecouple.model.rigid_body.RigidStage` (a stage file with a ``[body]`` table)
and its virtual-point drive. The axes (:data:`SIX_DOF_AXES`, units in the text):

- ``mass_kg``: the fine stage's mass m₂, kg (its inertia about the CoG kept);
- ``cog_x``, ``cog_y``, ``cog_z``: one coordinate of its CoG r_g from the CoR, m;
- ``actuator.NAME.x`` (``.y``, ``.z``): one coordinate of the position of the actuator
  ``NAME`` of the stage file, m from the CoR (its direction kept);
- ``cutoff`` (all three force axes), ``cutoff_x``, ``cutoff_y``, ``cutoff_z`` (one): the
  hybrid's cutoffs, Hz; an axis not swept keeps the base drive's cutoff (by default each
  design's own break frequency, :func:`~stagedecouple.drive.virtual_point.break_frequencies_hz`);
- ``pole_hz``: the controllers' closed-loop poles, Hz.

Design ``i`` is the base stage with its axis values put in (``dataclasses.replace``, so
every check of :class:`RigidStage` runs), the drive's thrust distribution on that stage
(:func:`~stagedecouple.drive.virtual_point.distribution_system`), and the step test of
:func:`~stagedecouple.loop.stage_loop.axis_steps` on ``axis``: one row a design with the
peak deviation of every other task axis (``theta_y_urad``, ``y_um``, …: µm and µrad, as
``step --axis`` prints them), every actuator's peak force (``peak_force_x1_n``, …, N),
the largest of them (``peak_actuator_force_n``), ``stable`` and ``valid`` (a stage the
model refuses, say a CoG so high that the rotation is statically unstable, or a cutoff or
pole that is not positive, is a row with ``valid`` 0 and no numbers).

:class:`SixDofSweepSpec` is a :class:`~stagedecouple.studies.sweep.ChunkedSweep`: it runs
through :func:`~stagedecouple.studies.sweep.run_sweep`, so its chunks, backends, parts,
``--resume`` checks, progress and the table's atomic writing are the 2-DOF sweep's.

Examples
--------
>>> from stagedecouple.loop.settings import StepTest
>>> from stagedecouple.model.rigid_file import example_stage
>>> spec = SixDofSweepSpec((parse_six_dof_axis("cog_z=-0.06:-0.04:2"),), stage=example_stage(),
...                        test=StepTest(duration_s=0.05))
>>> rows = spec.run_chunk(0)
>>> rows["cog_z"].tolist(), rows["stable"].tolist()
([-0.06, -0.04], [1.0, 1.0])
"""

from __future__ import annotations

import json
import re
from dataclasses import KW_ONLY, asdict, dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive.virtual_point import (
    HybridPointDrive,
    PointDriveLike,
    distribution_system,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import parameter_names
from stagedecouple.model.protocol import signal_names
from stagedecouple.model.rigid_body import Actuator, RigidStage
from stagedecouple.model.rigid_file import example_stage
from stagedecouple.studies.sweep import (
    DESIGN_AXES,
    Axis,
    Rows,
    check_axis_names,
    check_grid_size,
    check_poles,
    parse_axis,
)

__all__ = ["CUTOFF_AXES", "SIX_DOF_AXES", "SixDofAxis", "SixDofSweepSpec", "metric_names",
           "parse_six_dof_axis", "six_dof_designs"]

CUTOFF_AXES = ("cutoff", "cutoff_x", "cutoff_y", "cutoff_z")
"""The hybrid's cutoff axes, Hz: all three force axes, or f_x's, f_y's, f_z's alone."""

SIX_DOF_AXES = ("mass_kg", "cog_x", "cog_y", "cog_z", *CUTOFF_AXES, "pole_hz")
"""The named axes of a 6-DOF sweep (besides ``actuator.NAME.x|y|z``): the body's mass (kg),
its CoG (m from the CoR), the hybrid's cutoffs (Hz), the controllers' poles (Hz)."""

ACTUATOR_AXIS = re.compile(r"actuator\.(?P<name>.+)\.(?P<coord>[xyz])")
"""``actuator.NAME.x|y|z``: a coordinate of an actuator's position, m from the CoR."""

_COORD = {"x": 0, "y": 1, "z": 2}
_VALID = f"{', '.join(SIX_DOF_AXES)} or actuator.NAME.x|y|z (NAME an actuator of the stage)"


@dataclass(frozen=True)
class SixDofAxis(Axis):
    """One swept variable of a 6-DOF sweep: :class:`~stagedecouple.studies.sweep.Axis` with
    the names of :data:`SIX_DOF_AXES` and ``actuator.NAME.x|y|z``.

    Parameters
    ----------
    name : str
        ``mass_kg``, ``cog_x`` … ``cog_z``, ``actuator.NAME.x`` … ``.z``, ``cutoff``,
        ``cutoff_x`` … ``cutoff_z`` or ``pole_hz`` (no unit).
    start : float
        The first value: kg, m or Hz as the name says.
    stop : float
        The last value, in the same unit.
    count : int
        The number of values (dimensionless), at least 1.
    log : bool
        Log spacing (``start`` and ``stop`` positive) instead of linear.

    Examples
    --------
    >>> SixDofAxis("actuator.x1.z", 0.0, 0.03, 4).values.tolist()
    [0.0, 0.01, 0.02, 0.03]
    >>> SixDofAxis("cog_z", -60.0, -30.0, 3)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: --vary cog_z: -60 m is beyond ±1 m of the CoR (is it in \
mm? -0.06 m); lengths are in m
    >>> SixDofAxis("lfx", -0.05, 0.0, 3)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: --vary lfx: a 2-DOF axis; a 6-DOF stage varies \
mass_kg, cog_x, cog_y, cog_z, cutoff, cutoff_x, cutoff_y, cutoff_z, pole_hz or \
actuator.NAME.x|y|z (NAME an actuator of the stage)
    """

    def _check_name(self) -> None:
        if self.name in SIX_DOF_AXES or ACTUATOR_AXIS.fullmatch(self.name):
            if self.name.startswith(("cog_", "actuator.")):
                self._check_length()
            return
        if self.name in (*parameter_names(), *DESIGN_AXES):
            raise InputError(f"--vary {self.name}: a 2-DOF axis; a 6-DOF stage varies {_VALID}")
        raise InputError(f"--vary {self.name}: unknown axis for a 6-DOF stage; choose {_VALID}")


    def _check_length(self) -> None:
        """A length axis (m) within ±1 m of the CoR: beyond it, a value in mm (or a typo)."""
        from stagedecouple._checks import HEIGHT_LIMIT_M, height_doubt

        far = next((v for v in (self.start, self.stop) if abs(v) > HEIGHT_LIMIT_M), None)
        if far is not None:
            hint = height_doubt(far) or "a fine stage is centimetres across"
            raise InputError(f"--vary {self.name}: {far:g} m is beyond ±{HEIGHT_LIMIT_M:g} m "
                             f"of the CoR ({hint}); lengths are in m")


def parse_six_dof_axis(text: str) -> SixDofAxis:
    """``NAME=START:STOP:COUNT`` (``:log`` for log spacing) as a :class:`SixDofAxis`.

    Parameters
    ----------
    text : str
        The ``--vary`` option's value; START and STOP in the axis' unit (kg, m or Hz).

    Examples
    --------
    >>> parse_six_dof_axis("cog_z=-0.06:-0.04:3").values.tolist()
    [-0.06, -0.05, -0.04]
    """
    axis = parse_axis(text, kind=SixDofAxis)
    assert isinstance(axis, SixDofAxis)
    return axis


def _unit_suffix(unit: str) -> str:
    """The suffix of a peak deviation: µm for a translation (m), µrad for a rotation."""
    return {"m": "um", "rad": "urad"}[unit]


def metric_names(stage: RigidStage, axis: str) -> tuple[str, ...]:
    """Every metric column of a step on ``axis``: the other axes' peak deviations (µm,
    µrad), each actuator's peak force (N), the largest of them (N).

    Parameters
    ----------
    stage : RigidStage
        The stage (its task axes and actuators).
    axis : str
        The stepped task axis (``x`` … ``theta_z``).

    Examples
    --------
    >>> metric_names(example_stage(), "x")[:5]
    ('y_um', 'z_um', 'theta_x_urad', 'theta_y_urad', 'theta_z_urad')
    >>> metric_names(example_stage(), "x")[-2:]
    ('peak_force_z4_n', 'peak_actuator_force_n')
    """
    deviations = [f"{a.name}_{_unit_suffix(a.unit)}" for a in stage.axes if a.name != axis]
    forces = [f"peak_force_{name}_n" for name in signal_names(stage.actuators)]
    return (*deviations, *forces, "peak_actuator_force_n")


@dataclass(frozen=True)
class SixDofSweepSpec:
    """Everything that defines a 6-DOF sweep's table (a resumed sweep checks it is the same).

    Parameters
    ----------
    axes : tuple of Axis
        The grid's axes (:class:`SixDofAxis`), at least one, each name once (the last
        varies fastest).
    stage : RigidStage
        The base stage (SI units); the axes replace its mass, CoG and actuator positions.
    drive : PointDrive, HybridPointDrive or ExactPointDrive
        The base drive; the cutoff axes replace a hybrid's cutoffs (Hz). Point names
        (``cog``, ``combined``) and a default cutoff are each design's own.
    axis : str
        The stepped task axis (``x`` … ``theta_z``).
    step : float
        The step on ``axis``, m (a translation) or rad (a rotation).
    metrics : tuple of str
        The metric columns (:func:`metric_names`); empty: all of them.
    loop : LoopSettings
        The loop of every design: the pole frequency (Hz, unless a ``pole_hz`` axis), the
        nominal model, the sample rate (Hz; ``None``: continuous) and the delay (samples).
    test : StepTest
        The duration (s) and the output rate of a continuous loop (Hz); its ``step_m``
        is not used (``step`` is).
    chunk_size : int
        Designs a chunk (dimensionless), at least 1.

    Examples
    --------
    >>> spec = SixDofSweepSpec((parse_six_dof_axis("cog_z=-0.06:-0.03:3"),),
    ...                        test=StepTest(duration_s=0.05))
    >>> spec.size, spec.columns[:2]
    (3, ('y_um', 'z_um'))
    >>> rows = spec.run_chunk(0)
    >>> [round(float(v), 1) for v in rows["theta_y_urad"]]  # the pitch of an x step, µrad
    [14.8, 11.2, 7.5]
    """

    axes: tuple[Axis, ...]
    _: KW_ONLY
    stage: RigidStage = field(default_factory=example_stage)
    drive: PointDriveLike = field(default_factory=HybridPointDrive)
    axis: str = "x"
    step: float = 1e-4
    metrics: tuple[str, ...] = ()
    loop: LoopSettings = LoopSettings()
    test: StepTest = StepTest()
    chunk_size: int = 500

    def __post_init__(self) -> None:
        check_axis_names(self.axes)
        names = [a.name for a in self.axes]
        for a in self.axes:
            if not isinstance(a, SixDofAxis):  # an Axis of the 2-DOF names
                SixDofAxis(a.name, a.start, a.stop, a.count, log=a.log)
        actuators = signal_names(self.stage.actuators)
        for name in names:
            match = ACTUATOR_AXIS.fullmatch(name)
            if match and match["name"] not in actuators:
                raise InputError(f"--vary {name}: the stage has no actuator "
                                 f"{match['name']!r}; its actuators: {', '.join(actuators)}")
        cutoffs = [n for n in names if n in CUTOFF_AXES]
        if cutoffs and not isinstance(self.drive, HybridPointDrive):
            raise InputError(f"--vary {cutoffs[0]}: a cutoff needs the hybrid drive (--drive "
                             f"hybrid), not {self.drive.label}")
        if "cutoff" in cutoffs and len(cutoffs) > 1:
            raise InputError(f"--vary {next(n for n in cutoffs if n != 'cutoff')}: --vary "
                             f"cutoff sets all three force axes; vary cutoff or cutoff_x, "
                             f"cutoff_y, cutoff_z, not both")
        task = signal_names(self.stage.axes)
        if self.axis not in task:
            raise InputError(f"--axis {self.axis!r}: choose one of {', '.join(task)}")
        if not (isinstance(self.step, float | int) and np.isfinite(self.step) and self.step):
            raise InputError(f"the step must be a finite non-zero number, got {self.step!r}")
        every = metric_names(self.stage, self.axis)
        unknown = [m for m in self.metrics if m not in every]
        if unknown:
            raise InputError(f"--metric {unknown[0]}: not a column of a 6-DOF sweep stepping "
                             f"{self.axis}; choose from {', '.join(every)}")
        if len(set(self.metrics)) != len(self.metrics):
            raise InputError("--metric: a metric is given twice")
        check_grid_size(self.axes, chunk_size=self.chunk_size)
        check_poles(self.axes, self.loop)

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape, one entry an axis."""
        return tuple(a.count for a in self.axes)

    @property
    def size(self) -> int:
        """The number of designs."""
        return int(np.prod(self.shape, dtype=np.int64))

    @property
    def n_chunks(self) -> int:
        """The number of chunks."""
        return -(-self.size // self.chunk_size)

    @property
    def columns(self) -> tuple[str, ...]:
        """The metric columns written: :attr:`metrics`, or all of :func:`metric_names`."""
        return self.metrics or metric_names(self.stage, self.axis)

    def to_json(self) -> str:
        """The spec as JSON (stored beside the parts, compared on resume): the stage as its
        stage file's text, the drive's JSON form, the loop and the step test."""
        from stagedecouple.model.rigid_file import rigid_stage_text

        loop, test = self.loop, self.test
        return json.dumps({
            "kind": "six_dof", "axes": [asdict(a) for a in self.axes],
            "stage": rigid_stage_text(self.stage), "drive": self.drive.to_dict(),
            "axis": self.axis, "step": self.step, "metrics": list(self.columns),
            "pole_hz": loop.pole_hz, "nominal_model": loop.nominal_model,
            "sample_rate_hz": loop.sample_rate_hz, "delay_samples": loop.delay_samples,
            "duration_s": test.duration_s, "output_rate_hz": test.output_rate_hz,
            "chunk_size": self.chunk_size}, sort_keys=True)

    def part_schema(self) -> list[tuple[str, str]]:
        """The columns of every part and of the table: ``(name, arrow type)`` in order.

        Examples
        --------
        >>> spec = SixDofSweepSpec((parse_six_dof_axis("cog_x=0:0.01:2"),),
        ...                        metrics=("theta_y_urad",))
        >>> [name for name, _ in spec.part_schema()]
        ['design', 'cog_x', 'valid', 'stable', 'theta_y_urad']
        """
        names = ("design", *(a.name for a in self.axes), "valid", "stable", *self.columns)
        return [(name, "int64" if name == "design" else "double") for name in names]

    def run_chunk(self, chunk: int) -> Rows:
        """The table rows of chunk ``chunk``: design index, axis values, validity, metrics.

        Pure: the same spec and chunk give the same rows on any machine or worker.

        Parameters
        ----------
        chunk : int
            The chunk's index (dimensionless), ``0 <= chunk < n_chunks``.
        """
        if not 0 <= chunk < self.n_chunks:
            raise InputError(f"chunk {chunk} is outside 0..{self.n_chunks - 1}")
        first = chunk * self.chunk_size
        index = np.arange(first, min(first + self.chunk_size, self.size), dtype=np.int64)
        with np.errstate(all="ignore"):
            return self._rows(index)

    def probe(self) -> None:
        """Evaluate the grid's corners (those of the 2-DOF sweep's probe) before any work;
        refuse, naming the corner, one whose design cannot be computed (a stage the model
        refuses is a row with ``valid`` 0, not an error)."""
        from stagedecouple.studies.sweep import _corners

        with np.errstate(all="ignore"):
            for i in _corners(self):  # one by one: each is a step test, and names itself
                try:
                    self._rows(np.array([i], dtype=np.int64))
                except (ValueError, ArithmeticError) as err:
                    grid = np.unravel_index(int(i), self.shape)
                    where = ", ".join(f"{a.name}={a.start if g == 0 else a.stop:g}"
                                      for a, g in zip(self.axes, grid, strict=True))
                    first = (str(err).strip().splitlines() or [type(err).__name__])[0]
                    raise InputError(f"--vary {where}: the design there cannot be computed "
                                     f"({first})") from None

    def _rows(self, index: NDArray[np.int64]) -> Rows:
        from stagedecouple.loop.stage_loop import axis_steps

        values, stages, drives, poles = six_dof_designs(self, index)
        rows: Rows = {"design": index.astype(np.int64)}
        rows.update(values)
        designs: dict[int, tuple[RigidStage, StateSpace]] = {}
        for k, (stage, drive) in enumerate(zip(stages, drives, strict=True)):
            if stage is None or drive is None:
                continue
            try:
                designs[k] = stage, distribution_system(stage, drive)
            except InputError:  # a drive the stage cannot realize: a row, like a bad stage
                continue
        rows["valid"] = np.array([k in designs for k in range(index.size)], dtype=float)
        columns = self.columns
        for name in ("stable", *columns):
            rows[name] = np.full(index.size, np.nan)
        for pole in np.unique(poles[rows["valid"] > 0]):
            group = [k for k in designs if poles[k] == pole]  # one loop setting a call
            results = axis_steps([designs[k][0] for k in group], [designs[k][1] for k in group],
                                 axis=self.axis, step=self.step,
                                 loop=replace(self.loop, pole_hz=float(pole)), test=self.test)
            for k, r in zip(group, results, strict=True):
                rows["stable"][k] = float(r["stable"])
                if not r["stable"]:
                    continue
                found = {**r["peak_deviation"],
                         **{f"peak_force_{n}_n": v
                            for n, v in r["peak_actuator_force_n"].items()}}
                found["peak_actuator_force_n"] = max(r["peak_actuator_force_n"].values())
                for name in columns:
                    rows[name][k] = found[name]
        return rows


def six_dof_designs(spec: SixDofSweepSpec, index: NDArray[np.int64]) -> tuple[
        dict[str, FloatArray], list[RigidStage | None], list[PointDriveLike | None], FloatArray]:
    """The designs ``index`` of a 6-DOF sweep: every axis' values, and each design's stage,
    drive and pole frequency (``None`` stage and drive: a design the model refuses).

    Parameters
    ----------
    spec : SixDofSweepSpec
        The sweep.
    index : ndarray of int64
        Design indices (dimensionless), each in ``0..spec.size - 1``.

    Returns
    -------
    values : dict of str to ndarray
        Each axis' value at the designs (kg, m or Hz).
    stages : list of RigidStage or None
        Each design's stage.
    drives : list of PointDriveLike or None
        Each design's drive (a hybrid's cutoffs in Hz).
    poles : ndarray
        Each design's controller pole frequency, Hz.

    Examples
    --------
    >>> spec = SixDofSweepSpec((parse_six_dof_axis("actuator.x1.z=0:0.04:3"),
    ...                         parse_six_dof_axis("cutoff_x=10:20:2")))
    >>> values, stages, drives, poles = six_dof_designs(spec, np.array([5]))
    >>> stages[0].actuators[0].position_m.tolist(), drives[0].cutoff_hz[0], poles.tolist()
    ([0.0, 0.06, 0.04], 20.0, [20.0])
    """
    grid = np.unravel_index(index, spec.shape)
    values = {a.name: a.at(np.asarray(g, dtype=np.int64))
              for a, g in zip(spec.axes, grid, strict=True)}
    base = spec.stage
    poles = values.get("pole_hz", np.full(index.size, spec.loop.pole_hz))
    stages: list[RigidStage | None] = []
    drives: list[PointDriveLike | None] = []
    for k in range(index.size):
        changes: dict[str, Any] = {}
        cog = base.cog_m.copy()
        positions = {a.name: a.position_m.copy() for a in base.actuators}
        moved = False
        for name, value in values.items():
            v = float(value[k])
            if name == "mass_kg":
                changes["mass_kg"] = v
            elif name in ("cog_x", "cog_y", "cog_z"):
                cog[_COORD[name[-1]]] = v
                changes["cog_m"] = cog
            elif (match := ACTUATOR_AXIS.fullmatch(name)) is not None:
                positions[match["name"]][_COORD[match["coord"]]] = v
                moved = True
        if moved:
            changes["actuators"] = tuple(
                Actuator(a.name, positions[a.name], a.direction) for a in base.actuators)
        stage: RigidStage | None
        drive: PointDriveLike | None
        try:
            if not poles[k] > 0:
                raise InputError("the pole frequency must be positive")
            stage = replace(base, **changes) if changes else base
            drive = _drive_of(spec.drive, stage, values, k)
        except InputError:  # a stage the model refuses, a cutoff or pole not positive
            stage = drive = None
        stages.append(stage)
        drives.append(drive)
    return values, stages, drives, np.asarray(poles, dtype=float)


def _drive_of(drive: PointDriveLike, stage: RigidStage, values: dict[str, FloatArray],
              k: int) -> PointDriveLike:
    """The base drive with design ``k``'s cutoffs (a hybrid's; the others unchanged)."""
    swept = [n for n in CUTOFF_AXES if n in values]
    if not swept or not isinstance(drive, HybridPointDrive):
        return drive
    cut = drive.cutoffs(stage)
    for name in swept:
        if name == "cutoff":
            cut[:] = values[name][k]
        else:
            cut[_COORD[name[-1]]] = values[name][k]
    return replace(drive, cutoff_hz=(float(cut[0]), float(cut[1]), float(cut[2])))
