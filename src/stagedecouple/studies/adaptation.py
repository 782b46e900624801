"""The update law of the adaptive hybrid: from the estimated stage to the next hybrid.

A stage in production moves all day; :mod:`stagedecouple.studies.cog_estimator`
estimates from every move the true stage's CoR and CoG ratios (``a_r``, ``a_g``)
and the break frequency of g21, and this module turns them into the hybrid of
the drive vocabulary (:class:`~stagedecouple.drive.drives.Hybrid`, so figures and
``to_dict`` work on it):

* **target** — where the drive goes: the paper's rule on the estimated stage
  (:func:`rule_target`) or the first-order hybrid that is best on the estimated
  stage over the moves the stage runs — each move's peak error relative to the
  paper rule's, summed, none worse than the rule's (:func:`optimal_targets`,
  searched again by :class:`TargetSearch` only when the estimate moves);
* **update law** (:func:`adapted_drive`), once per move — a rate far below the
  20 Hz loop bandwidth, so the loop is LTI during a move: each ratio moves a
  fraction ``gain`` of the way to its target, the cutoff likewise in log;
* **projection**: the ratios stay in ``ratio_bounds`` (default [0, 1], the
  virtual point between the two motors, so neither motor pushes against the
  other and each carries at most the total force), the cutoff within
  ``cutoff_range`` of the nominal break frequency;
* **freeze**: no update while the estimate's standard error of ``a_g`` exceeds
  ``freeze_std`` (not excited enough), or after a move whose peak motor force
  exceeded ``force_limit_n`` (and, in the scenario, from the move the estimator
  finds the model does not fit the motion on:
  :meth:`~stagedecouple.studies.cog_estimator.CoGEstimator.model_valid`);
* **supervisor** (:class:`Supervisor`): the controller measures each move's peak
  error; a design whose move is worse than the stale design's (the paper's rule on
  the model, measured on the same kind of move at the start and after every
  detected change) by more than :data:`SUPERVISOR_TOLERANCE` is dropped for the last
  design that did better, and its target is not tried again until the stage changes.

The scenario that runs the law move after move is
:mod:`stagedecouple.studies.adaptive_scenario`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass, replace
from typing import Literal

import numpy as np

from stagedecouple._checks import positive
from stagedecouple._typing import FloatArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import Hybrid, height_for_ratio
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import (
    DISTURBED_INPUTS,
    LOOP_OUTPUTS,
    RationalController,
    close_loop,
)
from stagedecouple.loop.timeresp import step_peaks
from stagedecouple.model.effects import PlantEffects
from stagedecouple.model.lti import StateSpace, is_stable
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import break_frequency_hz
from stagedecouple.studies.batched_moves import controller_blocks, peak_responses, sampled_plants
from stagedecouple.studies.cog_estimator import CoGEstimate, CoGEstimator, EstimatedEffects
from stagedecouple.studies.robust import EvaluationSettings

__all__ = [
    "SUPERVISOR_TOLERANCE",
    "AdaptationSettings",
    "Supervisor",
    "TargetSearch",
    "adapted_drive",
    "design_distance",
    "optimal_targets",
    "rule_target",
]

SUPERVISOR_TOLERANCE = 0.02
"""How much worse than the stale design's a move's measured peak may be before the
supervisor falls back (2 %: below the 5 % goal, above the spread of a step's noiseless
peak between nearby designs)."""

CLOSE = 0.02
"""Two designs (or targets) nearer than this in (a_r, a_g, ln cutoff) are the same one."""

@dataclass(frozen=True)
class AdaptationSettings:
    """The update law of the adaptive hybrid.

    Parameters
    ----------
    gain : float
        The fraction, in (0, 1], of the way to the estimate a ratio moves per move.
    fit_threshold : float
        The largest equation error, over its noise floor, of a move that fits the model
        (:meth:`~stagedecouple.studies.cog_estimator.CoGEstimator.model_valid`; above
        it the scenario freezes the adaptation). Where the model holds it is about 1
        (below 2 at noise x1 and x100); an unmodelled cable, lag, delay or motor
        gain takes it above 3 at noise x1 (tests/test_adaptive_validity.py).
    supervise : bool
        Whether the scenario's :class:`Supervisor` runs (False: the law alone, as before
        issue 21).
    ratio_bounds : (float, float)
        The ratios allowed (the projection), default (0, 1): between the motors.
    cutoff_range : (float, float)
        The cutoff allowed, as factors of the nominal break frequency.
    freeze_std : float
        No update while the standard error of the estimated ``a_g`` exceeds this.
    force_limit_n : float
        No update after a move whose peak motor force exceeded this, N.
    adapt_low : bool
        Adapt the low-frequency ratio too.
    adapt_cutoff : bool
        Adapt the cutoff too.
    target : {"optimal", "rule"}
        What the drive moves toward: ``"optimal"``, the first-order hybrid that is
        best, by ``criterion``, on the *estimated* stage (a pattern search the
        controller runs on its model, :func:`optimal_targets`), or ``"rule"``, the
        paper's rule on the estimated stage (CoR and CoG ratios of the true motors,
        cutoff at the estimated break frequency).
    reoptimize : float
        The optimal target is searched again only when the rule target has moved
        by more than this (in ratio, and in relative cutoff) since the last search.
    criterion : {"moves", "step"}
        What "best" is. ``"moves"`` (the default): on the moves the stage runs (a
        step move and a scan move), the smallest sum of each move's peak |e_θ|
        relative to the paper rule's on the estimated stage, no move worse than the
        rule's. ``"step"``: the smallest peak of the step test alone. The step
        test rewards a low cutoff with the low height moved up; the scan move's
        error is the feedback's tracking of its 2 mm ramp (the feedforward's
        part is a tenth), and a lower cutoff costs it: in the demonstration of
        :mod:`stagedecouple.figures.adaptive` after the payload, the cutoff
        lowered from the rule's 11.0 Hz to the step optimum's 8.6 Hz alone takes
        the scan peak from 56 to 70 µrad, and the step optimum's scan moves were
        worse than the fixed paper rule's (66 against 46 µrad).
    """

    _: KW_ONLY
    gain: float = 0.7
    fit_threshold: float = 3.0
    supervise: bool = True
    ratio_bounds: tuple[float, float] = (0.0, 1.0)
    cutoff_range: tuple[float, float] = (0.5, 2.0)
    freeze_std: float = 0.01
    force_limit_n: float = 50.0
    adapt_low: bool = True
    adapt_cutoff: bool = True
    target: Literal["optimal", "rule"] = "optimal"
    reoptimize: float = 0.002
    criterion: Literal["moves", "step"] = "moves"

    def __post_init__(self) -> None:
        if self.target not in ("optimal", "rule"):
            raise InputError(f"target must be 'optimal' or 'rule', got {self.target!r}")
        if self.criterion not in ("moves", "step"):
            raise InputError(f"criterion must be 'moves' or 'step', got {self.criterion!r}")
        if not 0.0 < self.gain <= 1.0:
            raise InputError(f"gain must be in (0, 1], got {self.gain!r}")
        positive("fit_threshold", self.fit_threshold)
        lo, hi = self.ratio_bounds
        if not lo < hi:
            raise InputError(f"ratio_bounds must be (low, high) with low < high, got "
                             f"{self.ratio_bounds!r}")
        c_lo, c_hi = self.cutoff_range
        if not 0.0 < c_lo <= 1.0 <= c_hi:
            raise InputError(f"cutoff_range must be (low, high) with 0 < low <= 1 <= high, "
                             f"got {self.cutoff_range!r}")
        positive("freeze_std", self.freeze_std)
        positive("force_limit_n", self.force_limit_n)


def rule_target(estimate: CoGEstimate) -> tuple[float, float, float]:
    """The paper's rule on the estimated stage: ``(a_r, a_g, cutoff_hz)`` on the true motors.

    Parameters
    ----------
    estimate : CoGEstimate
        One estimator's estimate (scalars).

    Examples
    --------
    >>> from stagedecouple.studies.cog_estimator import CoGEstimator
    >>> [round(v, 4) for v in rule_target(CoGEstimator.start(StageParameters()).estimate())]
    [0.7879, 0.2727, 13.437]
    """
    return (float(estimate.ratio_cor), float(estimate.ratio_cog), float(estimate.cutoff_hz))


def adapted_drive(current: Hybrid, target: tuple[float, float, float], std_ratio: float,
                  nominal: StageParameters, *, settings: AdaptationSettings | None = None,
                  last_peak_force_n: float = 0.0) -> tuple[Hybrid, bool]:
    """The hybrid after one update: a step toward the target, projected; and whether it moved.

    ``current`` is resolved on the nominal model (heights in m as the controller
    computes them, with the nominal motor heights); the target's ratios are
    those of the true motors, and the result puts them into the same nominal
    coordinates, ``height = a L_fx1⁰ + (1 − a) L_fx2⁰``, so the split the controller
    computes commands exactly those ratios.

    Parameters
    ----------
    current : Hybrid
        The drive now, resolved on ``nominal`` (numeric heights and cutoff).
    target : (float, float, float)
        ``(a_r, a_g, cutoff_hz)`` to move toward (:func:`rule_target`, :func:`optimal_targets`).
    std_ratio : float
        The standard error of the estimated ``a_g`` (the freeze test).
    nominal : StageParameters
        The model the controller has, SI units.
    settings : AdaptationSettings, optional
        Gain, bounds, freeze; the defaults by default.
    last_peak_force_n : float
        The larger motor's peak force in the last move, N.

    Examples
    --------
    >>> p = StageParameters()
    >>> target = (0.7879, 0.2, 13.0)
    >>> d, moved = adapted_drive(Hybrid().resolved(p), target, 1e-4, p,
    ...                          settings=AdaptationSettings(gain=1.0))
    >>> moved, round(float(d.high), 4)
    (True, -0.0582)
    >>> adapted_drive(Hybrid().resolved(p), target, 0.5, p)[1]      # not excited: frozen
    False
    """
    cfg = settings or AdaptationSettings()
    a_r, a_g = current.constant_ratios(nominal)
    cut = current.cutoff(nominal)
    if (not math.isfinite(std_ratio) or std_ratio > cfg.freeze_std
            or last_peak_force_n > cfg.force_limit_n
            or not all(math.isfinite(t) for t in target) or target[2] <= 0.0):
        return current, False
    lo, hi = cfg.ratio_bounds
    k = cfg.gain
    new_r = float(np.clip(a_r + k * (target[0] - a_r), lo, hi)) if cfg.adapt_low else a_r
    new_g = float(np.clip(a_g + k * (target[1] - a_g), lo, hi))
    new_cut = cut
    if cfg.adapt_cutoff:
        f0 = break_frequency_hz(nominal)
        log_cut = math.log(cut) + k * (math.log(target[2]) - math.log(cut))
        new_cut = float(np.clip(math.exp(log_cut), cfg.cutoff_range[0] * f0,
                                cfg.cutoff_range[1] * f0))
    drive = Hybrid(low=height_for_ratio(nominal, new_r), high=height_for_ratio(nominal, new_g),
                   cutoff_hz=new_cut, form=current.form, filter_order=current.filter_order)
    return drive, True


def _step_peaks_of(plants: StateSpace, ratios: FloatArray,
                   controllers: tuple[RationalController, RationalController],
                   test: EvaluationSettings) -> FloatArray:
    """Peak |e_θ| (µrad, inf unstable) of N (plant, first-order hybrid ``(a_r, a_g, f_c)``)."""
    from stagedecouple.loop.timeresp import step_signals

    split = kernel.hybrid_split(ratios[:, 0], ratios[:, 1], ratios[:, 2])
    rate = test.sample_rate_hz
    k = controller_blocks(split, controllers, loop=test.loop)
    loops = close_loop(plants, k)
    _, y, ok = step_signals(loops, test.test.step_m, test.test.duration_s,
                            output_rate_hz=rate, outputs=["e_theta"])
    with np.errstate(invalid="ignore"):
        peak = np.max(np.abs(y["e_theta"]), axis=1) * 1e6
    return np.asarray(np.where(ok, peak, np.inf), dtype=float)


def _record_peaks_of(plants: StateSpace, ratios: FloatArray,
                     controllers: tuple[RationalController, RationalController],
                     test: EvaluationSettings, records: Sequence[FloatArray]) -> FloatArray:
    """Peak |e_θ| (µrad, inf unstable) of N (plant, hybrid) on each record, ``[N, R]``."""
    split = kernel.hybrid_split(ratios[:, 0], ratios[:, 1], ratios[:, 2])
    k = controller_blocks(split, controllers, loop=test.loop)
    loops = close_loop(plants, k)
    ok = np.asarray(is_stable(loops), dtype=bool).reshape(-1)
    out = np.full((ratios.shape[0], len(records)), np.inf)
    if ok.any():
        stable = loops[ok] if not ok.all() else loops
        e_theta = LOOP_OUTPUTS.index("e_theta")
        for r, w in enumerate(records):
            step = _step_of(w)
            if step is None:
                out[ok, r] = peak_responses(stable, w, e_theta) * 1e6
            else:  # the step test's own (fused) kernel: the same numbers, faster
                duration = (w.shape[-1] - 1) / test.sample_rate_hz
                out[ok, r] = step_peaks(stable, step, duration,
                                        output_rate_hz=test.sample_rate_hz)[0][
                    "e_theta"] * 1e6
    return out


def _step_of(record: FloatArray) -> float | None:
    """The step of a record that is a step in x* alone (else None)."""
    x = record[DISTURBED_INPUTS.index("x_ref")]
    others = np.delete(record, DISTURBED_INPUTS.index("x_ref"), axis=0)
    if others.any() or not x.size or x[0] == 0.0 or np.any(x != x[0]):
        return None
    return float(x[0])


def optimal_targets(
    models: Sequence[StageParameters], start: FloatArray,
    controllers: tuple[RationalController, RationalController], nominal: StageParameters,
    *,
    settings: AdaptationSettings | None = None, test: EvaluationSettings | None = None,
    iterations: int = 12, records: Sequence[FloatArray] | None = None,
    effects: Sequence[PlantEffects] | None = None,
) -> tuple[FloatArray, FloatArray]:
    """The best first-order hybrid on each model, from ``start``: a batched pattern search.

    Variables ``(a_r, a_g, log f_c)``: each iteration tries ±step along every
    variable for every model at once (one batched simulation), moves to the best
    trial that improves, else halves that model's steps; the ratios stay in
    ``ratio_bounds``, the cutoff in ``cutoff_range`` of the nominal break frequency.
    The controllers are the nominal ones and the split is applied with each
    model's motor heights, as the real loop would. Local, deterministic,
    ``1 + 6 × iterations`` simulations of each record a model.

    What is minimized: without ``records``, the step test's peak |e_θ|; with
    them (the moves the stage runs), ``Σ_r peak_r / peak_r(start)`` — each
    move's peak relative to the start's (the paper's rule), so a scan and a
    step count alike although their peaks differ fourfold — and a trial with any
    move worse than the start's is refused, so the result is never worse than
    the start on any recorded move (on the model). A model whose start is
    unstable keeps its start.

    Parameters
    ----------
    models : sequence of StageParameters
        The stages to tune on (the controller's estimates).
    start : ndarray, shape (N, 3)
        ``(a_r, a_g, cutoff_hz)`` to start from, one row a model.
    controllers : (c1, c2)
        The loop's controllers.
    nominal : StageParameters
        The model whose break frequency bounds the cutoff.
    settings : AdaptationSettings, optional
        The bounds.
    test : EvaluationSettings, optional
        The sampled loop (rate, computation delay) and the step test (step, length);
        its ``pole_hz`` and ``nominal_model`` are not used (the controllers are given).
    iterations : int
        Pattern-search iterations.
    records : sequence of ndarray, shape (len(DISTURBED_INPUTS), K), optional
        Noiseless loop inputs of the moves to tune on (each its own length ``K``);
        by default the step test of ``test``.
    effects : sequence of PlantEffects, optional
        What each model has beyond the 2-DOF model (the estimated cable, lag and
        delay: :func:`~stagedecouple.studies.cog_estimator.estimated_plant`), one a
        model, all with the same kinds of effects (plants of one size).

    Returns
    -------
    targets : ndarray, shape (N, 3)
        ``(a_r, a_g, cutoff_hz)``.
    values : ndarray, shape (N,)
        The minimized value: the step test's peak |e_θ| on each model, µrad, or
        with ``records`` the sum of the relative peaks (``len(records)`` at the start).

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> p = StageParameters()
    >>> t, peak = optimal_targets([p], np.array([[0.7879, 0.2727, 13.44]]),
    ...                           design_axis_controllers(p, pole_hz=20.0), p, iterations=4)
    >>> bool(peak[0] < 15.0)                       # the paper's rule: 15.1 µrad
    True
    >>> from stagedecouple.loop.closed import DISTURBED_INPUTS
    >>> step = np.zeros((len(DISTURBED_INPUTS), 4001))
    >>> step[DISTURBED_INPUTS.index("x_ref")] = 100e-6
    >>> t, value = optimal_targets([p], np.array([[0.7879, 0.2727, 13.44]]),
    ...                            design_axis_controllers(p, pole_hz=20.0), p, iterations=4,
    ...                            records=[step])
    >>> bool(value[0] < 1.0)                       # better than the start on the record
    True
    """
    cfg = settings or AdaptationSettings()
    n = len(models)
    if n == 0:
        return np.zeros((0, 3)), np.zeros(0)
    f0 = break_frequency_hz(nominal)
    lo = np.array([cfg.ratio_bounds[0], cfg.ratio_bounds[0], math.log(cfg.cutoff_range[0] * f0)])
    hi = np.array([cfg.ratio_bounds[1], cfg.ratio_bounds[1], math.log(cfg.cutoff_range[1] * f0)])
    v = np.column_stack([start[:, 0], start[:, 1], np.log(start[:, 2])])
    v = np.clip(v, lo, hi)
    steps = np.tile([0.05, 0.05, 0.2], (n, 1))
    loop = test or EvaluationSettings()
    dt = 1.0 / loop.sample_rate_hz
    if effects is None or all(e.none for e in effects):
        plants = sampled_plants(list(models), dt)
    else:
        each = [sampled_plants([m], dt, e) for m, e in zip(models, effects, strict=True)]
        plants = StateSpace(np.concatenate([p.A for p in each]),
                            np.concatenate([p.B for p in each]),
                            np.concatenate([p.C for p in each]),
                            np.concatenate([p.D for p in each]), dt=dt)

    reference: FloatArray | None = None

    def run(points: FloatArray, repeat: int) -> FloatArray:
        a, b, c, d = (np.repeat(m, repeat, axis=0) for m in (plants.A, plants.B, plants.C,
                                                              plants.D))
        pl = StateSpace(a, b, c, d, dt=dt)
        ratios = np.column_stack([points[:, 0], points[:, 1], np.exp(points[:, 2])])
        if records is None:
            return _step_peaks_of(pl, ratios, controllers, loop)
        peaks = _record_peaks_of(pl, ratios, controllers, loop, records)
        if reference is None:
            return peaks
        rel = peaks / np.repeat(reference, repeat, axis=0)  # each move against the start
        return np.asarray(np.where(np.all(rel <= 1.0, axis=1), rel.sum(axis=1), np.inf),
                          dtype=float)

    if records is None:
        best = run(v, 1)
        searchable = np.ones(n, dtype=bool)
    else:
        reference = run(v, 1)
        searchable = np.all(np.isfinite(reference), axis=1)  # else the start stays
        best = np.where(searchable, float(len(records)), np.inf)
    eye = np.eye(3)
    rows = np.arange(n)
    for _ in range(iterations):
        trials = np.concatenate([v[:, None] + sign * eye[None] * steps[:, None]
                                 for sign in (1.0, -1.0)], axis=1)  # [N, 6, 3]
        trials = np.clip(trials, lo, hi)
        values = run(trials.reshape(-1, 3), 6).reshape(n, 6)
        i = np.argmin(values, axis=1)
        better = (values[rows, i] < best) & searchable
        v = np.where(better[:, None], trials[rows, i], v)
        best = np.where(better, values[rows, i], best)
        steps = np.where(better[:, None], steps, steps / 2.0)
    return np.column_stack([v[:, 0], v[:, 1], np.exp(v[:, 2])]), best


class TargetSearch:
    """The target of each of N estimators, the optimal one searched again only when needed.

    With ``law.target == "rule"`` the target is the paper's rule on each
    estimated stage; with ``"optimal"`` it is :func:`optimal_targets` on the
    stage and effects the estimate rebuilds
    (:func:`~stagedecouple.studies.cog_estimator.estimated_plant`: a cable, a lag, a delay),
    searched again for an estimator only when its rule target has moved by more
    than ``law.reoptimize`` since the last search (the rule target where none
    has been found yet).

    Parameters
    ----------
    n : int
        The number of estimators (the batch).
    nominal : StageParameters
        The model the controller has.
    law : AdaptationSettings
        The target kind and the bounds.
    controllers : (c1, c2)
        The loop's controllers.
    test : EvaluationSettings
        The sampled loop and the step test the optimal target is searched with.

    Examples
    --------
    >>> p = StageParameters()
    >>> search = TargetSearch(1, p, AdaptationSettings(target="rule"), (None, None),
    ...                       EvaluationSettings())
    >>> [round(v, 4) for v in search(CoGEstimator.start(p))[0]]
    [0.7879, 0.2727, 13.437]
    """

    def __init__(self, n: int, nominal: StageParameters, law: AdaptationSettings,
                 controllers: tuple[RationalController, RationalController],
                 test: EvaluationSettings, records: Sequence[FloatArray] | None = None) -> None:
        self.n, self.nominal, self.law = n, nominal, law
        self.controllers, self.test, self.records = controllers, test, records
        self.rule_seen = np.full((n, 3), np.nan)
        self.optimum = np.full((n, 3), np.nan)
        self.effects = EstimatedEffects()

    def __call__(self, est: CoGEstimator) -> list[tuple[float, float, float]]:
        """``(a_r, a_g, cutoff_hz)`` of each estimator's target.

        Parameters
        ----------
        est : CoGEstimator
            The estimators (batch shape ``(n,)`` or a single one when ``n == 1``).
        """
        e = est.estimate()
        rules = np.column_stack([np.reshape(e.ratio_cor, -1), np.reshape(e.ratio_cog, -1),
                                 np.reshape(e.cutoff_hz, -1)])
        if self.law.target == "rule":
            return [(float(r[0]), float(r[1]), float(r[2])) for r in rules]
        if est.effects != self.effects:  # another model of the stage: search all again
            self.effects = est.effects
            self.rule_seen[:] = np.nan
            self.optimum[:] = np.nan
        moved = np.abs(rules[:, :2] - self.rule_seen[:, :2]).max(axis=1)
        moved = np.maximum(moved, np.abs(np.log(rules[:, 2] / self.rule_seen[:, 2])))
        again = ~(moved <= self.law.reoptimize) & np.all(np.isfinite(rules), axis=1)
        if again.any():
            plants = est.estimated_plants()
            idx = [i for i in np.flatnonzero(again)]
            ok = [i for i in idx if plants[i] is not None]
            found = [pair for pair in (plants[i] for i in ok) if pair is not None]
            if ok:
                t, _ = optimal_targets([st for st, _ in found], rules[ok], self.controllers,
                                       self.nominal, settings=self.law, test=self.test,
                                       records=self.records,
                                       effects=[e for _, e in found])
                self.optimum[ok] = t
            self.rule_seen[idx] = rules[idx]
        out = np.where(np.isfinite(self.optimum), self.optimum, rules)
        return [(float(r[0]), float(r[1]), float(r[2])) for r in out]


def design_distance(a: Hybrid | tuple[float, float, float],
                    b: Hybrid | tuple[float, float, float], nominal: StageParameters) -> float:
    """The largest difference of two hybrids (or targets) in (a_r, a_g, ln cutoff).

    Parameters
    ----------
    a, b : Hybrid or (a_r, a_g, cutoff_hz)
        Hybrids resolved on ``nominal``, or targets.
    nominal : StageParameters
        The model the ratios are taken on.

    Examples
    --------
    >>> p = StageParameters()
    >>> design_distance(Hybrid().resolved(p), Hybrid().resolved(p), p)
    0.0
    """
    def point(d: Hybrid | tuple[float, float, float]) -> tuple[float, float, float]:
        if isinstance(d, Hybrid):
            r, g = d.constant_ratios(nominal)
            return float(r), float(g), float(d.cutoff(nominal))
        return float(d[0]), float(d[1]), float(d[2])

    (r1, g1, c1), (r2, g2, c2) = point(a), point(b)
    if not (c1 > 0.0 and c2 > 0.0):
        return math.inf
    return max(abs(r1 - r2), abs(g1 - g2), abs(math.log(c1 / c2)))


@dataclass(frozen=True)
class Supervisor:
    """Falls back to the last design that did better when a move's measured peak says so.

    It knows what the controller knows: the design each move ran, the kind of move,
    the peak |e_θ| it measured and whether the estimator saw the stage change. The
    stale design's peak on each kind of move is the reference (measured by running it
    at the start and after each detected change, when the stale design runs again); a
    design worse than that by more than ``tolerance`` is dropped for the most recent
    design that was not worse on both kinds of move (else the stale design), and its
    target is not tried again. Values, not state: :meth:`observe` returns the next supervisor.

    Parameters
    ----------
    stale : Hybrid
        The design the adaptive hybrid starts from (resolved on ``nominal``).
    nominal : StageParameters
        The model the controller has.
    kinds : tuple of str
        The kinds of move the stage runs (a reference is needed for each).
    tolerance : float
        The fraction by which a move may be worse than the stale design's.
    reference : tuple of (str, float)
        The stale design's measured peak by kind of move, µrad (this epoch).
    passed : tuple of (Hybrid, frozenset of str)
        Designs that did not do worse, with the kinds of move they ran, oldest first.
    rejected : tuple of (float, float, float)
        Targets whose designs did worse (this epoch).

    Examples
    --------
    >>> p = StageParameters()
    >>> s = Supervisor(Hybrid().resolved(p), p, ("step",))
    >>> s, back, _ = s.observe(s.stale, "step", 15.0, False)   # the reference
    >>> s.ready, back is None
    (True, True)
    >>> worse = Hybrid(high=-0.07).resolved(p)
    >>> s, back, note = s.observe(worse, "step", 16.0, False, (0.79, 0.1, 13.0))
    >>> back == s.stale, s.blocked((0.79, 0.1, 13.0))
    (True, True)
    """

    stale: Hybrid
    nominal: StageParameters
    kinds: tuple[str, ...]
    _: KW_ONLY
    tolerance: float = SUPERVISOR_TOLERANCE
    reference: tuple[tuple[str, float], ...] = ()
    passed: tuple[tuple[Hybrid, frozenset[str]], ...] = ()
    rejected: tuple[tuple[float, float, float], ...] = ()

    @property
    def ready(self) -> bool:
        """Whether the stale design's peak is known on every kind of move (else: hold)."""
        return set(self.kinds) <= {k for k, _ in self.reference}

    def blocked(self, target: tuple[float, float, float]) -> bool:
        """Whether ``target`` is one whose design did worse (this epoch).

        Parameters
        ----------
        target : (a_r, a_g, cutoff_hz)
            The target the update law moves toward.
        """
        return any(design_distance(target, r, self.nominal) < CLOSE for r in self.rejected)

    def fallback(self) -> Hybrid:
        """The most recent design that did not do worse on every kind of move, else stale."""
        for design, kinds in reversed(self.passed):
            if set(self.kinds) <= kinds:
                return design
        return self.stale

    def observe(self, design: Hybrid, kind: str, peak_urad: float, changed: bool,
                target: tuple[float, float, float] | None = None
                ) -> tuple[Supervisor, Hybrid | None, str | None]:
        """After a move: the next supervisor, the design to fall back to (None: keep it), a note.

        Parameters
        ----------
        design : Hybrid
            The design the move ran.
        kind : str
            Its kind of move.
        peak_urad : float
            Its measured peak |e_θ|, µrad (not finite: unstable, the worst).
        changed : bool
            Whether the estimator detected a change of the stage in this move.
        target : (a_r, a_g, cutoff_hz), optional
            The target ``design`` was moved toward (blocked if it did worse).
        """
        is_stale = design_distance(design, self.stale, self.nominal) < 1e-12
        ref = dict(self.reference)
        worse = (not is_stale and kind in ref
                 and not (math.isfinite(peak_urad)
                          and peak_urad <= (1.0 + self.tolerance) * ref[kind]))
        blocked = self.rejected + ((tuple(float(t) for t in target),)
                                   if worse and target else ())
        if changed:  # the references are of the old stage; the rejected targets stay
            fresh = replace(self, reference=(), passed=(), rejected=blocked)  # type: ignore[arg-type]
            note = "the stage changed: the stale design runs until it is measured again"
            return fresh, (None if is_stale else self.stale), note
        if is_stale:
            ref[kind] = peak_urad
            return replace(self, reference=tuple(ref.items())), None, None
        if kind not in ref:
            return self, None, None
        if worse:
            after = replace(self, rejected=blocked)  # type: ignore[arg-type]
            back = after.fallback()
            note = (f"a {kind} move's peak error {peak_urad:.4g} µrad is worse than the stale "
                    f"design's {ref[kind]:.4g}: back to {back.label}")
            return after, back, note
        passed = list(self.passed)
        if passed and design_distance(passed[-1][0], design, self.nominal) < CLOSE:
            passed[-1] = (design, passed[-1][1] | {kind})
        else:
            passed.append((design, frozenset({kind})))
        return replace(self, passed=tuple(passed)), None, None
