"""Figures of the adaptive hybrid: peak errors per move, the estimate against the truth.

Each function takes an :class:`~stagedecouple.studies.adaptive.AdaptiveRun` and
returns a matplotlib :class:`~matplotlib.figure.Figure` with the
:class:`~stagedecouple.figures.frequency.FigureData` behind it (SI units in the
CSV: rad, m, N, s); :mod:`matplotlib.pyplot` is never used.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from stagedecouple.figures.frequency import FigureData, column_slug
from stagedecouple.studies.adaptive import AdaptiveRun

__all__ = ["estimate_figure", "peaks_figure"]


def _payload_marks(ax: object, run: AdaptiveRun) -> None:
    for change in run.settings.payloads:
        ax.axvline(change.move + 1, color="0.5", ls=":", lw=1.0)  # type: ignore[attr-defined]


def peaks_figure(run: AdaptiveRun) -> tuple[Figure, FigureData]:
    """Peak |e_θ| of every move for each strategy (top) and the peak motor force (bottom).

    Moves are numbered from 1; dotted lines mark the payload changes. The
    data: ``move``, ``start_s``, ``kind`` (0 step, 1 scan) and per strategy
    ``peak_theta_error_<name>_rad`` and ``peak_motor_force_<name>_n``.

    Parameters
    ----------
    run : AdaptiveRun
        The scenario's results.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.adaptive import ScenarioSettings, run_scenario
    >>> p = StageParameters()
    >>> fig, data = peaks_figure(run_scenario(p, p, ScenarioSettings(moves=2), retune=False))
    >>> data.n_rows, len(fig.axes)
    (2, 2)
    """
    moves = np.arange(1, run.settings.moves + 1)
    fig = Figure(figsize=(8.0, 6.0), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    cols: dict[str, object] = {
        "move": moves, "start_s": run.move_time_s,
        "kind": [0.0 if run.settings.kind(m) == "step" else 1.0 for m in range(moves.size)]}
    for name, values in run.peak_theta_error_urad.items():
        style = {"adaptive": ("C3", "-", 2.0), "true-tuned": ("k", "--", 1.2)}.get(
            name, (None, "-", 1.0))
        ax1.plot(moves, values, marker="o", ms=3, color=style[0], ls=style[1], lw=style[2],
                 label=name)
        ax2.plot(moves, run.peak_force_n[name], marker="o", ms=3, color=style[0], ls=style[1],
                 lw=style[2], label=name)
        slug = column_slug(name)
        cols[f"peak_theta_error_{slug}_rad"] = values * 1e-6
        cols[f"peak_motor_force_{slug}_n"] = run.peak_force_n[name]
    for ax in (ax1, ax2):
        _payload_marks(ax, run)
        ax.grid(True, alpha=0.3)
    ax1.set_ylabel("peak |e_θ| of the move, µrad")
    ax1.set_yscale("log")
    kinds = " / ".join(run.settings.pattern)
    ax1.set_title(f"Repeated moves ({kinds}), payload changes dotted")
    ax1.legend(fontsize=8, ncol=3)
    ax2.set_ylabel("peak motor force, N")
    ax2.set_xlabel("move")
    return fig, FigureData.from_columns(cols)  # type: ignore[arg-type]


def estimate_figure(run: AdaptiveRun) -> tuple[Figure, FigureData]:
    """The estimated L_g2 (±2 standard errors) against the true one, over time.

    The estimate after each move is drawn at the move's end; frozen updates are
    open circles. The data: ``time_s`` (end of each move), ``true_L_g2_m``,
    ``L_g2_estimate_m``, ``L_g2_std_m``, ``frozen``, ``high_m`` and ``cutoff_hz``
    (the adaptive hybrid after the move).

    Parameters
    ----------
    run : AdaptiveRun
        The scenario's results.

    Examples
    --------
    >>> from stagedecouple.model.parameters import StageParameters
    >>> from stagedecouple.studies.adaptive import ScenarioSettings, run_scenario
    >>> p = StageParameters()
    >>> fig, data = estimate_figure(run_scenario(p, p, ScenarioSettings(moves=2), retune=False))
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
    ax.step(np.append(0.0, ends), np.append(run.true_L_g2_m, run.true_L_g2_m[-1]) * 1e3,
            where="post", color="k", lw=1.2, label="true L_g2")
    ax.fill_between(ends, est - 2 * std, est + 2 * std, color="C3", alpha=0.2, lw=0)
    ax.plot(ends, est, color="C3", lw=1.0)
    live = ~run.frozen
    ax.plot(ends[live], est[live], "o", color="C3", ms=4, label="estimate (update made)")
    ax.plot(ends[~live], est[~live], "o", mfc="none", color="C3", ms=4, label="estimate (frozen)")
    ax.plot(ends, [d["high_m"] * 1e3 for d in after], "s", color="C0", ms=3,
            label="adaptive hybrid's high height (controller's coordinates)")
    ax.set_xlabel("time, s")
    ax.set_ylabel("height above the CoR, mm")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Online CoG estimate against the truth")
    data = FigureData.from_columns({
        "time_s": ends, "true_L_g2_m": run.true_L_g2_m, "L_g2_estimate_m": run.L_g2_estimate_m,
        "L_g2_std_m": run.L_g2_std_m, "frozen": run.frozen.astype(float),
        "high_m": [d["high_m"] for d in after], "cutoff_hz": [d["cutoff_hz"] for d in after]})
    return fig, data
