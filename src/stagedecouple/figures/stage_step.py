"""The step test of a stage model's loop (``step --stage six.toml --out DIR``): the stepped
axis, every other axis's deviation, every actuator's force over time.

Like :mod:`stagedecouple.figures.step`, it takes results (the time series of
:func:`~stagedecouple.loop.timeresp.step_signals`) and returns a matplotlib
:class:`~matplotlib.figure.Figure` with the :class:`~stagedecouple.figures.base.FigureData`
behind it: ``time_s`` and one column a named loop output, its SI unit in the name
(``x_a_m``, ``f_x1_n``, ``e_theta_y_rad``, ``theta_y_pose_rad``). Plots use µm, µrad, N.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure

from stagedecouple._typing import FloatArray
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, column_slug, unique_slugs
from stagedecouple.figures.style import LEGEND_FONTSIZE, axis_label
from stagedecouple.model.protocol import StageModel

__all__ = ["stage_step_data", "stage_step_figure"]

_UNIT_SLUGS = {"m": "m", "rad": "rad", "N": "n", "N·m": "n_m"}


def _unit_slug(unit: str) -> str:
    return _UNIT_SLUGS.get(unit, column_slug(unit).lower())


def stage_step_data(time_s: FloatArray, signals: Mapping[str, FloatArray],
                    units: Mapping[str, str]) -> FigureData:
    """The CSV of a stage step test: ``time_s``, then each signal as ``{name}_{unit}``, SI.

    Parameters
    ----------
    time_s : ndarray, shape (K,)
        The sample times, s.
    signals : mapping of str to ndarray, shape (K,)
        The named loop outputs, in order.
    units : mapping of str to str
        Each signal's SI unit (``m``, ``rad``, ``N``, ``N·m``).

    Examples
    --------
    >>> import numpy as np
    >>> d = stage_step_data(np.array([0.0, 1e-4]), {"f_x1": np.ones(2), "e_x": np.zeros(2)},
    ...                     {"f_x1": "N", "e_x": "m"})
    >>> d.columns
    ('time_s', 'f_x1_n', 'e_x_m')
    """
    names = unique_slugs([f"{column_slug(name)}_{_unit_slug(units[name])}" for name in signals])
    if "time_s" in names:
        raise InputError("a signal of the loop is named time (its column would be time_s)")
    columns: dict[str, FloatArray] = {"time_s": np.asarray(time_s, dtype=float)}
    columns.update({slug: np.asarray(signals[name], dtype=float)
                    for slug, name in zip(names, signals, strict=True)})
    return FigureData.from_columns(columns)


def stage_step_figure(time_s: FloatArray, signals: Mapping[str, FloatArray], *,
                      model: StageModel, axis: str, step: float) -> tuple[Figure, FigureData]:
    """The step on ``axis``: its pose and reference, every other axis's error, the forces.

    Parameters
    ----------
    time_s : ndarray, shape (K,)
        The sample times, s.
    signals : mapping of str to ndarray, shape (K,)
        The loop's named outputs (``{axis}_pose``, ``e_{axis}``, the actuators, …).
    model : StageModel
        Names the signals and gives their units (the task axes, actuators, sensors).
    axis : str
        The stepped axis.
    step : float
        The step, in the axis's unit.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import PointDrive, distribution_system
    >>> from stagedecouple.loop.stage_loop import loop_outputs, stage_loop
    >>> from stagedecouple.loop.timeresp import step_signals
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> st = example_stage()
    >>> sl = stage_loop(st, distribution_system(st, PointDrive("cog")))
    >>> t, y, _ = step_signals(sl.system[None], 1e-4, 0.05, outputs=loop_outputs(st),
    ...                        step_input="x_ref")
    >>> fig, data = stage_step_figure(t, {k: v[0] for k, v in y.items()}, model=st,
    ...                               axis="x", step=1e-4)
    >>> len(fig.axes), data.columns[0]
    (3, 'time_s')
    """
    axes, actuators = tuple(model.axes), tuple(model.actuators)
    units = {s.name: s.unit for s in (*model.sensors, *actuators, *axes)}
    if axis not in units:
        raise InputError(f"axis must be one of {', '.join(a.name for a in axes)}, got {axis!r}")
    every = {}
    for name in signals:
        base = name.removeprefix("e_").removesuffix("_pose")
        every[name] = units.get(name, units.get(base, ""))
    fig = Figure(figsize=(7.5, 7.5), layout="constrained")
    ax_a, ax_e, ax_f = fig.subplots(3, 1, sharex=True)
    micro = "µrad" if units[axis] == "rad" else "µm"
    ax_a.plot(time_s, np.asarray(signals[f"{axis}_pose"]) * 1e6, label=f"{axis} (pose)")
    ax_a.axhline(step * 1e6, color="0.5", ls=":", label=f"{axis}*")
    ax_a.set_ylabel(f"{axis} [{micro}]")
    ax_a.legend(fontsize=LEGEND_FONTSIZE)
    for a in axes:
        if a.name != axis and f"e_{a.name}" in signals:
            unit = "µrad" if a.unit == "rad" else "µm"
            ax_e.plot(time_s, -np.asarray(signals[f"e_{a.name}"]) * 1e6,
                      label=f"{a.name} [{unit}]")
    ax_e.set_ylabel("Other axes [µm, µrad]")
    ax_e.legend(fontsize=LEGEND_FONTSIZE, ncols=2)
    for a in actuators:
        if a.name in signals:
            ax_f.plot(time_s, signals[a.name], label=f"{a.name} [{a.unit}]")
    ax_f.set_ylabel("Actuators [N]")
    ax_f.set_xlabel(axis_label("Time", "s"))
    ax_f.legend(fontsize=LEGEND_FONTSIZE, ncols=4)
    for ax in (ax_a, ax_e, ax_f):
        ax.grid(True, alpha=0.4)
    ax_a.set_title(f"A {step * 1e6:g} {micro} step on {axis}")
    return fig, stage_step_data(time_s, signals, every)
