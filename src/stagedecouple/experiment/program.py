r"""The excitation for a real target: the two experiments of the FRF measurement, as files.

A real-time target that measures the stage plays experiment 1 (a multisine added
to f_x*, nothing on τ_y*), then experiment 2 (one added to τ_y*), at its sample
rate, each :attr:`~stagedecouple.experiment.measurement.MeasurementSettings.total_periods`
periods long, and logs what :mod:`stagedecouple.experiment.logs` describes.
:func:`write_excitation` writes, into a folder:

* ``excitation.csv``: ``# sample_rate_hz``, ``# period_samples`` lines, then
  ``time_s,experiment,r_fx,r_tau``, one row a sample (the first four columns of a
  log; the target's log adds the rest);
* ``excitation.mat``: the same columns as MATLAB variables (column vectors) and
  the scalars;
* ``excitation.toml``: everything that defines the signals: sample rate,
  period, periods (transient and averaged), band, spacing, and per experiment
  the RMS, the seed, the DFT lines ``k``, their frequencies and phases ``φ_k`` and
  the amplitude ``A`` of every line, so that

      r[n] = Σ_k A cos(2π k n / N + φ_k),    A = rms · sqrt(2 / K)

  for the K lines of a period of N samples.

The signals are :meth:`~stagedecouple.experiment.measurement.MeasurementSettings.excitations`,
the very arrays the virtual experiment adds (bit for bit: the CSV holds
``repr`` of every number).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from stagedecouple.experiment.logs import (
    LOG_SIGNALS,
    ExperimentLog,
    log_mat_variables,
    log_table_text,
    write_mat,
)
from stagedecouple.experiment.measurement import MeasurementSettings
from stagedecouple.io.atomic import write_text_atomic

EXCITATION_COLUMNS = ("time_s", "experiment", "r_fx", "r_tau")
"""The columns of ``excitation.csv``."""
EXCITATION_FILES = ("excitation.csv", "excitation.mat", "excitation.toml")


def excitation_log(settings: MeasurementSettings) -> ExperimentLog:
    """The excitation as a log whose plant signals are zero (only r_fx, r_tau are set).

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.

    Examples
    --------
    >>> log = excitation_log(MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=1))
    >>> log.periods(1), log.period_samples
    (2, 2000)
    """
    records = []
    for r_fx, r_tau in settings.excitations():
        record = np.zeros((len(LOG_SIGNALS), r_fx.size))
        record[0], record[1] = r_fx, r_tau
        records.append(record)
    n = settings.multisine("f_x").samples_per_period
    return ExperimentLog(settings.sample_rate_hz, n, (records[0], records[1]),
                         comments=excitation_comments(settings), source="excitation")


def excitation_comments(settings: MeasurementSettings) -> tuple[str, ...]:
    """The comment lines of ``excitation.csv``.

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.

    Examples
    --------
    >>> excitation_comments(MeasurementSettings())[0]
    'stagedecouple excitation: experiment 1 adds r_fx to f_x* (N), experiment 2 r_tau to tau_y* (N m)'
    """  # noqa: E501
    return (
        "stagedecouple excitation: experiment 1 adds r_fx to f_x* (N), experiment 2 r_tau "
        "to tau_y* (N m)",
        f"each experiment: {settings.total_periods} periods, the first "
        f"{settings.transient_periods} transient (estimate --skip-periods "
        f"{settings.transient_periods}); see excitation.toml",
    )


def excitation_description(settings: MeasurementSettings) -> dict[str, Any]:
    """The contents of ``excitation.toml``: everything that defines the two signals.

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.

    Examples
    --------
    >>> d = excitation_description(MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0))
    >>> d["excitation"]["period_samples"], d["experiment_2"]["lines"][:3]
    (2000, [1, 2, 3])
    """
    first = settings.multisine("f_x")
    out: dict[str, Any] = {"excitation": {
        "sample_rate_hz": settings.sample_rate_hz,
        "period_samples": first.samples_per_period,
        "resolution_hz": settings.resolution_hz,
        "periods": settings.total_periods,
        "transient_periods": settings.transient_periods,
        "averaged_periods": settings.periods,
        "f_min_hz": settings.f_min_hz,
        "f_max_hz": settings.f_max_hz,
        "spacing": settings.spacing,
        "phases": settings.phases,
        "seed": settings.seed,
        "signal": "r[n] = sum_k amplitude * cos(2 pi k n / period_samples + phase_rad[k])",
        "files": {"csv": EXCITATION_FILES[0], "mat": EXCITATION_FILES[1]},
    }}
    for j, (channel, column, unit, target) in enumerate(
            (("f_x", "r_fx", "N", "f_x*"), ("tau_y", "r_tau", "N m", "tau_y*")), start=1):
        multisine = settings.multisine(channel)  # type: ignore[arg-type]
        lines = multisine.lines
        out[f"experiment_{j}"] = {
            "column": column,
            "added_to": target,
            "unit": unit,
            "rms": multisine.rms,
            "seed": multisine.seed,
            "amplitude": multisine.rms * math.sqrt(2.0 / lines.size),
            "lines": lines.tolist(),
            "frequency_hz": multisine.frequencies_hz.tolist(),
            "phase_rad": multisine.phase_angles().tolist(),
        }
    return out


def write_excitation(settings: MeasurementSettings, folder: Path) -> list[Path]:
    """Write ``excitation.csv``, ``excitation.mat`` and ``excitation.toml`` into ``folder``.

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.
    folder : pathlib.Path
        An existing folder (in the command line, one being built by
        :func:`~stagedecouple.io.atomic.building_folder`).

    Examples
    --------
    >>> import tempfile
    >>> with tempfile.TemporaryDirectory() as d:
    ...     paths = write_excitation(MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0),
    ...                              Path(d))
    ...     [p.name for p in paths]
    ['excitation.csv', 'excitation.mat', 'excitation.toml']
    """
    log = excitation_log(settings)
    csv = write_text_atomic(folder / EXCITATION_FILES[0],
                            log_table_text(log, EXCITATION_COLUMNS))
    mat = write_mat(folder / EXCITATION_FILES[1], log_mat_variables(log, EXCITATION_COLUMNS))
    header = "".join(f"# {line}\n" for line in excitation_comments(settings))
    toml = write_text_atomic(folder / EXCITATION_FILES[2],
                             header + tomli_w.dumps(excitation_description(settings)))
    return [csv, mat, toml]
