"""Sweeps: many designs evaluated in chunks, locally or on a cluster, resumable.

A sweep is a grid: axes ``NAME=START:STOP:COUNT`` (any stage parameter, or
``cutoff`` [Hz], ``lfx``/``low``/``high`` [m], ``payload_kg``, ``pole_hz``),
their Cartesian product in C order (the last axis varies fastest), and a list
of metrics. Design ``i`` of the grid is always the same design, so the table
is the same whatever the chunking and the backend.

The grid is cut into chunks of ``chunk_size`` designs. Each chunk is built
and simulated by the batched engine (:mod:`stagedecouple.loop.batch`) in one pure
function call, :func:`run_chunk`, which is what the backends distribute:
serially, over local processes (joblib), or over a ``dask.distributed``
cluster. Every finished chunk is written at once as a Parquet part beside the
result (``<out>.parts/``) together with the sweep's specification; an
interrupted sweep resumes from the parts it finds and recomputes nothing.
The parts folder has a manifest (:mod:`stagedecouple.io.manifest`), so
``--force`` never deletes a folder of that name the toolkit did not write, and
a lock file with the pid of the running sweep (:mod:`stagedecouple.io.lock`),
so a second sweep on the same ``--out`` is refused while the first runs and a
lock left by a dead process is taken over.
At the end the parts are streamed into one table (Parquet, or CSV), so
memory stays bounded by a chunk whatever the number of designs.

A design whose stage is not physical (say a CoG so high that the pitch is
statically unstable) is a row with ``valid`` false; one whose loop is
unstable is a row with ``stable`` false. Neither stops the sweep.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import sys
import tempfile
import time
import warnings
from collections.abc import Callable, Iterator, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, DriveKind, FixedHeight, Height, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import check_output_file, write_atomic
from stagedecouple.io.lock import LockHeld, release, try_lock
from stagedecouple.io.manifest import Manifest, first_foreign, write_manifest
from stagedecouple.loop import batch as engine
from stagedecouple.loop.design import NominalModel
from stagedecouple.model.parameters import (
    StageParameters,
    combine_payload,
    parameter_names,
    stage_valid,
)
from stagedecouple.model.plant import break_frequency_of

DESIGN_AXES = ("cutoff", "lfx", "low", "high", "payload_kg", "pole_hz")
"""Axes that are not stage parameters: hybrid cutoff [Hz], fixed height [m], hybrid low and
high heights [m], payload mass [kg] (at ``payload_height_m``), controller poles [Hz]."""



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
        if self.name not in (*parameter_names(), *DESIGN_AXES):
            raise InputError(
                f"--vary {self.name}: unknown axis; choose a stage parameter "
                f"({', '.join(parameter_names())}) or one of {', '.join(DESIGN_AXES)}"
            )
        if not (math.isfinite(self.start) and math.isfinite(self.stop)):
            raise InputError(f"--vary {self.name}: start and stop must be finite numbers")
        if isinstance(self.count, bool) or not isinstance(self.count, int) or self.count < 1:
            raise InputError(f"--vary {self.name}: COUNT must be a whole number >= 1")
        if self.log and (self.start <= 0 or self.stop <= 0):
            raise InputError(f"--vary {self.name}: a log axis needs positive start and stop")

    @property
    def values(self) -> FloatArray:
        """The axis values."""
        if self.log:
            return np.geomspace(self.start, self.stop, self.count)
        return np.linspace(self.start, self.stop, self.count)


def parse_axis(text: str) -> Axis:
    """``NAME=START:STOP:COUNT`` (append ``:log`` for log spacing) as an :class:`Axis`.

    Parameters
    ----------
    text : str
        The ``--vary`` option's value; START and STOP in the axis' unit (see :class:`Axis`).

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
    return Axis(name.strip(), start, stop, count, log=len(parts) == 4)


@dataclass(frozen=True)
class SweepSpec:
    """Everything that defines a sweep's table (so a resumed sweep can check it is the same).

    ``drive`` is the base drive (:func:`~stagedecouple.drive.drives.parse_drive`):
    a fixed height (the ``lfx`` axis replaces it), a hybrid (the ``low``,
    ``high`` and ``cutoff`` axes replace its heights and cutoff; ``"cor"``,
    ``"cog"`` and a default cutoff are each design's own CoR, CoG and break
    frequency of g21) or the exact drive. Controllers are designed on each
    design's own stage, on ``nominal_model``.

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
    pole_hz : float
        The controllers' closed-loop pole frequency, Hz (unless a ``pole_hz`` axis).
    nominal_model : {"suspended", "rigid"}
        The axis models the controllers are designed on (no unit).
    payload_height_m : float
        Height above the CoR of the ``payload_kg`` axis' payload, m.
    sample_rate_hz : float or None
        The sampled loop's rate, Hz, or ``None`` for the continuous loop.
    step_m : float
        The step in x* of the step test, m.
    duration_s : float
        Length of the step test, s.
    band_hz : (float, float)
        The band of ``peak_g21_rad_per_n``, Hz.
    chunk_size : int
        Designs a chunk (dimensionless), at least 1.
    delay_samples : int
        The computation delay of the sampled loops, samples.
    """

    axes: tuple[Axis, ...]
    metrics: tuple[str, ...] = ("peak_theta_error_urad",)
    stage: StageParameters = field(default_factory=StageParameters)
    drive: Drive = field(default_factory=Hybrid)
    pole_hz: float = 20.0
    nominal_model: NominalModel = "suspended"
    payload_height_m: float = 0.0
    sample_rate_hz: float | None = 10e3
    step_m: float = 100e-6
    duration_s: float = 0.4
    band_hz: tuple[float, float] = (1.0, 1000.0)
    chunk_size: int = 500
    delay_samples: int = 0

    def __post_init__(self) -> None:
        if not self.axes:
            raise InputError("a sweep needs at least one --vary axis")
        names = [a.name for a in self.axes]
        if len(set(names)) != len(names):
            raise InputError(f"--vary {names[0]}: an axis is given twice")
        unknown = sorted(set(self.metrics) - set(engine.METRICS))
        if unknown:
            raise InputError(f"unknown metric {unknown[0]!r}; choose from "
                             f"{', '.join(engine.METRICS)}")
        allowed = {DriveKind.FIXED: {"lfx"}, DriveKind.HYBRID: {"cutoff", "low", "high"},
                   DriveKind.EXACT: set()}[self.drive.kind]
        for name in sorted(set(names) & {"cutoff", "lfx", "low", "high"}):
            if name not in allowed:
                raise InputError(f"--vary {name}: does not apply to the drive "
                                 f"{self.drive.label}")
        if self.chunk_size < 1:
            raise InputError("chunk size must be at least 1")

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
        """The spec as JSON (stored beside the parts, compared on resume)."""
        data = asdict(self)
        data["stage"] = self.stage.to_dict()
        data["drive"] = self.drive.to_dict()
        if not self.delay_samples:  # the spec of a sweep from before the delay existed
            del data["delay_samples"]
        return json.dumps(data, sort_keys=True)


def _stage_of(
    spec: SweepSpec, index: NDArray[np.int64]
) -> tuple[dict[str, FloatArray], dict[str, FloatArray]]:
    """Every axis' value for the designs ``index``, and the stage arrays they give."""
    grid = np.unravel_index(index, spec.shape)
    values = {a.name: a.values[g] for a, g in zip(spec.axes, grid, strict=True)}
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


def _heights(height: Height, stage: dict[str, FloatArray]) -> FloatArray:
    """A base height for every design: metres, or each design's CoR (0) or CoG (L_g2)."""
    if height == "cog":
        return np.array(stage["L_g2"], dtype=np.float64)
    value = 0.0 if height == "cor" else float(height)
    return np.full(stage["L_g2"].size, value, dtype=np.float64)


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
    index = np.arange(chunk * spec.chunk_size, min((chunk + 1) * spec.chunk_size, spec.size))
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
    drive = spec.drive
    pole = pick.get("pole_hz", np.full(n, spec.pole_hz))
    if isinstance(drive, FixedHeight):
        low = pick["lfx"] if "lfx" in pick else _heights(drive.height, stage)
        designs = engine.Designs(stage, DriveKind.FIXED, low, np.zeros(n), np.ones(n), pole,
                                 nominal_model=spec.nominal_model)
    elif isinstance(drive, Hybrid):
        default_cutoff = (break_frequency_of(stage["M_x1"], stage["M_x2"], stage["C_x1"],
                                             stage["K_x1"]) if drive.cutoff_hz is None
                          else np.full(n, drive.cutoff_hz))
        designs = engine.Designs(
            stage, DriveKind.HYBRID, pick.get("low", _heights(drive.low, stage)),
            pick.get("high", _heights(drive.high, stage)), pick.get("cutoff", default_cutoff),
            pole, drive.filter_order, drive.form, spec.nominal_model)
    else:
        designs = engine.Designs(stage, DriveKind.EXACT, np.zeros(n), np.zeros(n), np.ones(n),
                                 pole, nominal_model=spec.nominal_model)
    metrics = engine.evaluate(designs, spec.metrics, step_m=spec.step_m,
                              duration_s=spec.duration_s, sample_rate_hz=spec.sample_rate_hz,
                              band_hz=spec.band_hz, delay_samples=spec.delay_samples)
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


def _write_part(folder: Path, chunk: int, rows: Rows) -> None:
    import pyarrow.parquet as pq

    table = _to_arrow(rows)
    write_atomic(_part_path(folder, chunk), lambda handle: pq.write_table(table, handle))


def _assemble(spec: SweepSpec, folder: Path, out: Path, fmt: Literal["parquet", "csv"]) -> None:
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
        with writer:
            for chunk in range(spec.n_chunks):
                writer.write_table(pq.read_table(_part_path(folder, chunk)))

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


Progress = Callable[[int, int], None]
"""``progress(chunks_done, chunks_total)``, called as chunks finish."""


def _no_progress(done: int, total: int) -> None:
    del done, total


TRACKER_WARNINGS = "ignore:resource_tracker:UserWarning"
"""A ``-W`` filter for the processes loky starts (the workers and its resource tracker):
interrupted, the sweep ends its workers, and the tracker, which outlives the command and
shares its stderr, may warn after the command's last line that it cleaned up what they
left (``resource_tracker: There appear to be 2 leaked …``, or a folder joblib had
already removed): the cleaning is done, so only those lines are silenced."""


def _quiet_resource_tracker() -> None:
    """Have the processes loky starts from here on take :data:`TRACKER_WARNINGS`: they are
    started with this interpreter's flags, ``-W`` options from ``sys.warnoptions`` among
    them (``subprocess._args_from_interpreter_flags``); this process's filters are not
    changed."""
    if TRACKER_WARNINGS not in sys.warnoptions:
        sys.warnoptions.append(TRACKER_WARNINGS)


WORKER_DIED = ("a worker process died (killed by a signal, or by the system when out of "
               "memory); the chunks written so far are kept: the same command with --resume "
               "continues")
"""What a sweep says when one of its workers is killed (the command line exits with 1)."""


def _results(
    spec: SweepSpec, pending: Sequence[int], jobs: int, scheduler: str | None
) -> Iterator[tuple[int, Rows]]:
    """(chunk, rows) as they finish, from the chosen backend."""
    if scheduler is not None:
        try:
            from distributed import Client, as_completed
        except ImportError:
            raise InputError("--scheduler needs dask.distributed: pip install "
                             "'stagedecouple[cluster]'") from None
        try:
            client = Client(scheduler, timeout="10s")  # type: ignore[no-untyped-call]
        except (OSError, TimeoutError) as err:
            raise InputError(f"--scheduler {scheduler}: cannot connect ({err})") from None
        with client:
            futures = {client.submit(run_chunk, spec, c, pure=False): c for c in pending}
            for future in as_completed(futures):  # type: ignore[no-untyped-call]
                yield futures[future], future.result()
        return
    if jobs == 1 or len(pending) <= 1:
        for c in pending:
            yield c, run_chunk(spec, c)
        return
    from joblib import Parallel, delayed
    from joblib.externals.loky.process_executor import TerminatedWorkerError

    from stagedecouple._forked import WorkerDied, die_with_parent

    def task(c: int) -> tuple[int, Rows]:
        return c, run_chunk(spec, c)

    _quiet_resource_tracker()
    # the workers die with this process, however it ends (kill -9, the OOM killer)
    parallel = Parallel(n_jobs=jobs, return_as="generator_unordered",
                        initializer=die_with_parent, initargs=(os.getpid(),))
    results = parallel(delayed(task)(c) for c in pending)
    # interrupted, joblib ends its workers and warns that it cancelled the chunks still
    # running (wherever the interrupt lands): that is what was asked for, so only that
    # warning of joblib's is silenced, while the sweep runs
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=r".*(cancelled|not used)",
                                category=UserWarning, module=r"joblib\..*")
        try:
            yield from results
        except TerminatedWorkerError:
            raise WorkerDied(WORKER_DIED) from None
        finally:
            results.close()


def run_sweep(
    spec: SweepSpec,
    out: str | os.PathLike[str],
    fmt: Literal["parquet", "csv"] = "parquet",
    jobs: int = 1,
    scheduler: str | None = None,
    resume: bool = False,
    force: bool = False,
    progress: Progress = _no_progress,
) -> SweepResult:
    """Run a sweep into ``out`` (Parquet or CSV), chunk by chunk, resumable.

    Parameters
    ----------
    spec : SweepSpec
        The sweep (units as there).
    out : path
        The table to write; finished chunks go to ``<out>.parts/`` meanwhile.
    fmt : {"parquet", "csv"}
        The table's format (no unit).
    jobs : int
        Local worker processes (joblib) when no scheduler is given.
    scheduler : str, optional
        Address of a ``dask.distributed`` scheduler; the chunks run there.
    resume : bool
        Continue an interrupted sweep from its parts (the spec must be the same).
    force : bool
        Replace an existing table (a regular file), or discard the parts of another
        sweep (only when the parts folder holds nothing but what a sweep writes).
    progress : callable
        ``progress(chunks_done, chunks_total)`` (dimensionless counts), called at the
        start and as each chunk finishes; by default nothing.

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
    lock = _take_parts(folder, spec, target, resume, force)
    try:
        start = time.perf_counter()
        done = [c for c in range(spec.n_chunks) if _part_path(folder, c).exists()]
        pending = [c for c in range(spec.n_chunks) if not _part_path(folder, c).exists()]
        progress(len(done), spec.n_chunks)
        finished = len(done)
        for chunk, rows in _results(spec, pending, jobs, scheduler):
            _write_part(folder, chunk, rows)
            finished += 1
            progress(finished, spec.n_chunks)
        _assemble(spec, folder, target, fmt)
        # moved aside while still locked, so a sweep waiting for it finds no folder to take
        done_folder = Path(tempfile.mkdtemp(dir=folder.parent, prefix=f".{folder.name}.done-"))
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
    return SweepResult(target, spec.size, len(pending), len(done), time.perf_counter() - start)


LOCK_NAME = ".lock"
"""The lock file of a parts folder: the pid of the sweep writing it."""

SPEC_NAME = "spec.json"

PARTS_MANIFEST = Manifest(files=(SPEC_NAME, LOCK_NAME), patterns=("chunk-???????.parquet",))
"""What a sweep writes into its parts folder; ``--force`` removes nothing else."""


def _write_spec(folder: Path, spec: SweepSpec) -> None:
    write_manifest(folder, PARTS_MANIFEST)
    write_atomic(folder / SPEC_NAME, lambda handle: handle.write(spec.to_json().encode("utf-8")))


def _create_parts(folder: Path, spec: SweepSpec) -> int | None:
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


def _take_parts(folder: Path, spec: SweepSpec, target: Path, resume: bool, force: bool) -> int:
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
            spec_file = folder / SPEC_NAME
            same = spec_file.is_file() and spec_file.read_text(encoding="utf-8") == spec.to_json()
            if resume and not same:
                raise InputError(f"--resume: {folder} holds the parts of a different sweep; "
                                 f"run it with its own options, or use --force to start anew")
            if not resume and not force:
                raise InputError(f"{folder} holds an interrupted sweep; add --resume to "
                                 f"continue it or --force to start anew")
            if not resume:  # --force: the earlier sweep's parts go, the lock stays
                for entry in sorted(os.listdir(folder)):
                    if entry != LOCK_NAME:
                        (folder / entry).unlink()
                _write_spec(folder, spec)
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
