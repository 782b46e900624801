"""Figures of the adaptive hybrid: peak errors per move, the estimate against the truth.

Each function takes an :class:`~stagedecouple.studies.adaptive_scenario.AdaptiveRun` and
returns a matplotlib :class:`~matplotlib.figure.Figure` with the
:class:`~stagedecouple.figures.base.FigureData` behind it (SI units in the
CSV: rad, m, N, s); :mod:`matplotlib.pyplot` is never used.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from stagedecouple.drive.drives import Drive
from stagedecouple.figures.base import FigureData, column_slug, log_scale
from stagedecouple.figures.style import (
    LEGEND_FONTSIZE,
    STRATEGY_STYLES,
    axis_label,
    integer_ticks,
    legend_label,
    outside_legend,
)
from stagedecouple.io.tables import Table
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.adaptive_scenario import (
    AdaptiveRun,
    PayloadChange,
    ScenarioSettings,
    run_scenario,
)
from stagedecouple.studies.adaptive_uncertainty import StrategyRow, evaluate_over_uncertainty

__all__ = ["DEMO_PAYLOAD", "DEMO_PLANT", "AdaptiveSection", "adaptive_scenario",
           "adaptive_section", "adaptive_table", "comparison_figure", "estimate_figure",
           "peaks_figure"]


def _payload_marks(ax: Axes, run: AdaptiveRun) -> None:
    """A dotted line half a move before each payload change's move (it comes before it)."""
    for change in run.settings.payloads:
        ax.axvline(change.move - 0.5, color="0.5", ls=":", lw=1.0)


def _style(name: str) -> dict[str, Any]:
    return dict(STRATEGY_STYLES.get(name, {"color": "0.3", "linestyle": "-", "linewidth": 1.0}))


def peaks_figure(run: AdaptiveRun) -> tuple[Figure, FigureData]:
    """Peak |e_θ| of every step move (top) and scan move (middle), peak motor force (bottom).

    One line a strategy over the moves of each kind (moves numbered from 0 over
    the whole run, as ``stagedecouple adapt`` and ``--payload-at`` count them, on
    integer ticks); a dotted vertical line half a move before a payload change's move
    marks it (``--payload-at 10:…`` comes before move 10). Each strategy has its style
    in every figure (:data:`~stagedecouple.figures.style.STRATEGY_STYLES`); the legend
    is under the axes, off the data. The data:
    ``move``, ``start_s``, ``kind`` (0 step, 1 scan) and per strategy
    ``peak_theta_error_<name>_rad`` and ``peak_motor_force_<name>_n``.

    Parameters
    ----------
    run : AdaptiveRun
        The scenario's results.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.adaptive_scenario import ScenarioSettings, run_scenario
    >>> p = StageParameters()
    >>> run = run_scenario(p, p, settings=ScenarioSettings(moves=2), retune=False)
    >>> fig, data = peaks_figure(run)
    >>> data.n_rows, len(fig.axes), data.column("move").tolist()
    (2, 3, [0.0, 1.0])
    """
    moves = np.arange(run.settings.moves)
    kinds = np.array([run.settings.kind(m) for m in range(moves.size)])
    fig = Figure(figsize=(8.0, 8.0), layout="constrained")
    ax_step, ax_scan, ax_force = fig.subplots(3, 1, sharex=True)
    cols: dict[str, object] = {"move": moves, "start_s": run.move_time_s,
                               "kind": (kinds == "scan").astype(float)}
    for name, values in run.peak_theta_error_urad.items():
        style = _style(name)
        for ax, kind in ((ax_step, "step"), (ax_scan, "scan")):
            pick = kinds == kind
            ax.plot(moves[pick], values[pick], marker="o", ms=3, label=name, **style)
        ax_force.plot(moves, run.peak_force_n[name], marker="o", ms=3, label=name, **style)
        slug = column_slug(name)
        cols[f"peak_theta_error_{slug}_rad"] = values * 1e-6
        cols[f"peak_motor_force_{slug}_n"] = run.peak_force_n[name]
    for ax in (ax_step, ax_scan, ax_force):
        _payload_marks(ax, run)
        ax.grid(True, alpha=0.3)
    ax_step.set_ylabel("Step moves:\n" + axis_label("peak |e_θ|", "µrad"))
    ax_scan.set_ylabel("Scan moves:\n" + axis_label("peak |e_θ|", "µrad"))
    log_scale(ax_step, "y")
    log_scale(ax_scan, "y")
    fig.suptitle("Repeated moves; payload changes dotted")
    ax_force.set_ylabel(axis_label("Peak motor force", "N"))
    ax_force.set_xlabel(axis_label("Move (from 0, as stagedecouple adapt counts)"))
    integer_ticks(ax_force, "x")
    handles, labels = ax_step.get_legend_handles_labels()
    outside_legend(fig, handles=handles, labels=labels)  # under the axes: above, it hid the title
    return fig, FigureData.from_columns(cols)  # type: ignore[arg-type]


def estimate_figure(run: AdaptiveRun) -> tuple[Figure, FigureData]:
    """The estimated L_g2 (±2 standard errors) against the true one, over time.

    The estimate after each move is drawn at the move's end; frozen updates are
    open circles; the legend is under the axes, off the data. The data: ``time_s``
    (end of each move), ``true_L_g2_m``, ``L_g2_estimate_m``, ``L_g2_std_m``,
    ``frozen``, ``high_m`` and ``cutoff_hz`` (the adaptive hybrid after the move).

    Parameters
    ----------
    run : AdaptiveRun
        The scenario's results.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.adaptive_scenario import ScenarioSettings, run_scenario
    >>> p = StageParameters()
    >>> run = run_scenario(p, p, settings=ScenarioSettings(moves=2), retune=False)
    >>> fig, data = estimate_figure(run)
    >>> data.columns[:3]
    ('time_s', 'true_L_g2_m', 'L_g2_estimate_m')
    """
    n = run.settings.moves
    ends = np.append(run.move_time_s[1:], run.move_time_s[-1] + (
        run.move_time_s[-1] - run.move_time_s[-2] if n > 1 else 0.4))
    after = [*run.drives[1:], run.final_drive.to_dict()]
    fig = Figure(figsize=(8.0, 4.5), layout="constrained")
    ax = fig.subplots()
    est, std = run.L_g2_estimate_m * 1e3, run.L_g2_std_m * 1e3
    red = STRATEGY_STYLES["adaptive"]["color"]
    ax.step(np.append(0.0, ends), np.append(run.true_L_g2_m, run.true_L_g2_m[-1]) * 1e3,
            where="post", color="k", lw=1.2, label=legend_label("true L_g2"))
    ax.fill_between(ends, est - 2 * std, est + 2 * std, color=red, alpha=0.2, lw=0,
                    label="estimate ± 2 standard errors")
    ax.plot(ends, est, color=red, lw=1.0)
    live = ~run.frozen
    ax.plot(ends[live], est[live], "o", color=red, ms=4, label="estimate (update made)")
    ax.plot(ends[~live], est[~live], "o", mfc="none", color=red, ms=4,
            label="estimate (frozen)")
    ax.plot(ends, [d["high_m"] * 1e3 for d in after], "s", color="tab:blue", ms=3,
            label="adaptive hybrid's high height (controller's coordinates)")
    ax.set_xlabel(axis_label("Time", "s"))
    ax.set_ylabel(axis_label("Height above the CoR", "mm"))
    ax.grid(True, alpha=0.3)
    handles, labels = ax.get_legend_handles_labels()
    outside_legend(fig, handles=handles, labels=labels, ncols=2)
    ax.set_title("Online CoG estimate against the truth")
    data = FigureData.from_columns({
        "time_s": ends, "true_L_g2_m": run.true_L_g2_m, "L_g2_estimate_m": run.L_g2_estimate_m,
        "L_g2_std_m": run.L_g2_std_m, "frozen": run.frozen.astype(float),
        "high_m": [d["high_m"] for d in after], "cutoff_hz": [d["cutoff_hz"] for d in after]})
    return fig, data


def comparison_figure(rows: Sequence[StrategyRow]) -> tuple[Figure, FigureData]:
    """Bars of the nominal, Monte Carlo mean, p95 and largest peak θ_y error of each strategy.

    The last bar is "worst case found" when every row's worst case was searched, else
    "MC max" (the largest of the Monte Carlo stages: a lower bound of the worst case).

    The data: one row a strategy (``index``) with ``nominal_rad``, ``mean_rad``,
    ``p95_rad`` and ``worst_rad`` (inf where unstable).

    Parameters
    ----------
    rows : sequence of StrategyRow
        The table of :func:`stagedecouple.studies.adaptive_uncertainty.evaluate_over_uncertainty`.

    Examples
    --------
    >>> from stagedecouple.studies.adaptive_uncertainty import StrategyRow
    >>> rows = [StrategyRow("CoR", 111.5, 113.7, 134.9, 174.2, True, 0, 50),
    ...         StrategyRow("adaptive", 6.1, 6.9, 8.8, 14.2, True, 20, 50)]
    >>> fig, data = comparison_figure(rows)
    >>> data.column("worst_rad").tolist()
    [0.0001742, 1.42e-05]
    """
    fig = Figure(figsize=(8.0, 4.5), layout="constrained")
    ax = fig.subplots()
    x = np.arange(len(rows))
    searched = bool(rows) and all(r.searched for r in rows)
    keys = (("nominal_urad", "nominal"), ("mean_urad", "MC mean"), ("p95_urad", "MC p95"),
            ("worst_urad", "worst case found" if searched else "MC max"))
    width = 0.2
    for i, (key, label) in enumerate(keys):
        ax.bar(x + (i - 1.5) * width, [getattr(r, key) for r in rows], width, label=label)
    ax.set_xticks(x, [r.name for r in rows], rotation=20)
    log_scale(ax, "y")
    ax.set_ylabel(axis_label("Peak |θ_y error| of the step test", "µrad"))
    ax.set_title("Strategies on the uncertainty set (±10 % every parameter, ±20 % CoG)")
    ax.legend(fontsize=LEGEND_FONTSIZE, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.grid(True, axis="y", alpha=0.3)
    data = FigureData.from_columns({
        "index": x.astype(float), **{f"{k.removesuffix('_urad')}_rad":
                                     [getattr(r, k) * 1e-6 for r in rows] for k, _ in keys}})
    return fig, data


@dataclass(frozen=True)
class AdaptiveSection:
    """What a report section on the adaptive hybrid needs: the run, the table, the figures.

    Parameters
    ----------
    run : AdaptiveRun
        The scenario on the demonstration plant.
    rows : tuple of StrategyRow
        The strategies on the uncertainty set (the goals' table).
    table : Table
        ``rows`` as a table (CSV, Markdown, HTML).
    figures : tuple of (str, Figure, FigureData)
        Name (a file name without extension), figure and data of each figure.
    goals : dict of str to float
        The goals' measured ratios: ``worst_over_cor_nominal`` (goal ≤ 0.2),
        ``worst_over_true_tuned`` and ``worst_over_true_optimal`` (goal ≤ 1.5), and
        ``moves`` (goal ≤ 20).
    """

    run: AdaptiveRun
    rows: tuple[StrategyRow, ...]
    table: Table
    figures: tuple[tuple[str, Figure, FigureData], ...]
    goals: dict[str, float]

    def to_dict(self) -> dict[str, Any]:
        """JSON form (the run, the table's rows, the goals; not the figures)."""
        return {"run": self.run.to_dict(), "rows": [r.to_dict() for r in self.rows],
                "goals": dict(self.goals)}


DEMO_PLANT = {"L_g2": -0.058, "L_fx1": 0.023, "M_x2": 5.6}
"""The demonstration's true stage: Table I with these values (a CoG 7 mm lower, a motor
2 mm higher, 6 % more mass than the model)."""

DEMO_PAYLOAD = PayloadChange(10, 1.0, 0.05)
"""1 kg at 50 mm above the CoR, before move 10 of 20."""


def adaptive_section(
    *,
    nominal: StageParameters | None = None,
    plant: StageParameters | None = None,
    scenario: ScenarioSettings | None = None,
    n_samples: int = 50,
    seed: int = 0,
    robust_drive: Drive | None = None,
    retune_samples: int = 8,
    worst_search: bool = True,
    retune: bool = True,
) -> AdaptiveSection:
    """The report section on the adaptive hybrid: scenario, comparison table, three figures.

    The scenario (:func:`~stagedecouple.studies.adaptive_scenario.run_scenario`) runs on
    ``plant`` (default: Table I changed by :data:`DEMO_PLANT`, with
    :data:`DEMO_PAYLOAD`); the table is
    :func:`~stagedecouple.studies.adaptive_uncertainty.evaluate_over_uncertainty` (with the
    defaults about 4 minutes on this project's machine, most of it the
    worst-case searches). Figures: ``adaptive_peaks``, ``adaptive_estimate``,
    ``adaptive_comparison``.

    Parameters
    ----------
    nominal : StageParameters, optional
        The model (default Table I).
    plant : StageParameters, optional
        The true stage of the scenario.
    scenario : ScenarioSettings, optional
        Its moves, noise and payloads (default 20 moves, the demo payload).
    n_samples : int
        Monte Carlo stages of the table.
    seed : int
        Their seed.
    robust_drive : Drive, optional
        The robust hybrid (``optimize``) to include.
    retune_samples : int
        Stages re-tuned by a fresh FRF measurement for the table.
    worst_search : bool
        Whether to run the worst-case searches.
    retune : bool
        Whether the scenario runs the re-tuning strategy (an FRF experiment and a fit
        after every payload change).

    Examples
    --------
    >>> from stagedecouple.studies.adaptive_scenario import ScenarioSettings
    >>> s = adaptive_section(scenario=ScenarioSettings(moves=2), n_samples=2, retune_samples=0,
    ...                      worst_search=False, retune=False)
    >>> [name for name, _, _ in s.figures]
    ['adaptive_peaks', 'adaptive_estimate', 'adaptive_comparison']
    """
    run, scenario_figures = adaptive_scenario(nominal=nominal, plant=plant, scenario=scenario,
                                              robust_drive=robust_drive, retune=retune)
    rows, table, goals, comparison = adaptive_table(nominal=nominal, scenario=scenario,
                                                    n_samples=n_samples, seed=seed,
                                                    robust_drive=robust_drive,
                                                    retune_samples=retune_samples,
                                                    worst_search=worst_search)
    return AdaptiveSection(run, rows, table, (*scenario_figures, comparison), goals)


def adaptive_scenario(
    *,
    nominal: StageParameters | None = None,
    plant: StageParameters | None = None,
    scenario: ScenarioSettings | None = None,
    robust_drive: Drive | None = None,
    retune: bool = True,
) -> tuple[AdaptiveRun, tuple[tuple[str, Figure, FigureData], ...]]:
    """The scenario half of :func:`adaptive_section`: the run and its two figures.

    It needs nothing of :func:`adaptive_table`, so the report computes the two halves
    side by side; the arguments mean what they mean there.

    Parameters
    ----------
    nominal : StageParameters, optional
        The model (default Table I).
    plant : StageParameters, optional
        The true stage of the scenario.
    scenario : ScenarioSettings, optional
        Its moves, noise and payloads.
    robust_drive : Drive, optional
        The robust hybrid to include.
    retune : bool
        Whether the scenario runs the re-tuning strategy.

    Examples
    --------
    >>> from stagedecouple.figures.adaptive import ScenarioSettings  # the studies' settings
    >>> run, figs = adaptive_scenario(scenario=ScenarioSettings(moves=2), retune=False)
    >>> [name for name, _, _ in figs]
    ['adaptive_peaks', 'adaptive_estimate']
    """
    nom = nominal or StageParameters()
    true = plant or nom.replace(**DEMO_PLANT)
    cfg = scenario or ScenarioSettings(payloads=(DEMO_PAYLOAD,))
    run = run_scenario(nom, true, settings=cfg, robust_drive=robust_drive, retune=retune)
    return run, (("adaptive_peaks", *peaks_figure(run)),
                 ("adaptive_estimate", *estimate_figure(run)))


def _strategy_table(rows: Sequence[StrategyRow]) -> Table:
    """The strategies as a table: the worst column named for how it was found, whole moves.

    The worst column is ``worst case found [µrad]`` where every row's was searched (a lower
    bound), ``MC max [µrad]`` where none was (the largest of the Monte Carlo stages), and
    ``worst [µrad]`` with a ``worst found by`` column where the rows differ. ``moves
    adapted`` is given for the strategies that adapt on line (empty for the others); ``MC
    stages`` is how many stages each row's statistics are over.

    Parameters
    ----------
    rows : sequence of StrategyRow
        The table of :func:`stagedecouple.studies.adaptive_uncertainty.evaluate_over_uncertainty`.

    Examples
    --------
    >>> from stagedecouple.studies.adaptive_uncertainty import StrategyRow
    >>> t = _strategy_table([StrategyRow("CoR", 111.5, 113.7, 134.9, 150.9, False, 0, 32),
    ...                     StrategyRow("adaptive", 6.8, 7.2, 9.4, 11.3, False, 10.0, 32)])
    >>> t.headers[4], t.rows[1][5], t.rows[0][5]
    ('MC max [µrad]', 10.0, None)
    """
    searched = {r.searched for r in rows}
    mixed = len(searched) > 1
    if mixed:
        worst = ("worst_urad", "worst [µrad]")
    elif searched == {True}:
        worst = ("worst_case_urad", "worst case found [µrad]")
    else:
        worst = ("mc_max_urad", "MC max [µrad]")
    columns = [("strategy", "strategy"), ("nominal_urad", "nominal [µrad]"),
               ("mc_mean_urad", "MC mean [µrad]"), ("mc_p95_urad", "MC p95 [µrad]"), worst]
    if mixed:
        columns.append(("worst_found_by", "worst found by"))
    columns += [("moves_adapted", "moves adapted"), ("n_samples", "MC stages")]
    cells = []
    for r in rows:
        row: list[str | float | None] = [r.name, r.nominal_urad, r.mean_urad, r.p95_urad,
                                         r.worst_urad]
        if mixed:
            row.append("search (lower bound)" if r.searched else f"max of {r.n_samples}")
        adapts = r.moves_to_converge is not None and r.moves_to_converge > 0
        row += [float(r.moves_to_converge) if adapts and r.moves_to_converge is not None
                else None, float(r.n_samples)]
        cells.append(tuple(row))
    return Table(tuple(c for c, _ in columns), tuple(h for _, h in columns), tuple(cells))


def adaptive_table(
    *,
    nominal: StageParameters | None = None,
    scenario: ScenarioSettings | None = None,
    n_samples: int = 50,
    seed: int = 0,
    robust_drive: Drive | None = None,
    retune_samples: int = 8,
    worst_search: bool = True,
) -> tuple[tuple[StrategyRow, ...], Table, dict[str, float],
           tuple[str, Figure, FigureData]]:
    """The table half of :func:`adaptive_section`: rows, table, goals, comparison figure.

    The strategies over the uncertainty set with the scenario's moves and noise and
    no payload; the arguments mean what they mean in :func:`adaptive_section`.

    Parameters
    ----------
    nominal : StageParameters, optional
        The model (default Table I).
    scenario : ScenarioSettings, optional
        The adaptation's moves and noise (its payloads are left out).
    n_samples : int
        Monte Carlo stages of the table.
    seed : int
        Their seed.
    robust_drive : Drive, optional
        The robust hybrid to include.
    retune_samples : int
        Stages re-tuned by a fresh FRF measurement.
    worst_search : bool
        Whether to run the worst-case searches.

    Examples
    --------
    >>> from stagedecouple.figures.adaptive import ScenarioSettings  # the studies' settings
    >>> rows, table, goals, (name, _, _) = adaptive_table(
    ...     scenario=ScenarioSettings(moves=2), n_samples=2, retune_samples=0,
    ...     worst_search=False)
    >>> name, goals["moves"]
    ('adaptive_comparison', 2.0)
    """
    nom = nominal or StageParameters()
    cfg = scenario or ScenarioSettings(payloads=(DEMO_PAYLOAD,))
    table_cfg = replace(cfg, payloads=())
    rows = tuple(evaluate_over_uncertainty(nom, n_samples=n_samples, seed=seed, scenario=table_cfg,
                                           robust_drive=robust_drive,
                                           retune_samples=retune_samples,
                                           worst_search=worst_search))
    table = _strategy_table(rows)
    by = {r.name: r for r in rows}
    goals: dict[str, float] = {"moves": float(cfg.moves)}
    if "adaptive" in by:
        worst = by["adaptive"].worst_urad
        goals["worst_over_cor_nominal"] = worst / by["CoR"].nominal_urad
        goals["worst_over_true_tuned"] = worst / by["true-tuned"].worst_urad
        goals["worst_over_true_optimal"] = worst / by["true-optimal"].worst_urad
    return rows, table, goals, ("adaptive_comparison", *comparison_figure(rows))
