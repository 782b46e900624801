"""The adaptive hybrid over the uncertainty set of ``optimize``: the goals' comparison.

:class:`AdaptiveTester` is a :class:`~stagedecouple.loop.step_tester.StepTester`
that first runs the scenario's moves
(:mod:`stagedecouple.studies.adaptive_scenario`) on each true stage, so
:func:`stagedecouple.studies.robust.worst_case` and the Monte Carlo search the
*converged* adaptive hybrid; :func:`evaluate_over_uncertainty` is the goals'
table, one :class:`StrategyRow` a strategy (the fixed drives, re-tuning from a
fresh FRF, the adaptive hybrid, and the hybrids tuned on each true stage).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from stagedecouple._typing import BoolArray
from stagedecouple.drive import split as kernel
from stagedecouple.drive.drives import Drive, ExactDecoupling, Hybrid
from stagedecouple.drive.implemented import ImplementedDrive
from stagedecouple.errors import InputError
from stagedecouple.loop.step_tester import StepPeaks, StepTester
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.adaptation import AdaptationSettings, adapted_drive
from stagedecouple.studies.adaptive_scenario import (
    ScenarioSettings,
    move_inputs,
    retuned_drive,
    target_search,
    true_optimal,
    true_tuned,
)
from stagedecouple.studies.batched_moves import (
    hybrid_splits,
    measured_signals,
    run_move,
    sampled_plants,
)
from stagedecouple.studies.cog_estimator import CoGEstimator, EstimatorSettings

__all__ = ["AdaptiveTester", "StrategyRow", "evaluate_over_uncertainty"]


@dataclass(frozen=True)
class _RatioDrive(Drive):
    """A first-order hybrid given by its ratios on the true motors (the true-optimal reference)."""

    ratios: tuple[float, float, float]
    kind = Hybrid.kind

    @property
    def label(self) -> str:
        return "hybrid (ratios)"

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "hybrid", "ratios": list(self.ratios)}

    def constant_ratios(self, params: StageParameters) -> tuple[float, ...]:
        return self.ratios[:2]

    def split(self, params: StageParameters) -> StateSpace:
        return kernel.hybrid_split(*self.ratios)

    def resolved(self, params: StageParameters) -> _RatioDrive:
        return self


class AdaptiveTester(StepTester):
    """A :class:`~stagedecouple.loop.step_tester.StepTester` whose drive adapts on each stage first.

    ``run(drive, stages)`` runs ``moves`` moves of the scenario on every stage
    (batched, noise included, the adaptive hybrid starting from ``drive``), then
    the noiseless step test of each stage's final hybrid: the adaptive hybrid
    *after convergence*, which :func:`stagedecouple.studies.robust.worst_case`
    and the Monte Carlo then search over. ``mode="true-tuned"`` runs the hybrid
    tuned on each true stage instead (the reference).

    Parameters
    ----------
    nominal : StageParameters
        The model the controller has.
    scenario : ScenarioSettings, optional
        Moves and noise of the adaptation, and the loop (rate, poles, nominal model,
        delay) of the adaptation and of the final step test.
    adaptation : AdaptationSettings, optional
        The update law.
    estimator : EstimatorSettings, optional
        The estimator.
    mode : {"adaptive", "true-tuned", "true-optimal"}
        What is tested on each stage: the adaptive hybrid after the moves, the
        paper's rule on the true stage, or the optimal hybrid (by the law's criterion) on the
        true stage.

    Examples
    --------
    >>> p = StageParameters()
    >>> t = AdaptiveTester(p, scenario=ScenarioSettings(moves=3))
    >>> peaks = t.run(Hybrid(), [p.replace(L_g2=-0.06)])
    >>> bool(peaks.theta_urad[0] < 20.0)
    True
    """

    def __init__(self, nominal: StageParameters, *, scenario: ScenarioSettings | None = None,
                 adaptation: AdaptationSettings | None = None,
                 estimator: EstimatorSettings | None = None,
                 mode: Literal["adaptive", "true-tuned", "true-optimal"] = "adaptive") -> None:
        self.scenario = scenario or ScenarioSettings()
        super().__init__(nominal, loop=self.scenario.loop, test=self.scenario.test)
        self.adaptation = adaptation or AdaptationSettings()
        self.estimator = estimator or EstimatorSettings()
        self.mode = mode
        self.final_drives: list[Hybrid] = []

    def adapt(self, drive: Hybrid, stages: Sequence[StageParameters]
              ) -> tuple[list[Hybrid], BoolArray]:
        """The adaptive hybrid after the scenario's moves on each stage, and which stayed stable.

        Parameters
        ----------
        drive : Hybrid
            The starting hybrid, resolved on the nominal model.
        stages : sequence of StageParameters
            The true stages.
        """
        cfg, nominal = self.scenario, self.nominal
        n = len(stages)
        rng = np.random.default_rng(cfg.seed)
        est = CoGEstimator.start(nominal, settings=self.estimator, batch=(n,))
        current = [drive] * n
        plants = sampled_plants(list(stages), cfg.dt)
        stable = np.ones(n, dtype=bool)
        targets = target_search(n, nominal, self.adaptation, self.controllers, cfg)
        for m in range(cfg.moves):
            k = cfg.blocks(hybrid_splits(nominal, current), self.controllers)
            w = move_inputs(cfg, nominal, m, rng, n)
            result = run_move(plants, k, w)
            stable &= result.stable
            signals = np.nan_to_num(result.signals)  # an unstable loop teaches nothing
            xm, th, f1, f2, tau = measured_signals(signals, w)
            est = est.update(xm, th, f1, f2, tau, cfg.dt)
            std = np.reshape(est.estimate().std_ratio_cog, -1)
            forces = np.nan_to_num(result.peak_force_n.max(axis=-1), nan=np.inf)
            goal = targets(est)
            for i in range(n):
                current[i], _ = adapted_drive(current[i], goal[i], float(std[i]), nominal,
                                              settings=self.adaptation,
                                              last_peak_force_n=float(forces[i]))
        return current, stable

    def run(self, drive: Drive, stages: Sequence[StageParameters] | StateSpace,
            forces: bool = False) -> StepPeaks:
        """The step test after adaptation (or of the true-tuned hybrid) on each stage.

        Parameters
        ----------
        drive : Drive
            The starting drive (a hybrid; others start from the paper's rule).
        stages : sequence of StageParameters
            The true stages (sampled plants are not accepted: the adaptation needs them).
        forces : bool, optional
            Whether to compute the motor forces too.
        """
        if isinstance(stages, StateSpace):
            raise InputError("AdaptiveTester needs the stages, not their sampled plants")
        if not stages:
            return super().run(drive, stages, forces)
        start = drive.drive if isinstance(drive, ImplementedDrive) else drive
        start = start.resolved(self.nominal) if isinstance(start, Hybrid) \
            else Hybrid().resolved(self.nominal)
        if self.mode == "true-tuned":
            finals: list[Drive] = [true_tuned(s) for s in stages]
        elif self.mode == "true-optimal":
            best = true_optimal(stages, self.controllers, self.nominal, law=self.adaptation,
                                settings=self.scenario)
            finals = [_RatioDrive((float(b[0]), float(b[1]), float(b[2]))) for b in best]
        else:
            adapted, during = self.adapt(start, stages)
            self.final_drives = adapted
            finals = [ImplementedDrive(d, self.nominal) for d in adapted]
        parts = [StepTester.run(self, d, [s], forces) for d, s in zip(finals, stages,
                                                                       strict=True)]
        stable = np.concatenate([p.stable for p in parts])
        if self.mode == "adaptive":
            stable &= during
        theta = np.where(stable, np.concatenate([p.theta_urad for p in parts]), np.nan)
        return StepPeaks(stable, theta, np.concatenate([p.force_n for p in parts]))


@dataclass(frozen=True)
class StrategyRow:
    """One strategy over the uncertainty set: the step test's peak θ_y error, µrad.

    Parameters
    ----------
    name : str
        The strategy.
    nominal_urad : float
        On the nominal stage.
    mean_urad, p95_urad : float
        Monte Carlo mean and 95th percentile (unstable counted as +inf in p95).
    worst_urad : float
        The worst case found (a lower bound; the Monte Carlo maximum where no search ran).
    searched : bool
        Whether a worst-case search ran (else ``worst_urad`` is the sample's maximum).
    moves_to_converge : float or None
        Moves until converged (0 for a fixed drive; None if not applicable).
    n_samples : int
        Monte Carlo stages.
    """

    name: str
    nominal_urad: float
    mean_urad: float
    p95_urad: float
    worst_urad: float
    searched: bool
    moves_to_converge: float | None
    n_samples: int

    def to_dict(self) -> dict[str, Any]:
        """JSON form."""
        return dict(self.__dict__)


def evaluate_over_uncertainty(
    nominal: StageParameters,
    *,
    n_samples: int = 50,
    seed: int = 0,
    scenario: ScenarioSettings | None = None,
    robust_drive: Drive | None = None,
    retune_samples: int = 8,
    worst_search: bool = True,
    adaptation: AdaptationSettings | None = None,
) -> list[StrategyRow]:
    """The comparison table of the goals: every strategy on the uncertainty set of ``optimize``.

    ±10 % on every stage parameter and a payload moving the CoG by ±20 %
    (:func:`stagedecouple.studies.uncertainty.default_uncertainty`), a seeded Monte Carlo
    sample and the worst-case search of :func:`stagedecouple.studies.robust.worst_case`.
    Fixed drives are tested as in ``robust``; the adaptive hybrid after
    ``scenario.moves`` moves (with noise) on each stage (:class:`AdaptiveTester`);
    the hybrid tuned on each true stage likewise; re-tuning (an FRF measurement
    and a fit per stage, seconds each) on the first ``retune_samples`` stages, its
    worst case the maximum over them. Rows: CoR (fixed), paper rule, robust (if
    given), exact, re-tuned, adaptive, true-tuned.

    Parameters
    ----------
    nominal : StageParameters
        The model, SI units.
    n_samples : int
        Monte Carlo stages.
    seed : int
        Their seed.
    scenario : ScenarioSettings, optional
        The adaptation's moves and noise (default 20 moves, step and scan).
    robust_drive : Drive, optional
        The robust hybrid to include.
    retune_samples : int
        Stages re-tuned (0 to leave the row out).
    worst_search : bool
        Whether to run the worst-case search (else the Monte Carlo maximum).
    adaptation : AdaptationSettings, optional
        The update law (and the true-optimal reference's criterion).

    Examples
    --------
    >>> rows = evaluate_over_uncertainty(StageParameters(), n_samples=2, retune_samples=0,
    ...                                  scenario=ScenarioSettings(moves=2), worst_search=False)
    >>> [r.name for r in rows][:3]
    ['CoR', 'paper rule', 'exact']
    """
    from stagedecouple.drive.drives import FixedHeight
    from stagedecouple.studies.robust import Statistics, WorstCaseSettings, worst_case
    from stagedecouple.studies.uncertainty import default_uncertainty, draw_stages

    cfg = scenario or ScenarioSettings()
    box = default_uncertainty(nominal)
    sample = draw_stages(nominal, box, n_samples, seed)
    plain = cfg.step_test.tester(nominal)
    rows: list[StrategyRow] = []
    light = WorstCaseSettings(corner_parameters=4, starts=1, maxiter=4)

    def row(name: str, tester: StepTester, drive: Drive, moves: float | None,
            budget: WorstCaseSettings | None) -> None:
        nom = tester.run(drive, [nominal]).objective[0]
        values = tester.run(drive, list(sample.stages)).objective
        stats = Statistics.of(values)
        if worst_search:
            wc = worst_case(drive, nominal, box, known=(sample.points, values), settings=budget,
                            tester=tester).peak_theta_error_urad
        else:
            wc = stats.max
        rows.append(StrategyRow(name, float(nom), stats.mean, stats.p95, float(wc),
                                worst_search, moves, len(sample)))

    row("CoR", plain, FixedHeight("cor"), 0, None)
    row("paper rule", plain, Hybrid(), 0, None)
    if robust_drive is not None:
        row("robust", plain, robust_drive, 0, None)
    row("exact", plain, ExactDecoupling(), 0, None)
    if retune_samples:
        ctrl = plain.controllers
        stages = [nominal, *sample.stages[:retune_samples]]
        vals = []
        for i, s in enumerate(stages):
            d, _ = retuned_drive(s, nominal, nominal, ctrl, seed + i, 1.0, loop=cfg.loop)
            vals.append(plain.run(d, [s]).objective[0])
        st = Statistics.of(np.array(vals[1:]))
        rows.append(StrategyRow("re-tuned", float(vals[0]), st.mean, st.p95, st.max, False, 0,
                                len(stages) - 1))
    adaptive = AdaptiveTester(nominal, scenario=cfg, adaptation=adaptation)
    row("adaptive", adaptive, Hybrid(), float(cfg.moves), light)
    row("true-tuned", AdaptiveTester(nominal, scenario=cfg, mode="true-tuned"), Hybrid(), None,
        light)
    row("true-optimal", AdaptiveTester(nominal, scenario=cfg, adaptation=adaptation,
                                       mode="true-optimal"), Hybrid(),
        None, light)
    return rows
