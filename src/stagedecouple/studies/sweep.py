"""Sweeps: many designs evaluated in chunks, locally or on a cluster, resumable.

A sweep is a grid: axes ``NAME=START:STOP:COUNT`` (any stage parameter, or
``cutoff`` [Hz], ``lfx``/``low``/``high`` [m], ``payload_kg``, ``pole_hz``),
their Cartesian product in C order (the last axis varies fastest), and a list
of metrics. Design ``i`` of the grid is always the same design, so the table
is the same whatever the chunking and the backend.

The grid is cut into chunks of ``chunk_size`` designs. Each chunk is built
and simulated by the batched engine (:mod:`stagedecouple.loop.batch`) in one pure
function call, :func:`run_chunk`, which is what the backends distribute:
serially, over local processes (the toolkit's pool,
``stagedecouple._forked.pooled``), or over a ``dask.distributed``
cluster. Every finished chunk is written at once as a Parquet part beside the
result (``<out>.parts/``) together with the sweep's specification; an
interrupted sweep resumes from the parts it finds and recomputes nothing it can
trust. Each part is fsynced before the rename that publishes it (and its folder
after), then recorded (chunk, first design, rows, sha256 of the file's bytes, tool
version) in ``parts.jsonl``, appended and fsynced, beside ``spec.json`` (the spec
and the version that wrote it). On ``--resume`` every part is checked against its
record and the spec: readable Parquet, this sweep's columns and types, the chunk's
row count and design range, the version, the checksum; a part that fails any of
them (a power cut, a forged or foreign file, another version) is deleted and
recomputed, one line on stderr saying why, never merged.
The parts folder has a manifest (:mod:`stagedecouple.io.manifest`), so
``--force`` never deletes a folder of that name the toolkit did not write, and
a lock file with the pid of the running sweep (:mod:`stagedecouple.io.lock`),
so a second sweep on the same ``--out`` is refused while the first runs and a
lock left by a dead process is taken over.
At the end the parts are streamed into one table (Parquet, or CSV), so
memory stays bounded by a chunk whatever the number of designs.

A grid of more than :data:`MAX_DESIGNS` (10⁸) designs, or of more than
:data:`MAX_PARTS` (10⁶) chunks, is refused before any work (see there why).

A design whose stage is not physical (say a CoG so high that the pitch is
statically unstable) is a row with ``valid`` false; one whose loop is
unstable is a row with ``stable`` false. Neither stops the sweep.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import shutil
import sys
import tempfile
import time
from collections.abc import Callable, Generator, Sequence
from contextlib import closing
from dataclasses import KW_ONLY, asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DRIVE_AXES, Drive, Hybrid
from stagedecouple.drive.drives import FixedHeight as FixedHeight  # the examples' drive
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import check_output_file, write_atomic
from stagedecouple.io.lock import LockHeld, release, try_lock
from stagedecouple.io.manifest import Manifest, first_foreign, write_manifest
from stagedecouple.loop import batch as engine
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.model.parameters import (
    StageParameters,
    combine_payload,
    parameter_names,
    stage_valid,
)

DESIGN_AXES = ("cutoff", "lfx", "low", "high", "payload_kg", "pole_hz")
"""Axes that are not stage parameters: hybrid cutoff [Hz], fixed height [m], hybrid low and
high heights [m], payload mass [kg] (at ``payload_height_m``), controller poles [Hz]."""

MAX_DESIGNS = 10**8
"""The most designs a sweep takes. The README's measured rate is 10⁶ designs in 16 s on
two local processes, so 10⁸ is about half an hour there and a table of a few GB (8 bytes
a cell); a grid beyond it (10⁹ would take hours and tens of GB) is almost always a
mistyped COUNT and is refused at once, naming the ``--vary`` options: split it into
several sweeps."""

MAX_PARTS = 10**6
"""The most chunks (part files) a sweep takes: a million files in one folder is already
slow to list on common file systems; raise ``--chunk`` instead."""

LARGEST_VALUE = 1e150
"""The largest magnitude of an axis' START and STOP, as for every option of the toolkit
(``stagedecouple._checks``): squared or multiplied, larger values overflow."""



@dataclass(frozen=True)
class Axis:
    """One swept variable: ``count`` values from ``start`` to ``stop`` (linear or log).

    Parameters
    ----------
    name : str
        A stage parameter or one of :data:`DESIGN_AXES` (no unit).
    start : float
        The first value, in the axis' unit (the stage parameter's SI unit; Hz for
        ``cutoff`` and ``pole_hz``, m for ``lfx``, ``low``, ``high``, kg for ``payload_kg``).
    stop : float
        The last value, in the axis' unit.
    count : int
        The number of values (dimensionless), at least 1.
    log : bool
        Log spacing (``start`` and ``stop`` positive) instead of linear.
    """

    name: str
    start: float
    stop: float
    count: int
    log: bool = False

    def __post_init__(self) -> None:
        self._check_name()
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise InputError(f"--vary {self.name}: start and stop must be finite numbers")
        if max(abs(self.start), abs(self.stop)) > LARGEST_VALUE:
            raise InputError(f"--vary {self.name}: START and STOP must be at most "
                             f"{LARGEST_VALUE:g} in magnitude, got {self.start!r}:{self.stop!r}")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise InputError(f"--vary {self.name}: COUNT must be a whole number >= 1")
        if self.log and (self.start <= 0 or self.stop <= 0):
            raise InputError(f"--vary {self.name}: a log axis needs positive start and stop")

    def _check_name(self) -> None:
        """Refuse a name this kind of sweep does not vary (a 6-DOF axis has its own)."""
        if self.name not in (*parameter_names(), *DESIGN_AXES):
            raise InputError(
                f"--vary {self.name}: unknown axis; choose a stage parameter "
                f"({', '.join(parameter_names())}) or one of {', '.join(DESIGN_AXES)}"
            )

    @property
    def values(self) -> FloatArray:
        """The axis values."""
        if self.log:
            return np.geomspace(self.start, self.stop, self.count)
        return np.linspace(self.start, self.stop, self.count)

    def at(self, index: NDArray[np.int64]) -> FloatArray:
        """The axis values at grid indices ``index``, without computing the others.

        Bit for bit ``self.values[index]``: the same floating-point operations as
        :func:`numpy.linspace` (``i·step + start``, the last index ``stop``) and
        :func:`numpy.geomspace` (``10**`` of that in log10, the ends ``start`` and
        ``stop``), done for the given indices only, so a chunk of a long axis costs its
        own size, not the axis' count.

        Parameters
        ----------
        index : ndarray of int64
            Grid indices along this axis (dimensionless), each in ``0..count - 1``.

        Examples
        --------
        >>> axis = parse_axis("cutoff=2:100:7:log")
        >>> bool(np.array_equal(axis.at(np.array([0, 3, 6])), axis.values[[0, 3, 6]]))
        True
        """
        i = np.asarray(index, dtype=np.int64)
        if not self.log:
            return _linspace_at(np.float64(self.start), np.float64(self.stop), self.count, i)
        start, stop = np.asarray(self.start, dtype=np.float64), np.asarray(self.stop,
                                                                          dtype=np.float64)
        exponent = _linspace_at(np.log10(start), np.log10(stop), self.count, i)
        out: FloatArray = np.power(10.0, exponent)
        out[i == 0] = start
        if self.count > 1:
            out[i == self.count - 1] = stop
        return out


def _linspace_at(start: np.float64 | FloatArray, stop: np.float64 | FloatArray, count: int,
                 i: NDArray[np.int64]) -> FloatArray:
    """``np.linspace(start, stop, count)[i]``, bit for bit, from ``i`` alone: numpy's own steps,
    ``arange·step + start`` (``arange/div·delta + start`` when the step underflows to 0), the
    last value ``stop`` (tests/test_sweep_axis.py compares the two on the installed numpy)."""
    div = count - 1
    delta = np.subtract(stop, start, dtype=np.float64)
    y = i.astype(np.float64)  # a fresh contiguous array, exact integers (< 2⁵³)
    if div > 0:
        step = delta / div
        if step == 0:
            y /= div
            y *= delta
        else:
            y *= step
    else:
        y = y * delta
    y += start
    if count > 1:
        y[i == div] = stop
    return y


def parse_axis(text: str, *, kind: type[Axis] = Axis) -> Axis:
    """``NAME=START:STOP:COUNT`` (append ``:log`` for log spacing) as an :class:`Axis`.

    Parameters
    ----------
    text : str
        The ``--vary`` option's value; START and STOP in the axis' unit (see :class:`Axis`).
    kind : type
        :class:`Axis` or a subclass with its own names (the 6-DOF sweep's
        :class:`~stagedecouple.studies.six_dof_sweep.SixDofAxis`).

    Examples
    --------
    >>> parse_axis("cutoff=2:100:50")
    Axis(name='cutoff', start=2.0, stop=100.0, count=50, log=False)
    >>> parse_axis("payload_kg=0:2:5").values
    array([0. , 0.5, 1. , 1.5, 2. ])
    """
    name, sep, rest = text.partition("=")
    parts = rest.split(":")
    if not sep or len(parts) not in (3, 4) or (len(parts) == 4 and parts[3] != "log"):
        raise InputError(f"--vary {text!r}: expected NAME=START:STOP:COUNT (or ...:COUNT:log)")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise InputError(f"--vary {text!r}: START and STOP must be numbers, COUNT a whole "
                         f"number") from None
    return kind(name.strip(), start, stop, count, log=len(parts) == 4)


def check_axis_names(axes: Sequence[Axis]) -> None:
    """Refuse a grid of no axis, or one with an axis given twice (one line naming it).

    Parameters
    ----------
    axes : sequence of Axis
        The grid's axes.

    Examples
    --------
    >>> check_axis_names([parse_axis("cutoff=5:50:3"), parse_axis("cutoff=1:2:2")])
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: --vary cutoff: an axis is given twice
    """
    if not axes:
        raise InputError("a sweep needs at least one --vary axis")
    names = [a.name for a in axes]
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:
        raise InputError(f"--vary {twice}: an axis is given twice")


def check_grid_size(axes: Sequence[Axis], *, chunk_size: int) -> None:
    """Refuse a chunk size below 1, more than :data:`MAX_DESIGNS` designs or more than
    :data:`MAX_PARTS` chunks, before any work (one line naming the options).

    Parameters
    ----------
    axes : sequence of Axis
        The grid's axes.
    chunk_size : int
        Designs a chunk (dimensionless).

    Examples
    --------
    >>> check_grid_size([parse_axis("cutoff=5:50:3")], chunk_size=500)
    >>> check_grid_size([parse_axis("cutoff=5:50:3")], chunk_size=0)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: chunk size must be at least 1
    """
    size = math.prod(a.count for a in axes)
    n_chunks = -(-size // chunk_size) if chunk_size >= 1 else 0
    if chunk_size < 1:
        raise InputError("chunk size must be at least 1")
    if size > MAX_DESIGNS:
        grid = " × ".join(f"--vary {a.name} ({a.count})" for a in axes)
        raise InputError(f"{grid} = {size} designs; a sweep takes at most "
                         f"{MAX_DESIGNS} (10⁸): lower a COUNT or split the sweep")
    if n_chunks > MAX_PARTS:
        raise InputError(f"--chunk {chunk_size}: {size} designs make "
                         f"{n_chunks} chunks; a sweep takes at most {MAX_PARTS} "
                         f"(10⁶): raise --chunk")


@dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep's table (so a resumed sweep can check it is the same).

    ``drive`` is the base drive (:func:`~stagedecouple.drive.drives.parse_drive`):
    a fixed height (the ``lfx`` axis replaces it), a hybrid (the ``low``,
    ``high`` and ``cutoff`` axes replace its heights and cutoff; ``"cor"``,
    ``"cog"`` and a default cutoff are each design's own CoR, CoG and break
    frequency of g21) or the exact drive. Controllers are designed on each
    design's own stage, on the loop's ``nominal_model``.

    Parameters
    ----------
    axes : tuple of Axis
        The grid's axes, at least one, each name once (the last varies fastest).
    metrics : tuple of str
        Names from :data:`stagedecouple.loop.batch.METRICS` (units in the names).
    stage : StageParameters
        The base stage (SI units); stage-parameter axes replace its fields.
    drive : Drive
        The base drive (heights in m, cutoff in Hz), as above.
    loop : LoopSettings
        The loop: the controllers' closed-loop pole frequency (Hz, unless a
        ``pole_hz`` axis) and the axis models they are designed on, the sample rate
        (Hz; ``None`` for the continuous loop), the computation delay (samples).
    payload_height_m : float
        Height above the CoR of the ``payload_kg`` axis' payload, m.
    test : StepTest
        The step in x* (m) and the length (s) of the step test.
    band_hz : (float, float)
        The band of ``peak_g21_rad_per_n``, Hz.
    chunk_size : int
        Designs a chunk (dimensionless), at least 1.
    """

    axes: tuple[Axis, ...]
    _: KW_ONLY
    metrics: tuple[str, ...] = ("peak_theta_error_urad",)
    stage: StageParameters = field(default_factory=StageParameters)
    drive: Drive = field(default_factory=Hybrid)
    loop: LoopSettings = LoopSettings()
    payload_height_m: float = 0.0
    test: StepTest = StepTest()
    band_hz: tuple[float, float] = (1.0, 1000.0)
    chunk_size: int = 500

    def __post_init__(self) -> None:
        check_axis_names(self.axes)
        names = [a.name for a in self.axes]
        unknown = sorted(set(self.metrics) - set(engine.METRICS))
        if unknown:
            raise InputError(f"unknown metric {unknown[0]!r}; choose from "
                             f"{', '.join(engine.METRICS)}")
        allowed = self.drive.batch_type.sweep_axes
        for name in sorted(set(names) & set(DRIVE_AXES)):
            if name not in allowed:
                raise InputError(f"--vary {name}: does not apply to the drive "
                                 f"{self.drive.label}")
        check_grid_size(self.axes, chunk_size=self.chunk_size)
        check_poles(self.axes, self.loop)

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape, one entry an axis."""
        return tuple(a.count for a in self.axes)

    @property
    def size(self) -> int:
        """The number of designs."""
        return math.prod(self.shape)

    @property
    def n_chunks(self) -> int:
        """The number of chunks."""
        return -(-self.size // self.chunk_size)

    def to_json(self) -> str:
        """The spec as JSON (stored beside the parts, compared on resume).

        The loop's and the step test's fields are written flat, as before they were
        grouped (a sweep stored then resumes); the step test's output rate is not
        written (the loops of a sweep are recorded at their own rate, or at the default).
        """
        data = asdict(self)
        data["stage"] = self.stage.to_dict()
        data["drive"] = self.drive.to_dict()
        del data["loop"], data["test"]
        loop, test = self.loop, self.test
        data.update(pole_hz=loop.pole_hz, nominal_model=loop.nominal_model,
                    sample_rate_hz=loop.sample_rate_hz, step_m=test.step_m,
                    duration_s=test.duration_s)
        if loop.delay_samples:  # the spec of a sweep from before the delay had none
            data["delay_samples"] = loop.delay_samples
        return json.dumps(data, sort_keys=True)

    def run_chunk(self, chunk: int) -> Rows:
        """:func:`run_chunk` of this sweep (what :func:`run_sweep`'s backends call).

        Parameters
        ----------
        chunk : int
            The chunk's index (dimensionless), ``0 <= chunk < n_chunks``.
        """
        return run_chunk(self, chunk)

    def probe(self) -> None:
        """:func:`probe` of this sweep (the grid's corners, before any work)."""
        probe(self)

    def part_schema(self) -> list[tuple[str, str]]:
        """:func:`part_schema` of this sweep (the columns of its parts and table)."""
        return part_schema(self)


def pole_range(sample_rate_hz: float | None) -> tuple[float, float]:
    """The closed-loop pole frequencies a sweep can place, Hz: ``(lowest, highest)``.

    The poles of c1 and c2 are a quadruple root at ω = 2π·f. In double precision
    a quadruple root is only known to a relative ε^¼ ≈ 1.2·10⁻⁴ (ε the machine
    epsilon), so a sampled loop whose root z = exp(−ωT) is closer than that to the
    unit circle (ωT < ε^¼, below 1.9·10⁻⁵ of the sample rate: 0.19 Hz at 10 kHz) has
    its stability decided by rounding, for every design. A continuous loop needs
    ω⁴, the constant of its polynomial, a normal float (f ≥ 1.9·10⁻⁷⁸ Hz), and every
    loop ω⁴ at most 10³⁰⁰ (f ≤ 1.6·10⁷⁴ Hz), so that the design's products stay finite.

    Parameters
    ----------
    sample_rate_hz : float or None
        The sampled loop's rate, Hz, or ``None`` for the continuous loop.

    Examples
    --------
    >>> low, high = pole_range(10e3)
    >>> round(low, 3), f"{high:.2g}"
    (0.194, '1.6e+74')
    >>> f"{pole_range(None)[0]:.2g}"
    '1.9e-78'
    """
    lowest = sys.float_info.min ** 0.25 / (2.0 * math.pi)
    if sample_rate_hz is not None:
        eps = sys.float_info.epsilon
        lowest = max(lowest, sample_rate_hz * eps ** 0.25 / (2.0 * math.pi))
    return lowest, 1e300 ** 0.25 / (2.0 * math.pi)


def check_poles(axes: Sequence[Axis], loop: LoopSettings) -> None:
    """Refuse pole frequencies outside :func:`pole_range` (positive ones: the others are
    rows with ``valid`` false), naming the option.

    Parameters
    ----------
    axes : sequence of Axis
        The grid's axes (a ``pole_hz`` axis, Hz, or none: the loop's).
    loop : LoopSettings
        The loop (its pole frequency, Hz, and sample rate, Hz).

    Examples
    --------
    >>> check_poles([parse_axis("cutoff=5:50:3")], LoopSettings(pole_hz=20.0))
    >>> try:
    ...     check_poles([parse_axis("cutoff=5:50:3")], LoopSettings(pole_hz=0.01))
    ... except InputError as err:
    ...     print(str(err).split(" Hz is")[0])
    --pole-hz 0.01: 0.01
    """
    low, high = pole_range(loop.sample_rate_hz)
    axis = next((a for a in axes if a.name == "pole_hz"), None)
    if axis is None:
        values, option = [loop.pole_hz], f"--pole-hz {loop.pole_hz!r}"
    else:
        values = [min(axis.start, axis.stop), max(axis.start, axis.stop)]
        option = f"--vary pole_hz={axis.start!r}:{axis.stop!r}"
    for value in values:
        if not value > 0:
            continue
        if value < low:
            why = ("a continuous loop can place ((2π·f)⁴ underflows)"
                   if loop.sample_rate_hz is None else
                   f"a loop sampled at {loop.sample_rate_hz:g} Hz can place (every design's "
                   f"stability would be decided by rounding)")
            raise InputError(f"{option}: {value:g} Hz is below {low:.3g} Hz, the slowest pole "
                             f"{why}")
        if value > high:
            raise InputError(f"{option}: {value:g} Hz is above {high:.3g} Hz, the fastest pole "
                             f"a design can place in double precision")


def _stage_of(
    spec: SweepSpec, index: NDArray[np.int64]
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Every axis' value for the designs ``index``, and the stage arrays they give."""
    grid = np.unravel_index(index, spec.shape)
    # each axis' values at this chunk's indices only (the whole axis every chunk was
    # quadratic in the designs of a long axis)
    values = {a.name: a.at(np.asarray(g, dtype=np.int64))
              for a, g in zip(spec.axes, grid, strict=True)}
    stage = {k: np.full(index.size, v) for k, v in spec.stage.to_dict().items()}
    for k in parameter_names():
        if k in values:
            stage[k] = values[k]
    if "payload_kg" in values:
        stage["M_x2"], stage["L_g2"], stage["J_y"] = combine_payload(
            stage["M_x2"], stage["L_g2"], stage["J_y"], values["payload_kg"],
            spec.payload_height_m,
        )
    return values, stage


def _valid(stage: dict[str, FloatArray], values: dict[str, FloatArray]) -> FloatArray:
    """Designs whose stage :class:`StageParameters` would accept (and positive axes)."""
    ok = stage_valid(stage)
    ok &= stage["M_x2"] > stage["M_x1"]  # the break frequency exists
    for k in ("cutoff", "pole_hz"):
        if k in values:
            ok &= values[k] > 0
    if "payload_kg" in values:
        ok &= values["payload_kg"] >= 0
    return ok.astype(float)


Rows = dict[str, NDArray[Any]]
"""A block of table rows: column name → array (``design`` is int64, the rest float64)."""


def run_chunk(spec: SweepSpec, chunk: int) -> Rows:
    """The table rows of chunk ``chunk``: design index, axis values, validity and metrics.

    Pure: the same spec and chunk give the same rows on any machine or worker.

    Parameters
    ----------
    spec : SweepSpec
        The sweep (units as there).
    chunk : int
        The chunk's index (dimensionless), ``0 <= chunk < spec.n_chunks``.

    Examples
    --------
    >>> spec = SweepSpec((parse_axis("cutoff=5:50:4"),), chunk_size=2)
    >>> rows = run_chunk(spec, 1)
    >>> rows["design"].tolist(), rows["cutoff"].tolist()
    ([2, 3], [35.0, 50.0])
    """
    if not 0 <= chunk < spec.n_chunks:
        raise InputError(f"chunk {chunk} is outside 0..{spec.n_chunks - 1}")
    # a design the floats cannot hold ends as a NaN row or a one-line numerical failure,
    # never as numpy's RuntimeWarnings on the worker's (shared) stderr
    index = np.arange(chunk * spec.chunk_size, min((chunk + 1) * spec.chunk_size, spec.size))
    with np.errstate(all="ignore"):
        return _rows(spec, index)


PROBE_AXES = 6
"""Up to this many axes every corner of the grid is probed (2⁶ = 64 designs); beyond, the
two extreme corners and each axis alone at either end."""


def _corners(spec: ChunkedSweep) -> NDArray[np.int64]:
    """The design indices of the grid's corners (see :data:`PROBE_AXES`), sorted, unique."""
    ends = [(0, a.count - 1) for a in spec.axes]
    k = len(ends)
    if k <= PROBE_AXES:
        points = [list(p) for p in itertools.product(*ends)]
    else:
        low, high = [e[0] for e in ends], [e[1] for e in ends]
        points = [low, high]
        for j in range(k):
            points += [[*low[:j], high[j], *low[j + 1:]], [*high[:j], low[j], *high[j + 1:]]]
    index = np.ravel_multi_index(np.array(points).T, spec.shape)
    return np.unique(np.asarray(index, dtype=np.int64))


def probe(spec: SweepSpec) -> None:
    """Evaluate the grid's corners, where values are extreme, before any work.

    A design the floats cannot hold (an overflow that leaves infinities for the
    eigenvalue solver) would otherwise end the sweep in its middle; here it is
    refused first, naming the corner.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Raises
    ------
    InputError
        A corner design cannot be computed, naming its axis values.

    Examples
    --------
    >>> probe(SweepSpec((parse_axis("cutoff=5:50:4"),), test=StepTest(duration_s=0.05)))
    >>> try:
    ...     probe(SweepSpec((parse_axis("K_y=1e150:1:3"),), test=StepTest(duration_s=0.05)))
    ... except InputError as err:
    ...     print(str(err).split(" (")[0])
    --vary K_y=1e+150: the design there cannot be computed
    """
    index = _corners(spec)
    with np.errstate(all="ignore"):
        try:
            _rows(spec, index)
            return
        except (ValueError, ArithmeticError):
            pass
        for i in index:  # one by one, to name the corner that fails
            try:
                _rows(spec, np.array([i], dtype=np.int64))
            except (ValueError, ArithmeticError) as err:
                grid = np.unravel_index(int(i), spec.shape)
                where = ", ".join(f"{a.name}={_end(a, int(g)):g}"
                                  for a, g in zip(spec.axes, grid, strict=True))
                raise InputError(f"--vary {where}: the design there cannot be computed "
                                 f"({_first_line(err)})") from None
    raise InputError("--vary: the grid's corners cannot be computed together (values too "
                     "far apart for one batch)")


def _end(axis: Axis, g: int) -> float:
    """An axis' value at index ``g`` of an end (0 or the last), without all its values."""
    return axis.start if g == 0 else axis.stop


def _rows(spec: SweepSpec, index: NDArray[np.int64]) -> Rows:
    """The rows of designs ``index``, numpy's floating-point state as the caller set it."""
    values, stage_all = _stage_of(spec, index)
    valid = _valid(stage_all, values)
    rows: Rows = {"design": index.astype(np.int64)}
    rows.update(values)
    rows["valid"] = valid
    for name in ("stable", *spec.metrics):
        rows[name] = np.full(index.size, np.nan)
    good = np.flatnonzero(valid > 0)
    if good.size == 0:
        return rows
    stage = {k: v[good] for k, v in stage_all.items()}
    n = good.size
    pick = {k: v[good] for k, v in values.items()}
    pole = pick.get("pole_hz", np.full(n, spec.loop.pole_hz))
    drive = spec.drive.batch_type.from_axes(spec.drive, stage, pick)
    designs = engine.Designs(stage, drive, pole, nominal_model=spec.loop.nominal_model)
    metrics = engine.evaluate(designs, metrics=spec.metrics, test=spec.test, loop=spec.loop,
                              band_hz=spec.band_hz)
    for name, value in metrics.items():
        rows[name][good] = value
    return rows




# ----------------------------------------------------------------------------- storage


def parts_folder(out: Path) -> Path:
    """Where the finished chunks of a sweep writing ``out`` are kept until it completes.

    Parameters
    ----------
    out : Path
        The sweep's table (a file path, no unit).

    Examples
    --------
    >>> parts_folder(Path("runs") / "s.parquet").as_posix()
    'runs/s.parquet.parts'
    """
    return out.with_name(out.name + ".parts")


def _part_path(folder: Path, chunk: int) -> Path:
    return folder / f"chunk-{chunk:07d}.parquet"


def _to_arrow(rows: Rows) -> Any:
    import pyarrow as pa

    return pa.table({k: pa.array(v) for k, v in rows.items()})


RECORDS_NAME = "parts.jsonl"
"""The parts' records, one JSON line a part as it is published: ``chunk``, ``first``
(design), ``rows``, ``sha256`` (of the file's bytes) and ``version`` (of the toolkit)."""


def part_schema(spec: SweepSpec) -> list[tuple[str, str]]:
    """The columns of every part and of the table: ``(name, arrow type)`` in order.

    Parameters
    ----------
    spec : SweepSpec
        The sweep.

    Examples
    --------
    >>> [name for name, _ in part_schema(SweepSpec((parse_axis("cutoff=5:50:4"),)))]
    ['design', 'cutoff', 'valid', 'stable', 'peak_theta_error_urad']
    >>> part_schema(SweepSpec((parse_axis("cutoff=5:50:4"),)))[:2]
    [('design', 'int64'), ('cutoff', 'double')]
    """
    names = dict.fromkeys(("design", *(a.name for a in spec.axes), "valid", "stable",
                           *spec.metrics))
    return [(name, "int64" if name == "design" else "double") for name in names]


def _chunk_designs(spec: ChunkedSweep, chunk: int) -> tuple[int, int]:
    """The first design of chunk ``chunk`` and its number of designs."""
    first = chunk * spec.chunk_size
    return first, min(first + spec.chunk_size, spec.size) - first


def _fsync_folder(folder: Path) -> None:
    """Make a rename or a new file in ``folder`` durable (its entry is in the folder)."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_part(folder: Path, chunk: int, rows: Rows) -> None:
    """Publish a part: bytes fsynced, renamed into place, then recorded (fsynced), folder
    fsynced; a power cut leaves either no part, a part without record (recomputed on
    ``--resume``) or a part and its record."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from stagedecouple.io.manifest import tool_version

    sink = pa.BufferOutputStream()
    pq.write_table(_to_arrow(rows), sink)
    data = sink.getvalue().to_pybytes()

    def write(handle: Any) -> None:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())

    write_atomic(_part_path(folder, chunk), write)
    record = {"chunk": chunk, "first": int(rows["design"][0]), "rows": len(rows["design"]),
              "sha256": hashlib.sha256(data).hexdigest(), "version": tool_version()}
    with open(folder / RECORDS_NAME, "a", encoding="utf-8") as log:
        log.write(json.dumps(record, sort_keys=True) + "\n")
        log.flush()
        os.fsync(log.fileno())
    _fsync_folder(folder)


def _read_records(folder: Path) -> dict[int, dict[str, Any]]:
    """The parts' records by chunk, the last one of a chunk winning; a torn line (a power
    cut while it was appended) is no record, and the file is ended with a newline so the
    next record starts on its own line."""
    path = folder / RECORDS_NAME
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        return {}
    if data and not data.endswith(b"\n"):
        with open(path, "ab") as log:
            log.write(b"\n")
            log.flush()
            os.fsync(log.fileno())
    records: dict[int, dict[str, Any]] = {}
    for line in data.decode("utf-8", errors="replace").splitlines():
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if isinstance(record, dict) and type(record.get("chunk")) is int:
            records[record["chunk"]] = record
    return records


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _part_problem(spec: ChunkedSweep, folder: Path, chunk: int,
                  record: dict[str, Any] | None, version: str) -> str | None:
    """Why the part of ``chunk`` cannot be merged, in words, or ``None`` if it can."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        data = _part_path(folder, chunk).read_bytes()
    except OSError as err:
        return f"cannot be read ({err.strerror or err})"
    first, count = _chunk_designs(spec, chunk)
    try:
        parquet = pq.ParquetFile(pa.BufferReader(data))
        columns = [(f.name, str(f.type)) for f in parquet.schema_arrow]
        if columns != spec.part_schema():
            return (f"has the columns {', '.join(n for n, _ in columns) or 'none'} "
                    f"({', '.join(t for _, t in columns)}), not this sweep's")
        rows = parquet.metadata.num_rows
        if rows != count:
            return f"holds {rows} rows, chunk {chunk} has {count}"
        design = parquet.read(columns=["design"]).column(0).to_numpy()
    except (pa.ArrowException, OSError, ValueError, IndexError, KeyError) as err:
        return f"is not a readable Parquet file ({_first_line(err)})"
    if not np.array_equal(design, np.arange(first, first + count)):
        return (f"holds designs {design[0]}..{design[-1]}, chunk {chunk} is designs "
                f"{first}..{first + count - 1}")
    if record is None:
        return (f"has no record in {RECORDS_NAME} (cut off before it was recorded, or "
                f"written by a version before records)")
    if record.get("version") != version:
        return f"was written by stagedecouple {record.get('version')}, this is {version}"
    if (record.get("first"), record.get("rows")) != (first, count):
        return f"is recorded as designs of another chunk in {RECORDS_NAME}"
    if hashlib.sha256(data).hexdigest() != record.get("sha256"):
        return "is not the file that was recorded (its sha256 differs: damaged or changed)"
    return None


MAX_NOTICES = 20
"""Parts named one by one on ``--resume``; beyond, one line counts the rest."""


def _verified_parts(spec: ChunkedSweep, folder: Path, notice: Notice) -> list[int]:
    """The chunks whose part can be merged; a part that cannot is deleted (one line said
    on ``notice`` why, at most :data:`MAX_NOTICES` of them), to be recomputed."""
    from stagedecouple.io.manifest import tool_version

    version = tool_version()
    names = set(os.listdir(folder))
    found = [c for c in range(spec.n_chunks) if _part_path(folder, c).name in names]
    if not found:
        return []
    records = _read_records(folder)
    done: list[int] = []
    bad = 0
    for chunk in found:
        problem = _part_problem(spec, folder, chunk, records.get(chunk), version)
        if problem is None:
            done.append(chunk)
            continue
        bad += 1
        if bad <= MAX_NOTICES:
            notice(f"--resume: {folder / _part_path(folder, chunk).name} {problem}; "
                   f"recomputing it")
        _part_path(folder, chunk).unlink()
    if bad > MAX_NOTICES:
        notice(f"--resume: {bad - MAX_NOTICES} more parts of {folder} cannot be merged; "
               f"recomputing them")
    return done


def _assemble(spec: ChunkedSweep, folder: Path, out: Path, fmt: Literal["parquet", "csv"]) -> None:
    """Stream the parts, in design order, into one file (atomically); memory: one chunk."""
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    first = pq.read_table(_part_path(folder, 0))

    def write(handle: Any) -> None:
        writer: Any
        if fmt == "parquet":
            writer = pq.ParquetWriter(handle, first.schema)
        else:
            writer = pcsv.CSVWriter(handle, first.schema)
        rows = 0
        with writer:
            for chunk in range(spec.n_chunks):
                table = pq.read_table(_part_path(folder, chunk))
                rows += table.num_rows
                writer.write_table(table)
        if rows != spec.size:  # the parts are checked on --resume: this is a bug
            raise RuntimeError(f"{folder}: the parts hold {rows} rows for {spec.size} designs")

    write_atomic(out, write)


@dataclass(frozen=True)
class SweepResult:
    """What a sweep did: the table written, how many designs, computed now or found done.

    Parameters
    ----------
    path : Path
        The table written (a file path, no unit).
    designs : int
        The number of designs (rows), dimensionless.
    chunks_computed : int
        Chunks computed by this run (dimensionless).
    chunks_reused : int
        Chunks found done in the parts folder and not recomputed (dimensionless).
    seconds : float
        Wall-clock time of the run, s.
    """

    path: Path
    designs: int
    chunks_computed: int
    chunks_reused: int
    seconds: float

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return {"path": str(self.path), "designs": self.designs,
                "chunks_computed": self.chunks_computed, "chunks_reused": self.chunks_reused,
                "seconds": self.seconds}


class ChunkedSweep(Protocol):
    """What :func:`run_sweep` (its chunks, backends, parts, ``--resume`` checks and table)
    needs of a sweep: :class:`SweepSpec`, or the 6-DOF sweep's
    :class:`~stagedecouple.studies.six_dof_sweep.SixDofSweepSpec`.

    ``run_chunk`` must be pure (design ``i`` is the same row on any worker) and picklable
    with its sweep (the local pool spawns its workers); ``to_json`` is what a resumed
    sweep compares; ``part_schema`` the columns every part holds.
    """

    @property
    def axes(self) -> tuple[Axis, ...]:
        """The grid's axes (the last varies fastest)."""
        ...

    @property
    def shape(self) -> tuple[int, ...]:
        """The grid's shape, one entry an axis."""
        ...

    @property
    def chunk_size(self) -> int:
        """Designs a chunk."""
        ...

    @property
    def size(self) -> int:
        """The number of designs."""
        ...

    @property
    def n_chunks(self) -> int:
        """The number of chunks."""
        ...

    def to_json(self) -> str:
        """The sweep as JSON (stored beside the parts, compared on resume)."""
        ...

    def run_chunk(self, chunk: int) -> Rows:
        """The rows of chunk ``chunk``.

        Parameters
        ----------
        chunk : int
            The chunk's index (dimensionless).
        """
        ...

    def probe(self) -> None:
        """Refuse, before any work, a grid whose designs cannot be computed."""
        ...

    def part_schema(self) -> list[tuple[str, str]]:
        """The columns of every part and of the table: ``(name, arrow type)`` in order."""
        ...


Progress = Callable[[int, int], None]
"""``progress(chunks_done, chunks_total)``, called as chunks finish."""


def _no_progress(done: int, total: int) -> None:
    del done, total


Notice = Callable[[str], None]
"""``notice(line)``: one line for the user (a part recomputed on ``--resume``)."""


def _to_stderr(line: str) -> None:
    print(line, file=sys.stderr)


def _connect(scheduler: str) -> Any:
    """A ``dask.distributed`` client of ``scheduler``, before any work (one line if not)."""
    try:
        from distributed import Client
    except ImportError:
        raise InputError("--scheduler needs dask.distributed: pip install "
                         "'stagedecouple[cluster]'") from None
    try:
        return Client(scheduler, timeout="10s")  # type: ignore[no-untyped-call]
    except (OSError, TimeoutError, ValueError, TypeError) as err:
        raise InputError(f"--scheduler {scheduler}: cannot connect "
                         f"({_first_line(err)})") from None


WORKER_DIED = ("a worker process died (killed by a signal, or by the system when out of "
               "memory); the chunks written so far are kept: the same command with --resume "
               "continues")
"""What a sweep says when one of its workers is killed (the command line exits with 1)."""


def _results(
    spec: ChunkedSweep, pending: Sequence[int], jobs: int, client: Any
) -> Generator[tuple[int, Rows], None, None]:
    """(chunk, rows) as they finish, from the chosen backend (``client``: a dask client)."""
    if client is not None:
        from distributed import as_completed

        futures = {client.submit(spec.run_chunk, c, pure=False): c for c in pending}
        for future in as_completed(futures):  # type: ignore[no-untyped-call]
            yield futures[future], future.result()
        return
    if jobs == 1 or len(pending) <= 1:
        for c in pending:
            yield c, spec.run_chunk(c)
        return
    from stagedecouple._forked import pooled

    # the toolkit's pool (workers forked, or spawned where a thread runs: the progress bar's)
    # that die with this process; a killed one is WorkerDied, and the workers still
    # running end with the generator (Ctrl-C, an error)
    results = pooled(spec.run_chunk, pending, jobs, died=WORKER_DIED)
    try:
        for k, rows in results:
            yield pending[k], rows
    finally:
        results.close()


def run_sweep(
    spec: ChunkedSweep,
    out: str | os.PathLike[str],
    *,
    fmt: Literal["parquet", "csv"] = "parquet",
    jobs: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Progress = _no_progress,
    notice: Notice = _to_stderr,
) -> SweepResult:
    """Run a sweep into ``out`` (Parquet or CSV), chunk by chunk, resumable.

    Parameters
    ----------
    spec : SweepSpec or ChunkedSweep
        The sweep (units as there; a 6-DOF sweep's
        :class:`~stagedecouple.studies.six_dof_sweep.SixDofSweepSpec` too).
    out : path
        The table to write; finished chunks go to ``<out>.parts/`` meanwhile.
    fmt : {"parquet", "csv"}
        The table's format (no unit).
    jobs : int
        Local worker processes (the toolkit's pool) when no scheduler is given.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler; the chunks run there.
    resume : bool
        Continue an interrupted sweep from its parts (the spec must be the same).
        Each part is checked (readable Parquet, this sweep's columns, the chunk's rows
        and designs, recorded by this version with the same sha256); one that is not is
        recomputed, never merged.
    force : bool
        Replace an existing table (a regular file), or discard the parts of another
        sweep (only when the parts folder holds nothing but what a sweep writes).
    progress : callable
        ``progress(chunks_done, chunks_total)`` (dimensionless counts), called at the
        start and as each chunk finishes; by default nothing.
    notice : callable
        ``notice(line)``, called with one line for each part ``resume`` cannot merge
        (before the first ``progress``); by default printed on stderr.

    Raises
    ------
    InputError
        Bad options; ``out`` exists (without ``force``) or is a folder; its parts
        folder holds a file no sweep wrote, is being written by a running sweep
        (its lock names the pid; a lock of a dead process is taken over), or holds
        an interrupted or different sweep (see ``resume`` and ``force``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> spec = SweepSpec((parse_axis("cutoff=5:50:3"),))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     r = run_sweep(spec, pathlib.Path(d) / "s.parquet")
    ...     r.designs, r.chunks_computed
    (3, 1)
    """
    target = Path(out)
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 1:
        raise InputError(f"--jobs must be a whole number >= 1, got {jobs!r}")
    if fmt not in ("parquet", "csv"):
        raise InputError(f"format must be parquet or csv, got {fmt!r}")
    check_output_file(target, force)
    folder = parts_folder(target)
    spec.probe()
    client = None if scheduler is None else _connect(scheduler)  # refused before any file
    try:
        lock = _take_parts(folder, spec, target, resume, force, notice)
        try:
            start = time.perf_counter()
            done = _verified_parts(spec, folder, notice)
            pending = sorted(set(range(spec.n_chunks)) - set(done))
            progress(len(done), spec.n_chunks)
            finished = len(done)
            # closed here whatever ends the loop (an interrupt while a part is written, too),
            # so the pool's workers and threads end now, not when the traceback is freed
            # (at exit, where concurrent.futures' wakeup of its thread can race its close)
            with closing(_results(spec, pending, jobs, client)) as results:
                for chunk, rows in results:
                    _write_part(folder, chunk, rows)
                    finished += 1
                    progress(finished, spec.n_chunks)
            _assemble(spec, folder, target, fmt)
            # moved aside while still locked, so a sweep waiting for it finds no folder
            done_folder = Path(tempfile.mkdtemp(dir=folder.parent,
                                                prefix=f".{folder.name}.done-"))
            os.replace(folder, done_folder / "parts")
            shutil.rmtree(done_folder, ignore_errors=True)
        except BaseException:
            # write_atomic removes its temporary file, but an interrupt that lands between
            # its creation and the cleanup's reach (inside mkstemp) would leave one: the
            # folder is locked by this sweep, so any part's temporary file in it is ours
            for stray in folder.glob(".chunk-???????.parquet.*.tmp"):
                stray.unlink(missing_ok=True)
            raise
        finally:
            release(folder / LOCK_NAME, lock)
    finally:
        if client is not None:
            client.close()
    return SweepResult(target, spec.size, len(pending), len(done), time.perf_counter() - start)


LOCK_NAME = ".lock"
"""The lock file of a parts folder: the pid of the sweep writing it."""

SPEC_NAME = "spec.json"

PARTS_MANIFEST = Manifest(files=(SPEC_NAME, LOCK_NAME, RECORDS_NAME),
                          patterns=("chunk-???????.parquet",))
"""What a sweep writes into its parts folder; ``--force`` removes nothing else."""

VERSION_KEY = "stagedecouple_version"
"""The key of ``spec.json`` naming the version that wrote the parts (not part of the spec)."""


def _spec_text(spec: ChunkedSweep) -> str:
    """``spec.json``: the spec's JSON and this toolkit's version."""
    from stagedecouple.io.manifest import tool_version

    data = json.loads(spec.to_json())
    data[VERSION_KEY] = tool_version()
    return json.dumps(data, sort_keys=True)


def _stored_spec(path: Path) -> tuple[Any, str | None]:
    """The spec stored in ``spec.json`` (``None`` if unreadable) and its version."""
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None, None
    if not isinstance(data, dict):
        return None, None
    version = data.pop(VERSION_KEY, None)
    return data, version if isinstance(version, str) else None


def _write_spec(folder: Path, spec: ChunkedSweep) -> None:
    write_manifest(folder, PARTS_MANIFEST)
    write_atomic(folder / SPEC_NAME, lambda handle: handle.write(_spec_text(spec).encode("utf-8")))


def _create_parts(folder: Path, spec: ChunkedSweep) -> int | None:
    """Create the parts folder whole (lock, spec, manifest) in one rename; ``None`` if beaten."""
    staging = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.partial-"))
    lock: int | None = None
    try:
        lock = try_lock(staging / LOCK_NAME)
        assert lock is not None  # a new file in a new folder
        _write_spec(staging, spec)
        os.chmod(staging, 0o755)
        os.rename(staging, folder)
    except OSError:
        if lock is not None:
            release(staging / LOCK_NAME, lock)
        shutil.rmtree(staging, ignore_errors=True)
        if folder.exists():
            return None  # another sweep created it first
        raise
    except BaseException:
        if lock is not None:
            release(staging / LOCK_NAME, lock)
        shutil.rmtree(staging, ignore_errors=True)
        raise
    return lock


def _take_parts(folder: Path, spec: ChunkedSweep, target: Path, resume: bool, force: bool,
                notice: Notice) -> int:
    """Lock the parts folder of ``target`` for this sweep (creating it); the lock's descriptor.

    Refused: a folder the toolkit did not write (whatever ``force``), one a
    running sweep holds, one of a different sweep with ``resume``, one of an
    interrupted sweep without ``resume`` or ``force``. With ``force`` the
    parts of an earlier sweep are discarded.
    """
    folder.parent.mkdir(parents=True, exist_ok=True)
    for _ in range(200):
        if not os.path.lexists(folder):
            created = _create_parts(folder, spec)
            if created is not None:
                return created
            continue
        if folder.is_symlink() or not folder.is_dir():
            raise InputError(f"{folder}: exists and is not the parts folder of a sweep; move it "
                             f"away or choose another --out")
        try:
            foreign = first_foreign(folder)
        except FileNotFoundError:
            continue  # moved away by the sweep that just finished
        if foreign is not None:
            raise InputError(f"{folder}: holds {foreign}, which stagedecouple did not write; "
                             f"move it away or choose another --out")
        try:
            lock = try_lock(folder / LOCK_NAME)
        except FileNotFoundError:
            continue
        except LockHeld as held:
            who = "another process" if held.pid is None else f"pid {held.pid}"
            raise InputError(f"--out {target}: another sweep ({who}) is writing it now; wait "
                             f"for it to finish or choose another --out") from None
        if lock is None:
            time.sleep(0.01)
            continue
        try:
            check_output_file(target, force)  # a sweep that just finished wrote it
            stored, version = _stored_spec(folder / SPEC_NAME)
            same = stored == json.loads(spec.to_json())
            if resume and not same:
                raise InputError(f"--resume: {folder} holds the parts of a different sweep; "
                                 f"run it with its own options, or use --force to start anew")
            if not resume and not force:
                raise InputError(f"{folder} holds an interrupted sweep; add --resume to "
                                 f"continue it or --force to start anew")
            from stagedecouple.io.manifest import tool_version

            if resume and version != tool_version():  # the same sweep, another version
                who = f"stagedecouple {version}" if version else "a version that kept none"
                notice(f"--resume: the parts in {folder} were written by {who}, this is "
                       f"stagedecouple {tool_version()}; recomputing all of them")
            if not resume or version != tool_version():
                # --force, or another version's parts: they go, the lock stays
                for entry in sorted(os.listdir(folder)):
                    if entry != LOCK_NAME:
                        (folder / entry).unlink()
                _write_spec(folder, spec)
            else:
                write_manifest(folder, PARTS_MANIFEST)  # a folder of an earlier manifest
        except BaseException:
            release(folder / LOCK_NAME, lock, remove=False)
            raise
        return lock
    raise InputError(f"--out {target}: its parts folder {folder} keeps changing; try again")


def read_table(path: str | os.PathLike[str]) -> Rows:
    """A sweep table (Parquet or CSV) as ``{column: array}``.

    Parameters
    ----------
    path : str or os.PathLike
        The table's file (``.csv`` is read as CSV, anything else as Parquet).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     f = pathlib.Path(d) / "s.csv"
    ...     spec = SweepSpec((parse_axis("lfx=-0.05:0:2"),), drive=FixedHeight(0.0))
    ...     _ = run_sweep(spec, f, fmt="csv")
    ...     sorted(read_table(f))
    ['design', 'lfx', 'peak_theta_error_urad', 'stable', 'valid']
    """
    import pyarrow.csv as pcsv
    import pyarrow.parquet as pq

    where = Path(path)
    if not where.exists():
        raise InputError(f"{where}: no such sweep table")
    table = pcsv.read_csv(where) if where.suffix == ".csv" else pq.read_table(where)
    return {name: table.column(name).to_numpy() for name in table.column_names}
