"""Robustness of the drives to model error: uncertainty sets, Monte Carlo, worst case.

A drive is tuned on a *model* of the stage (the nominal parameters) but runs
on the *true* stage, which differs: every parameter is only known to a
tolerance, and a payload moves the CoG. This module

1. takes the set of possible true stages, an
   :class:`~stagedecouple.studies.uncertainty.UncertaintySet` (a box of relative
   tolerances on the stage parameters, plus a payload range that moves the CoG, and
   its seeded draws: :mod:`stagedecouple.studies.uncertainty`);
2. evaluates a drive on that set (:func:`evaluate_drive`): the drive and the
   controllers are designed on the nominal model, the plant of the sampled
   10 kHz loop is the true stage, and the peak θ_y error of the step test, the
   stability and the peak |g21| in a band are taken over a Monte Carlo sample
   and in a worst-case search (:func:`worst_case`).

:mod:`stagedecouple.studies.robust_design` builds on it: a hybrid drive designed for
the worst case, and the comparison with the paper's drives.

What the controller knows
-------------------------
The loop under test is :func:`stagedecouple.loop.closed.closed_loop` of the true stage
with the nominal controllers (``design_axis_controllers(nominal)``) and the
drive as the controller implements it,
:class:`~stagedecouple.drive.implemented.ImplementedDrive`: the thrust
split ``f_x* → (f_x1*, f_x2*)`` is computed entirely on the nominal model,
motor heights included. If the true motor heights differ, the virtual height
the split produces on the true stage differs too, as it would on the machine.

The step test is simulated in batches by
:class:`~stagedecouple.loop.step_tester.StepTester`: the true stages' sampled plants and
the one nominal controller are closed as stacked arrays, and their peaks come from the
compiled step-test kernel; the tests check it against ``closed_loop`` and
``loop_step_responses``. :class:`EvaluationSettings` hands it its loop and step test
(:meth:`EvaluationSettings.tester`).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._checks import finite
from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive
from stagedecouple.drive.implemented import ImplementedDrive, implemented
from stagedecouple.errors import InputError
from stagedecouple.io.tables import json_float
from stagedecouple.loop.closed import RationalController
from stagedecouple.loop.frequency import as_frequencies, drive_frequency_response
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.model.parameters import (
    StageParameters,
    stacked,
)
from stagedecouple.model.plant import PLANT_OUTPUTS, PLANT_STATES, compliance
from stagedecouple.studies.uncertainty import StageSample, UncertaintySet, draw_stages, stages_at

DEFAULT_FORCE_LIMIT_N = 50.0
"""Default limit on the peak force of each x motor in the nominal step test, N."""

_G21_CHUNK = 256  # stages per batched compliance of the |g21| peaks


# --------------------------------------------------------------------------- drives


# --------------------------------------------------------------------------- the step test


@dataclass(frozen=True)
class EvaluationSettings:
    """How a drive is tested on a true stage.

    Attributes
    ----------
    loop : LoopSettings
        The sampled loop of Fig. 9: its rate (Hz), the poles (Hz) and axis models of
        the controllers designed on the nominal model, the computation delay between
        controller and plant (samples).
    test : StepTest
        The step in x* (m) and the length of the step test (s).
    band_hz : (float, float)
        Band over which the peak |g21| is taken, Hz.
    band_points : int
        Log-spaced frequencies in that band.

    Examples
    --------
    >>> EvaluationSettings().n_samples
    4001
    """

    _: KW_ONLY
    loop: LoopSettings = LoopSettings()
    test: StepTest = StepTest()
    band_hz: tuple[float, float] = (1.0, 1000.0)
    band_points: int = 200

    def __post_init__(self) -> None:
        if self.loop.sample_rate_hz is None:
            raise InputError("the step test of the robustness study runs the sampled loop "
                             "(give a sample rate)")
        lo, hi = self.band_hz
        if not (0.0 < finite("band low", lo) < finite("band high", hi)):
            raise InputError(
                f"band_hz must be (low, high) with 0 < low < high, got {self.band_hz!r}"
            )
        if isinstance(self.band_points, bool) or not isinstance(self.band_points, int) \
                or self.band_points < 2:
            raise InputError(f"band_points must be an integer >= 2, got {self.band_points!r}")

    @property
    def sample_rate_hz(self) -> float:
        """The loop's sample rate, Hz (always sampled here)."""
        assert self.loop.sample_rate_hz is not None  # checked on construction
        return self.loop.sample_rate_hz

    @property
    def n_samples(self) -> int:
        """Samples of the step test, t = 0 … duration."""
        return round(self.test.duration_s * self.sample_rate_hz) + 1

    def band(self) -> FloatArray:
        """The frequencies of the |g21| band, Hz."""
        return np.logspace(math.log10(self.band_hz[0]), math.log10(self.band_hz[1]),
                           self.band_points)

    def tester(
        self, nominal: StageParameters,
        controllers: tuple[RationalController, RationalController] | None = None,
    ) -> StepTester:
        """The step tester of this loop and step test, designed on ``nominal``.

        Parameters
        ----------
        nominal : StageParameters
            The model the controllers are designed on, SI units.
        controllers : (c1, c2), optional
            The controllers, instead of those designed on ``nominal``.

        Examples
        --------
        >>> EvaluationSettings().tester(StageParameters()).sample_rate_hz
        10000.0
        """
        return StepTester(nominal, loop=self.loop, test=self.test, controllers=controllers)


# --------------------------------------------------------------------------- results


@dataclass(frozen=True)
class Statistics:
    """Mean, 95th percentile and maximum of a sampled quantity.

    ``mean`` is over the stable samples; ``p95`` and ``max`` count an unstable
    sample as +inf (so ``p95`` is inf when more than 5 % are unstable).

    Parameters
    ----------
    mean : float
        Mean over the stable samples, in the quantity's unit.
    p95 : float
        95th percentile, unstable samples counted as +inf.
    max : float
        Maximum, +inf if any sample is unstable.
    n : int
        Number of samples.
    """

    mean: float
    p95: float
    max: float
    n: int

    @classmethod
    def of(cls, values: ArrayLike) -> Statistics:
        """From samples, +inf for an unstable one.

        Parameters
        ----------
        values : array_like
            The sampled values, +inf for an unstable sample.

        Examples
        --------
        >>> Statistics.of([1.0, 2.0, 3.0]).max
        3.0
        """
        v = np.asarray(values, dtype=float).reshape(-1)
        if v.size == 0:
            return cls(math.nan, math.nan, math.nan, 0)
        finite = v[np.isfinite(v)]
        mean = float(finite.mean()) if finite.size else math.inf
        srt = np.sort(v)
        # the 95th percentile by linear interpolation, valid with +inf entries
        pos = 0.95 * (v.size - 1)
        lo, hi = math.floor(pos), math.ceil(pos)
        p95 = float(srt[lo]) if lo == hi or srt[hi] == srt[lo] else float(
            srt[lo] + (pos - lo) * (srt[hi] - srt[lo]))
        return cls(mean, p95, float(srt[-1]), int(v.size))

    def to_dict(self) -> dict[str, float | int | None]:
        """JSON form (None for inf or NaN)."""
        return {"mean": json_float(self.mean), "p95": json_float(self.p95),
                "max": json_float(self.max), "n": self.n}


@dataclass(frozen=True)
class WorstCase:
    """The worst true stage found for one drive: the largest peak θ_y error.

    Attributes
    ----------
    peak_theta_error_urad : float
        µrad; +inf when a stage of the set makes the loop unstable.
    point : dict of str to float
        The coordinates in the box where it occurs.
    params : StageParameters
        The true stage there.
    source : str
        Which stage of the search found it: ``"nominal"``, ``"one-at-a-time"``,
        ``"corner"``, ``"monte carlo"`` or ``"local search"``.
    n_evaluations : int
        Step tests run by the search (the Monte Carlo sample not included).
    """

    peak_theta_error_urad: float
    point: dict[str, float]
    params: StageParameters
    source: str
    n_evaluations: int

    @property
    def stable(self) -> bool:
        """False when the worst case is an unstable loop."""
        return math.isfinite(self.peak_theta_error_urad)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (``peak_theta_error_urad`` None when unstable)."""
        return {
            "peak_theta_error_urad": json_float(self.peak_theta_error_urad),
            "stable": self.stable,
            "point": dict(self.point),
            "params": self.params.to_dict(),
            "source": self.source,
            "n_evaluations": self.n_evaluations,
        }


@dataclass(frozen=True)
class DriveRobustness:
    """One drive tuned on the nominal model, tested on the uncertainty set.

    Attributes
    ----------
    label : str
    drive : Drive
        The drive as implemented
        (:class:`~stagedecouple.drive.implemented.ImplementedDrive` on the nominal model).
    nominal_peak_urad : float
        Peak θ_y error on the nominal stage, µrad (inf when unstable).
    nominal_force_n : (float, float)
        Peak |f_x1|, |f_x2| of the nominal step test, N.
    nominal_g21_peak : float
        Peak |g21| over the band on the nominal stage, rad/N.
    theta_samples_urad : ndarray
        Peak θ_y error of each Monte Carlo stage, µrad (inf when unstable).
    g21_samples : ndarray
        Peak |g21| over the band of each Monte Carlo stage, rad/N.
    theta : Statistics
    g21 : Statistics
    fraction_unstable : float
        Of the Monte Carlo stages.
    n_rejected : int
        Monte Carlo draws rejected as stages (skipped).
    worst : WorstCase
    """

    label: str
    drive: Drive
    nominal_peak_urad: float
    nominal_force_n: tuple[float, float]
    nominal_g21_peak: float
    theta_samples_urad: FloatArray
    g21_samples: FloatArray
    theta: Statistics
    g21: Statistics
    fraction_unstable: float
    n_rejected: int
    worst: WorstCase

    def to_dict(self, samples: bool = False) -> dict[str, Any]:
        """JSON form; ``samples=True`` adds the Monte Carlo values.

        Parameters
        ----------
        samples : bool, optional
            Whether to include the Monte Carlo values (default no).
        """
        out: dict[str, Any] = {
            "label": self.label,
            "nominal_peak_theta_error_urad": json_float(self.nominal_peak_urad),
            "nominal_peak_force_n": {"f_x1": json_float(self.nominal_force_n[0]),
                                     "f_x2": json_float(self.nominal_force_n[1])},
            "nominal_g21_peak_rad_per_n": self.nominal_g21_peak,
            "monte_carlo": {
                "peak_theta_error_urad": self.theta.to_dict(),
                "g21_peak_rad_per_n": self.g21.to_dict(),
                "fraction_unstable": self.fraction_unstable,
                "n_rejected": self.n_rejected,
            },
            "worst_case": self.worst.to_dict(),
        }
        if samples:
            out["monte_carlo"]["theta_samples_urad"] = [
                json_float(float(v)) for v in self.theta_samples_urad]
            out["monte_carlo"]["g21_samples_rad_per_n"] = self.g21_samples.tolist()
        return out


# --------------------------------------------------------------------------- worst case


@dataclass(frozen=True)
class WorstCaseSettings:
    """The budget of the worst-case search (see :func:`worst_case`).

    Attributes
    ----------
    corner_parameters : int
        m: the corners of the m most influential coordinates are tried (2^m).
    starts : int
        Local searches, from the worst points found so far.
    maxiter : int
        Iterations of each local search (L-BFGS-B).
    fd_step : float
        Finite-difference step of the gradient, in box coordinates.
    """

    _: KW_ONLY
    corner_parameters: int = 6
    starts: int = 3
    maxiter: int = 15
    fd_step: float = 1e-3

    def __post_init__(self) -> None:
        for name in ("corner_parameters", "starts", "maxiter"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise InputError(f"{name} must be a non-negative integer, got {value!r}")
        if self.corner_parameters > 16:
            raise InputError(f"corner_parameters must be at most 16 (2^m corners), "
                             f"got {self.corner_parameters}")
        if not 0.0 < finite("fd_step", self.fd_step) < 0.5:
            raise InputError(f"fd_step must be in (0, 0.5), got {self.fd_step!r}")


class _Unstable(Exception):
    """Raised inside the local search when an unstable stage has been found."""


class _Search:
    """Evaluates points of the box for one drive and remembers the worst one."""

    def __init__(self, drive: Drive, nominal: StageParameters, uncertainty: UncertaintySet,
                 tester: StepTester) -> None:
        self.drive = drive
        self.nominal = nominal
        self.uncertainty = uncertainty
        self.tester = tester
        self.best_value = -math.inf
        self.best_point: FloatArray = np.zeros(uncertainty.dimension)
        self.best_source = "nominal"
        self.n_evaluations = 0

    def offer(self, points: FloatArray, values: FloatArray, source: str) -> None:
        if values.size == 0:
            return
        i = int(np.argmax(values))
        if values[i] > self.best_value:
            self.best_value = float(values[i])
            self.best_point = np.array(points[i], dtype=float)
            self.best_source = source

    def evaluate(self, points: FloatArray, source: str) -> FloatArray:
        """Peak θ_y error at each point (inf unstable, −inf rejected)."""
        pts = np.clip(np.atleast_2d(np.asarray(points, dtype=float)), -1.0, 1.0)
        values = np.full(pts.shape[0], -math.inf)
        if type(self.tester) is StepTester:
            # the stages as arrays, straight into their sampled plants: no StageParameters
            # and no plant cache for points the search meets once
            arrays, valid = self.uncertainty.stage_arrays(self.nominal, pts)
            ok = np.flatnonzero(valid)
            if ok.size:
                plants = self.tester.plants_of({k: v[ok] for k, v in arrays.items()})
                values[ok] = self.tester.run(self.drive, plants).objective
        else:  # a tester of its own kind (the adaptive one) is given the stages
            stages, _ = stages_at(self.nominal, self.uncertainty, pts)
            ok = np.array([i for i, s in enumerate(stages) if s is not None], dtype=int)
            if ok.size:
                values[ok] = self.tester.run(self.drive,
                                             [s for s in stages if s is not None]).objective
        self.n_evaluations += int(ok.size)
        self.offer(pts, values, source)
        return values

    def result(self) -> WorstCase:
        params = self.uncertainty.stage(self.nominal, self.best_point)
        return WorstCase(self.best_value, self.uncertainty.describe(self.best_point), params,
                         self.best_source, self.n_evaluations)


def _local_search(search: _Search, start: FloatArray, settings: WorstCaseSettings) -> None:
    """Maximize the peak error from ``start`` with L-BFGS-B in the box, batched gradients."""
    k = start.size
    h = settings.fd_step

    def fun(z: FloatArray) -> tuple[float, FloatArray]:
        z = np.clip(z, -1.0, 1.0)
        # forward differences, backward where the step would leave the box
        steps = np.where(z + h <= 1.0, h, -h)
        points = np.vstack([z, z + np.diag(steps)])
        values = search.evaluate(points, "local search")
        if np.any(np.isposinf(values)):
            raise _Unstable
        if not np.isfinite(values[0]):
            return 0.0, np.zeros(k)
        grad = np.where(np.isfinite(values[1:]), (values[1:] - values[0]) / steps, 0.0)
        return -float(values[0]), -grad

    from scipy import optimize  # here: 0.45 s to import, for the worst-case search only

    optimize.minimize(fun, start, jac=True, method="L-BFGS-B", bounds=[(-1.0, 1.0)] * k,
                      options={"maxiter": settings.maxiter})


def _screen(search: _Search, corner_parameters: int) -> tuple[FloatArray, FloatArray]:
    """Steps 1 and 2 of :func:`worst_case`: the nominal point, one at a time, corners.

    Returns the points (nominal first) and their values; stops early, with
    what it has, at an unstable point.
    """
    k = search.uncertainty.dimension
    zero = np.zeros((1, k))
    v0 = search.evaluate(zero, "nominal")
    if search.best_value == math.inf or k == 0:
        return zero, v0
    oat = np.vstack([-np.eye(k), np.eye(k)])
    v = search.evaluate(oat, "one-at-a-time")
    if search.best_value == math.inf:
        return np.vstack([zero, oat]), np.concatenate([v0, v])
    minus, plus = v[:k], v[k:]
    influence = np.maximum(minus, plus) - v0[0]
    side = np.where(plus >= minus, 1.0, -1.0) * (influence > 0)
    m = min(corner_parameters, k)
    top = np.argsort(-influence, kind="stable")[:m]
    signs = (np.array(np.meshgrid(*([[-1.0, 1.0]] * m), indexing="ij")).reshape(m, -1).T
             if m else np.zeros((1, 0)))
    corners = np.tile(side, (signs.shape[0], 1))
    corners[:, top] = signs
    vc = search.evaluate(corners, "corner")
    return np.vstack([zero, oat, corners]), np.concatenate([v0, v, vc])


def screening_points(
    drive: Drive,
    nominal: StageParameters,
    uncertainty: UncertaintySet,
    *,
    corner_parameters: int = 6,
    tester: StepTester | None = None,
) -> FloatArray:
    """The points :func:`worst_case` screens for ``drive`` before its local search.

    The nominal point, each coordinate alone at −1 and +1, and the 2^m
    corners of the m = ``corner_parameters`` coordinates most influential for
    this drive (fewer when a point is unstable). A fixed batch of stages on
    which many designs can be compared cheaply (:mod:`stagedecouple.studies.robust_design`).

    Parameters
    ----------
    drive : Drive
        The drive, resolved on and implemented from ``nominal``.
    nominal : StageParameters
        The nominal stage, SI units.
    uncertainty : UncertaintySet
        The box of true stages.
    corner_parameters : int, optional
        m, the number of most influential coordinates whose corners are taken
        (default 6).
    tester : StepTester, optional
        Reuse one across calls to share the controllers and cached plants.

    Returns
    -------
    ndarray, shape (n, k)

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> p = StageParameters()
    >>> screening_points(Hybrid(), p, UncertaintySet.uniform(0.1), corner_parameters=3).shape
    (31, 11)
    """
    WorstCaseSettings(corner_parameters=corner_parameters)  # checks it
    search = _Search(implemented(drive, nominal), nominal, uncertainty,
                     tester or StepTester(nominal))
    return _screen(search, corner_parameters)[0]


def worst_case(
    drive: Drive,
    nominal: StageParameters,
    uncertainty: UncertaintySet,
    *,
    known: tuple[ArrayLike, ArrayLike] | None = None,
    settings: WorstCaseSettings | None = None,
    tester: StepTester | None = None,
) -> WorstCase:
    """The worst peak θ_y error found over the box: corners plus a local search.

    The scheme (deterministic; every step tests many stages in one batch):

    1. **one at a time**: the nominal stage and each coordinate alone at −1
       and +1 (2k + 1 step tests); a coordinate's *influence* is how much its
       worse end raises the error, its *worse side* that end (or 0 when neither
       end raises it);
    2. **corners**: all 2^m sign patterns of the m most influential coordinates
       (:attr:`WorstCaseSettings.corner_parameters`), every other coordinate at
       its worse side (so the coordinate-wise worst corner is among them);
    3. **local search**: L-BFGS-B ascent inside the box (finite-difference
       gradients, one batch per gradient) from the ``starts`` worst points seen
       so far — the corners and the points in ``known``, typically the Monte
       Carlo sample with its values.

    The result is the largest error seen anywhere, the ``known`` values included,
    so it is never below a Monte Carlo sample. An unstable loop anywhere makes
    the worst case +inf and ends the search.

    Limits: this is a search, not a proof. It returns a **lower bound** on the
    true worst case, which may lie at a corner of less influential coordinates,
    or at an interior point that no start leads to. With k ≤ m it does try every
    corner of the box.

    Parameters
    ----------
    drive : Drive
        Resolved on and implemented from ``nominal``
        (:func:`~stagedecouple.drive.implemented.implemented`).
    nominal : StageParameters
    uncertainty : UncertaintySet
    known : (points, values), optional
        Points of the box already tested (shape (n, k)) and their peak errors
        (µrad, inf unstable).
    settings : WorstCaseSettings, optional
    tester : StepTester, optional
        Reuse one across calls to share the controllers and cached plants.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> p = StageParameters()
    >>> u = UncertaintySet({"L_g2": 0.1})
    >>> wc = worst_case(FixedHeight("cor"), p, u)
    >>> wc.point, round(wc.params.L_g2, 4), wc.source
    ({'L_g2': 1.0}, -0.0561, 'one-at-a-time')
    """
    cfg = settings or WorstCaseSettings()
    tester = tester or StepTester(nominal)
    search = _Search(implemented(drive, nominal), nominal, uncertainty, tester)
    k = uncertainty.dimension
    if known is not None:
        vals = np.asarray(known[1], dtype=float).reshape(-1)
        pts = np.asarray(known[0], dtype=float)
        if pts.size != vals.size * k:
            raise InputError("known points and values differ in number")
        pts = pts.reshape(vals.size, k)  # (n, 0) when nothing is uncertain
        search.offer(pts, vals, "monte carlo")
    else:
        pts, vals = np.zeros((0, k)), np.zeros(0)
    try:
        screened, screened_values = _screen(search, cfg.corner_parameters)
        if search.best_value == math.inf or k == 0:
            return search.result()
        # the starts: the worst points seen so far, the nominal stage left out
        all_pts = np.vstack([pts, screened[1:]])
        all_vals = np.concatenate([vals, screened_values[1:]])
        order = np.argsort(-np.where(np.isfinite(all_vals), all_vals, -math.inf), kind="stable")
        starts: list[FloatArray] = []
        for i in order:
            if len(starts) >= cfg.starts:
                break
            if not np.isfinite(all_vals[i]):
                continue
            if any(np.allclose(all_pts[i], s) for s in starts):
                continue
            starts.append(all_pts[i])
        for s in starts:
            _local_search(search, s, cfg)
    except _Unstable:
        pass
    return search.result()


# --------------------------------------------------------------------------- evaluation


def _g21_peaks(
    drive: Drive, stages: Sequence[StageParameters], band: FloatArray
) -> FloatArray:
    """Peak |g21| over ``band`` of ``drive`` on each stage.

    An implemented drive has one ratio a(s) whatever the stage, so every stage
    is one batched compliance: g21 = L_fx(s) E A⁻¹[1, 1] + E A⁻¹[1, 0] with
    L_fx = L_fx2 + a (L_fx1 − L_fx2) of each stage, the products of
    :func:`~stagedecouple.loop.frequency.drive_frequency_response` in the same order;
    another drive is evaluated stage by stage.
    """
    if not isinstance(drive, ImplementedDrive):
        return np.array([float(np.max(np.abs(drive_frequency_response(p, [drive], band)
                                             .entry("g21")))) for p in stages])
    out = np.empty(len(stages))
    f = as_frequencies(band)
    # θ_y's row, and the columns of the x force and the pitch torque: by name, once
    pitch_row = PLANT_OUTPUTS.index("theta_y")
    x_col, tau_col = PLANT_STATES.index("x_g1"), PLANT_STATES.index("theta_y")
    s = np.asarray(2j * np.pi * f, dtype=complex)
    ratio = drive.ratio(drive.model, s)
    for start in range(0, len(stages), _G21_CHUNK):
        chunk = stages[start:start + _G21_CHUNK]
        arrays = stacked(chunk)
        comp = compliance(arrays, s)  # [n, output, coordinate, F]
        low, high = arrays["L_fx2"][:, None], arrays["L_fx1"][:, None]
        height = low + ratio[None, :] * (high - low)
        g21 = height * comp[:, pitch_row, tau_col, :] + comp[:, pitch_row, x_col, :]
        out[start:start + len(chunk)] = np.max(np.abs(g21), axis=1)
    return out


def evaluate_drive(
    drive: Drive,
    nominal: StageParameters,
    uncertainty: UncertaintySet,
    *,
    sample: StageSample | None = None,
    n_samples: int = 200,
    seed: int | None = 0,
    settings: EvaluationSettings | None = None,
    worst: WorstCaseSettings | None = None,
    tester: StepTester | None = None,
    found_worst: WorstCase | None = None,
) -> DriveRobustness:
    """Test a drive tuned on the nominal model on the uncertainty set.

    The drive is resolved on ``nominal`` and implemented from it; the
    controllers are designed on ``nominal``; the loop is sampled at
    the rate of :attr:`EvaluationSettings.loop`. Reported: the nominal step test,
    the Monte Carlo statistics (``sample``, or ``n_samples`` draws with
    ``seed``), and the worst case of :func:`worst_case` started from the Monte
    Carlo sample; ``found_worst`` is that worst case when a caller has already
    searched it for this drive, sample and ``worst`` (the search is then not
    run again).

    Parameters
    ----------
    drive : Drive
        The drive as tuned.
    nominal : StageParameters
        The nominal model, SI units.
    uncertainty : UncertaintySet
        The box of true stages.
    sample : StageSample, optional
        The Monte Carlo stages; by default ``n_samples`` drawn with ``seed``.
    n_samples : int, optional
        Number of Monte Carlo stages when ``sample`` is not given (default 200).
    seed : int or None, optional
        Seed of those draws (default 0).
    settings : EvaluationSettings, optional
        Sample rate, step and controller poles of the test; the defaults by
        default.
    worst : WorstCaseSettings, optional
        The budget of the worst-case search; the defaults by default.
    tester : StepTester, optional
        Reuse one across calls to share the controllers and cached plants.
    found_worst : WorstCase, optional
        The worst case already searched for this drive, sample and ``worst``.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> p = StageParameters()
    >>> r = evaluate_drive(Hybrid(), p, UncertaintySet({"L_g2": 0.1}), n_samples=8)
    >>> round(r.nominal_peak_urad, 1), r.worst.peak_theta_error_urad >= r.theta.max
    (15.1, True)
    """
    cfg = settings or EvaluationSettings()
    tester = tester or cfg.tester(nominal)
    if sample is None:
        sample = draw_stages(nominal, uncertainty, n_samples, seed)
    impl = implemented(drive, nominal)
    nom = tester.run(impl, [nominal], forces=True)
    mc = tester.run(impl, sample.stages)
    band = cfg.band()
    g21_nominal = float(_g21_peaks(impl, [nominal], band)[0])
    g21 = _g21_peaks(impl, sample.stages, band)
    values = mc.objective
    wc = found_worst or worst_case(impl, nominal, uncertainty, known=(sample.points, values),
                                   settings=worst, tester=tester)
    return DriveRobustness(
        label=impl.label,
        drive=impl,
        nominal_peak_urad=float(nom.objective[0]),
        nominal_force_n=(float(nom.force_n[0, 0]), float(nom.force_n[0, 1])),
        nominal_g21_peak=g21_nominal,
        theta_samples_urad=values,
        g21_samples=g21,
        theta=Statistics.of(values),
        g21=Statistics.of(g21),
        fraction_unstable=float(np.mean(~mc.stable)) if len(sample) else 0.0,
        n_rejected=sample.n_rejected,
        worst=wc,
    )
