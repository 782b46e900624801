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
  period, periods (transient and averaged), band, spacing, phases, the line set and
  the detection lines (``[detection]``), and per experiment the RMS, the crest
  factor, the seed, the DFT lines ``k``, their frequencies and phases ``φ_k`` and
  the amplitude ``A`` of every line, so that

      r[n] = Σ_k A cos(2π k n / N + φ_k),    A = rms · sqrt(2 / K)

  for the K lines of a period of N samples; with a sizing, the limits and the peaks
  the model predicts (``[sizing]``).

The signals are :meth:`~stagedecouple.experiment.measurement.MeasurementSettings.excitations`,
the very arrays the virtual experiment adds (bit for bit: the CSV holds
``repr`` of every number).

:func:`size_excitation` sizes them to the stage: the loop is linear and starts from
rest, so every signal of an experiment is proportional to its RMS; one noiseless
run of the model's sampled loop (:func:`~stagedecouple.experiment.measurement.run_experiment`)
at unit RMS gives the peak of f_x1, f_x2, τ_y, x_m and θ_y over everything the
target plays (the transient period included), and the largest RMS meeting every
limit is the smallest ratio limit / peak, each experiment on its own.
"""

from __future__ import annotations

import math
from dataclasses import KW_ONLY, dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import tomli_w

from stagedecouple._checks import positive
from stagedecouple.drive.drives import Drive
from stagedecouple.errors import InputError
from stagedecouple.experiment.logs import (
    LOG_SIGNALS,
    ExperimentLog,
    log_mat_variables,
    log_table_text,
    write_mat,
)
from stagedecouple.experiment.measurement import MeasurementSettings, noiseless, run_experiment
from stagedecouple.io.atomic import write_text_atomic
from stagedecouple.loop.closed import RationalController
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters

EXCITATION_COLUMNS = ("time_s", "experiment", "r_fx", "r_tau")
"""The columns of ``excitation.csv``."""
EXCITATION_FILES = ("excitation.csv", "excitation.mat", "excitation.toml")

LIMITED_SIGNALS = {"force_n": ("f_x1", "f_x2"), "torque_nm": ("tau_y",), "x_m": ("x_m",),
                   "theta_rad": ("theta_y",)}
"""The signals each field of :class:`ExcitationLimits` bounds (by log signal name)."""
SIGNAL_UNITS = {"f_x1": "N", "f_x2": "N", "tau_y": "N m", "x_m": "m", "theta_y": "rad"}


@dataclass(frozen=True)
class ExcitationLimits:
    """Peak limits on the loop's signals while the excitation plays (None: no limit).

    Parameters
    ----------
    force_n : float, optional
        The largest |f_x1| and |f_x2|, each x motor's force, N.
    torque_nm : float, optional
        The largest |τ_y|, N·m.
    x_m : float, optional
        The largest |x_m|, the measured x excursion, m.
    theta_rad : float, optional
        The largest |θ_y|, rad.

    Examples
    --------
    >>> ExcitationLimits(force_n=5.0).by_signal()
    {'f_x1': 5.0, 'f_x2': 5.0}
    """

    _: KW_ONLY
    force_n: float | None = None
    torque_nm: float | None = None
    x_m: float | None = None
    theta_rad: float | None = None

    def __post_init__(self) -> None:
        for name in LIMITED_SIGNALS:
            if getattr(self, name) is not None:
                positive(name, getattr(self, name))

    def by_signal(self) -> dict[str, float]:
        """The limit of each limited signal, by log signal name.

        Examples
        --------
        >>> ExcitationLimits(torque_nm=2.0, theta_rad=1e-3).by_signal()
        {'tau_y': 2.0, 'theta_y': 0.001}
        """
        out: dict[str, float] = {}
        for name, signals in LIMITED_SIGNALS.items():
            value = getattr(self, name)
            if value is not None:
                out.update(dict.fromkeys(signals, float(value)))
        return out

    def __bool__(self) -> bool:
        return any(getattr(self, name) is not None for name in LIMITED_SIGNALS)


@dataclass(frozen=True)
class ExcitationSizing:
    """The largest excitation the limits allow, as the model predicts it.

    Parameters
    ----------
    rms : (float, float)
        The largest RMS of experiment 1 (on f_x*, N) and of experiment 2 (on τ_y*,
        N·m) for which every limit holds.
    limited_by : (str, str)
        The signal whose limit sets each of them.
    peaks_per_rms : (dict, dict)
        The predicted peak |signal| of f_x1, f_x2, τ_y, x_m, θ_y in each experiment at
        unit RMS (SI units); the peaks at RMS ``a`` are ``a`` times these.
    limits : ExcitationLimits
        The limits it was sized for.
    """

    rms: tuple[float, float]
    limited_by: tuple[str, str]
    peaks_per_rms: tuple[dict[str, float], dict[str, float]]
    limits: ExcitationLimits = field(default_factory=ExcitationLimits)

    def peaks(self, experiment: int, rms: float) -> dict[str, float]:
        """The predicted peak of every signal in one experiment at an RMS.

        Parameters
        ----------
        experiment : {1, 2}
            The experiment.
        rms : float
            Its RMS (N for experiment 1, N·m for experiment 2).

        Examples
        --------
        >>> sizing = ExcitationSizing((2.0, 3.0), ("f_x2", "tau_y"),
        ...                           ({"f_x2": 2.5}, {"tau_y": 1.5}))
        >>> sizing.peaks(2, 3.0)
        {'tau_y': 4.5}
        """
        return {name: rms * peak for name, peak in self.peaks_per_rms[experiment - 1].items()}

    def sized(self, settings: MeasurementSettings) -> MeasurementSettings:
        """``settings`` with the sized RMS of both experiments.

        Parameters
        ----------
        settings : MeasurementSettings
            The measurement to size.

        Examples
        --------
        >>> sizing = ExcitationSizing((2.0, 3.0), ("f_x2", "tau_y"),
        ...                           ({"f_x2": 2.5}, {"tau_y": 1.5}))
        >>> cfg = sizing.sized(MeasurementSettings())
        >>> cfg.force_rms, cfg.torque_rms
        (2.0, 3.0)
        """
        return replace(settings, force_rms=self.rms[0], torque_rms=self.rms[1])


def size_excitation(
    params: StageParameters,
    drive: Drive,
    settings: MeasurementSettings,
    limits: ExcitationLimits,
    *,
    controllers: tuple[RationalController, RationalController] | None = None,
    loop: LoopSettings | None = None,
) -> ExcitationSizing:
    """The largest RMS of each experiment for which the model's loop keeps every limit.

    One noiseless :func:`~stagedecouple.experiment.measurement.run_experiment` at unit
    RMS (from rest, every period the target plays); each signal's peak scales with
    the RMS, so experiment j may have ``min over the limited signals of limit / peak``.

    Parameters
    ----------
    params : StageParameters
        The stage model, SI units.
    drive : Drive
        The drive the target runs while measuring.
    settings : MeasurementSettings
        The measurement (band, lines, phases, periods, sample rate); its RMS and noise
        are not used.
    limits : ExcitationLimits
        The peak limits; at least one.
    controllers : (c1, c2), optional
        The controllers closing the loop; by default designed by pole assignment with
        every pole at the loop's ``pole_hz``.
    loop : LoopSettings, optional
        The loop the target runs while measuring, at the measurement's sample rate
        (:func:`~stagedecouple.experiment.measurement.run_experiment`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> cfg = MeasurementSettings(f_max_hz=100.0, resolution_hz=2.0, periods=2)
    >>> sizing = size_excitation(StageParameters(), Hybrid(), cfg, ExcitationLimits(force_n=5.0))
    >>> sizing.limited_by, round(sizing.peaks(1, sizing.rms[0])["f_x2"], 9)
    (('f_x2', 'f_x2'), 5.0)
    """
    given = limits.by_signal()
    if not given:
        raise InputError("size_excitation needs at least one limit")
    unit = replace(noiseless(settings), force_rms=1.0, torque_rms=1.0)
    log = run_experiment(params, drive, settings=unit, controllers=controllers, loop=loop)
    rms: list[float] = []
    limited_by: list[str] = []
    peaks: list[dict[str, float]] = []
    for j in (1, 2):
        peak = {name: float(np.max(np.abs(log.signal(j, name)))) for name in SIGNAL_UNITS}
        ratios = {name: (limit / peak[name] if peak[name] > 0.0 else math.inf)
                  for name, limit in given.items()}
        name = min(ratios, key=lambda key: ratios[key])
        if not math.isfinite(ratios[name]):
            raise InputError(f"the limits ({', '.join(sorted(given))}) do not bound experiment "
                             f"{j}: the model predicts none of those signals move")
        rms.append(ratios[name])
        limited_by.append(name)
        peaks.append(peak)
    return ExcitationSizing((rms[0], rms[1]), (limited_by[0], limited_by[1]),
                            (peaks[0], peaks[1]), limits)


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
        record[LOG_SIGNALS.index("r_fx")], record[LOG_SIGNALS.index("r_tau")] = r_fx, r_tau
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


def excitation_description(settings: MeasurementSettings,
                           sizing: ExcitationSizing | None = None) -> dict[str, Any]:
    """The contents of ``excitation.toml``: everything that defines the two signals.

    ``[detection]`` lists the DFT bins between the first and the last excited line
    that are not excited, even and odd apart (the detection lines of an odd or
    odd-odd multisine; empty lists for every line of a linear grid); ``[sizing]``,
    with a sizing, the limits and the peaks the model predicts at the RMS written.

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.
    sizing : ExcitationSizing, optional
        How it was sized (or checked) against peak limits.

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
        "line_set": settings.line_set,
        "seed": settings.seed,
        "signal": "r[n] = sum_k amplitude * cos(2 pi k n / period_samples + phase_rad[k])",
        "files": {"csv": EXCITATION_FILES[0], "mat": EXCITATION_FILES[1]},
    }}
    free = first.detection_lines
    out["detection"] = {
        "note": "DFT lines k of the band, from the first excited line to the last, not "
                "excited: power there is nonlinear distortion (even lines: even order; odd "
                "lines: odd order) or noise",
        "even_lines": free[free % 2 == 0].tolist(),
        "odd_lines": free[free % 2 == 1].tolist(),
    }
    for j, (channel, column, unit, target) in enumerate(
            (("f_x", "r_fx", "N", "f_x*"), ("tau_y", "r_tau", "N m", "tau_y*")), start=1):
        multisine = settings.multisine(channel)  # type: ignore[arg-type]
        lines = multisine.lines
        out[f"experiment_{j}"] = {
            "column": column,
            "added_to": target,
            "unit": unit,
            "rms": multisine.rms,
            "crest_factor": multisine.crest_factor,
            "seed": multisine.seed,
            "amplitude": multisine.rms * math.sqrt(2.0 / lines.size),
            "lines": lines.tolist(),
            "frequency_hz": multisine.frequencies_hz.tolist(),
            "phase_rad": multisine.phase_angles().tolist(),
        }
    if sizing is not None:
        limits = {name: value for name in LIMITED_SIGNALS
                  if (value := getattr(sizing.limits, name)) is not None}
        out["sizing"] = {"limits": limits, "note": "peak |signal| the model predicts at the "
                         "RMS written (N, N m, m, rad); limited_by: the signal whose limit "
                         "sets the largest RMS allowed"}
        for j, rms in enumerate((settings.force_rms, settings.torque_rms), start=1):
            out["sizing"][f"experiment_{j}"] = {
                "largest_rms": sizing.rms[j - 1], "limited_by": sizing.limited_by[j - 1],
                "predicted_peak": sizing.peaks(j, rms)}
    return out


def write_excitation(settings: MeasurementSettings, folder: Path,
                     sizing: ExcitationSizing | None = None) -> list[Path]:
    """Write ``excitation.csv``, ``excitation.mat`` and ``excitation.toml`` into ``folder``.

    Parameters
    ----------
    settings : MeasurementSettings
        The measurement the excitation is for.
    folder : pathlib.Path
        An existing folder (in the command line, one being built by
        :func:`~stagedecouple.io.atomic.building_folder`).
    sizing : ExcitationSizing, optional
        How the RMS was sized or checked, for ``excitation.toml``'s ``[sizing]``.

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
                             header + tomli_w.dumps(excitation_description(settings, sizing)))
    return [csv, mat, toml]
