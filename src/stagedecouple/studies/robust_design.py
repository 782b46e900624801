"""A hybrid drive designed for the worst case, and the drives compared on one uncertainty set.

The paper tunes its hybrid by a rule of thumb on a perfectly known stage: the
cutoff at the break frequency of g21, a first-order complementary pair, the
CoR below and the CoG above (heights 0 and ``L_g2``). :func:`robust_design`
chooses the cutoff, the filter order (1–4) and the two heights to minimize the
**worst-case peak θ_y error** of the step test over an
:class:`~stagedecouple.studies.uncertainty.UncertaintySet`, with every design tuned on the
nominal model and run on the true stage (:mod:`stagedecouple.studies.robust`), and
with the peak force of each x motor in the nominal step test within a limit.

The search
----------
1. **Scenarios**: a fixed batch of true stages, the points
   :func:`~stagedecouple.studies.robust.screening_points` finds for the paper's rule
   (nominal, one coordinate at a time, corners of the most influential ones)
   plus the Monte Carlo sample. The sampled plants are computed once.
2. **Grid**: the paper's rule, and every filter order × cutoff factor (times
   the nominal break frequency) with the heights of the rule (the nominal
   a_cor and a_cog). The score of a design is its largest peak θ_y error over
   the scenarios (+inf if a loop is unstable); a design whose nominal step
   test needs more than the force limit is rejected.
3. **Refinement**: bounded Nelder–Mead over (log cutoff, low, high), order
   fixed, from the best grid designs.
4. **Rounds**: the full :func:`~stagedecouple.studies.robust.worst_case` of the
   refined design; its worst stage joins the scenarios and the refinement is
   repeated from there.
5. **Choice**: of the finalists (the paper's rule first, the best grid design,
   the refined design of each round) the one with the smallest full worst
   case, computed exactly as :func:`~stagedecouple.studies.robust.evaluate_drive` does
   on the same sample. The paper's rule is a finalist, so the robust design's
   worst case is never above the rule's (when the rule meets the force limit).

:func:`compare_drives` puts the CoR, CoG, paper-rule hybrid, robust hybrid
and exact drives side by side, nominal, Monte Carlo and worst case.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any, TypeVar

import numpy as np

from stagedecouple._checks import positive
from stagedecouple._forked import forked_map
from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid, resolve_height
from stagedecouple.drive.implemented import implemented
from stagedecouple.errors import InputError
from stagedecouple.io.tables import Cell, Table, json_float, table_of
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.robust import (
    DEFAULT_FORCE_LIMIT_N,
    DriveRobustness,
    EvaluationSettings,
    WorstCase,
    WorstCaseSettings,
    evaluate_drive,
    screening_points,
    worst_case,
)
from stagedecouple.studies.uncertainty import (
    StageSample,
    UncertaintySet,
    draw_stages,
    stages_at,
)

Progress = Callable[[str], None]
"""A callback that receives one line of progress (the CLI prints it on stderr)."""

DEFAULT_CUTOFF_FACTORS = (0.25, 0.35, 0.5, 0.71, 1.0, 1.41, 2.0, 2.83, 4.0)
"""Grid cutoffs of :func:`robust_design`, as multiples of the nominal break frequency."""

DRIVE_NAMES = ("CoR", "CoG", "hybrid (paper rule)", "hybrid (robust)", "exact")
"""The rows of :func:`compare_drives`, in order."""

T = TypeVar("T")
R = TypeVar("R")

_INFEASIBLE = 1e12  # the score of an unstable or over-limit design inside Nelder–Mead


def _quiet(_: str) -> None:
    pass


def _count(name: str, value: int, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise InputError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return value


def paper_rule(nominal: StageParameters) -> Hybrid:
    """The paper's hybrid, resolved on the nominal model: CoR, CoG, break frequency, order 1.

    Parameters
    ----------
    nominal : StageParameters
        The nominal model, SI units.

    Examples
    --------
    >>> paper_rule(StageParameters()).label
    'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)'
    """
    return Hybrid().resolved(nominal)


@dataclass(frozen=True)
class DesignSettings:
    """The budget of :func:`robust_design`.

    Attributes
    ----------
    orders : tuple of int
        Filter orders tried, each in 1–4.
    cutoff_factors : tuple of float
        Grid cutoffs, times the nominal break frequency.
    cutoff_range : (float, float)
        Bounds of the refined cutoff, times the nominal break frequency.
    height_margin_m : float
        The refined heights stay within this distance of the span of the motors,
        the CoR and the CoG, m.
    refine_starts : int
        Best grid designs the refinement starts from (0: no refinement).
    refine_evaluations : int
        Score evaluations of each refinement (Nelder–Mead ``maxfev``).
    rounds : int
        Refinement rounds, each after adding the last winner's worst stage.
    corner_parameters : int
        m of the screening corners (2^m scenarios).
    """

    _: KW_ONLY
    orders: tuple[int, ...] = (1, 2, 3, 4)
    cutoff_factors: tuple[float, ...] = DEFAULT_CUTOFF_FACTORS
    cutoff_range: tuple[float, float] = (0.1, 10.0)
    height_margin_m: float = 0.05
    refine_starts: int = 2
    refine_evaluations: int = 80
    rounds: int = 2
    corner_parameters: int = 6

    def __post_init__(self) -> None:
        orders = tuple(self.orders)
        if not orders or any(isinstance(n, bool) or n not in (1, 2, 3, 4) for n in orders):
            raise InputError(f"filter orders must be among 1, 2, 3, 4, got {self.orders!r}")
        object.__setattr__(self, "orders", orders)
        factors = tuple(positive("cutoff factor", f) for f in self.cutoff_factors)
        if not factors:
            raise InputError("cutoff_factors must not be empty")
        object.__setattr__(self, "cutoff_factors", factors)
        lo, hi = (positive("cutoff range", v) for v in self.cutoff_range)
        if not lo < hi:
            raise InputError(f"cutoff_range must be (low, high), low < high, got "
                             f"{self.cutoff_range!r}")
        object.__setattr__(self, "cutoff_range", (lo, hi))
        margin = self.height_margin_m
        if isinstance(margin, bool) or not isinstance(margin, int | float) or not (
                math.isfinite(margin) and margin >= 0.0):
            raise InputError(f"height_margin_m must be a non-negative number, got {margin!r}")
        _count("refine_starts", self.refine_starts, 0)
        _count("refine_evaluations", self.refine_evaluations, 1)
        _count("rounds", self.rounds, 1)
        WorstCaseSettings(corner_parameters=self.corner_parameters)  # checks it


@dataclass(frozen=True)
class Candidate:
    """One hybrid design scored on the scenarios.

    Attributes
    ----------
    filter_order : int
    cutoff_hz : float
    low_m, high_m : float
        Virtual heights below and above the cutoff, m above the CoR.
    scenario_worst_urad : float
        Largest peak θ_y error over the scenarios of its round, µrad (inf unstable).
    peak_force_n : float
        Larger of the two motors' peak forces in the nominal step test, N.
    feasible : bool
        Stable on every scenario and within the force limit.
    stage : str
        ``"paper rule"``, ``"grid"`` or ``"refined"``.
    round : int
        The round it was scored in (its scenarios), from 0.
    """

    filter_order: int
    cutoff_hz: float
    low_m: float
    high_m: float
    scenario_worst_urad: float
    peak_force_n: float
    feasible: bool
    stage: str
    round: int

    @property
    def drive(self) -> Hybrid:
        """The hybrid drive of this design (Fig. 7(d))."""
        return Hybrid(low=self.low_m, high=self.high_m, cutoff_hz=self.cutoff_hz, form="d",
                      filter_order=self.filter_order)

    def to_dict(self) -> dict[str, Any]:
        """JSON form (None for inf)."""
        return {
            "filter_order": self.filter_order, "cutoff_hz": self.cutoff_hz,
            "low_m": self.low_m, "high_m": self.high_m,
            "scenario_worst_urad": json_float(self.scenario_worst_urad),
            "peak_force_n": json_float(self.peak_force_n), "feasible": self.feasible,
            "stage": self.stage, "round": self.round,
        }


@dataclass(frozen=True)
class RobustDesign:
    """The result of :func:`robust_design`.

    Attributes
    ----------
    drive : Hybrid
        The chosen design (heights in metres, cutoff in Hz), to be implemented
        on the nominal model.
    worst : WorstCase
        Its full worst case on the uncertainty set.
    paper_rule_worst : WorstCase
        The paper rule's, found the same way.
    nominal_peak_urad : float
        The chosen design's peak θ_y error on the nominal stage, µrad.
    nominal_force_n : (float, float)
        Its peak |f_x1|, |f_x2| in the nominal step test, N.
    force_limit_n : float
    paper_rule_feasible : bool
        Whether the paper's rule meets the force limit (if not, it was no finalist).
    chosen : str
        The stage of the chosen design: ``"paper rule"``, ``"grid"`` or ``"refined"``.
    candidates : tuple of Candidate
        Every design scored, in order.
    n_scenarios : int
        Scenario stages of the last round.
    n_step_tests : int
        Step tests run (loops simulated), all stages.
    """

    drive: Hybrid
    worst: WorstCase
    paper_rule_worst: WorstCase
    nominal_peak_urad: float
    nominal_force_n: tuple[float, float]
    force_limit_n: float
    paper_rule_feasible: bool
    chosen: str
    candidates: tuple[Candidate, ...]
    n_scenarios: int
    n_step_tests: int

    @property
    def improvement_urad(self) -> float:
        """The paper rule's worst case minus the robust design's, µrad (≥ 0 by construction)."""
        return self.paper_rule_worst.peak_theta_error_urad - self.worst.peak_theta_error_urad

    def to_dict(self, candidates: bool = False) -> dict[str, Any]:
        """JSON form; ``candidates=True`` adds every scored design.

        Parameters
        ----------
        candidates : bool, optional
            Whether to include every scored design (default no).
        """
        d = self.drive
        out: dict[str, Any] = {
            "drive": {"label": d.label, "filter_order": d.filter_order,
                      "cutoff_hz": d.cutoff_hz, "low_m": d.low, "high_m": d.high,
                      "form": d.form},
            "chosen": self.chosen,
            "worst_case": self.worst.to_dict(),
            "paper_rule_worst_case": self.paper_rule_worst.to_dict(),
            "improvement_urad": json_float(self.improvement_urad),
            "nominal_peak_theta_error_urad": json_float(self.nominal_peak_urad),
            "nominal_peak_force_n": {"f_x1": json_float(self.nominal_force_n[0]),
                                     "f_x2": json_float(self.nominal_force_n[1])},
            "force_limit_n": self.force_limit_n,
            "paper_rule_feasible": self.paper_rule_feasible,
            "n_candidates": len(self.candidates),
            "n_scenarios": self.n_scenarios,
            "n_step_tests": self.n_step_tests,
        }
        if candidates:
            out["candidates"] = [c.to_dict() for c in self.candidates]
        return out


class _Scorer:
    """Scores hybrid designs on one batch of scenario stages (plants computed once)."""

    def __init__(self, tester: StepTester, nominal: StageParameters,
                 stages: list[StageParameters], limit: float, round_: int) -> None:
        self.tester = tester
        self.nominal = nominal
        self.plants = tester.plants(stages)
        self.n = len(stages)
        self.limit = limit
        self.round = round_
        self.scored: list[Candidate] = []

    def score(self, order: int, cutoff: float, low: float, high: float, stage: str) -> Candidate:
        drive = implemented(Hybrid(low=low, high=high, cutoff_hz=cutoff, form="d",
                                   filter_order=order), self.nominal)
        force = float(np.max(self.tester.run(drive, [self.nominal], forces=True).force_n))
        feasible = math.isfinite(force) and force <= self.limit
        worst = math.inf
        if feasible:
            worst = float(np.max(self.tester.run(drive, self.plants).objective))
            feasible = math.isfinite(worst)
        c = Candidate(order, float(cutoff), float(low), float(high), worst, force, feasible,
                      stage, self.round)
        self.scored.append(c)
        return c


def _refine(scorer: _Scorer, start: Candidate, break_hz: float, cfg: DesignSettings,
            heights: tuple[float, float]) -> Candidate:
    """Bounded Nelder–Mead over (log10 cutoff/break, low, high) from ``start``, order fixed."""
    lo_c, hi_c = (math.log10(f) for f in cfg.cutoff_range)
    bounds = [(lo_c, hi_c), heights, heights]
    order = start.filter_order
    best = [start]

    def fun(x: FloatArray) -> float:
        z = np.clip(x, [b[0] for b in bounds], [b[1] for b in bounds])
        c = scorer.score(order, break_hz * 10.0 ** float(z[0]), float(z[1]), float(z[2]),
                         "refined")
        if c.feasible and c.scenario_worst_urad < best[0].scenario_worst_urad:
            best[0] = c
        if not c.feasible:
            excess = max(0.0, c.peak_force_n - scorer.limit) if math.isfinite(c.peak_force_n) \
                else 1.0
            return _INFEASIBLE * (1.0 + excess)
        return c.scenario_worst_urad

    x0 = np.array([math.log10(start.cutoff_hz / break_hz), start.low_m, start.high_m])
    steps = np.array([0.1, 0.005, 0.005])
    simplex = np.vstack([x0] + [x0 + np.where(np.arange(3) == i, steps, 0.0) for i in range(3)])
    upper = np.array([b[1] for b in bounds])
    simplex = np.where(simplex > upper, 2.0 * x0 - simplex, simplex)  # step inward at a bound
    from scipy import optimize  # here: 0.45 s to import, for the refinement only

    optimize.minimize(fun, x0, method="Nelder-Mead", bounds=bounds,
                      options={"maxfev": cfg.refine_evaluations, "initial_simplex": simplex,
                               "xatol": 1e-4, "fatol": 1e-3})
    return best[0]


def _key(c: Candidate) -> tuple[int, float, float, float]:
    """What makes two candidates one design: order, cutoff and heights."""
    return c.filter_order, c.cutoff_hz, c.low_m, c.high_m


def _shared(scorer: _Scorer, fn: Callable[[T], R], items: Sequence[T], jobs: int) -> list[R]:
    """``[fn(item) for item in items]`` shared between ``jobs`` processes (``forked_map``).

    What ``fn`` adds to the scorer (the designs it scored) and to its tester (the step-test
    count) comes back with each result and is added here in the items' order, as the
    plain loop would have added it.
    """
    scored, loops = len(scorer.scored), scorer.tester.n_loops

    def one(item: T) -> tuple[R, list[Candidate], int]:
        before, tests = len(scorer.scored), scorer.tester.n_loops
        result = fn(item)
        return result, scorer.scored[before:], scorer.tester.n_loops - tests

    results = forked_map(one, items, jobs)
    scorer.scored[scored:] = [c for _, new, _ in results for c in new]
    scorer.tester.n_loops = loops + sum(tests for _, _, tests in results)
    return [result for result, _, _ in results]


def _refined(scorer: _Scorer, starts: list[Candidate], break_hz: float, cfg: DesignSettings,
             heights: tuple[float, float], jobs: int) -> list[Candidate]:
    """:func:`_refine` from each start, the starts shared between ``jobs`` processes."""
    if jobs > 1 and len(starts) > 1:
        # _refine's import, made here once before the fork rather than in every process
        # (0.3-0.5 s of CPU each)
        importlib.import_module("scipy.optimize")
    return _shared(scorer, lambda start: _refine(scorer, start, break_hz, cfg, heights),
                   starts, jobs)


def _full_worst(drive: Drive, nominal: StageParameters, uncertainty: UncertaintySet,
                sample: StageSample, worst: WorstCaseSettings | None,
                tester: StepTester) -> WorstCase:
    """:func:`worst_case` as :func:`~stagedecouple.studies.robust.evaluate_drive` runs it."""
    impl = implemented(drive, nominal)
    values = tester.run(impl, sample.stages).objective
    return worst_case(impl, nominal, uncertainty, known=(sample.points, values),
                      settings=worst, tester=tester)


def robust_design(
    nominal: StageParameters,
    uncertainty: UncertaintySet,
    *,
    sample: StageSample | None = None,
    n_samples: int = 200,
    seed: int | None = 0,
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N,
    settings: DesignSettings | None = None,
    evaluation: EvaluationSettings | None = None,
    worst: WorstCaseSettings | None = None,
    tester: StepTester | None = None,
    progress: Progress | None = None,
    jobs: int = 1,
) -> RobustDesign:
    """The hybrid drive with the smallest worst-case peak θ_y error, within a force limit.

    See the module docstring for the search. Every design is implemented on
    the nominal model with the nominal controllers and tested on the true
    stages of ``uncertainty``.

    Parameters
    ----------
    nominal : StageParameters
        The model the drives and controllers are designed on.
    uncertainty : UncertaintySet
        The possible true stages.
    sample : StageSample, optional
        The Monte Carlo sample (scenarios, and the start of the worst-case
        search); by default ``n_samples`` draws with ``seed``.
    n_samples : int
        Draws when ``sample`` is not given.
    seed : int, optional
        Seed of those draws.
    force_limit_n : float
        Largest allowed peak force of each x motor in the nominal step test, N.
    settings : DesignSettings, optional
        The grid and the refinement.
    evaluation : EvaluationSettings, optional
        The step test (used when no ``tester`` is given).
    worst : WorstCaseSettings, optional
        The budget of the full worst-case searches.
    tester : StepTester, optional
        Reuse one to share the cached plants (its settings win over ``evaluation``).
    progress : callable, optional
        Receives a line of text at each stage.
    jobs : int
        Processes for the grid, the refinements of a round and the finalists' full worst cases
        (this one and forked copies, where it can fork:
        ``stagedecouple._forked.forked_map``); the same design whatever the number.

    Returns
    -------
    RobustDesign

    Raises
    ------
    InputError
        A non-positive force limit, or no design within it.

    Examples
    --------
    >>> from stagedecouple.studies.uncertainty import UncertaintySet
    >>> p = StageParameters()
    >>> u = UncertaintySet({"L_g2": 0.1, "J_y": 0.1})
    >>> cfg = DesignSettings(orders=(1, 2), cutoff_factors=(0.5, 1.0, 2.0), refine_starts=1,
    ...                      refine_evaluations=10, rounds=1)
    >>> r = robust_design(p, u, n_samples=8, settings=cfg)
    >>> r.worst.peak_theta_error_urad <= r.paper_rule_worst.peak_theta_error_urad
    True
    """
    cfg = settings or DesignSettings()
    limit = positive("force limit", force_limit_n)
    tester = tester or (evaluation or EvaluationSettings()).tester(nominal)
    say = progress or _quiet
    if sample is None:
        sample = draw_stages(nominal, uncertainty, n_samples, seed)
    paper = paper_rule(nominal)
    break_hz = float(paper.cutoff_hz or 0.0)
    low0, high0 = resolve_height(nominal, paper.low), resolve_height(nominal, paper.high)
    span = (min(nominal.L_fx1, nominal.L_fx2, 0.0, nominal.L_g2) - cfg.height_margin_m,
            max(nominal.L_fx1, nominal.L_fx2, 0.0, nominal.L_g2) + cfg.height_margin_m)

    points = np.vstack([screening_points(paper, nominal, uncertainty,
                                         corner_parameters=cfg.corner_parameters,
                                         tester=tester), sample.points])
    stages_or_none, _ = stages_at(nominal, uncertainty, points)
    scenarios = [s for s in stages_or_none if s is not None]
    scorer = _Scorer(tester, nominal, scenarios, limit, 0)
    say(f"robust design: {len(scenarios)} scenario stages; grid of "
        f"{len(cfg.orders) * len(cfg.cutoff_factors) + 1} designs")

    paper_c = scorer.score(1, break_hz, low0, high0, "paper rule")
    grid = [paper_c, *_shared(
        scorer, lambda nf: scorer.score(nf[0], break_hz * nf[1], low0, high0, "grid"),
        [(n, f) for n in cfg.orders for f in cfg.cutoff_factors], jobs)]
    feasible = sorted((c for c in grid if c.feasible), key=lambda c: c.scenario_worst_urad)
    finalists: list[Candidate] = []
    if paper_c.feasible:
        finalists.append(paper_c)
    if feasible:
        finalists.append(feasible[0])
    candidates: list[Candidate] = []
    best = feasible[0] if feasible else None
    known: dict[tuple[int, float, float, float], WorstCase] = {}
    if best is not None and cfg.refine_starts > 0:
        starts = feasible[:cfg.refine_starts]
        for r in range(cfg.rounds):
            say(f"robust design: refinement round {r + 1}/{cfg.rounds} from "
                f"{len(starts)} design(s)")
            refined = _refined(scorer, starts, break_hz, cfg, span, jobs)
            best = min(refined, key=lambda c: c.scenario_worst_urad)
            if best.feasible:
                finalists.append(best)
            if r + 1 == cfg.rounds:
                break
            wc = _full_worst(best.drive, nominal, uncertainty, sample, worst, tester)
            known[_key(best)] = wc  # a finalist if feasible: not searched again
            new = uncertainty.stage(nominal, list(wc.point.values()))
            candidates += scorer.scored
            scorer = _Scorer(tester, nominal, [*scenarios, new], limit, r + 1)
            scenarios = [*scenarios, new]
            starts = [scorer.score(best.filter_order, best.cutoff_hz, best.low_m, best.high_m,
                                   "refined")]
    candidates += scorer.scored
    if not finalists:
        raise InputError(
            f"no hybrid design keeps both x motors within the force limit of {limit:g} N "
            f"in the nominal step test (the paper's rule needs {paper_c.peak_force_n:.4g} N)"
        )

    say(f"robust design: full worst case of {len(finalists)} finalists")
    first: dict[tuple[int, float, float, float], Candidate] = {}
    for c in finalists:  # the paper's rule first: on a tie it stays
        first.setdefault(_key(c), c)
    unique = list(first.values())
    unknown = [c for c in unique if _key(c) not in known]
    searched = _shared(scorer, lambda c: _full_worst(c.drive, nominal, uncertainty, sample,
                                                     worst, tester), unknown, jobs)
    known.update((_key(c), found) for c, found in zip(unknown, searched, strict=True))
    results = [(c, known[_key(c)]) for c in unique]
    chosen, chosen_worst = min(results, key=lambda cw: cw[1].peak_theta_error_urad)
    paper_worst = (results[0][1] if paper_c.feasible
                   else _full_worst(paper, nominal, uncertainty, sample, worst, tester))
    nom = tester.run(implemented(chosen.drive, nominal), [nominal], forces=True)
    return RobustDesign(
        drive=chosen.drive,
        worst=chosen_worst,
        paper_rule_worst=paper_worst,
        nominal_peak_urad=float(nom.objective[0]),
        nominal_force_n=(float(nom.force_n[0, 0]), float(nom.force_n[0, 1])),
        force_limit_n=limit,
        paper_rule_feasible=paper_c.feasible,
        chosen=chosen.stage,
        candidates=tuple(candidates),
        n_scenarios=len(scenarios),
        n_step_tests=tester.n_loops,
    )


# --------------------------------------------------------------------------- comparison


@dataclass(frozen=True)
class DriveComparison:
    """The drives side by side on one uncertainty set (:func:`compare_drives`).

    Attributes
    ----------
    names : tuple of str
        :data:`DRIVE_NAMES`.
    rows : tuple of DriveRobustness
        One per name, all on the same Monte Carlo sample.
    design : RobustDesign
        How the robust hybrid was found.
    nominal : StageParameters
    uncertainty : UncertaintySet
    n_samples : int
        Accepted Monte Carlo stages.
    n_rejected : int
        Draws rejected as stages.
    seed : int or None
    force_limit_n : float
    """

    names: tuple[str, ...]
    rows: tuple[DriveRobustness, ...]
    design: RobustDesign
    nominal: StageParameters
    uncertainty: UncertaintySet
    n_samples: int
    n_rejected: int
    seed: int | None
    force_limit_n: float

    def row(self, name: str) -> DriveRobustness:
        """The row of one drive by its name in :data:`DRIVE_NAMES`.

        Parameters
        ----------
        name : str
            A name of :data:`DRIVE_NAMES`.
        """
        if name not in self.names:
            raise InputError(f"no drive {name!r} in the comparison; choose one of "
                             f"{', '.join(self.names)}")
        return self.rows[self.names.index(name)]

    def to_dict(self, samples: bool = False) -> dict[str, Any]:
        """JSON form; ``samples=True`` adds the Monte Carlo values of each drive.

        Parameters
        ----------
        samples : bool, optional
            Whether to include each drive's Monte Carlo values (default no).
        """
        return {
            "stage": self.nominal.to_dict(),
            "uncertainty": self.uncertainty.to_dict(),
            "monte_carlo": {"n_samples": self.n_samples, "n_rejected": self.n_rejected,
                            "seed": self.seed},
            "force_limit_n": self.force_limit_n,
            "drives": [{"name": n, **r.to_dict(samples)}
                       for n, r in zip(self.names, self.rows, strict=True)],
            "robust_design": self.design.to_dict(),
        }

    def _cells(self, r: DriveRobustness) -> list[float]:
        return [r.nominal_peak_urad, r.theta.mean, r.theta.p95, r.theta.max,
                r.worst.peak_theta_error_urad, r.nominal_force_n[0], r.nominal_force_n[1],
                r.nominal_g21_peak, r.g21.max]

    _COLUMNS = ("nominal_peak_theta_urad", "mc_mean_peak_theta_urad", "mc_p95_peak_theta_urad",
                "mc_max_peak_theta_urad", "worst_case_peak_theta_urad",
                "nominal_peak_f_x1_n", "nominal_peak_f_x2_n", "nominal_peak_g21_rad_per_n",
                "mc_max_peak_g21_rad_per_n")

    def to_csv(self) -> str:
        """One row a drive: the numbers of :meth:`to_markdown` at full precision.

        An unstable value (inf) is written as an empty cell.
        """
        columns = ("drive", "label", *self._COLUMNS, "fraction_unstable",
                   "worst_case_source", "within_force_limit")
        rows = []
        for name, r in zip(self.names, self.rows, strict=True):
            cells = [float(v) if math.isfinite(v) else None for v in self._cells(r)]
            within = max(r.nominal_force_n) <= self.force_limit_n
            rows.append((name, r.label, *cells, float(r.fraction_unstable), r.worst.source,
                         str(within).lower()))
        return Table(columns, columns, tuple(rows)).to_csv()

    def to_markdown(self) -> str:
        """The comparison table in Markdown (µrad, N), with the robust design below it."""
        def num(v: float, digits: int = 1) -> str:
            return "unstable" if not math.isfinite(v) else f"{v:.{digits}f}"

        rows: list[list[Cell]] = []
        for name, r in zip(self.names, self.rows, strict=True):
            digits = 3 if r.nominal_peak_urad < 0.1 else 1
            rows.append([
                name, num(r.nominal_peak_urad, digits), num(r.theta.mean), num(r.theta.p95),
                num(r.theta.max), num(r.worst.peak_theta_error_urad),
                f"{r.nominal_force_n[0]:.1f} / {r.nominal_force_n[1]:.1f}",
                f"{1e6 * r.nominal_g21_peak:.3g} / {1e6 * r.g21.max:.3g}",
            ])
        table = table_of(
            [("drive", "drive"), ("nominal", "nominal"), ("mc_mean", "MC mean"),
             ("mc_p95", "MC p95"), ("mc_max", "MC max"), ("worst", "worst case"),
             ("force", "peak f_x1 / f_x2 [N]"),
             ("g21", "peak |g21| nominal / MC max [µrad/N]")],
            rows,
        )
        lines = [
            f"Peak θ_y error of the {1e6 * EvaluationSettings().test.step_m:g} µm step test "
            "[µrad]; "
            f"Monte Carlo over {self.n_samples} stages (seed {self.seed}); force limit "
            f"{self.force_limit_n:g} N.",
            "",
            table.to_markdown().rstrip("\n"),
        ]
        d = self.design.drive
        low, high = (1e3 * resolve_height(self.nominal, h) for h in (d.low, d.high))
        lines += [
            "",
            f"Robust hybrid: cutoff {d.cutoff_hz:.4g} Hz, filter order {d.filter_order}, "
            f"low {low:.2f} mm, high {high:.2f} mm "
            f"(chosen from the {self.design.chosen}; {len(self.design.candidates)} designs "
            f"scored).",
        ]
        return "\n".join(lines) + "\n"


def comparison_drives(nominal: StageParameters, robust: Hybrid) -> tuple[Drive, ...]:
    """The drives of :data:`DRIVE_NAMES`, resolved on the nominal model.

    Parameters
    ----------
    nominal : StageParameters
        The nominal model, SI units.
    robust : Hybrid
        The robust hybrid design.

    Examples
    --------
    >>> p = StageParameters()
    >>> [d.label for d in comparison_drives(p, paper_rule(p))][:2]
    ['L_fx = 0.0 mm', 'L_fx = -51.0 mm']
    """
    return tuple(d.resolved(nominal) for d in (
        FixedHeight("cor"), FixedHeight("cog"), paper_rule(nominal), robust, ExactDecoupling()))


def compare_drives(
    nominal: StageParameters,
    uncertainty: UncertaintySet,
    *,
    n_samples: int = 200,
    seed: int | None = 0,
    force_limit_n: float = DEFAULT_FORCE_LIMIT_N,
    settings: DesignSettings | None = None,
    evaluation: EvaluationSettings | None = None,
    worst: WorstCaseSettings | None = None,
    progress: Progress | None = None,
    jobs: int = 1,
) -> DriveComparison:
    """CoR, CoG, the paper-rule hybrid, the robust hybrid and the exact drive, on one set.

    One Monte Carlo sample (``n_samples`` draws with ``seed``) and one
    :class:`~stagedecouple.loop.step_tester.StepTester` serve every drive, so the
    numbers are paired: the same true stages for each. The robust hybrid comes
    from :func:`robust_design` on that same sample; its worst case and the
    paper rule's in the table are the ones the design compared.

    Parameters
    ----------
    nominal : StageParameters
    uncertainty : UncertaintySet
    n_samples : int
        Monte Carlo draws.
    seed : int, optional
    force_limit_n : float
        Of the robust design, N.
    settings : DesignSettings, optional
    evaluation : EvaluationSettings, optional
    worst : WorstCaseSettings, optional
    progress : callable, optional
        Receives a line of text at each stage.
    jobs : int
        Processes for the robust design's searches (:func:`robust_design`) and for the
        drives' evaluations; the same table whatever the number.

    Examples
    --------
    >>> from stagedecouple.studies.uncertainty import UncertaintySet
    >>> p = StageParameters()
    >>> cfg = DesignSettings(orders=(1,), cutoff_factors=(1.0, 2.0), refine_starts=0)
    >>> c = compare_drives(p, UncertaintySet({"L_g2": 0.1}), n_samples=4, settings=cfg)
    >>> c.names[3], c.row("hybrid (robust)").worst.peak_theta_error_urad <= \\
    ...     c.row("hybrid (paper rule)").worst.peak_theta_error_urad
    ('hybrid (robust)', True)
    """
    say = progress or _quiet
    evaluation = evaluation or EvaluationSettings()
    tester = evaluation.tester(nominal)
    sample = draw_stages(nominal, uncertainty, n_samples, seed)
    design = robust_design(nominal, uncertainty, sample=sample, force_limit_n=force_limit_n,
                           settings=settings, worst=worst, tester=tester, progress=say,
                           jobs=jobs)
    searched = {"hybrid (paper rule)": design.paper_rule_worst, "hybrid (robust)": design.worst}
    say(f"compare: {', '.join(DRIVE_NAMES)}")

    def evaluated(named: tuple[str, Drive]) -> DriveRobustness:
        name, drive = named
        return evaluate_drive(drive, nominal, uncertainty, sample=sample,
                              settings=evaluation, worst=worst, tester=tester,
                              found_worst=searched.get(name))

    rows = forked_map(evaluated, list(zip(DRIVE_NAMES, comparison_drives(nominal, design.drive),
                                          strict=True)), jobs)
    return DriveComparison(DRIVE_NAMES, tuple(rows), design, nominal, uncertainty,
                           len(sample), sample.n_rejected, seed, design.force_limit_n)
