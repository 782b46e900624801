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
drive as the controller implements it, :class:`ImplementedDrive`: the thrust
split ``f_x* → (f_x1*, f_x2*)`` is computed entirely on the nominal model,
motor heights included. If the true motor heights differ, the virtual height
the split produces on the true stage differs too, as it would on the machine.

The step test is simulated here in batches (:class:`StepTester`): the true
stages' sampled plants and the one nominal controller are closed as stacked
arrays (:func:`stagedecouple.loop.closed.close_loop`), and their peaks come from
:func:`stagedecouple.loop.timeresp.step_peaks` (the compiled step-test kernel, about
20 µs a loop); the tests check it against ``closed_loop`` and ``loop_step_responses``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, ClassVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._checks import finite
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive.drives import Drive, DriveBatch, DriveKind
from stagedecouple.errors import InputError
from stagedecouple.io.tables import json_float
from stagedecouple.loop.closed import (
    RationalController,
    close_loop,
    controller_system,
    sampled_part,
    wire_controller,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import as_frequencies, drive_frequency_response
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import step_peaks
from stagedecouple.model.lti import StateSpace, tustin, zoh
from stagedecouple.model.parameters import (
    StageParameters,
    stacked,
)
from stagedecouple.model.plant import compliance, plant_system
from stagedecouple.studies.uncertainty import StageSample, UncertaintySet, draw_stages, stages_at

DEFAULT_FORCE_LIMIT_N = 50.0
"""Default limit on the peak force of each x motor in the nominal step test, N."""

_CHUNK = 256  # loops per batch of the step recursion


# --------------------------------------------------------------------------- drives


@dataclass(frozen=True)
class ImplementedDrive(Drive):
    """A drive as the controller implements it: its force split computed on ``model``.

    Whatever stage it is asked about, the ratio a(s) and the split come from
    ``model`` (the nominal model), as in a real controller that knows only the
    model. The virtual height on a true stage then follows from that stage's
    motor heights (:meth:`~stagedecouple.drive.drives.Drive.virtual_height`).

    Parameters
    ----------
    drive : Drive
        The drive as tuned.
    model : StageParameters
        The nominal model the controller computes the split on, SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> nominal = StageParameters()
    >>> d = ImplementedDrive(FixedHeight("cog"), nominal)
    >>> true = nominal.replace(L_g2=-0.06)
    >>> round(float(d.virtual_height(true, np.array([1j])).real[0]), 4)   # not -0.06
    -0.051
    """

    drive: Drive
    model: StageParameters
    batch_type: ClassVar[type[DriveBatch]]  # ImplementedBatch, below

    @property
    def label(self) -> str:
        return self.drive.label

    @property
    def kind(self) -> DriveKind:  # type: ignore[override]
        return self.drive.kind

    def to_dict(self) -> dict[str, Any]:
        return self.drive.resolved(self.model).to_dict()

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        """The drive's constant ratios on ``model``, whatever stage is asked about.

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored: the ratios come from ``model``).
        """
        return self.drive.constant_ratios(self.model)

    def split(self, params: StageParameters) -> StateSpace:
        """The drive's force split on ``model``, input f_x*, outputs (f_x1*, f_x2*).

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored: the split comes from ``model``).
        """
        return self.drive.split(self.model)

    def resolved(self, params: StageParameters) -> ImplementedDrive:
        """This drive itself: it is already resolved, on ``model``.

        Parameters
        ----------
        params : StageParameters
            The stage asked about (ignored).
        """
        return self


@dataclass(frozen=True)
class ImplementedBatch(DriveBatch):
    """N implemented drives: their drives' own batch form, computed on the models.

    Splits and ratios are the tuned drives' (:attr:`inner`) on :attr:`model`,
    whatever stage they are asked about; the virtual height on a stage then
    follows from that stage's motor heights, as for :class:`ImplementedDrive`.

    Parameters
    ----------
    inner : DriveBatch
        The drives as tuned, stacked (resolved) on their models.
    model : mapping of str to ndarray
        The models the splits are computed on: every stage field, shape (N,), SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> nominal = StageParameters()
    >>> b = ImplementedBatch.stack([implemented(FixedHeight("cog"), nominal)], [nominal])
    >>> b.kind.value, b.n
    ('fixed', 1)
    """

    inner: DriveBatch
    model: Mapping[str, FloatArray]

    @property
    def kind(self) -> DriveKind:
        return self.inner.kind

    @property
    def n(self) -> int:
        return self.inner.n

    @classmethod
    def group(cls, drive: Drive) -> tuple[Any, ...]:
        """What drives of this kind must share to be stacked together (e.g. a filter order).

        Parameters
        ----------
        drive : Drive
            A drive of this kind.
        """
        inner = _implemented(drive).drive
        return (inner.batch_type, *inner.batch_type.group(inner))

    @classmethod
    def stack(cls, drives: Sequence[Drive], stages: Sequence[StageParameters]) -> ImplementedBatch:
        """N drives of this kind, each resolved on its own stage, as one batch.

        Parameters
        ----------
        drives : sequence of Drive
            The drives, all of this kind (and of one :meth:`group`).
        stages : sequence of StageParameters
            One stage per drive (SI units): names and default cutoffs are taken from it.
        """
        inner = [_implemented(d).drive for d in drives]
        kinds = {d.batch_type for d in inner}
        if len(kinds) != 1:
            raise InputError("a batch of implemented drives must implement drives of one kind")
        models = [_implemented(d).model for d in drives]
        return ImplementedBatch(kinds.pop().stack(inner, models), stacked(models))

    def select(self, index: slice | NDArray[np.int64]) -> ImplementedBatch:
        return ImplementedBatch(self.inner.select(index),
                                {k: v[index] for k, v in self.model.items()})

    def split(self, stage: Mapping[str, FloatArray]) -> StateSpace:
        return self.inner.split(self.model)


ImplementedDrive.batch_type = ImplementedBatch


def _implemented(drive: Drive) -> ImplementedDrive:
    if not isinstance(drive, ImplementedDrive):
        raise InputError(f"a batch of implemented drives cannot take the drive {drive.label}")
    return drive


def implemented(drive: Drive, nominal: StageParameters) -> ImplementedDrive:
    """``drive`` resolved on the nominal model and implemented from it.

    Parameters
    ----------
    drive : Drive
        The drive as tuned.
    nominal : StageParameters
        The nominal model, SI units.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> implemented(Hybrid(), StageParameters()).label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    if isinstance(drive, ImplementedDrive):
        return drive
    return ImplementedDrive(drive.resolved(nominal), nominal)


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


@dataclass(frozen=True)
class StepPeaks:
    """The step test of one drive on N true stages (arrays of length N; NaN where unstable).

    Attributes
    ----------
    stable : ndarray of bool
    theta_urad : ndarray
        Peak |θ_y error|, µrad.
    force_n : ndarray, shape (N, 2)
        Peak |f_x1| and |f_x2|, N.
    """

    stable: BoolArray
    theta_urad: FloatArray
    force_n: FloatArray

    @property
    def objective(self) -> FloatArray:
        """The peak θ_y error with an unstable loop as +inf."""
        return np.where(self.stable, self.theta_urad, np.inf)


def _sampled_plants(stages: Sequence[StageParameters], dt: float) -> StateSpace:
    """Zero-order-hold plants of many stages at once."""
    return _sampled_plants_of(stacked(stages), dt)


def _sampled_plants_of(arrays: Mapping[str, FloatArray], dt: float) -> StateSpace:
    """Zero-order-hold plants of the stages given as arrays (every Table I name)."""
    plants = zoh(plant_system(arrays), dt)
    n = plants.A.shape[0]
    return StateSpace(plants.A, plants.B, plants.C, np.zeros((n, 2, 3)), dt=dt)


_CONTROLLERS_KEPT = 256
"""Controllers a :class:`StepTester` keeps (a few kB each): the drives of a worst-case search
are met again and again, a design search's mostly once."""


class StepTester:
    """The sampled step test of drives on true stages, batched; designed on ``nominal``.

    The controllers are designed once on the nominal model; the sampled plants
    of the true stages are computed once per stage and kept, so testing many
    drives on the same stages (the robust design) costs only the loop algebra
    and the recursion.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> nominal = StageParameters()
    >>> tester = StepTester(nominal)
    >>> peaks = tester.run(Hybrid(), [nominal, nominal.replace(L_g2=-0.06)])
    >>> peaks.stable.tolist(), np.round(peaks.theta_urad, 1).tolist()
    ([True, True], [15.1, 32.1])
    """

    def __init__(self, nominal: StageParameters, settings: EvaluationSettings | None = None,
                 controllers: tuple[RationalController, RationalController] | None = None
                 ) -> None:
        self.nominal = nominal
        self.settings = settings or EvaluationSettings()
        self.controllers = controllers or design_axis_controllers(
            nominal, pole_hz=self.settings.loop.pole_hz,
            nominal_model=self.settings.loop.nominal_model)
        self.dt = 1.0 / self.settings.sample_rate_hz
        # c1 and c2 mapped once (as sampled_parts does: Tustin, unless already sampled at
        # the loop's rate); sampled_parts would map them again for every drive
        self._sampled_controllers = (
            sampled_part(controller_system(self.controllers[0], name="c1"), "c1", self.dt),
            sampled_part(controller_system(self.controllers[1], name="c2"), "c2", self.dt))
        self._plant_cache: dict[StageParameters, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._controller_cache: dict[Drive, StateSpace] = {}
        self.n_loops = 0

    def plants(self, stages: Sequence[StageParameters]) -> StateSpace:
        """The sampled plants of ``stages`` (cached per stage).

        Parameters
        ----------
        stages : sequence of StageParameters
            The true stages, SI units.
        """
        missing = [p for p in dict.fromkeys(stages) if p not in self._plant_cache]
        if missing:
            new = _sampled_plants(missing, self.dt)
            for i, p in enumerate(missing):
                self._plant_cache[p] = (new.A[i], new.B[i], new.C[i])
        if not stages:
            return StateSpace(np.zeros((0, 4, 4)), np.zeros((0, 4, 3)), np.zeros((0, 2, 4)),
                              np.zeros((0, 2, 3)), dt=self.dt)
        a, b, c = (np.stack(m) for m in zip(*(self._plant_cache[p] for p in stages),
                                             strict=True))
        return StateSpace(a, b, c, np.zeros((len(stages), 2, 3)), dt=self.dt)

    def controller(self, drive: Drive) -> StateSpace:
        """``K: (e_x, e_θ, …) → (f_x1, f_x2, τ_y)`` of the drive on the nominal model, by Tustin.

        Parameters
        ----------
        drive : Drive
            The drive, resolved on and implemented from the nominal model.
        """
        try:  # the worst-case search tests one drive many times: its K is built once
            return self._controller_cache[drive]
        except KeyError:
            pass
        except TypeError:  # a drive that cannot be hashed is built every time
            return self._controller_of(drive)
        if len(self._controller_cache) >= _CONTROLLERS_KEPT:  # the oldest goes
            del self._controller_cache[next(iter(self._controller_cache))]
        k = self._controller_cache[drive] = self._controller_of(drive)
        return k

    def _controller_of(self, drive: Drive) -> StateSpace:
        # sampled_parts(c1, c2, split, rate) with c1, c2 mapped once: the same numbers
        split = implemented(drive, self.nominal).split(self.nominal)
        return wire_controller(*self._sampled_controllers, tustin(split, self.dt),
                               self.settings.loop.delay_samples)

    def run(
        self,
        drive: Drive,
        stages: Sequence[StageParameters] | StateSpace,
        forces: bool = False,
    ) -> StepPeaks:
        """The step test of ``drive`` (implemented on the nominal model) on each true stage.

        ``forces=False`` skips the motor forces (they are NaN): the worst-case
        search needs only the θ_y error, and it is three times cheaper.

        Parameters
        ----------
        drive : Drive
            The drive, resolved on and implemented from the nominal model.
        stages : sequence of StageParameters or StateSpace
            The true stages, or their sampled plants from :meth:`plants`.
        forces : bool, optional
            Whether to compute the motor forces too (default no).
        """
        plants = stages if isinstance(stages, StateSpace) else self.plants(stages)
        k = self.controller(drive)
        n = plants.A.shape[0]
        stable = np.zeros(n, dtype=bool)
        theta = np.full(n, np.nan)
        force = np.full((n, 2), np.nan)
        for start in range(0, n, _CHUNK):
            sl = slice(start, min(n, start + _CHUNK))
            stable[sl], theta[sl], f = _step_peaks(plants[sl], k, self.settings, forces)
            if forces:
                force[sl] = f
        self.n_loops += n
        return StepPeaks(stable, theta, force)


def _step_peaks(
    plants: StateSpace, k: StateSpace, settings: EvaluationSettings, forces: bool
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Close the loop of each plant with the one controller ``K`` and run the step test.

    The loops are :func:`~stagedecouple.loop.closed.close_loop` of the stacked
    plants and ``K`` broadcast over them; the recursion is
    :func:`~stagedecouple.loop.timeresp.step_peaks` (θ_y* = 0, x* steps; the signals not kept).
    """
    n = plants.A.shape[0]
    loops = close_loop(plants, k)
    names = ("e_theta", "f_x1", "f_x2") if forces else ("e_theta",)
    peaks, ok = step_peaks(loops, settings.test.step_m, settings.test.duration_s,
                           output_rate_hz=settings.sample_rate_hz, outputs=names)
    theta = peaks["e_theta"] * 1e6
    force = (np.stack([peaks["f_x1"], peaks["f_x2"]], axis=1) if forces
             else np.full((n, 2), np.nan))
    return ok, theta, force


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
        The drive as implemented (:class:`ImplementedDrive` on the nominal model).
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
                plants = _sampled_plants_of({k: v[ok] for k, v in arrays.items()},
                                            self.tester.dt)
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
        Resolved on and implemented from ``nominal`` (:func:`implemented`).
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

    An :class:`ImplementedDrive` has one ratio a(s) whatever the stage, so every stage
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
    s = np.asarray(2j * np.pi * f, dtype=complex)
    ratio = drive.ratio(drive.model, s)
    for start in range(0, len(stages), _CHUNK):
        chunk = stages[start:start + _CHUNK]
        arrays = stacked(chunk)
        comp = compliance(arrays, s)  # [n, 2, 2, F]
        low, high = arrays["L_fx2"][:, None], arrays["L_fx1"][:, None]
        height = low + ratio[None, :] * (high - low)
        g21 = height * comp[:, 1, 1, :] + comp[:, 1, 0, :]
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
    tester = tester or StepTester(nominal, cfg)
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
