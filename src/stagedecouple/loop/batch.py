"""The batch face of the kernel: N closed-loop designs built, sampled and simulated at once.

:func:`stagedecouple.loop.closed.closed_loop` and
:func:`stagedecouple.loop.timeresp.loop_step_response` are the batch of one; here
the same kernel functions run on arrays with a leading design axis, so 10,000
designs cost little more than one:

1. the plant of every stage (:class:`~stagedecouple.model.two_dof.TwoDofStage`, the stage model:
   :func:`~stagedecouple.model.plant.plant_system`);
2. the two PID controllers of Fig. 9 in closed form
   (:func:`~stagedecouple.loop.design.pid_polynomials` on
   :func:`~stagedecouple.loop.design.nominal_axis_coefficients`);
3. the force split of the drive (:mod:`stagedecouple.drive.split`);
4. the loop wired by name, :func:`~stagedecouple.loop.closed.wire_loop`, sampled or
   continuous (the parts that do not vary across the designs built, discretized and
   joined once);
5. the step test's metrics, :func:`~stagedecouple.loop.timeresp.step_test_metrics`
   (the numbers of :func:`~stagedecouple.loop.timeresp.step_metrics` of
   :func:`~stagedecouple.loop.timeresp.step_signals`, without keeping the
   signals), and the peak of |g21|.

Sweeps, the robustness study and the explorer call this face.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from stagedecouple._cache import BoundedCache
from stagedecouple._checks import positive
from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, DriveBatch, DriveKind
from stagedecouple.drive.drives import FixedHeight as FixedHeight  # the examples' drives
from stagedecouple.drive.drives import Hybrid as Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import wire_loop
from stagedecouple.loop.design import NominalModel, nominal_axis_coefficients, pid_polynomials
from stagedecouple.loop.settings import LoopSettings, StepTest
from stagedecouple.loop.timeresp import STEP_METRICS, step_test_metrics
from stagedecouple.loop.timeresp import step_metrics as step_metrics  # the reference path
from stagedecouple.loop.timeresp import step_signals as step_signals
from stagedecouple.model.lti import StateSpace, is_stable, realize, tustin, zoh
from stagedecouple.model.parameters import StageParameters, parameter_names, stacked
from stagedecouple.model.plant import compliance
from stagedecouple.model.two_dof import TwoDofStage

__all__ = ["METRICS", "Designs", "closed_loops", "designs_from", "evaluate", "peak_g21"]


METRICS = (*STEP_METRICS, "peak_g21_rad_per_n")
"""The metrics :func:`evaluate` can compute."""


@dataclass(frozen=True)
class Designs:
    """N closed-loop designs of one drive kind, as arrays of length N.

    The controllers are designed on each design's own stage. The drive's numbers
    are its kind's batch form (:class:`~stagedecouple.drive.base.DriveBatch`: a
    :class:`~stagedecouple.drive.fixed.FixedBatch`,
    :class:`~stagedecouple.drive.hybrid.HybridBatch` or
    :class:`~stagedecouple.drive.exact.ExactBatch`), which also gives the split.

    Parameters
    ----------
    stage : mapping of str to ndarray
        Every :class:`~stagedecouple.model.parameters.StageParameters` field, shape (N,),
        in its SI unit (kg, m, N/m, ...).
    drive : DriveBatch
        The N drives, resolved on their stages (heights in m, cutoffs in Hz).
    pole_hz : ndarray, shape (N,)
        The closed-loop pole frequency of the controllers, Hz.
    nominal_model : {"suspended", "rigid"}
        The axis models the controllers are designed on (no unit).
    """

    stage: Mapping[str, FloatArray]
    drive: DriveBatch
    pole_hz: FloatArray
    nominal_model: NominalModel = "suspended"

    def __post_init__(self) -> None:
        missing = sorted(set(parameter_names()) - set(self.stage))
        if missing:
            raise InputError(f"designs: missing stage parameter {missing[0]!r}")
        if not isinstance(self.drive, DriveBatch):
            raise InputError(f"designs: the drive must be a DriveBatch, got {self.drive!r}")
        sizes = {np.shape(v) for v in (*self.stage.values(), self.pole_hz)}
        if len(sizes) != 1 or len(next(iter(sizes))) != 1 or self.drive.n != self.n:
            raise InputError(f"designs: every array must be 1-D of one length, got {sizes} "
                             f"and {self.drive.n} drives")

    @property
    def n(self) -> int:
        """The number of designs."""
        return int(self.pole_hz.shape[0])

    @property
    def kind(self) -> DriveKind:
        """The drive kind of every design."""
        return self.drive.kind

    def select(self, index: slice | NDArray[np.int64]) -> Designs:
        """A subset of the designs (a chunk).

        Parameters
        ----------
        index : slice or ndarray of int
            Which designs to keep (dimensionless positions along the design axis).
        """
        return Designs({k: v[index] for k, v in self.stage.items()}, self.drive.select(index),
                       self.pole_hz[index], self.nominal_model)


def designs_from(
    stages: Sequence[StageParameters],
    drives: Sequence[Drive],
    *,
    pole_hz: float | Sequence[float] | None = None,
    loop: LoopSettings = LoopSettings(),
) -> Designs:
    """Designs from one-at-a-time objects (each drive resolved on its own stage).

    The drives are stacked by their kind's batch form (``batch_type.stack``).

    Parameters
    ----------
    stages : sequence of StageParameters
        One stage per design (the controllers are designed on it, and it is the plant).
    drives : sequence of Drive
        One drive per design, all of one kind (and hybrids of one order and form).
    pole_hz : float or sequence of float, optional
        The controllers' closed-loop pole frequency, Hz, one for all or one per
        design; by default the loop's.
    loop : LoopSettings
        Its ``pole_hz`` (unless given) and ``nominal_model`` (the axis models the
        controllers are designed on); its sample rate and delay are
        :func:`closed_loops`' and :func:`evaluate`'s.

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [Hybrid(), Hybrid(cutoff_hz=16.0)], pole_hz=20.0)
    >>> d.kind.value, d.n, np.round(d.drive.cutoff_hz, 2)
    ('hybrid', 2, array([13.44, 16.  ]))
    """
    if len(stages) != len(drives):
        raise InputError("designs_from: one stage per drive")
    nominal_model = loop.nominal_model
    if pole_hz is None:
        pole_hz = loop.pole_hz
    poles = np.broadcast_to(np.asarray(pole_hz, dtype=float), (len(drives),)).copy()
    kinds = {type(d) for d in drives}
    if len(kinds) != 1:
        raise InputError("designs_from: all drives must be of one kind")
    try:
        batch = drives[0].batch_type.stack(drives, stages)
    except InputError as err:
        raise InputError(f"designs_from: {err}") from None
    return Designs(stacked(stages), batch, poles, nominal_model=nominal_model)


def split_of(designs: Designs) -> StateSpace:
    """The force split ``f_x* → (f_x1*, f_x2*)`` of every design (its drive kind's batch form).

    Examples
    --------
    >>> designs_from([StageParameters()] * 3, [Hybrid()] * 3, pole_hz=20.0).n
    3
    """
    return designs.drive.split(designs.stage)


def controllers_of(designs: Designs) -> tuple[StateSpace, StateSpace]:
    """c1 and c2 of every design, by pole assignment on its own stage's nominal axis models."""
    x_axis, pitch_axis = nominal_axis_coefficients(designs.stage, designs.nominal_model)
    return (realize(*pid_polynomials(*x_axis, designs.pole_hz)),
            realize(*pid_polynomials(*pitch_axis, designs.pole_hz)))


def closed_loops(designs: Designs, *, loop: LoopSettings = LoopSettings()) -> StateSpace:
    """The closed loops of all designs, sampled at the loop's rate or continuous.

    The same loops as :func:`~stagedecouple.loop.closed.assemble_loop` of every
    design's parts, but what does not vary across the designs is built once: the
    plant (and its ZOH) for each distinct stage, the controllers (and their
    Tustin maps) for each distinct stage and pole. A sweep over the cutoff or
    the heights builds and samples one plant and one pair of controllers. Each
    part is a function of its own design's numbers only, so the loops are
    bit for bit those built design by design.

    Parameters
    ----------
    designs : Designs
        The N designs (stages in SI units, heights in m, frequencies in Hz).
    loop : LoopSettings
        The sample rate (Hz; ``None``: the continuous loops) and the computation
        delay of the sampled loops (samples, :func:`~stagedecouple.loop.closed.delayed`);
        the pole frequencies and the nominal model are the designs' own.

    Examples
    --------
    >>> d = designs_from([StageParameters()], [FixedHeight("cor")], pole_hz=20.0)
    >>> closed_loops(d).A.shape
    (1, 8, 8)
    """
    sample_rate_hz, delay_samples = loop.sample_rate_hz, loop.delay_samples
    names = parameter_names()
    stage_key = np.column_stack([np.asarray(designs.stage[k], dtype=float) for k in names])
    plant_first, plant_of = _distinct_rows(stage_key)
    control_first, control_of = _distinct_rows(np.column_stack([stage_key, designs.pole_hz]))
    dt = None if sample_rate_hz is None else 1.0 / positive("sample_rate_hz", sample_rate_hz)
    key = (stage_key[plant_first].tobytes(), designs.pole_hz[control_first].tobytes(),
           stage_key[control_first].tobytes(), designs.nominal_model, dt)
    parts = _PARTS.get(key)
    if parts is None:
        plant = TwoDofStage({k: np.asarray(designs.stage[k])[plant_first] for k in names}).plant()
        c1, c2 = controllers_of(designs.select(control_first))
        if dt is not None:
            plant, c1, c2 = zoh(plant, dt), tustin(c1, dt), tustin(c2, dt)
        parts = (plant, c1, c2)
        if max(plant_first.size, control_first.size) <= _SHARED_PARTS:
            _PARTS.put(key, parts)
    plant, c1, c2 = parts
    split = split_of(designs)
    if dt is not None:
        split = tustin(split, dt)
    # a part the same for every design keeps its batch of one: the loop joins it once
    return wire_loop(_spread(plant, plant_of), _spread(c1, control_of), _spread(c2, control_of),
                     split, delay_samples)


_PARTS: BoundedCache[tuple[bytes, bytes, bytes, str, float | None],
                     tuple[StateSpace, StateSpace, StateSpace]] = BoundedCache(8)
"""The sampled plants and controllers of the last few design sets with few distinct stages
(every chunk of a cutoff or height sweep has the same one: built once, not once a chunk)."""
_SHARED_PARTS = 16


def _spread(part: StateSpace, index: NDArray[np.int64]) -> StateSpace:
    """The distinct parts given to each design (one shared part stays a batch of one)."""
    return part if part.batch_shape == (1,) else part[index]


def _distinct_rows(key: FloatArray) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
    """Indices of the distinct rows of ``key`` (bit for bit) and each row's place among them."""
    if key.shape[0] <= 1:
        index = np.arange(key.shape[0])
        return index, index
    raw = np.ascontiguousarray(key).view(np.dtype((np.void, key.dtype.itemsize * key.shape[1])))
    if bool(np.all(raw == raw[0])):  # one stage (a sweep of the drive): np.unique's answer
        return np.zeros(1, dtype=np.int64), np.zeros(key.shape[0], dtype=np.int64)
    _, first, inverse = np.unique(raw.ravel(), return_index=True, return_inverse=True)
    return first.astype(np.int64), inverse.reshape(-1).astype(np.int64)


def peak_g21(designs: Designs, *, band_hz: tuple[float, float] = (1.0, 1000.0),
             points: int = 200) -> FloatArray:
    """max |g21(j2πf)| over a log grid of the band, rad/N, for every design (continuous model).

    g21 is ``θ_y/f_x* = [E A(s)⁻¹]_{θ,x} + L_fx(s) [E A(s)⁻¹]_{θ,θ}`` with the
    virtual height ``L_fx(s) = L_fx1 a(s) + L_fx2 (1 − a(s))`` of the split.

    Parameters
    ----------
    designs : Designs
        The N designs (stages in SI units, heights in m, frequencies in Hz).
    band_hz : (float, float)
        The lowest and highest frequency of the grid, Hz.
    points : int
        The number of grid frequencies (dimensionless), log spaced.

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [FixedHeight("cor"), FixedHeight("cog")],
    ...                  pole_hz=20.0)
    >>> bool(peak_g21(d)[0] > 0)
    True
    """
    s = 2j * np.pi * np.geomspace(band_hz[0], band_hz[1], points)
    comp = compliance(designs.stage, s)  # [N, 2, 2, F]
    shares = split_of(designs).evaluate(s)  # [N, 2, 1, F]
    st = designs.stage
    height = st["L_fx1"][:, None] * shares[:, 0, 0] + st["L_fx2"][:, None] * shares[:, 1, 0]
    g21 = comp[:, 1, 0] + height * comp[:, 1, 1]
    return np.asarray(np.max(np.abs(g21), axis=1), dtype=float)


def evaluate(
    designs: Designs,
    *,
    metrics: Sequence[str] = ("peak_theta_error_urad",),
    test: StepTest = StepTest(),
    loop: LoopSettings = LoopSettings(),
    band_hz: tuple[float, float] = (1.0, 1000.0),
) -> dict[str, FloatArray]:
    """The requested metrics of every design, as arrays of length N (``stable`` always).

    Parameters
    ----------
    designs : Designs
        The designs.
    metrics : sequence of str
        Names from :data:`METRICS`.
    test : StepTest
        The step in x* (m) and the length of the step test (s); a continuous loop
        is recorded at its ``output_rate_hz``.
    loop : LoopSettings
        The sample rate (Hz; ``None``: continuous) and computation delay (samples)
        of :func:`closed_loops`; the poles and the nominal model are the designs'.
    band_hz : (float, float)
        The band of ``peak_g21_rad_per_n``, Hz.

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [Hybrid(), Hybrid(cutoff_hz=16.0)], pole_hz=20.0)
    >>> np.round(evaluate(d)["peak_theta_error_urad"], 1)
    array([15.1, 19.5])
    """
    unknown = sorted(set(metrics) - set(METRICS))
    if unknown:
        raise InputError(f"unknown metric {unknown[0]!r}; choose from {', '.join(METRICS)}")
    out: dict[str, FloatArray] = {}
    loops = closed_loops(designs, loop=loop)
    if set(metrics) - {"peak_g21_rad_per_n", "stable"}:
        all_metrics = step_test_metrics(loops, test.step_m, test.duration_s,
                                        output_rate_hz=test.output_rate_hz,
                                        metrics=[k for k in metrics if k in STEP_METRICS])
        out["stable"] = all_metrics["stable"]
        for key in metrics:
            if key in all_metrics:
                out[key] = all_metrics[key]
    else:
        out["stable"] = is_stable(loops).astype(float)
    if "peak_g21_rad_per_n" in metrics:
        out["peak_g21_rad_per_n"] = peak_g21(designs, band_hz=band_hz)
    return out
