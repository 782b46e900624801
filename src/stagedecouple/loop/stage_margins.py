r"""Margins per loop of a stage model's decentralized loop: one loop broken, the others closed.

The loop of :mod:`stagedecouple.loop.stage_loop` closes one SISO controller ``c_k`` a task
axis. Its loop gain on axis ``k`` is the standard MIMO "loop at a time" gain: the loop
broken at ``c_k``'s output (the wrench entry ``w_k``), every other loop closed,

    L_k = c_k · P_k,   P_k = the plant w_k → a_k with the other controllers in place,

built from the loop itself (:func:`loop_gain`: the loop of
:func:`~stagedecouple.loop.stage_loop.stage_loop` with ``c_k = 0``, whose transfer
``d_{w_k} → e_{a_k}`` is ``−P_k``, in series with ``c_k``), so the thrust distribution, the
sampling (Tustin controllers and distribution, ZOH plant) and the computation delay are
those the step test runs. With ``others="open"`` every other controller is zero too:
``L_k = c_k G_kk``, the convention of the 2-DOF margins of :mod:`stagedecouple.loop.margins`
(``L_x = g11 c1``, each loop with the other open, as the controllers were designed); for the
symmetric stage of Table I (:func:`~stagedecouple.model.rigid_file.symmetric_stage`) the x
and theta_y loops then give the 2-DOF margins, and with the other loops closed they do too
under the exact drive in continuous time (``g21 = 0``, so
``g11 − g12 c2 g21/(1 + c2 g22) = g11``; sampled, the ZOH plant under the Tustin
distribution leaves a small coupling).

The margins (gain, phase, modulus ``min |1 + L|``, crossovers in Hz) are
:class:`~stagedecouple.loop.margins.Margins`: of a continuous ``L_k``
:func:`~stagedecouple.loop.margins.margins_from_state_space`, of a sampled one
:func:`~stagedecouple.loop.margins.margins_from_sampled` up to Nyquist. :func:`stage_margins`
evaluates each ``L_k`` from the parts as the loop runs them, ``c_k [(I + G C₀)⁻¹ G]_kk`` with
``G`` the task plant and ``C₀`` the other controllers (a few small solves a frequency, shared
by the six axes, instead of one of the whole loop's 30–40 states); the tests hold it to the
margins of :func:`loop_gain`'s realization.

A loop designed on one stage and run on another (``--plant``): :func:`plant_stage_loop`,
the controllers, the thrust distribution and the pose map of the design stage, the plant of
the true one (:class:`OnPlant`).

Examples
--------
>>> from stagedecouple.drive.virtual_point import HybridPointDrive, distribution_system
>>> from stagedecouple.model.rigid_file import example_stage
>>> st = example_stage()
>>> m = stage_margins(st, distribution_system(st, HybridPointDrive()))
>>> sorted(m) == sorted(a.name for a in st.axes), m["x"].method
(True, 'sampled')
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from stagedecouple._cache import BoundedCache
from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import ControllerLike, controller_system
from stagedecouple.loop.margins import Margins, margins_from_sampled, margins_from_state_space
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.loop.stage_loop import (
    StageLoop,
    axis_controllers,
    loop_controllers,
    sampled_loop_parts,
    stage_loop,
)
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.protocol import Signal, StageModel, signal_names

__all__ = ["OTHERS", "DiskMargin", "OnPlant", "axis_loop_gains", "loop_gain",
           "plant_stage_loop", "stage_disk_margins", "stage_loop_margins", "stage_margins"]

OTHERS = ("closed", "open")
"""What the other loops do while one is broken: ``closed`` (loop at a time), ``open``."""

Others = Literal["closed", "open"]

_ZERO = StateSpace(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), np.zeros((1, 1)))
"""The controller of a broken (or open) loop: no state, zero gain."""


@dataclass(frozen=True)
class OnPlant:
    """A stage model designed on ``nominal`` and run on ``true``: the signals and the pose
    map (the controller's software) of the design stage, the plant of the true one.

    Parameters
    ----------
    nominal : StageModel
        The design stage: its signals and its pose map.
    true : StageModel
        The true stage: its plant (actuators → sensors). Its actuators, sensors and axes
        must be the design stage's, by name and in order.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> OnPlant(st, st).plant().n_states == st.plant().n_states
    True
    """

    nominal: StageModel
    true: StageModel

    def __post_init__(self) -> None:
        for what in ("actuators", "sensors", "axes"):
            mine = signal_names(getattr(self.nominal, what))
            theirs = signal_names(getattr(self.true, what))
            if mine != theirs:
                raise InputError(f"the true stage's {what} ({', '.join(theirs)}) are not the "
                                 f"design stage's ({', '.join(mine)})")

    @property
    def actuators(self) -> tuple[Signal, ...]:
        """The design stage's actuators."""
        return tuple(self.nominal.actuators)

    @property
    def sensors(self) -> tuple[Signal, ...]:
        """The design stage's sensors."""
        return tuple(self.nominal.sensors)

    @property
    def axes(self) -> tuple[Signal, ...]:
        """The design stage's task axes."""
        return tuple(self.nominal.axes)

    @property
    def wrench(self) -> tuple[Signal, ...]:
        """The design stage's virtual wrench."""
        return tuple(self.nominal.wrench)

    def plant(self) -> StateSpace:
        """The true stage's plant (actuators → sensors), named as the design stage's."""
        true = self.true.plant()
        return true.with_signals(signal_names(self.actuators), signal_names(self.sensors),
                                 true.states)

    def pose_map(self) -> FloatArray:
        """The design stage's pose map (sensors → task axes)."""
        return np.asarray(self.nominal.pose_map(), dtype=float)


def plant_stage_loop(nominal: StageModel, distribution: StateSpace, *,
                     plant: StageModel | None = None,
                     controllers: Sequence[ControllerLike] | None = None,
                     loop: LoopSettings = LoopSettings()) -> StageLoop:
    """The loop designed on ``nominal`` (controllers, thrust distribution, pose map), run on
    ``plant``: :func:`~stagedecouple.loop.stage_loop.stage_loop` of :class:`OnPlant`.

    Parameters
    ----------
    nominal : StageModel
        The design stage (``nominal_axes`` for the default controllers).
    distribution : StateSpace
        The thrust distribution designed on ``nominal`` (the wrench → the actuators).
    plant : StageModel, optional
        The true stage (same actuator, sensor and axis names); default ``nominal``, which
        gives :func:`~stagedecouple.loop.stage_loop.stage_loop` itself.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default
        :func:`~stagedecouple.loop.stage_loop.axis_controllers` of ``nominal``.
    loop : LoopSettings
        Pole frequency (Hz) and nominal model, sample rate (Hz), delay (samples).

    Examples
    --------
    >>> from dataclasses import replace
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> heavy = replace(st, mass_kg=1.3 * st.mass_kg)
    >>> plant_stage_loop(st, distribution_system(st, PointDrive("cog")), plant=heavy)
    StageLoop(OnPlant, sampled at 10000 Hz, 24 states)
    """
    if controllers is None:
        controllers = axis_controllers(nominal, loop)
    model: StageModel = nominal if plant is None or plant is nominal else OnPlant(nominal, plant)
    return stage_loop(model, distribution, controllers=controllers, loop=loop)


def _others(others: str) -> Others:
    if others not in OTHERS:
        raise InputError(f"others must be one of {', '.join(OTHERS)}, got {others!r}")
    return "closed" if others == "closed" else "open"


def _series(first: StateSpace, second: StateSpace) -> StateSpace:
    """``second · first`` of two SISO systems at one ``dt``: ``u → first → second``."""
    n1, n2 = first.n_states, second.n_states
    a = np.zeros((n1 + n2, n1 + n2))
    a[:n1, :n1] = first.A
    a[n1:, :n1] = second.B @ first.C
    a[n1:, n1:] = second.A
    b = np.concatenate([first.B, second.B @ first.D], axis=0)
    c = np.concatenate([second.D @ first.C, second.C], axis=1)
    return StateSpace(a, b, c, second.D @ first.D, dt=first.dt)


@dataclass(frozen=True)
class _ComposedLoop(StateSpace):
    """A loop gain ``L_k`` (its realization: poles, size) that :meth:`evaluate` computes from its
    parts, ``L_k = c_k [(I + G C₀)⁻¹ G]_kk`` with ``G = P_map plant z^-N T`` (6×6) and
    ``C₀ = diag(c)`` without ``c_k`` (and without the others when they are open): a few
    small solves a point instead of one of the whole loop's ~30-40 states."""

    parts: tuple[Any, ...] = ()

    def evaluate(self, points: ArrayLike) -> ComplexArray:
        """``L_k(λ)`` at complex points λ (s in rad/s, or z), ``[1, 1, K]``.

        Parameters
        ----------
        points : array_like of complex, shape (K,)
            The points λ.
        """
        lam = np.atleast_1d(np.asarray(points, dtype=complex))
        plant, distribution, delay, controllers, pose, k, mode, cache = self.parts
        if lam.size == 0:
            return np.zeros((1, 1, 0), dtype=complex)
        key = lam.tobytes()
        kept = cache.get(key)
        if kept is None:  # the grid is every axis's: G and c once
            gp = np.moveaxis(plant.evaluate(lam), -1, 0)                 # [K, sensors, act]
            gt = np.moveaxis(distribution.evaluate(lam), -1, 0)          # [K, act, wrench]
            g = pose @ gp @ gt                                           # [K, axes, wrench]
            if delay:
                g = g * lam[:, None, None] ** -delay
            c = np.diagonal(controllers.evaluate(lam), axis1=0, axis2=1)  # [K, axes]
            kept = cache.put(key, (g, c))
        g, c = kept
        c = c.copy()
        ck = c[:, k].copy()
        c[:, k] = 0.0
        if mode == "open":
            c[:] = 0.0
        eye = np.eye(g.shape[-1])
        p = np.linalg.solve(eye + g * c[:, None, :], g)                         # [K, a, w]
        return np.asarray((ck * p[:, k, k])[None, None, :], dtype=complex)

    def poles(self) -> NDArray[np.complex128]:
        """The poles of the parts (every axis's: one grid for all of them)."""
        plant, distribution, _, controllers, *_ = self.parts
        return np.concatenate([s.poles() for s in (plant, distribution, controllers)])


def _block_diagonal(parts: Sequence[StateSpace]) -> StateSpace:
    """SISO systems at one ``dt`` side by side: input ``k`` → output ``k`` through ``parts[k]``."""
    n = [p.n_states for p in parts]
    at = np.concatenate([[0], np.cumsum(n)]).astype(int)
    a = np.zeros((at[-1], at[-1]))
    b = np.zeros((at[-1], len(parts)))
    c = np.zeros((len(parts), at[-1]))
    d = np.zeros((len(parts), len(parts)))
    for k, p in enumerate(parts):
        a[at[k]:at[k + 1], at[k]:at[k + 1]] = p.A
        b[at[k]:at[k + 1], k] = p.B[:, 0]
        c[k, at[k]:at[k + 1]] = p.C[0]
        d[k, k] = p.D[0, 0]
    return StateSpace(a, b, c, d, dt=parts[0].dt if parts else None)


def loop_gain(nominal: StageModel, distribution: StateSpace, axis: str, *,
              plant: StageModel | None = None,
              controllers: Sequence[ControllerLike] | None = None,
              loop: LoopSettings = LoopSettings(), others: str = "closed") -> StateSpace:
    """One task axis's loop gain ``L_k = c_k P_k``: the loop broken at ``c_k``'s output.

    ``P_k`` is the transfer ``w_k → a_k`` of the loop with ``c_k = 0`` (the other
    controllers in place for ``others="closed"``, zero for ``"open"``), read as
    ``−(d_{w_k} → e_{a_k})`` from that loop; ``c_k`` as the loop runs it (sampled by Tustin
    in a sampled loop). Not minimal: it carries the states of the whole loop.

    Parameters
    ----------
    nominal : StageModel
        The design stage.
    distribution : StateSpace
        The continuous thrust distribution (the wrench → the actuators).
    axis : str
        The task axis (``x`` … ``theta_z``).
    plant : StageModel, optional
        The true stage (:func:`plant_stage_loop`); default ``nominal``.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default the designed ones of ``nominal``.
    loop : LoopSettings
        The loop (continuous, or sampled with its delay).
    others : {"closed", "open"}
        The other loops closed (loop at a time, the default) or open.

    Returns
    -------
    StateSpace
        SISO, continuous or sampled as the loop: the wrench entry injected (N or N·m) →
        the wrench entry that comes back, with the sign of negative feedback (``L``).

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.loop.settings import CONTINUOUS
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> lx = loop_gain(st, distribution_system(st, PointDrive("cog")), "x", loop=CONTINUOUS)
    >>> lx.D.shape, lx.dt
    ((1, 1), None)
    """
    mode = _others(others)
    model = nominal if plant is None else plant
    axes = signal_names(nominal.axes)
    if axis not in axes:
        raise InputError(f"axis must be one of {', '.join(axes)}, got {axis!r}")
    if controllers is None:
        controllers = axis_controllers(nominal, loop)
    k = axes.index(axis)
    rate = loop.sample_rate_hz
    own = loop_controllers(nominal, controllers, None if rate is None else 1.0 / rate)[k]
    broken = [_ZERO if (j == k or mode == "open") else c for j, c in enumerate(controllers)]
    sl = plant_stage_loop(nominal, distribution, plant=model, controllers=broken, loop=loop)
    system = sl.disturbed
    w = signal_names(nominal.wrench)[k]
    row, col = system.outputs.index(f"e_{axis}"), system.inputs.index(f"d_{w}")
    minus_p = StateSpace(system.A, system.B[:, col:col + 1], -system.C[row:row + 1],
                         -system.D[row:row + 1, col:col + 1], dt=system.dt)
    return _series(minus_p, own)


def axis_loop_gains(nominal: StageModel, distribution: StateSpace, *,
                    plant: StageModel | None = None,
                    controllers: Sequence[ControllerLike] | None = None,
                    loop: LoopSettings = LoopSettings(),
                    others: str = "closed") -> dict[str, StateSpace]:
    """:func:`loop_gain` of every task axis, by axis name.

    Parameters
    ----------
    nominal : StageModel
        The design stage.
    distribution : StateSpace
        The continuous thrust distribution (the wrench → the actuators).
    plant : StageModel, optional
        The true stage; default ``nominal``.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default the designed ones of ``nominal``.
    loop : LoopSettings
        The loop.
    others : {"closed", "open"}
        The other loops closed (the default) or open.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import ExactPointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> list(axis_loop_gains(st, distribution_system(st, ExactPointDrive())))[:3]
    ['x', 'y', 'z']
    """
    if controllers is None:
        controllers = axis_controllers(nominal, loop)
    return {a: loop_gain(nominal, distribution, a, plant=plant, controllers=controllers,
                         loop=loop, others=others) for a in signal_names(nominal.axes)}


def stage_margins(nominal: StageModel, distribution: StateSpace, *,
                  plant: StageModel | None = None,
                  controllers: Sequence[ControllerLike] | None = None,
                  loop: LoopSettings = LoopSettings(),
                  others: str = "closed") -> dict[str, Margins]:
    """The margins of every task axis's loop gain (:func:`axis_loop_gains`), by axis name.

    Continuous loop gains by :func:`~stagedecouple.loop.margins.margins_from_state_space`,
    sampled ones by :func:`~stagedecouple.loop.margins.margins_from_sampled`.

    Parameters
    ----------
    nominal : StageModel
        The design stage.
    distribution : StateSpace
        The continuous thrust distribution (the wrench → the actuators).
    plant : StageModel, optional
        The true stage; default ``nominal``.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default the designed ones of ``nominal``.
    loop : LoopSettings
        The loop.
    others : {"closed", "open"}
        The other loops closed (loop at a time, the default) or open.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.loop.settings import CONTINUOUS
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> m = stage_margins(st, distribution_system(st, PointDrive("cog")), loop=CONTINUOUS)
    >>> m["z"].method, m["z"].phase_margin_deg > 30.0
    ('state_space', True)
    """
    return {a: m for a, (m, _) in _margins(nominal, distribution, plant=plant,
                                           controllers=controllers, loop=loop,
                                           others=others).items()}


@dataclass(frozen=True)
class DiskMargin:
    """The balanced disk margin of a SISO loop gain ``L`` (skew 0).

    ``α = 1/max_ω |(S − T)/2| = 2/max_ω |(1 − L)/(1 + L)|``: the loop stays stable for any
    gain and phase change ``(1 + α δ/2)/(1 − α δ/2)``, ``|δ| ≤ 1``, at every frequency at
    once, so for a gain in ``[(2 − α)/(2 + α), (2 + α)/(2 − α)]`` with no phase change and a
    phase change up to ``±2 atan(α/2)`` with no gain change (:func:`control.disk_margins`).

    Attributes
    ----------
    disk_margin : float
        ``α`` (dimensionless).
    gain_margin : float
        ``(2 + α)/(2 − α)``, a ratio (``inf`` for ``α ≥ 2``).
    phase_margin_deg : float
        ``2 atan(α/2)``, degrees.
    frequency_hz : float
        Where ``|(1 − L)/(1 + L)|`` peaks, Hz.
    """

    disk_margin: float
    gain_margin: float
    phase_margin_deg: float
    frequency_hz: float

    def to_dict(self) -> dict[str, Any]:
        """The JSON keys ``disk_margin``, ``disk_gain_margin``, ``disk_phase_margin_deg``,
        ``disk_margin_hz`` (non-finite values ``None``).

        Examples
        --------
        >>> DiskMargin(0.5, 5.0 / 3.0, 28.07, 12.0).to_dict()["disk_gain_margin"]
        1.6666666666666667
        """
        from stagedecouple.io.tables import json_float

        return {"disk_margin": json_float(self.disk_margin),
                "disk_gain_margin": json_float(self.gain_margin),
                "disk_phase_margin_deg": json_float(self.phase_margin_deg),
                "disk_margin_hz": json_float(self.frequency_hz)}


def _disk_margins(gains: Sequence[StateSpace], grids: Sequence[FloatArray]
                  ) -> list[DiskMargin]:
    """The disk margin of each of ``gains`` from its grid (Hz), its peak refined by golden
    section between the grid's neighbours; the searches run side by side, each step's points
    of every gain in one evaluation (the loop gains of one loop share their parts, so
    :class:`_ComposedLoop` evaluates them once a step: the same numbers as one search a
    gain, a sixth of the evaluations)."""

    def one(gain: StateSpace, x: FloatArray) -> FloatArray:
        """``|(1 − L)/(1 + L)|`` of a gain at the points ``x`` (Hz)."""
        lam = 2j * np.pi * x if gain.dt is None else np.exp(2j * np.pi * x * gain.dt)
        loop = gain.evaluate(lam)[0, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = np.asarray(np.abs((1.0 - loop) / (1.0 + loop)), dtype=float)
        return np.where(np.isinf(loop), 1.0, ratio)  # |L| → ∞: the ratio's limit, 1

    def balanced(x: FloatArray) -> FloatArray:
        """Every gain ``k`` at every point ``x`` (Hz), ``[k, x]``."""
        return np.asarray([one(gain, x) for gain in gains], dtype=float)

    n = len(gains)
    if n == 0:
        return []
    peaks, ats, lo, hi = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    for j, (gain, f) in enumerate(zip(gains, grids, strict=True)):
        values = one(gain, f)
        k = int(np.argmax(np.where(np.isnan(values), np.inf, values)))
        lo[j], hi[j] = np.log(f[max(k - 1, 0)]), np.log(f[min(k + 1, f.size - 1)])
        peaks[j], ats[j] = float(values[k]), float(f[k])
    r = (np.sqrt(5.0) - 1.0) / 2.0
    for _ in range(40):  # maximize in log f
        c, d = hi - r * (hi - lo), lo + r * (hi - lo)
        both = balanced(np.exp(np.concatenate([c, d])))
        idx = np.arange(n)
        vc, vd = both[idx, idx], both[idx, n + idx]
        right = vc > vd
        hi = np.where(right, d, hi)
        lo = np.where(right, lo, c)
        for v, x in ((vc, c), (vd, d)):
            better = v > peaks
            peaks = np.where(better, v, peaks)
            ats = np.where(better, np.exp(x), ats)
    out = []
    for peak, at in zip(peaks, ats, strict=True):
        # a NaN loop gain at the worst point leaves the margin unknown (NaN), never ∞
        alpha = 2.0 / peak if peak > 0.0 else (np.inf if peak == 0.0 else np.nan)
        gm = (2.0 + alpha) / (2.0 - alpha) if alpha < 2.0 else (
            np.nan if np.isnan(alpha) else np.inf)
        out.append(DiskMargin(float(alpha), float(gm),
                              float(np.degrees(2.0 * np.arctan(alpha / 2.0))), float(at)))
    return out


def _grid(gain: StateSpace) -> FloatArray:
    """The grid of the margins (Hz): up to Nyquist (sampled), or three decades beyond the
    poles (continuous), as :func:`~stagedecouple.loop.margins.margins_from_sampled` and
    :func:`~stagedecouple.loop.margins.margins_from_state_space` take it."""
    points = 4000
    if gain.dt is not None:
        nyquist = 0.5 / gain.dt
        f = nyquist * np.logspace(-7, 0.0, points)
        f[-1] = nyquist
        return np.asarray(f, dtype=float)
    mags = np.abs(gain.poles()) / (2.0 * np.pi)
    mags = mags[mags > 1e-12 * max(1.0, float(mags.max(initial=0.0)))]
    lo, hi = (float(mags.min()), float(mags.max())) if mags.size else (1.0, 1.0)
    return np.asarray(np.geomspace(lo * 1e-3, hi * 1e3, points), dtype=float)


def _margins(nominal: StageModel, distribution: StateSpace, *, plant: StageModel | None,
             controllers: Sequence[ControllerLike] | None, loop: LoopSettings,
             others: str) -> dict[str, tuple[Margins, DiskMargin]]:
    """Each axis's margins and disk margin, from its loop gain evaluated from the parts."""
    mode = _others(others)
    if controllers is None:
        controllers = axis_controllers(nominal, loop)
    gains = axis_loop_gains(nominal, distribution, plant=plant, controllers=controllers,
                            loop=loop, others=mode)
    true, sampled, parts = sampled_loop_parts(nominal if plant is None else plant,
                                              distribution, controllers, loop)
    delay = 0 if loop.sample_rate_hz is None else loop.delay_samples
    pose = np.asarray(nominal.pose_map(), dtype=float)
    block = _block_diagonal(parts)
    margins, composed = {}, []
    cache: BoundedCache[bytes, tuple[ComplexArray, ComplexArray]] = BoundedCache(5)
    for k, (a, g) in enumerate(gains.items()):
        composed.append(_ComposedLoop(g.A, g.B, g.C, g.D, dt=g.dt,
                                      parts=(true, sampled, delay, block, pose, k, mode, cache)))
        margins[a] = (margins_from_state_space(composed[-1]) if g.dt is None
                      else margins_from_sampled(composed[-1]))
    disks = _disk_margins(composed, [_grid(c) for c in composed])
    return {a: (m, d) for (a, m), d in zip(margins.items(), disks, strict=True)}


def stage_disk_margins(nominal: StageModel, distribution: StateSpace, *,
                       plant: StageModel | None = None,
                       controllers: Sequence[ControllerLike] | None = None,
                       loop: LoopSettings = LoopSettings(),
                       others: str = "closed") -> dict[str, DiskMargin]:
    """The balanced disk margin of every task axis's loop gain (:func:`axis_loop_gains`).

    Parameters
    ----------
    nominal : StageModel
        The design stage.
    distribution : StateSpace
        The continuous thrust distribution (the wrench → the actuators).
    plant : StageModel, optional
        The true stage; default ``nominal``.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default the designed ones of ``nominal``.
    loop : LoopSettings
        The loop.
    others : {"closed", "open"}
        The other loops closed (loop at a time, the default) or open.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> d = stage_disk_margins(st, distribution_system(st, PointDrive("cog")))
    >>> 0.0 < d["x"].disk_margin < 2.0, d["x"].phase_margin_deg < 90.0
    (True, True)
    """
    return {a: d for a, (_, d) in _margins(nominal, distribution, plant=plant,
                                           controllers=controllers, loop=loop,
                                           others=others).items()}


def stage_loop_margins(nominal: StageModel, distribution: StateSpace, *,
                       plant: StageModel | None = None,
                       controllers: Sequence[ControllerLike] | None = None,
                       loop: LoopSettings = LoopSettings(),
                       others: str = "closed") -> dict[str, Any]:
    """The margins of a stage loop as ``step --json`` prints them, 2-DOF's keys.

    ``"margins"``: of the continuous loop gains (``None`` when a controller given is
    sampled); ``"margins_sampled"``: of the loop as the target runs it, with its
    computation delay, or ``None`` for a continuous loop; each ``{axis: …}`` of
    :meth:`~stagedecouple.loop.margins.Margins.to_dict`; ``"margins_others"``: what the
    other loops did (``"closed"``: loop at a time).

    Parameters
    ----------
    nominal : StageModel
        The design stage.
    distribution : StateSpace
        The continuous thrust distribution (the wrench → the actuators).
    plant : StageModel, optional
        The true stage; default ``nominal``.
    controllers : sequence of ControllerLike, optional
        One controller a task axis; default the designed ones of ``nominal``.
    loop : LoopSettings
        The loop.
    others : {"closed", "open"}
        The other loops closed (the default) or open.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import ExactPointDrive, distribution_system
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> m = stage_loop_margins(st, distribution_system(st, ExactPointDrive()))
    >>> sorted(m["margins"]) == sorted(m["margins_sampled"]), m["margins_others"]
    (True, 'closed')
    """
    mode = _others(others)
    if controllers is None:
        controllers = axis_controllers(nominal, loop)
    continuous = replace(loop, sample_rate_hz=None, delay_samples=0)
    parts = [controller_system(c, name=f"controllers[{k}]", dt="any")
             for k, c in enumerate(controllers)]
    out: dict[str, Any] = {"margins": None, "margins_sampled": None,
                           "margins_others": mode}
    if all(p.dt is None for p in parts):
        out["margins"] = {a: {**m.to_dict(), **d.to_dict()} for a, (m, d) in _margins(
            nominal, distribution, plant=plant, controllers=controllers, loop=continuous,
            others=mode).items()}
    if loop.sample_rate_hz is not None:
        out["margins_sampled"] = {a: {**m.to_dict(), **d.to_dict()} for a, (m, d) in _margins(
            nominal, distribution, plant=plant, controllers=controllers, loop=loop,
            others=mode).items()}
    return out
