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
each experiment (its steps must be the sample period; an offset such as the time
since boot, and float32 rounding of it, are accepted: :func:`check_time`);
``r_fx``, ``r_tau`` are the excitations added (N, N·m), ``f_x1``, ``f_x2``,
``tau_y`` the plant inputs (N, N, N·m), ``x_m``, ``theta_y`` the measured outputs
(m, rad). Columns may come in any order; other columns are ignored (text too:
only these must hold numbers). Each experiment is a whole number of periods of
``period_samples`` (``trim`` keeps the last whole periods of one that is not);
``L_fx`` (the virtual height of f_x while measuring, m) is optional, and so are
``loop_rate_hz`` (the rate the controller ran at, when the target logged only
every k-th sample: default ``sample_rate_hz``; the hold and the controllers are
at the loop's rate) and ``delay_samples`` (the target's known delay from a
logged command to the logged sensors, in loop samples). The MATLAB form
(``.mat``, read and written through :mod:`scipy.io`, format 5; format 7.3,
HDF5, is read through h5py, the ``mat73`` extra) has one variable a column (a
vector) and scalars ``sample_rate_hz``, ``period_samples`` and optionally
``L_fx``. Open-loop records are logs too: there ``r_fx`` is ``f_x1 + f_x2``.

:func:`read_log` refuses, in one line naming the file and the line (CSV) or the
variable (MAT): a missing column, a cell of one of these columns that is not a
finite number, an experiment other than 1 or 2 or one missing, a ``time_s`` whose
steps disagree with the sample rate (a lost sample), a record that is not a whole
number of periods, and signals that are constant where they must move or clipped
(:func:`check_signals`). ``ignore_time`` reads a log without ``time_s`` (or with
one that is not the sample clock). :func:`write_log` writes every number with
:func:`repr`, so the CSV reads back bit for bit.
"""

from __future__ import annotations

import difflib
import io
import math
import os
import re
from collections.abc import Callable, Collection, Mapping, Sequence
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import write_atomic, write_text_atomic
from stagedecouple.io.inputs import (
    MIB,
    check_comma_separated,
    check_rows,
    lines_after_header,
    read_regular_file,
)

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
LOG_ROW_LIMIT = 5_000_000
"""The most samples of a log (both experiments; CSV rows, or elements of a ``.mat`` variable):
what a 1 GiB CSV holds, 500 s at 10 kHz. Checked before the file is parsed, so a compressed
``.mat`` cannot hold more than its CSV could (:func:`read_mat_variables`). Measured for a
million samples: ``estimate`` peaks at 0.52 GB from a CSV (140 MB), 0.40 GB from a ``.mat``."""
LOG_ROW_ADVICE = (f"a log holds at most {LOG_ROW_LIMIT} samples, both experiments together: "
                  f"record fewer periods, or log every k-th sample")
CLIP_SHARE = 0.01
"""A signal is clipped when more than this share of its samples sits at its largest (or
smallest) value in runs of at least :data:`CLIP_RUN` samples."""
CLIP_RUN = 3
STEP_TOLERANCE = 0.5
"""How far a step of ``time_s`` may stray from ``1 / sample_rate_hz``, in sample periods, beyond
its rounding (a lost sample is a step of 2 periods, 1 period off)."""
RATE_TOLERANCE = 1e-3
"""How far the mean step of ``time_s`` over a record may stray from ``1 / sample_rate_hz``,
relative, beyond its rounding."""
WINDOW_FACTOR = 4.0
"""Where float32 rounding of ``time_s`` (spacing q) exceeds the step tolerance, time_s is
averaged over windows of ``WINDOW_FACTOR * (q * sample_rate_hz)**2`` samples before the step
test: enough that the rounding averages out (measured: under 0.15 periods at 5-20 kHz and 300 s
to 70000 s since boot; tests/test_logs_read.py), and a lost sample remains a jump of one period."""

_METADATA_LINE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)")
_MAT_MAGIC = b"MATLAB 5.0"
_MAT73_MAGIC = b"MATLAB 7.3"
_HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"
MAT73_INSTALL = "pip install 'stagedecouple[mat73]'"
"""How to get h5py, which reads MATLAB 7.3 (HDF5) files."""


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
    _: KW_ONLY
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


def _required_columns(ignore_time: bool) -> tuple[str, ...]:
    """The columns a log must have: all of :data:`LOG_COLUMNS`, or all but time_s."""
    return tuple(name for name in LOG_COLUMNS if not (ignore_time and name == "time_s"))


def _missing_columns(where: str, have: Sequence[str], required: Sequence[str]) -> None:
    missing = [name for name in required if name not in have]
    if not missing:
        return
    hints = []
    for name in missing:
        close = difflib.get_close_matches(name, [h for h in have if h not in LOG_COLUMNS], n=1)
        hints.append(f"{name} (is {close[0]!r} it?)" if close else name)
    without = ("; a log without time_s is read by estimate --ignore-time"
               if "time_s" in missing else "")
    raise InputError(f"{where}: missing column{'s' if len(missing) > 1 else ''} "
                     f"{', '.join(hints)}; a log has {', '.join(LOG_COLUMNS)}{without}")


@dataclass(frozen=True, eq=False)
class LogReading:
    """A log as :func:`load_log` read it: the checked records and what ``trim`` dropped.

    Parameters
    ----------
    log : ExperimentLog
        The records, each a whole number of periods.
    trimmed : tuple of two int
        Samples dropped at the start of experiment 1 and of experiment 2 (``trim``).

    Examples
    --------
    >>> r = np.vstack([np.ones(4), np.zeros((6, 4))])
    >>> LogReading(ExperimentLog(100.0, 2, (r, r)), (1, 0)).trimmed
    (1, 0)
    """

    log: ExperimentLog
    trimmed: tuple[int, int] = (0, 0)


_COMMENT_LINE = re.compile(r"^[ \t]*#", re.MULTILINE)
_IGNORE_TIME_HINT = "estimate --ignore-time reads the log without this check"


def check_time(where: str, t: FloatArray, sample_rate_hz: float, experiment: int,
               row: Callable[[int], str]) -> None:
    """Refuse a ``time_s`` whose steps disagree with the sample rate, or a lost sample.

    The steps are checked, not the times, so an offset (time since boot) is accepted.
    ``time_s`` may be rounded to float32 at its magnitude (spacing ``q``, e.g. 0.98 ms
    at 12345 s): the mean step over the record must be ``1 / sample_rate_hz`` to
    :data:`RATE_TOLERANCE` (relative) beyond ``q``, every step to :data:`STEP_TOLERANCE`
    periods beyond ``q``; where ``q`` hides a lost sample in the steps, time_s is
    averaged over windows (:data:`WINDOW_FACTOR`) first, in which a lost sample still
    jumps by one period. A record too short to average ``q`` out is refused.

    Parameters
    ----------
    where : str
        The file, for messages.
    t : ndarray
        time_s of one experiment, s.
    sample_rate_hz : float
        The log's sample rate, Hz.
    experiment : {1, 2}
        The experiment, for messages.
    row : callable
        ``row(k)`` names sample ``k`` of the experiment in the file (``"log.csv:57"``).

    Examples
    --------
    Time since boot in float32 (steps of 0 and 0.98 ms at 10 kHz), then a sample lost:

    >>> t = (12345.678 + np.arange(20000) / 1e4).astype(np.float32).astype(float)
    >>> check_time("log.csv", t, 1e4, 1, str)
    >>> check_time("log.csv", np.delete(t, 5000), 1e4, 1, lambda k: f"log.csv:{k + 7}")
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: log.csv:5009: column time_s jumps by 1.01 sample periods about here (time_s averaged over 382 samples either side, for its float32 rounding of 0.000977 s at 12347.7 s): a lost sample? (estimate --ignore-time reads the log without this check)
    """  # noqa: E501
    n = t.size
    if n < 2:
        return
    period = 1.0 / sample_rate_hz
    top = float(np.max(np.abs(t)))
    # float32's spacing at the largest magnitude bounds any value's float32 rounding (the
    # values need not be float32 exactly: a float32 printed with 9 digits is not)
    with np.errstate(over="ignore", invalid="ignore"):  # beyond float32: q is infinite
        q = float(np.spacing(np.float32(top))) + 4.0 * float(np.spacing(top))
    q = q if math.isfinite(q) else math.inf
    mean_step = (float(t[-1]) - float(t[0])) / (n - 1)
    if abs(mean_step - period) > RATE_TOLERANCE * period + q / (n - 1):
        implied = 1.0 / mean_step if mean_step else math.inf
        raise InputError(
            f"{row(1)}: column time_s: the sample rate disagrees with time_s: its "
            f"{n - 1} steps in {EXPERIMENT_NAMES[experiment]} average {mean_step:.6g} s "
            f"({implied:.6g} Hz), but sample_rate_hz = {sample_rate_hz:g}"
            f"{' (lost samples?)' if mean_step > period else ''}; {_IGNORE_TIME_HINT}")
    off = np.abs(np.diff(t) - period)
    if float(off.max()) <= STEP_TOLERANCE * period:
        return
    # back to the float32 values: a float32 printed in shortest or 9 digits is not one (its
    # digits add their own rounding, which would not average out); a double is rounded as
    # float32 would round it, within the tolerance q
    with np.errstate(over="ignore", invalid="ignore"):  # beyond float32, too coarse below
        t32 = t.astype(np.float32).astype(float)
        bad = np.abs(np.diff(t32) - period) > STEP_TOLERANCE * period + q
    if np.any(bad):
        k = int(np.argmax(bad)) + 1
        step = float(t[k] - t[k - 1])
        what = "lost" if step > period else "repeated"
        raise InputError(
            f"{row(k)}: column time_s: {float(t[k]):.9g} s, {step / period:.3g} sample periods "
            f"after the previous sample ({float(t[k - 1]):.9g} s) at sample_rate_hz = "
            f"{sample_rate_hz:g}: a {what} sample? ({_IGNORE_TIME_HINT})")
    width_needed = WINDOW_FACTOR * (q / period) ** 2
    if width_needed > n // 2:  # no two windows of ceil(width_needed) samples fit
        raise InputError(
            f"{where}: column time_s of {EXPERIMENT_NAMES[experiment]} is too coarse to check "
            f"against sample_rate_hz = {sample_rate_hz:g}: float32 rounding at {top:g} s is "
            f"{q:.3g} s ({q / period:.3g} sample periods), and {n} samples are too few to "
            f"average it out ({2.0 * width_needed:.3g} needed); log time_s in double or "
            f"from 0, or "
            f"{_IGNORE_TIME_HINT}")
    width = max(1, math.ceil(width_needed))
    residual = (t32 - t32[0]) - np.arange(n) * period
    sums = np.concatenate([[0.0], np.cumsum(residual)])
    means = (sums[width:] - sums[:-width]) / width
    jump = np.abs(means[width:] - means[:-width])
    if float(jump.max()) > STEP_TOLERANCE * period:
        first = int(np.argmax(jump > STEP_TOLERANCE * period))
        # a lost sample at k makes jump a triangle 2 * width wide, its peak (one period) at
        # k - width: the peak follows the first crossing within width samples
        k = first + int(np.argmax(jump[first: first + width + 1])) + width
        near = np.flatnonzero(off[max(0, k - width): k + width] > STEP_TOLERANCE * period)
        if near.size == 1:  # one step off where the others are not: a double time_s
            k = max(0, k - width) + int(near[0]) + 1
            raise InputError(
                f"{row(k)}: column time_s: {float(t[k]):.9g} s, "
                f"{float(t[k] - t[k - 1]) / period:.3g} sample periods after the previous "
                f"sample ({float(t[k - 1]):.9g} s) at sample_rate_hz = {sample_rate_hz:g}: a "
                f"lost sample? ({_IGNORE_TIME_HINT})")
        raise InputError(
            f"{row(k)}: column time_s jumps by {float(jump[k - width]) / period:.3g} sample "
            f"periods about here (time_s averaged over {width} samples either side, for its "
            f"float32 rounding of {q:.3g} s at {top:g} s): a lost sample? "
            f"({_IGNORE_TIME_HINT})")


def _assemble(
    where: str, columns: Mapping[str, FloatArray], metadata: Mapping[str, float],
    comments: Sequence[str], row: Callable[[int], str], rows: Callable[[int, int], str],
    ignore_time: bool = False, trim: bool = False,
) -> LogReading:
    """A checked :class:`ExperimentLog` from the columns of a file.

    ``row(i)`` names the 0-based row ``i`` (``"log.csv:57"``); ``rows(a, b)`` a span.
    ``trim`` keeps the last whole periods of each experiment.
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
    trimmed = [0, 0]
    for j in (1, 2):
        index = np.flatnonzero(experiment == j)
        if index.size == 0:
            raise InputError(f"{where}: no rows of {EXPERIMENT_NAMES[j]}; a log holds both "
                             f"experiments (column experiment 1 and 2)")
        if not ignore_time:
            check_time(where, columns["time_s"][index], rate, j,
                       lambda k, index=index: row(int(index[k])))  # type: ignore[misc]
        if trim and index.size >= n:
            trimmed[j - 1] = int(index.size % n)
            index = index[trimmed[j - 1]:]
        try:
            whole_periods(where, j, index.size, n)
        except InputError as err:
            hint = ("; --trim needs one whole period" if trim else
                    "; estimate --trim keeps the last whole periods")
            raise InputError(f"{err}{hint}") from None
        spans[j] = rows(int(index[0]), int(index[-1]))
        records.append(np.vstack([columns[name][index] for name in LOG_SIGNALS]))
    log = ExperimentLog(rate, n, (records[0], records[1]), L_fx=metadata.get("L_fx"),
                        comments=tuple(comments), source=where,
                        loop_rate_hz=metadata.get("loop_rate_hz"),
                        delay_samples=metadata.get("delay_samples"))
    check_signals(log, spans)
    return LogReading(log, (trimmed[0], trimmed[1]))


def load_log(path: str | os.PathLike[str], *, ignore_time: bool = False,
             trim: bool = False) -> LogReading:
    """Read a log, CSV or MATLAB (``.mat``, format 5 or 7.3), check it, and say what was trimmed.

    Parameters
    ----------
    path : str or os.PathLike
        The log file.
    ignore_time : bool
        Do not read ``time_s`` (it may be absent, or not a number): the samples are
        taken to be ``1 / sample_rate_hz`` apart.
    trim : bool
        Keep the last whole periods of each experiment, dropping the partial period
        of a log that starts (or stops) mid-period: the ``len % period_samples``
        first samples. The excitation is periodic, so a window of ``period_samples``
        starting anywhere holds one whole period of it, and the estimate is the same
        wherever the windows start (each experiment's DFTs share one phase factor,
        which cancels in ``G`` and in the coherence); counting from the end drops the
        start, where the loop's transient is. An experiment shorter than one period
        is refused.

    Returns
    -------
    LogReading
        The log and the samples dropped from each experiment.

    Raises
    ------
    InputError
        See the module docstring; the message names the file and the line or variable.

    Examples
    --------
    Each experiment starts mid-period (5 samples, periods of 2); ``mode`` is ignored:

    >>> import tempfile, pathlib
    >>> up, down = "1,1,1,0,1,1,1,run\\n", "-1,-1,-1,0,-1,-1,-1,run\\n"
    >>> text = ("# sample_rate_hz = 4\\n# period_samples = 2\\n"
    ...         "r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y,mode,experiment\\n"
    ...         + "".join((down + 2 * (up + down)).replace("run", f"run,{j}") for j in (1, 2)))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = pathlib.Path(d) / "log.csv"
    ...     _ = path.write_text(text)
    ...     reading = load_log(path, ignore_time=True, trim=True)
    >>> reading.trimmed, reading.log.periods(1), reading.log.signal(1, "x_m").tolist()
    ((1, 1), 2, [1.0, -1.0, 1.0, -1.0])
    """
    where = os.fspath(path)
    try:
        data = read_regular_file(path, LOG_FILE_LIMIT, what="log file")
    except FileNotFoundError:
        raise InputError(f"{where}: log file not found") from None
    except OSError as err:
        raise InputError(f"{where}: cannot read log file ({err.strerror or err})") from None
    if (Path(where).suffix.lower() == ".mat" or data.startswith(_MAT_MAGIC)
            or data.startswith(_MAT73_MAGIC)):
        return _read_mat_log(where, data, ignore_time, trim)
    check_rows(where, lines_after_header(data), LOG_ROW_LIMIT, "lines", LOG_ROW_ADVICE)
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(f"{where}: cannot read log file ({err})") from None
    del data  # a large log: its bytes are not needed beside its text
    return _read_csv_log(where, text, ignore_time, trim)


def read_log(path: str | os.PathLike[str], *, ignore_time: bool = False,
             trim: bool = False) -> ExperimentLog:
    """Read a log, CSV or MATLAB (``.mat``, or any file starting as one), and check it.

    Parameters
    ----------
    path : str or os.PathLike
        The log file.
    ignore_time : bool
        Do not read ``time_s`` (see :func:`load_log`).
    trim : bool
        Keep the last whole periods of each experiment (see :func:`load_log`).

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
    return load_log(path, ignore_time=ignore_time, trim=trim).log


def _header(where: str, text: str) -> tuple[int, int, dict[str, float], list[str]]:
    """The header's line number and the offset after it; the metadata and comments before it."""
    metadata: dict[str, float] = {}
    seen_line: dict[str, int] = {}
    comments: list[str] = []
    start, number = 0, 0
    while start < len(text):
        end = text.find("\n", start)
        end = len(text) if end < 0 else end
        number += 1
        content = text[start:end].strip()
        line_start, start = start, end + 1
        if not content:
            continue
        if not content.startswith("#"):
            return number, line_start, metadata, comments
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
    raise InputError(f"{where}: no header line; expected {','.join(LOG_COLUMNS)}")


def _read_csv_log(where: str, text: str, ignore_time: bool = False,
                  trim: bool = False) -> LogReading:
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    header_at, header_start, metadata, comments = _header(where, text)
    header_end = text.find("\n", header_start)
    header_end = len(text) if header_end < 0 else header_end
    check_comma_separated(f"{where}:{header_at}", text[header_start:header_end])
    names = [name.strip() for name in text[header_start:header_end].split(",")]
    if len(set(names)) != len(names):
        twice = next(name for name in names if names.count(name) > 1)
        raise InputError(f"{where}:{header_at}: column {twice!r} appears twice in the header")
    required = _required_columns(ignore_time)
    _missing_columns(f"{where}:{header_at}", names, required)
    wanted = [names.index(name) for name in required]
    start = header_end + 1  # the body, by offsets into text (a copy of it is as large)
    lines = text[start:].split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    comment = _COMMENT_LINE.search(text, start) if text.find("#", start) >= 0 else None
    if comment:
        number = header_at + 1 + text.count("\n", start, comment.start())
        raise InputError(f"{where}:{number}: comment lines must come before the header "
                         f"(line {header_at})")
    cells = len(names) - 1  # commas a row
    values: FloatArray | None = None
    # the fast path (one numpy parse of the required columns): every line a row of as many
    # cells as the header; blank lines are left out below, and a bad row found line by line
    if text.count(",", start) == len(lines) * cells:
        try:
            values = np.loadtxt(lines, delimiter=",", usecols=wanted, comments=None, ndmin=2,
                                dtype=float)
        except ValueError:
            values = None
    if values is not None and values.shape[0] == len(lines) > 0:
        first = header_at + 1
        numbers: Any = np.arange(first, first + len(lines))
    else:
        rows_ = [(number, raw) for number, raw in enumerate(lines, start=header_at + 1)
                 if raw.strip()]
        if not rows_:
            raise InputError(f"{where}:{header_at}: no data rows after the header")
        numbers = np.array([number for number, _ in rows_])
        raws = [raw for _, raw in rows_]
        try:
            if sum(raw.count(",") for raw in raws) != len(raws) * cells:
                raise ValueError("a row of another length")
            values = np.loadtxt(raws, delimiter=",", usecols=wanted, comments=None, ndmin=2,
                                dtype=float)
        except ValueError as err:
            _find_bad_cell(where, names, rows_, wanted)
            # a cell float() reads and numpy does not ("1_0")
            raise InputError(f"{where}: cannot read the data rows ({err})") from None
    del lines  # parsed: a million lines are 180 MB of str
    bad = ~np.isfinite(values)
    if np.any(bad):
        k, c = (int(v) for v in np.argwhere(bad)[0])
        raise InputError(f"{where}:{numbers[k]}: column {required[c]}: {float(values[k, c])!r} "
                         f"is not a finite number")
    columns = {name: values[:, c] for c, name in enumerate(required)}
    return _assemble(where, columns, metadata, comments,
                     lambda k: f"{where}:{numbers[k]}",
                     lambda a, b: f"lines {numbers[a]}-{numbers[b]}", ignore_time, trim)


def _find_bad_cell(where: str, names: Sequence[str], body: Sequence[tuple[int, str]],
                   wanted: Sequence[int]) -> None:
    """Raise the one-line error for the first row that is not a row of numbers where it must.

    Only the ``wanted`` cells (the required columns) must be numbers; the others may hold
    anything (a mode, a date) without a comma.
    """
    for number, raw in body:
        cells = raw.split(",")
        if len(cells) != len(names):
            raise InputError(f"{where}:{number}: {len(cells)} cells, but the header has "
                             f"{len(names)} columns")
        for c in wanted:
            cell = cells[c].strip()
            try:
                float(cell)
            except ValueError:
                what = "an empty cell" if cell == "" else repr(cell)
                raise InputError(f"{where}:{number}: column {names[c]}: {what} is not a "
                                 f"number") from None


def _read_mat_log(where: str, data: bytes, ignore_time: bool = False,
                  trim: bool = False) -> LogReading:
    required = _required_columns(ignore_time)
    _missing_columns(where, list(mat_contents(where, data)), required)
    variables = read_mat_variables(where, data, names=(*required, *LOG_KEYS), limit=LOG_ROW_LIMIT,
                                   total=len(required) * LOG_ROW_LIMIT + MAT_TOTAL_SLACK,
                                   what="samples", advice=LOG_ROW_ADVICE)
    metadata: dict[str, float] = {}
    for key in LOG_KEYS:
        if key in variables:
            value = mat_scalar(where, key, variables[key])
            metadata[key] = _parse_metadata(f"{where}: variable {key}", key, repr(value))
    columns: dict[str, FloatArray] = {}
    for name in required:
        columns[name] = mat_vector(where, name, variables[name], real=True)
    sizes = {name: x.size for name, x in columns.items()}
    if len(set(sizes.values())) != 1:
        first = required[0]
        other = next(name for name in required if sizes[name] != sizes[first])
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
                     lambda a, b: f"samples {a + 1}-{b + 1}", ignore_time, trim)


def _is_hdf5(data: bytes) -> bool:
    """Whether ``data`` is an HDF5 file: its signature at 0 or after a user block (512, 1024…)."""
    offset = 0
    while offset + len(_HDF5_SIGNATURE) <= len(data):
        if data[offset: offset + len(_HDF5_SIGNATURE)] == _HDF5_SIGNATURE:
            return True
        offset = 512 if offset == 0 else 2 * offset
    return False


def _mat73_value(item: Any) -> Any:
    """A MATLAB 7.3 dataset as :func:`scipy.io.loadmat` gives the variable (MATLAB's shape)."""
    attrs = item.attrs
    if int(np.asarray(attrs.get("MATLAB_empty", 0)).ravel()[0]):
        return np.zeros((0, 0))
    value = np.asarray(item[()])
    names = value.dtype.names or ()
    if "real" in names and "imag" in names:
        value = value["real"] + 1j * value["imag"]
    kind = attrs.get("MATLAB_class", b"")
    if (kind.decode() if isinstance(kind, bytes) else str(kind)) == "char":
        return "".join(map(chr, value.ravel()))
    return value.T  # MATLAB writes column-major: an n x 1 vector is stored 1 x n


def _read_mat73(where: str, data: bytes, names: Collection[str] | None = None,
                check: Callable[[Mapping[str, MatVariable]], None] | None = None
                ) -> dict[str, Any]:
    """The variables ``names`` (all by default) of a MATLAB 7.3 file (HDF5) through h5py;
    structs and cells are left out. ``check`` sees their shapes before any is read."""
    try:
        import h5py
    except ImportError:
        raise InputError(f"{where}: a MATLAB 7.3 (HDF5) file: reading it needs h5py "
                         f"({MAT73_INSTALL}), or save with save(..., '-v7')") from None
    try:
        with h5py.File(io.BytesIO(data), "r") as file:
            items = {name: item for name, item in file.items()
                     if isinstance(item, h5py.Dataset) and not name.startswith("#")}
            if check is not None:
                check({name: _mat73_variable(item) for name, item in items.items()})
            return {name: _mat73_value(item) for name, item in items.items()
                    if names is None or name in names}
    except InputError:
        raise
    except Exception as err:  # h5py raises many kinds on a corrupt file
        raise InputError(f"{where}: cannot read MATLAB 7.3 file "
                         f"({' '.join(str(err).split()) or type(err).__name__})") from None


def _mat73_variable(item: Any) -> MatVariable:
    """A 7.3 dataset's shape (MATLAB's: the stored one reversed) and class, from its header."""
    kind = item.attrs.get("MATLAB_class", b"")
    kind = kind.decode() if isinstance(kind, bytes) else str(kind)
    if int(np.asarray(item.attrs.get("MATLAB_empty", 0)).ravel()[0]):
        return MatVariable((0, 0), kind)
    return MatVariable(tuple(int(d) for d in reversed(item.shape)), kind)


@dataclass(frozen=True)
class MatVariable:
    """What a MATLAB file declares of one variable, before it is read.

    Parameters
    ----------
    shape : tuple of int
        Its shape, MATLAB's (an n-vector is ``(n, 1)`` or ``(1, n)``).
    kind : str
        Its class: ``"double"``, ``"single"``, ``"int32"``, ``"cell"``, ``"char"``, ...

    Examples
    --------
    >>> MatVariable((3, 1), "double").elements
    3
    """

    shape: tuple[int, ...]
    kind: str

    @property
    def elements(self) -> int:
        """The elements it declares: the product of its shape."""
        return math.prod(self.shape)


MAT_TOTAL_SLACK = 1024
"""Elements beyond a reader's total allowed for its scalars (a rate, a height)."""
_INFLATE_STEP = 1 << 20


def mat_contents(where: str, data: bytes) -> dict[str, MatVariable]:
    """The variables a MATLAB file's bytes declare, with their shapes, none of them read.

    Format 4 and 5 through :func:`scipy.io.whosmat` (a compressed variable's header
    only is inflated), 7.3 (HDF5) through h5py.

    Parameters
    ----------
    where : str
        The file name, for messages.
    data : bytes
        Its contents.

    Examples
    --------
    >>> import io
    >>> from scipy.io import savemat
    >>> buffer = io.BytesIO()
    >>> savemat(buffer, {"x_m": np.zeros(10**6)}, do_compression=True, oned_as="column")
    >>> len(buffer.getvalue()) < 10_000, mat_contents("log.mat", buffer.getvalue())
    (True, {'x_m': MatVariable(shape=(1000000, 1), kind='double')})
    """
    return {name: v for name, v in _listed(where, data) if not name.startswith("__")}


class _ShortReads(io.BytesIO):
    """The bytes of a file, read at most :data:`_HEADER_READ` bytes at a time.

    :func:`scipy.io.whosmat` inflates a compressed variable a block of its compressed
    bytes at a time (256 kB, up to 1032 times that inflated: 280 MB of a bomb's zeros,
    measured) to read its header; reads this short keep that burst near 8 MB.
    """

    def read(self, size: int | None = -1, /) -> bytes:
        short = _HEADER_READ if size is None or size < 0 else min(size, _HEADER_READ)
        return super().read(short)


_HEADER_READ = 8192


def _listed(where: str, data: bytes) -> list[tuple[str, MatVariable]]:
    """Every variable a MATLAB file declares, in file order (scipy's ``__`` ones included)."""
    if _is_hdf5(data[:1 << 16]):
        found: dict[str, MatVariable] = {}
        _read_mat73(where, data, (), found.update)
        return list(found.items())
    from scipy.io import whosmat

    try:
        listed = whosmat(_ShortReads(data))
    except NotImplementedError:  # a 7.3 file whose HDF5 signature sits past a user block
        found = {}
        _read_mat73(where, data, (), found.update)
        return list(found.items())
    except Exception as err:  # scipy raises many kinds on a corrupt file
        raise InputError(f"{where}: cannot read MATLAB file "
                         f"({' '.join(str(err).split()) or type(err).__name__})") from None
    return [(name, MatVariable(tuple(int(d) for d in shape), kind))
            for name, shape, kind in listed]


def _mat5_inflated(data: bytes, cap: int) -> list[int]:
    """The bytes each top-level element of a MATLAB 5 file holds, in file order, inflating a
    compressed one up to ``cap`` bytes only (then ``cap + 1``): what loading it could take.

    A compressed variable's header may declare any shape, and its data element any length;
    loadmat allocates what its data inflates to. Inflated in steps, nothing kept.
    """
    import struct
    import zlib

    if len(data) < 128 or data[126:128] not in (b"IM", b"MI"):
        return []
    order = "<" if data[126:128] == b"IM" else ">"
    view = memoryview(data)
    sizes: list[int] = []
    pos = 128
    while pos + 8 <= len(data):
        mdtype, nbytes = struct.unpack(order + "II", view[pos:pos + 8])
        body = view[pos + 8:pos + 8 + nbytes]
        pos += 8 + nbytes
        if mdtype != 15:  # miMATRIX: as long as its bytes in the file
            sizes.append(len(body))
            continue
        inflate = zlib.decompressobj()
        inflated, pending = 0, bytes(body[:_INFLATE_STEP])
        offset = len(pending)
        try:
            while inflated <= cap and not inflate.eof:
                inflated += len(inflate.decompress(pending, _INFLATE_STEP))
                pending = inflate.unconsumed_tail
                if not pending:
                    if offset >= len(body):
                        inflated += len(inflate.flush())
                        break
                    pending = bytes(body[offset:offset + _INFLATE_STEP])
                    offset += len(pending)
        except zlib.error:  # a corrupt stream: loadmat says what is wrong with it
            pass
        sizes.append(min(inflated, cap + 1))
    return sizes


def read_mat_variables(where: str, data: bytes, *, names: Collection[str] | None = None,
                       limit: int | None = None, total: int | None = None,
                       what: str = "elements", advice: str = "") -> dict[str, Any]:
    """The variables of a MATLAB file's bytes: format 4 or 5, or 7.3 (HDF5) with h5py.

    A 7.3 file is read through h5py (``pip install 'stagedecouple[mat73]'``), each
    variable transposed back to MATLAB's shape; without h5py it is refused in one line
    saying how to install it. With a ``limit``, memory is bounded by what the file
    declares, checked before anything is loaded: the shapes the variables ``names``
    declare (:func:`mat_contents`), at most ``limit`` elements each and ``total``
    together (:func:`~stagedecouple.io.inputs.check_elements`), and for a compressed
    (format 5) file what their data inflate to, at most 16 bytes (a complex double) an
    element allowed, inflated in steps and thrown away: a few MB that inflate to GB are
    refused in one line instead of filling the memory.

    Parameters
    ----------
    where : str
        The file name, for messages.
    data : bytes
        Its contents.
    names : collection of str, optional
        The variables to read; all by default. Others are not loaded (nor checked).
    limit : int, optional
        The most elements of one variable read; no limit by default.
    total : int, optional
        The most elements of all of them together (default ``limit`` times their number).
    what : str
        What an element is, plural, for the message (``"samples"``).
    advice : str
        Why the limit, or what to do, for the message.

    Examples
    --------
    >>> read_mat_variables("x.mat", b"not a mat file")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: x.mat: cannot read MATLAB file (...)
    """
    from stagedecouple.io.inputs import check_elements

    def check(contents: Mapping[str, MatVariable]) -> None:
        if limit is None:
            return
        sizes = {name: v.elements for name, v in contents.items()
                 if names is None or name in names}
        most = total if total is not None else limit * max(len(sizes), 1)
        check_elements(where, sizes, limit, most, what, advice)

    if _is_hdf5(data[:1 << 16]):
        return _read_mat73(where, data, names, check)
    from scipy.io import loadmat

    listed = _listed(where, data)
    contents = {name: v for name, v in listed if not name.startswith("__")}
    check(contents)
    chosen = list(contents) if names is None else [n for n in contents if n in names]
    if limit is not None:
        _check_inflated(where, data, [name for name, _ in listed], chosen, limit, total, what,
                        advice)
    if not chosen:
        return {}
    try:
        variables = loadmat(io.BytesIO(data), variable_names=chosen)
    except NotImplementedError:
        return _read_mat73(where, data, names, check)
    except Exception as err:  # scipy raises many kinds on a corrupt file
        raise InputError(f"{where}: cannot read MATLAB file "
                         f"({' '.join(str(err).split()) or type(err).__name__})") from None
    return {k: v for k, v in variables.items() if not k.startswith("__")}


def _check_inflated(where: str, data: bytes, listed: Sequence[str], chosen: Sequence[str],
                    limit: int, total: int | None, what: str, advice: str) -> None:
    """Refuse chosen variables of a format 5 file whose data inflate beyond the limits."""
    each = 16 * limit + 4096  # a complex double an element, and the variable's header
    inflated = _mat5_inflated(data, each)
    if len(inflated) != len(listed):  # a layout whosmat read and this does not: loadmat judges
        return
    sizes = dict(zip(listed, inflated, strict=True))
    for name in chosen:
        if sizes[name] > each:
            raise InputError(f"{where}: variable {name} inflates to more than {each} bytes, "
                             f"more than {limit} {what} can take ({advice})")
    most = 16 * (total if total is not None else limit * len(chosen)) + 4096 * len(chosen)
    if sum(sizes[name] for name in chosen) > most:
        raise InputError(f"{where}: its variables inflate to more than {most} bytes together, "
                         f"more than the {what} accepted can take ({advice})")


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
