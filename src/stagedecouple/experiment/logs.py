"""Recorded time series of the two FRF experiments: the log a real target writes.

An FRF measurement of the stage is two experiments: a periodic excitation added
to the controller output f_x* (experiment 1), then one added to τ_y*
(experiment 2). A *log* holds both, sample by sample, as the target recorded
them. The CSV form::

    # sample_rate_hz = 10000
    # period_samples = 10000
    # L_fx = 0.0
    # any other comment line is kept
    time_s,experiment,r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y
    0.0,1,0.53,0.0,0.41,0.12,-0.002,1.2e-07,3.1e-07
    ...

one row a sample; ``experiment`` is 1 or 2; ``time_s`` counts from 0 within
each experiment (an offset is accepted, the step must be the sample period);
``r_fx``, ``r_tau`` are the excitations added (N, N·m), ``f_x1``, ``f_x2``,
``tau_y`` the plant inputs (N, N, N·m), ``x_m``, ``theta_y`` the measured outputs
(m, rad). Columns may come in any order; other columns are ignored. Each
experiment is a whole number of periods of ``period_samples``; ``L_fx`` (the
virtual height of f_x while measuring, m) is optional, and so are
``loop_rate_hz`` (the rate the controller ran at, when the target logged only
every k-th sample: default ``sample_rate_hz``; the hold and the controllers are
at the loop's rate) and ``delay_samples`` (the target's known delay from a
logged command to the logged sensors, in loop samples). The MATLAB form
(``.mat``, read and written through :mod:`scipy.io`, format 5) has one variable
a column (a vector) and scalars ``sample_rate_hz``, ``period_samples`` and
optionally ``L_fx``. Open-loop records are logs too: there ``r_fx`` is ``f_x1 + f_x2``.

:func:`read_log` refuses, in one line naming the file and the line (CSV) or the
variable (MAT): a missing column, a cell that is not a finite number, an
experiment other than 1 or 2 or one missing, a ``time_s`` step that disagrees
with the sample rate, a record that is not a whole number of periods, and
signals that are constant where they must move or clipped
(:func:`check_signals`). :func:`write_log` writes every number with
:func:`repr`, so the CSV reads back bit for bit.
"""

from __future__ import annotations

import difflib
import io
import math
import os
import re
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import write_atomic, write_text_atomic
from stagedecouple.io.inputs import MIB, read_regular_file

LOG_SIGNALS = ("r_fx", "r_tau", "f_x1", "f_x2", "tau_y", "x_m", "theta_y")
"""The signals of a record, in the order of the first axis of :attr:`ExperimentLog.records`."""
LOG_COLUMNS = ("time_s", "experiment", *LOG_SIGNALS)
"""The columns of a log file."""
SIGNAL_UNITS = {"time_s": "s", "r_fx": "N", "r_tau": "N·m", "f_x1": "N", "f_x2": "N",
                "tau_y": "N·m", "x_m": "m", "theta_y": "rad"}
EXCITED = {1: "r_fx", 2: "r_tau"}
"""The excitation of each experiment: experiment 1 on f_x*, experiment 2 on τ_y*."""
EXPERIMENT_NAMES = {1: "experiment 1 (excitation on f_x*)",
                    2: "experiment 2 (excitation on tau_y*)"}
LOG_KEYS = ("sample_rate_hz", "period_samples", "L_fx", "loop_rate_hz", "delay_samples")
"""The ``# key = value`` lines of a log; the first two are required."""
LOG_FILE_LIMIT = 1024 * MIB
"""The largest log file read, bytes (1 GiB: about five million rows)."""
CLIP_SHARE = 0.01
"""A signal is clipped when more than this share of its samples sits at its largest (or
smallest) value in runs of at least :data:`CLIP_RUN` samples."""
CLIP_RUN = 3
TIME_TOLERANCE = 0.1
"""How far ``time_s`` may stray from ``n / sample_rate_hz``, in sample periods."""

_METADATA_LINE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)")
_MAT_MAGIC = b"MATLAB 5.0"


def _near_key(key: str) -> str | None:
    """The log key that ``key`` misspells (case, ``-``, a letter or two), if any."""
    squash = key.lower().replace("-", "_")
    close = difflib.get_close_matches(squash, [k.lower() for k in LOG_KEYS], n=1, cutoff=0.85)
    return next((k for k in LOG_KEYS if close and k.lower() == close[0]), None)


@dataclass(frozen=True, eq=False)
class ExperimentLog:
    """The two records of an FRF measurement, sample by sample.

    Parameters
    ----------
    sample_rate_hz : float
        Sample rate of the records, Hz.
    period_samples : int
        Samples in one period of the excitation.
    records : tuple of two ndarrays
        Experiment 1 and experiment 2, each ``[signal, sample]`` with the signals
        :data:`LOG_SIGNALS` in SI units, a whole number of periods long.
    L_fx : float, optional
        The virtual height of f_x while measuring, m above the CoR.
    comments : tuple of str
        Other metadata, one line each.
    source : str
        Where the log came from (a file name), for messages.
    loop_rate_hz : float, optional
        The controller's rate, Hz, when it is above the log's (a target that logs every
        k-th sample); default ``sample_rate_hz``.
    delay_samples : float, optional
        The target's known delay from a logged command to the logged sensors, in samples
        of the loop; None where it is not stated.

    Examples
    --------
    >>> r = np.vstack([np.ones(4), np.zeros((6, 4))])
    >>> log = ExperimentLog(100.0, 2, (r, r))
    >>> log.periods(1), log.signal(2, "r_fx").tolist()
    (2, [1.0, 1.0, 1.0, 1.0])
    """

    sample_rate_hz: float
    period_samples: int
    records: tuple[FloatArray, FloatArray]
    L_fx: float | None = None
    comments: tuple[str, ...] = ()
    source: str = field(default="log")
    loop_rate_hz: float | None = None
    delay_samples: float | None = None

    @property
    def loop_rate(self) -> float:
        """The controller's rate, Hz: ``loop_rate_hz``, else the log's ``sample_rate_hz``."""
        return self.sample_rate_hz if self.loop_rate_hz is None else self.loop_rate_hz

    def __post_init__(self) -> None:
        rate = self.sample_rate_hz
        if isinstance(rate, bool) or not isinstance(rate, int | float | np.number) or not (
                math.isfinite(float(rate)) and float(rate) > 0.0):
            raise InputError(f"{self.source}: sample_rate_hz must be a positive number (Hz), "
                             f"got {rate!r}")
        object.__setattr__(self, "sample_rate_hz", float(rate))
        n = self.period_samples
        if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 2:
            raise InputError(f"{self.source}: period_samples must be a whole number >= 2, "
                             f"got {n!r}")
        object.__setattr__(self, "period_samples", int(n))
        if self.L_fx is not None and not math.isfinite(self.L_fx):
            raise InputError(f"{self.source}: L_fx must be a finite height (m), got {self.L_fx!r}")
        loop = self.loop_rate_hz
        if loop is not None and not (math.isfinite(loop) and loop >= float(rate) * (1 - 1e-12)):
            raise InputError(f"{self.source}: loop_rate_hz must be at least the log's "
                             f"sample_rate_hz = {float(rate):g} Hz (a target logs every k-th "
                             f"sample, not more), got {loop!r}")
        delay = self.delay_samples
        if delay is not None and not (math.isfinite(delay) and delay >= 0.0):
            raise InputError(f"{self.source}: delay_samples must be a number >= 0 (samples of "
                             f"the loop), got {delay!r}")
        if len(self.records) != 2:
            raise InputError(f"{self.source}: a log holds two experiments, got "
                             f"{len(self.records)}")
        records = []
        for j, record in zip((1, 2), self.records, strict=True):
            x = np.array(record, dtype=float, copy=True)
            if x.ndim != 2 or x.shape[0] != len(LOG_SIGNALS) or x.shape[1] == 0:
                raise InputError(f"{self.source}: the record of experiment {j} must be shaped "
                                 f"[{len(LOG_SIGNALS)} signals, samples], got {x.shape}")
            if not np.all(np.isfinite(x)):
                raise InputError(f"{self.source}: the record of experiment {j} is not finite")
            whole_periods(self.source, j, x.shape[1], int(n))
            x.flags.writeable = False
            records.append(x)
        object.__setattr__(self, "records", (records[0], records[1]))
        object.__setattr__(self, "comments", tuple(self.comments))

    def signal(self, experiment: int, name: str) -> FloatArray:
        """One signal of one experiment, SI units.

        Parameters
        ----------
        experiment : {1, 2}
            The experiment (1: excitation on f_x*, 2: on τ_y*).
        name : str
            One of :data:`LOG_SIGNALS`.
        """
        if name not in LOG_SIGNALS:
            raise InputError(f"unknown log signal {name!r}; the signals are "
                             f"{', '.join(LOG_SIGNALS)}")
        out: FloatArray = self.records[_experiment_index(experiment)][LOG_SIGNALS.index(name)]
        return out

    def periods(self, experiment: int) -> int:
        """The whole periods recorded in one experiment.

        Parameters
        ----------
        experiment : {1, 2}
            The experiment.
        """
        return int(self.records[_experiment_index(experiment)].shape[1] // self.period_samples)

    def time_s(self, experiment: int) -> FloatArray:
        """``n / sample_rate_hz`` for the samples of one experiment, s.

        Parameters
        ----------
        experiment : {1, 2}
            The experiment.
        """
        n = self.records[_experiment_index(experiment)].shape[1]
        return np.asarray(np.arange(n) / self.sample_rate_hz, dtype=float)


def _experiment_index(experiment: int) -> int:
    if experiment not in (1, 2):
        raise InputError(f"experiment must be 1 or 2, got {experiment!r}")
    return int(experiment) - 1


def whole_periods(where: str, experiment: int, samples: int, period_samples: int) -> None:
    """Refuse a record that is not a whole number (at least one) of periods.

    Parameters
    ----------
    where : str
        The file (or ``log``) the message starts with.
    experiment : {1, 2}
        Which experiment the record is.
    samples : int
        Its length in samples.
    period_samples : int
        The period, samples.

    Examples
    --------
    >>> whole_periods("log.csv", 1, 49990, 10000)
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: log.csv: experiment 1 (excitation on f_x*) has 49990 samples, not a whole number of periods of 10000 samples (4.999 periods)
    """  # noqa: E501
    if samples % period_samples or samples < period_samples:
        raise InputError(
            f"{where}: {EXPERIMENT_NAMES[experiment]} has {samples} samples, not a whole number "
            f"of periods of {period_samples} samples ({samples / period_samples:.4g} periods)")


def _runs_at(x: FloatArray, value: float) -> int:
    """Samples of ``x`` equal to ``value`` that start a run of :data:`CLIP_RUN` such samples."""
    at = x == value
    run = at[: at.size - CLIP_RUN + 1].copy()
    for k in range(1, CLIP_RUN):
        run &= at[k: at.size - CLIP_RUN + 1 + k]
    return int(np.count_nonzero(run))


def check_signals(log: ExperimentLog, spans: Mapping[int, str] | None = None) -> None:
    """Refuse signals that are constant where they must move, or clipped.

    In experiment 1 the excitation ``r_fx``, the force ``f_x1 + f_x2`` and both
    outputs must move, in experiment 2 ``r_tau``, ``tau_y`` and both outputs (the
    other channel may be still: an open-loop record). A signal is *clipped* when
    more than :data:`CLIP_SHARE` of its samples sit at its largest or smallest
    value in runs of at least :data:`CLIP_RUN` (a saturated amplifier or sensor;
    a quantized sensor holds its extreme for a few samples a period, far less).

    Parameters
    ----------
    log : ExperimentLog
        The log to check.
    spans : mapping, optional
        Where each experiment is in the file (``{1: "lines 5-50004", ...}``), for messages.

    Examples
    --------
    >>> t = np.arange(8.0)
    >>> moving = np.vstack([np.sin(t), np.zeros(8), np.cos(t), np.cos(t), np.zeros(8),
    ...                     np.sin(t), np.cos(t)])
    >>> check_signals(ExperimentLog(8.0, 4, (moving, moving[[1, 0, 2, 3, 4, 5, 6]])))
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: log: column tau_y is constant (0.0) in experiment 2 (excitation on tau_y*): it must move there
    """  # noqa: E501
    for j in (1, 2):
        where = EXPERIMENT_NAMES[j] + (f" ({spans[j]})" if spans and j in spans else "")
        record = log.records[j - 1]
        force = record[LOG_SIGNALS.index("f_x1")] + record[LOG_SIGNALS.index("f_x2")]
        must_move: dict[str, FloatArray] = {EXCITED[j]: log.signal(j, EXCITED[j])}
        if j == 1:
            must_move["f_x1 + f_x2"] = force
        else:
            must_move["tau_y"] = log.signal(j, "tau_y")
        must_move["x_m"] = log.signal(j, "x_m")
        must_move["theta_y"] = log.signal(j, "theta_y")
        for name, x in must_move.items():
            if x.min() == x.max():
                raise InputError(f"{log.source}: column {name} is constant ({float(x[0])!r}) in "
                                 f"{where}: it must move there")
        for name, x in zip(LOG_SIGNALS, record, strict=True):
            low, high = float(x.min()), float(x.max())
            if low == high:
                continue
            for value, side in ((high, "largest"), (low, "smallest")):
                held = _runs_at(x, value)
                if held > CLIP_SHARE * x.size:
                    raise InputError(
                        f"{log.source}: column {name} is clipped in {where}: "
                        f"{100.0 * held / x.size:.3g} % of its samples sit at its {side} value "
                        f"{value!r} (a saturated amplifier or sensor?); measure with a smaller "
                        f"excitation")


# --------------------------------------------------------------------------- writing


def _row_texts(log: ExperimentLog, names: Sequence[str]) -> list[str]:
    rows: list[str] = []
    for j in (1, 2):
        columns: list[list[str]] = []
        for name in names:
            if name == "time_s":
                columns.append([repr(v) for v in log.time_s(j).tolist()])
            elif name == "experiment":
                columns.append([str(j)] * log.records[j - 1].shape[1])
            else:
                columns.append([repr(v) for v in log.signal(j, name).tolist()])
        rows.extend(",".join(cells) for cells in zip(*columns, strict=True))
    return rows


def _header_lines(log: ExperimentLog) -> list[str]:
    lines = [f"# sample_rate_hz = {log.sample_rate_hz!r}",
             f"# period_samples = {log.period_samples}"]
    for key in ("L_fx", "loop_rate_hz", "delay_samples"):
        if getattr(log, key) is not None:
            lines.append(f"# {key} = {getattr(log, key)!r}")
    lines.extend(f"# {text}" if text else "#" for text in log.comments)
    return lines


def log_table_text(log: ExperimentLog, names: Sequence[str] = LOG_COLUMNS) -> str:
    """The CSV text of a log (or of some of its columns: an excitation file).

    Parameters
    ----------
    log : ExperimentLog
        The log.
    names : sequence of str
        The columns, in order; default :data:`LOG_COLUMNS`.

    Examples
    --------
    >>> r = np.vstack([np.ones(2), np.zeros((6, 2))])
    >>> print(log_table_text(ExperimentLog(100.0, 2, (r, r)), ["time_s", "experiment", "r_fx"]))
    # sample_rate_hz = 100.0
    # period_samples = 2
    time_s,experiment,r_fx
    0.0,1,1.0
    0.01,1,1.0
    0.0,2,1.0
    0.01,2,1.0
    <BLANKLINE>
    """
    return "\n".join([*_header_lines(log), ",".join(names), *_row_texts(log, names)]) + "\n"


def log_mat_variables(log: ExperimentLog, names: Sequence[str] = LOG_COLUMNS) -> dict[str, Any]:
    """The variables of the MAT form of a log: one column vector a column, scalars.

    Parameters
    ----------
    log : ExperimentLog
        The log.
    names : sequence of str
        The columns; default :data:`LOG_COLUMNS`.

    Examples
    --------
    >>> r = np.vstack([np.ones(2), np.zeros((6, 2))])
    >>> sorted(log_mat_variables(ExperimentLog(100.0, 2, (r, r)), ["time_s", "r_fx"]))
    ['period_samples', 'r_fx', 'sample_rate_hz', 'time_s']
    """
    out: dict[str, Any] = {"sample_rate_hz": log.sample_rate_hz,
                           "period_samples": float(log.period_samples)}
    for key in ("L_fx", "loop_rate_hz", "delay_samples"):
        if getattr(log, key) is not None:
            out[key] = getattr(log, key)
    for name in names:
        if name == "time_s":
            out[name] = np.concatenate([log.time_s(1), log.time_s(2)])
        elif name == "experiment":
            out[name] = np.concatenate([np.full(log.records[j].shape[1], j + 1.0)
                                        for j in (0, 1)])
        else:
            out[name] = np.concatenate([log.signal(1, name), log.signal(2, name)])
    return out


def write_mat(path: str | os.PathLike[str], variables: Mapping[str, Any]) -> Path:
    """Write MATLAB variables (format 5, vectors as columns) atomically.

    Parameters
    ----------
    path : str or os.PathLike
        The ``.mat`` file to write.
    variables : mapping
        Name → number or array.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from scipy.io import loadmat
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = write_mat(pathlib.Path(d) / "a.mat", {"x": np.arange(3.0)})
    ...     loadmat(path)["x"].shape
    (3, 1)
    """
    from scipy.io import savemat

    data = dict(variables)
    return write_atomic(path, lambda handle: savemat(handle, data, oned_as="column"))


def write_log(log: ExperimentLog, path: str | os.PathLike[str]) -> Path:
    """Write a log atomically: MATLAB format for a ``.mat`` name, else CSV.

    Parameters
    ----------
    log : ExperimentLog
        The log.
    path : str or os.PathLike
        The file to write; an existing file is replaced.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> r = np.vstack([np.sin(np.arange(8.0)), np.zeros(8), np.cos(np.arange(8.0)),
    ...                np.zeros(8), np.zeros(8), np.sin(np.arange(8.0)), np.cos(np.arange(8.0))])
    >>> log = ExperimentLog(8.0, 4, (r, r[[1, 0, 3, 3, 2, 5, 6]]), L_fx=0.0)
    >>> with tempfile.TemporaryDirectory() as d:
    ...     again = [read_log(write_log(log, pathlib.Path(d) / name))
    ...              for name in ("l.csv", "l.mat")]
    >>> all(np.array_equal(a.records[1], log.records[1]) for a in again)
    True
    """
    if Path(path).suffix.lower() == ".mat":
        return write_mat(path, log_mat_variables(log))
    return write_text_atomic(path, log_table_text(log))


# --------------------------------------------------------------------------- reading


def _parse_metadata(where: str, key: str, value: str) -> float:
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    if key == "period_samples":
        if not (math.isfinite(number) and number >= 2 and number == round(number)):
            raise InputError(f"{where}: period_samples must be a whole number >= 2, "
                             f"got {value!r}")
        return number
    rate = key in ("sample_rate_hz", "loop_rate_hz")
    if not math.isfinite(number) or (rate and number <= 0.0) or (
            key == "delay_samples" and number < 0.0):
        need = ("a positive number (Hz)" if rate else "a number >= 0 (samples)"
                if key == "delay_samples" else "a finite number (m)")
        raise InputError(f"{where}: {key} must be {need}, got {value!r}")
    return number


def _missing_columns(where: str, have: Sequence[str]) -> None:
    missing = [name for name in LOG_COLUMNS if name not in have]
    if not missing:
        return
    hints = []
    for name in missing:
        close = difflib.get_close_matches(name, [h for h in have if h not in LOG_COLUMNS], n=1)
        hints.append(f"{name} (is {close[0]!r} it?)" if close else name)
    raise InputError(f"{where}: missing column{'s' if len(missing) > 1 else ''} "
                     f"{', '.join(hints)}; a log has {', '.join(LOG_COLUMNS)}")


def _assemble(
    where: str, columns: Mapping[str, FloatArray], metadata: Mapping[str, float],
    comments: Sequence[str], row: Callable[[int], str], rows: Callable[[int, int], str],
) -> ExperimentLog:
    """A checked :class:`ExperimentLog` from the columns of a file.

    ``row(i)`` names the 0-based row ``i`` (``"log.csv:57"``); ``rows(a, b)`` a span.
    """
    for key in ("sample_rate_hz", "period_samples"):
        if key not in metadata:
            raise InputError(f"{where}: no {key} (a '# {key} = ...' line or a scalar variable)")
    rate = float(metadata["sample_rate_hz"])
    n = round(metadata["period_samples"])
    experiment = columns["experiment"]
    bad = ~np.isin(experiment, (1.0, 2.0))
    if np.any(bad):
        k = int(np.argmax(bad))
        raise InputError(f"{row(k)}: column experiment: {float(experiment[k])!r} is not 1 "
                         f"(excitation on f_x*) or 2 (excitation on tau_y*)")
    records: list[FloatArray] = []
    spans: dict[int, str] = {}
    for j in (1, 2):
        index = np.flatnonzero(experiment == j)
        if index.size == 0:
            raise InputError(f"{where}: no rows of {EXPERIMENT_NAMES[j]}; a log holds both "
                             f"experiments (column experiment 1 and 2)")
        spans[j] = rows(int(index[0]), int(index[-1]))
        t = columns["time_s"][index]
        expected = t[0] + np.arange(index.size) / rate
        off = np.abs(t - expected) > TIME_TOLERANCE / rate
        if np.any(off):
            k = int(np.argmax(off))
            steps = np.diff(t)
            implied = (index.size - 1) / (t[-1] - t[0]) if t[-1] != t[0] else math.inf
            raise InputError(
                f"{row(int(index[k]))}: column time_s: {float(t[k])!r} s, but sample {k} of "
                f"experiment {j} at sample_rate_hz = {rate:g} is at {float(expected[k])!r} s: "
                f"the sample rate disagrees with time_s (its steps of "
                f"{float(np.median(steps)) if steps.size else 0.0:.6g} s average "
                f"{implied:.6g} Hz; a lost sample?)")
        whole_periods(where, j, index.size, n)
        records.append(np.vstack([columns[name][index] for name in LOG_SIGNALS]))
    log = ExperimentLog(rate, n, (records[0], records[1]), L_fx=metadata.get("L_fx"),
                        comments=tuple(comments), source=where,
                        loop_rate_hz=metadata.get("loop_rate_hz"),
                        delay_samples=metadata.get("delay_samples"))
    check_signals(log, spans)
    return log


def read_log(path: str | os.PathLike[str]) -> ExperimentLog:
    """Read a log, CSV or MATLAB (``.mat``, or any file starting as one), and check it.

    Parameters
    ----------
    path : str or os.PathLike
        The log file.

    Raises
    ------
    InputError
        See the module docstring; the message names the file and the line or variable.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> text = ("# sample_rate_hz = 4\\n# period_samples = 2\\n"
    ...         "time_s,experiment,r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y\\n"
    ...         "0,1,1,0,1,0,0,1,1\\n0.25,1,-1,0,-1,0,0,-1,-1\\n")
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = pathlib.Path(d) / "log.csv"
    ...     _ = path.write_text(text)
    ...     try:
    ...         read_log(path)
    ...     except InputError as err:
    ...         print(str(err).replace(str(path), "log.csv"))
    log.csv: no rows of experiment 2 (excitation on tau_y*); a log holds both experiments (column experiment 1 and 2)
    """  # noqa: E501
    where = os.fspath(path)
    try:
        data = read_regular_file(path, LOG_FILE_LIMIT, "log file")
    except FileNotFoundError:
        raise InputError(f"{where}: log file not found") from None
    except OSError as err:
        raise InputError(f"{where}: cannot read log file ({err.strerror or err})") from None
    if Path(where).suffix.lower() == ".mat" or data.startswith(_MAT_MAGIC):
        return _read_mat_log(where, data)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"{where}: cannot read log file ({err})") from None
    return _read_csv_log(where, text)


def _read_csv_log(where: str, text: str) -> ExperimentLog:
    lines = text.splitlines()
    metadata: dict[str, float] = {}
    seen_line: dict[str, int] = {}
    comments: list[str] = []
    header_at = -1
    for number, raw in enumerate(lines, start=1):
        content = raw.strip()
        if not content:
            continue
        if not content.startswith("#"):
            header_at = number
            break
        comment = content[1:].strip()
        match = _METADATA_LINE.fullmatch(comment)
        key = match.group(1) if match else None
        if match and key in LOG_KEYS:
            if key in metadata:
                raise InputError(f"{where}:{number}: {key} is given twice (first on line "
                                 f"{seen_line[key]})")
            metadata[key] = _parse_metadata(f"{where}:{number}", key, match.group(2).strip())
            seen_line[key] = number
        elif key is not None and (near := _near_key(key)):
            raise InputError(f"{where}:{number}: metadata key {key!r} is not understood; "
                             f"did you mean {near!r}?")
        else:
            comments.append(comment)
    if header_at < 0:
        raise InputError(f"{where}: no header line; expected {','.join(LOG_COLUMNS)}")
    names = [name.strip() for name in lines[header_at - 1].split(",")]
    if len(set(names)) != len(names):
        twice = next(name for name in names if names.count(name) > 1)
        raise InputError(f"{where}:{header_at}: column {twice!r} appears twice in the header")
    _missing_columns(f"{where}:{header_at}", names)
    body = [(number, raw) for number, raw in enumerate(lines[header_at:], start=header_at + 1)
            if raw.strip()]
    if not body:
        raise InputError(f"{where}:{header_at}: no data rows after the header")
    numbers = np.array([number for number, _ in body])
    for number, raw in body:
        if raw.lstrip().startswith("#"):
            raise InputError(f"{where}:{number}: comment lines must come before the header "
                             f"(line {header_at})")
    wanted = [names.index(name) for name in LOG_COLUMNS]
    try:
        values = np.loadtxt([raw for _, raw in body], delimiter=",", ndmin=2, dtype=float)
    except ValueError:
        values = None
    if values is None or values.shape[1] != len(names):
        _find_bad_cell(where, names, body)
        raise InputError(f"{where}: cannot read the data rows")  # pragma: no cover
    table = values[:, wanted]
    bad = ~np.isfinite(table)
    if np.any(bad):
        k, c = (int(v) for v in np.argwhere(bad)[0])
        raise InputError(f"{where}:{numbers[k]}: column {LOG_COLUMNS[c]}: {float(table[k, c])!r} "
                         f"is not a finite number")
    columns = {name: table[:, c] for c, name in enumerate(LOG_COLUMNS)}
    return _assemble(where, columns, metadata, comments,
                     lambda k: f"{where}:{numbers[k]}",
                     lambda a, b: f"lines {numbers[a]}-{numbers[b]}")


def _find_bad_cell(where: str, names: Sequence[str], body: Sequence[tuple[int, str]]) -> None:
    """Raise the one-line error for the first row numpy could not read."""
    for number, raw in body:
        cells = [cell.strip() for cell in raw.split(",")]
        if len(cells) != len(names):
            raise InputError(f"{where}:{number}: {len(cells)} cells, but the header has "
                             f"{len(names)} columns")
        for name, cell in zip(names, cells, strict=True):
            try:
                float(cell)
            except ValueError:
                what = "an empty cell" if cell == "" else repr(cell)
                raise InputError(f"{where}:{number}: column {name}: {what} is not a "
                                 f"number") from None


def _read_mat_log(where: str, data: bytes) -> ExperimentLog:
    variables = read_mat_variables(where, data)
    _missing_columns(where, list(variables))
    metadata: dict[str, float] = {}
    for key in LOG_KEYS:
        if key in variables:
            value = mat_scalar(where, key, variables[key])
            metadata[key] = _parse_metadata(f"{where}: variable {key}", key, repr(value))
    columns: dict[str, FloatArray] = {}
    for name in LOG_COLUMNS:
        columns[name] = mat_vector(where, name, variables[name], real=True)
    sizes = {name: x.size for name, x in columns.items()}
    if len(set(sizes.values())) != 1:
        first = LOG_COLUMNS[0]
        other = next(name for name in LOG_COLUMNS if sizes[name] != sizes[first])
        raise InputError(f"{where}: variable {other} has {sizes[other]} samples, {first} "
                         f"{sizes[first]}; every column must have one value a sample")
    for name, x in columns.items():
        bad = ~np.isfinite(x)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(f"{where}: variable {name}, sample {k + 1}: {float(x[k])!r} is not "
                             f"a finite number")
    return _assemble(where, columns, metadata, (),
                     lambda k: f"{where}: sample {k + 1}",
                     lambda a, b: f"samples {a + 1}-{b + 1}")


def read_mat_variables(where: str, data: bytes) -> dict[str, Any]:
    """The variables of a MATLAB file's bytes (format 4 or 5; not 7.3).

    Parameters
    ----------
    where : str
        The file name, for messages.
    data : bytes
        Its contents.

    Examples
    --------
    >>> read_mat_variables("x.mat", b"not a mat file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: x.mat: cannot read MATLAB file (...)
    """
    from scipy.io import loadmat

    try:
        variables = loadmat(io.BytesIO(data))
    except NotImplementedError:
        raise InputError(f"{where}: MATLAB 7.3 (HDF5) files are not read; save with "
                         f"save(..., '-v7')") from None
    except Exception as err:  # scipy raises many kinds on a corrupt file
        raise InputError(f"{where}: cannot read MATLAB file "
                         f"({' '.join(str(err).split()) or type(err).__name__})") from None
    return {k: v for k, v in variables.items() if not k.startswith("__")}


def mat_vector(where: str, name: str, value: Any, real: bool = True) -> Any:
    """A MATLAB variable as a 1-D float (or complex) array; a matrix is refused.

    Parameters
    ----------
    where : str
        The file name, for messages.
    name : str
        The variable's name.
    value : array_like
        What :func:`scipy.io.loadmat` gave.
    real : bool
        Whether a complex variable is refused (default yes).

    Examples
    --------
    >>> mat_vector("a.mat", "x", np.ones((3, 1))).shape
    (3,)
    """
    x = np.asarray(value)
    if x.dtype.kind not in "biufc":
        raise InputError(f"{where}: variable {name} is not numeric ({x.dtype})")
    if x.dtype.kind == "c" and real:
        raise InputError(f"{where}: variable {name} is complex; it must be real")
    if sum(d > 1 for d in x.shape) > 1:
        raise InputError(f"{where}: variable {name} is a {'x'.join(map(str, x.shape))} matrix; "
                         f"it must be a vector")
    return x.astype(complex if x.dtype.kind == "c" else float).ravel()


def mat_scalar(where: str, name: str, value: Any) -> float:
    """A MATLAB variable that must hold one real number.

    Parameters
    ----------
    where : str
        The file name, for messages.
    name : str
        The variable's name.
    value : array_like
        What :func:`scipy.io.loadmat` gave.

    Examples
    --------
    >>> mat_scalar("a.mat", "sample_rate_hz", np.array([[1e4]]))
    10000.0
    """
    x = mat_vector(where, name, value)
    if x.size != 1:
        raise InputError(f"{where}: variable {name} must be one number, got {x.size} values")
    return float(x[0])
