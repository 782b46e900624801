"""The sampled step test of drives on many true stages, batched.

A drive is implemented on the nominal model
(:class:`~stagedecouple.drive.implemented.ImplementedDrive`), the controllers are
designed on it, and the loop runs on each true stage. :class:`StepTester` closes many such
sampled loops as stacked arrays: the true stages' zero-order-hold plants (cached per
stage), one nominal controller block ``K`` broadcast over them
(:func:`~stagedecouple.loop.closed.wire_controller`, the one loop assembly; ``K`` cached
per drive), closed by :func:`~stagedecouple.loop.closed.close_loop`; the peaks come from
:func:`~stagedecouple.loop.timeresp.step_peaks` (the compiled step-test kernel, about
20 µs a loop). It takes loop-layer values only (:class:`~stagedecouple.loop.settings.LoopSettings`,
:class:`~stagedecouple.loop.settings.StepTest`); the robustness and adaptive studies build on
it (:mod:`stagedecouple.studies.robust`, :mod:`stagedecouple.studies.adaptive_uncertainty`).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from stagedecouple._cache import BoundedCache
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive.base import Drive
from stagedecouple.drive.implemented import implemented
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import (
    RationalController,
    close_loop,
    controller_system,
    sampled_part,
    wire_controller,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import step_peaks
from stagedecouple.model.lti import StateSpace, tustin, zoh
from stagedecouple.model.parameters import StageParameters, stacked
from stagedecouple.model.plant import plant_system

__all__ = ["StepPeaks", "StepTester"]

_CHUNK = 256  # loops per batch of the step recursion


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

    Parameters
    ----------
    nominal : StageParameters
        The model the controllers are designed on and the drives implemented from, SI units.
    loop : LoopSettings, optional
        The sampled loop: its rate (Hz), the poles (Hz) and axis models of the controllers,
        the computation delay (samples); the default 10 kHz loop by default.
    test : StepTest, optional
        The step in x* (m) and the length of the test (s).
    controllers : (c1, c2), optional
        The controllers, instead of those designed on ``nominal``.

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> nominal = StageParameters()
    >>> tester = StepTester(nominal)
    >>> peaks = tester.run(Hybrid(), [nominal, nominal.replace(L_g2=-0.06)])
    >>> peaks.stable.tolist(), np.round(peaks.theta_urad, 1).tolist()
    ([True, True], [15.1, 32.1])
    """

    def __init__(self, nominal: StageParameters, *, loop: LoopSettings = LoopSettings(),
                 test: StepTest = StepTest(),
                 controllers: tuple[RationalController, RationalController] | None = None
                 ) -> None:
        if loop.sample_rate_hz is None:
            raise InputError("the step tester runs the sampled loop (give a sample rate)")
        self.nominal = nominal
        self.loop = loop
        self.test = test
        self.controllers = controllers or design_axis_controllers(
            nominal, pole_hz=loop.pole_hz, nominal_model=loop.nominal_model)
        self.sample_rate_hz = loop.sample_rate_hz
        self.dt = 1.0 / self.sample_rate_hz
        # c1 and c2 mapped once (as sampled_parts does: Tustin, unless already sampled at
        # the loop's rate); sampled_parts would map them again for every drive
        self._sampled_controllers = (
            sampled_part(controller_system(self.controllers[0], name="c1"), "c1", self.dt),
            sampled_part(controller_system(self.controllers[1], name="c2"), "c2", self.dt))
        self._plant_cache: dict[StageParameters, tuple[FloatArray, FloatArray, FloatArray]] = {}
        self._controller_cache: BoundedCache[Drive, StateSpace] = BoundedCache(
            _CONTROLLERS_KEPT)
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

    def plants_of(self, arrays: Mapping[str, FloatArray]) -> StateSpace:
        """The sampled plants of stages given as arrays (not cached).

        For stages met once (the points of a worst-case search): no
        :class:`~stagedecouple.model.parameters.StageParameters` is built.

        Parameters
        ----------
        arrays : mapping of str to ndarray
            Every Table I name, shape (N,), SI units.

        Examples
        --------
        >>> from stagedecouple.model.parameters import stacked
        >>> p = StageParameters()
        >>> StepTester(p).plants_of(stacked([p, p])).A.shape
        (2, 4, 4)
        """
        return _sampled_plants_of(arrays, self.dt)

    def controller(self, drive: Drive) -> StateSpace:
        """``K: (e_x, e_θ, …) → (f_x1, f_x2, τ_y)`` of the drive on the nominal model, by Tustin.

        Parameters
        ----------
        drive : Drive
            The drive, resolved on and implemented from the nominal model.
        """
        try:  # the worst-case search tests one drive many times: its K is built once
            k = self._controller_cache.get(drive)
        except TypeError:  # a drive that cannot be hashed is built every time
            return self._controller_of(drive)
        if k is None:
            k = self._controller_cache.put(drive, self._controller_of(drive))
        return k

    def _controller_of(self, drive: Drive) -> StateSpace:
        # sampled_parts(c1, c2, split, rate) with c1, c2 mapped once: the same numbers
        split = implemented(drive, self.nominal).split(self.nominal)
        return wire_controller(*self._sampled_controllers, tustin(split, self.dt),
                               self.loop.delay_samples)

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
            stable[sl], theta[sl], f = _step_peaks(plants[sl], k, self.test,
                                                   self.sample_rate_hz, forces)
            if forces:
                force[sl] = f
        self.n_loops += n
        return StepPeaks(stable, theta, force)


def _step_peaks(
    plants: StateSpace, k: StateSpace, test: StepTest, sample_rate_hz: float, forces: bool
) -> tuple[BoolArray, FloatArray, FloatArray]:
    """Close the loop of each plant with the one controller ``K`` and run the step test.

    The loops are :func:`~stagedecouple.loop.closed.close_loop` of the stacked
    plants and ``K`` broadcast over them; the recursion is
    :func:`~stagedecouple.loop.timeresp.step_peaks` (θ_y* = 0, x* steps; the signals not kept).
    """
    n = plants.A.shape[0]
    loops = close_loop(plants, k)
    names = ("e_theta", "f_x1", "f_x2") if forces else ("e_theta",)
    peaks, ok = step_peaks(loops, test.step_m, test.duration_s,
                           output_rate_hz=sample_rate_hz, outputs=names)
    theta = peaks["e_theta"] * 1e6
    force = (np.stack([peaks["f_x1"], peaks["f_x2"]], axis=1) if forces
             else np.full((n, 2), np.nan))
    return ok, theta, force
