"""The coupling map of a 6-DOF stage: the off-diagonal task plant relative to its diagonal.

The task plant (virtual wrench → control-point pose,
:func:`~stagedecouple.drive.virtual_point.task_response`) is 6 × 6; its coupling map is the
dimensionless ``|G_ij| / √(|G_ii| |G_jj|)``
(:meth:`~stagedecouple.drive.virtual_point.TaskResponse.coupling`). A drive only moves the
point where each *force* acts, so the torque columns are the same for every drive; the
figure draws the force columns, one panel per force axis
(columns f_x, f_y, f_z): the largest coupling of that force into a rotation (top row, the
paper's g21 generalized) and into another translation (bottom row), a line a drive in the
style of every figure (:func:`~stagedecouple.figures.style.drive_styles`), each axis's
break frequency dotted. The exact drive's entries are round-off and are left off the
scale, with a note of their bound in the legend. The CSV holds every off-diagonal entry of the force
columns per drive, and the two maxima drawn.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from numpy.typing import ArrayLike

from stagedecouple._typing import FloatArray
from stagedecouple.drive.drives import DriveKind
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    PointDriveLike,
    TaskResponse,
    break_frequencies_hz,
    task_responses,
)
from stagedecouple.errors import InputError
from stagedecouple.figures.base import FigureData, log_scale, style_frequency_axis, unique_slugs
from stagedecouple.figures.style import (
    axis_label,
    drive_styles,
    legend_label,
    outside_legend,
)
from stagedecouple.model.rigid_body import RigidStage

__all__ = [
    "COUPLING_FREQUENCY_HZ",
    "ROUND_OFF",
    "coupling_drives",
    "coupling_figure",
    "crossover_couplings",
    "crossover_responses",
    "drive_kind",
    "force_couplings",
]

COUPLING_FREQUENCY_HZ = (1.0, 1000.0, 241)
"""The coupling map's grid: ``(first, last, points)``, log-spaced, Hz."""

ROUND_OFF = 1e-12
"""A drive whose every coupling is below this is round-off (the exact drive on its own model):
named in the legend with its bound, not drawn."""

_FORCES = ("f_x", "f_y", "f_z")
_AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
_SYMBOL = {"x": "x", "y": "y", "z": "z", "theta_x": r"\theta_x", "theta_y": r"\theta_y",
           "theta_z": r"\theta_z", "f_x": "f_x", "f_y": "f_y", "f_z": "f_z"}


def coupling_drives() -> tuple[PointDriveLike, ...]:
    """The drives of the coupling map: CoR, CoG, combined CoG, the hybrid, exact.

    The hybrid is the CoR/CoG one with each force axis's break frequency as its cutoff
    (the defaults of :class:`~stagedecouple.drive.virtual_point.HybridPointDrive`).

    Examples
    --------
    >>> [d.label for d in coupling_drives()]
    ['CoR', 'CoG', 'combined CoG', 'hybrid (CoR, CoG)', 'exact']
    """
    return (PointDrive("cor"), PointDrive("cog"), PointDrive("combined"), HybridPointDrive(),
            ExactPointDrive())


def drive_kind(drive: PointDriveLike) -> DriveKind:
    """The kind a 6-DOF drive is drawn as: a fixed point, a hybrid or the exact drive.

    Parameters
    ----------
    drive : PointDrive, HybridPointDrive or ExactPointDrive
        The drive.

    Examples
    --------
    >>> drive_kind(PointDrive("cog")), drive_kind(ExactPointDrive())
    (<DriveKind.FIXED: 'fixed'>, <DriveKind.EXACT: 'exact'>)
    """
    if isinstance(drive, HybridPointDrive):
        return DriveKind.HYBRID
    if isinstance(drive, ExactPointDrive):
        return DriveKind.EXACT
    return DriveKind.FIXED


def force_couplings(response: TaskResponse) -> tuple[FloatArray, FloatArray]:
    """The largest coupling of each force into a rotation and into another translation.

    ``rotation[j] = max_k c[θ_k, f_j]`` and ``translation[j] = max_{i ≠ j} c[p_i, f_j]``,
    c the coupling map ``|G_ij| / √(|G_ii| |G_jj|)`` of the task plant.

    Parameters
    ----------
    response : TaskResponse
        A task plant (outputs x … theta_z, inputs f_x … tau_z).

    Returns
    -------
    rotation, translation : ndarray, shape (3, F)
        Per force axis f_x, f_y, f_z, dimensionless.

    Examples
    --------
    >>> from stagedecouple.drive.virtual_point import task_response
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> rot, tr = force_couplings(task_response(example_stage(), PointDrive("cor"), [13.437]))
    >>> round(float(rot[0, 0]), 3), bool(tr[0, 0] < 0.1 * rot[0, 0])
    (0.497, True)
    """
    if response.outputs != _AXES or response.inputs[:3] != _FORCES:
        raise InputError("a coupling map needs the task plant (x … theta_z, f_x … tau_z)")
    c = response.coupling()
    rotation = c[3:, :3, :].max(axis=0)
    translation = np.stack([np.delete(c[:3, j, :], j, axis=0).max(axis=0) for j in range(3)])
    return np.asarray(rotation, dtype=float), np.asarray(translation, dtype=float)


def crossover_couplings(stage: RigidStage, drives: Sequence[PointDriveLike]) -> FloatArray:
    """Each drive's force→rotation coupling at each force axis's break frequency, ``[D, 3]``.

    Entry ``[d, j]`` is ``max_k |θ_k/f_j| / √(|x_j/f_j| |θ_k/τ_k|)`` of drive d at the break
    frequency of force axis j
    (:func:`~stagedecouple.drive.virtual_point.break_frequencies_hz`), where the CoR and CoG
    drives' couplings cross.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The drives.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> c = crossover_couplings(example_stage(), coupling_drives())
    >>> bool(np.all(c[3] < np.minimum(c[0], c[1]))), bool(c[4].max() < 1e-12)
    (True, True)
    """
    out = np.zeros((len(drives), 3))
    for d, response in enumerate(crossover_responses(stage, drives)):
        rotation, _ = force_couplings(response)
        out[d] = np.diag(rotation)  # axis j at its own break frequency
    return out


def crossover_responses(stage: RigidStage, drives: Sequence[PointDriveLike]
                        ) -> list[TaskResponse]:
    """Each drive's task plant at the three force axes' break frequencies (``F = 3``).

    Frequency j is force axis j's break frequency
    (:func:`~stagedecouple.drive.virtual_point.break_frequencies_hz`), where the CoR and CoG
    drives' couplings cross: ``response[:, j, j]`` is force j's column there. One
    :func:`~stagedecouple.drive.virtual_point.task_responses` for all the drives, read by
    :func:`crossover_couplings` and the report's table.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive
        The drives.

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> [r.response.shape for r in crossover_responses(example_stage(), [PointDrive("cor")])]
    [(6, 6, 3)]
    """
    return task_responses(stage, drives, break_frequencies_hz(stage))


def _bound(value: float) -> str:
    """A power of ten above ``value``: ``1e-16``."""
    return f"1e{math.ceil(math.log10(value))}" if value > 0.0 else "1e-300"


def coupling_figure(
    stage: RigidStage,
    *,
    drives: Sequence[PointDriveLike] | None = None,
    frequency_hz: ArrayLike | None = None,
    title: str | None = None,
) -> tuple[Figure, FigureData]:
    """The coupling map of a 6-DOF stage per drive: a panel per force axis, two rows.

    Top row: the largest coupling of f_j into a rotation, ``max_k c[θ_k, f_j]``; bottom
    row: into another translation, ``max_{i ≠ j} c[p_i, f_j]`` (:func:`force_couplings`),
    c = ``|G_ij| / √(|G_ii| |G_jj|)``. The torque columns do not depend on the drive and
    are not drawn. A drive whose couplings are all round-off (below :data:`ROUND_OFF`: the
    exact drive on its own model) is left off the scale, named in the legend with their
    bound.

    Parameters
    ----------
    stage : RigidStage
        The stage.
    drives : sequence of PointDrive, HybridPointDrive or ExactPointDrive, optional
        The drives (default :func:`coupling_drives`).
    frequency_hz : array_like, optional
        The frequencies, Hz (default :data:`COUPLING_FREQUENCY_HZ`).
    title : str, optional
        The figure's title (default none).

    Returns
    -------
    (Figure, FigureData)
        The figure; its data: ``frequency_hz``, then per drive (slug of its label)
        ``{slug}_{output}_per_{force}`` for every off-diagonal entry of the force columns
        and the two maxima drawn, ``{slug}_rotation_per_{force}`` and
        ``{slug}_translation_per_{force}`` (dimensionless).

    Examples
    --------
    >>> from stagedecouple.model.rigid_file import example_stage
    >>> fig, data = coupling_figure(example_stage())
    >>> len(fig.axes), data.columns[:2], data.n_rows
    (6, ('frequency_hz', 'CoR_y_per_f_x'), 241)
    """
    drives = tuple(coupling_drives() if drives is None else drives)
    if not drives:
        raise InputError("a coupling map needs at least one drive")
    if frequency_hz is None:
        lo, hi, n = COUPLING_FREQUENCY_HZ
        frequency_hz = np.geomspace(lo, hi, n)
    responses = task_responses(stage, drives, frequency_hz)
    f = responses[0].frequency_hz
    labels = [d.label for d in drives]
    kinds = [drive_kind(d) for d in drives]
    styles = drive_styles(kinds, len(drives), labels)
    breaks = break_frequencies_hz(stage)

    fig = Figure(figsize=(12, 6.6), layout="constrained")
    axes = fig.subplots(2, 3, sharex=True, sharey="row")
    columns: dict[str, FloatArray] = {"frequency_hz": f}
    round_off, hidden = 0.0, []
    for d, (slug, r, style, label) in enumerate(zip(unique_slugs(labels), responses, styles,
                                                    labels, strict=True)):
        c = r.coupling()
        for j, force in enumerate(_FORCES):
            for i, out in enumerate(_AXES):
                if i != j:
                    columns[f"{slug}_{out}_per_{force}"] = c[i, j]
        rotation, translation = force_couplings(r)
        for j, force in enumerate(_FORCES):
            columns[f"{slug}_rotation_per_{force}"] = rotation[j]
            columns[f"{slug}_translation_per_{force}"] = translation[j]
        largest = max(float(rotation.max()), float(translation.max()))
        if largest < ROUND_OFF:
            hidden.append(d)
            round_off = max(round_off, largest)
            continue
        drawn = {**style, "zorder": 2.0 + 0.01 * (len(drives) - d)}  # the first on top
        for j in range(3):
            axes[0, j].plot(f, rotation[j], label=legend_label(label), **drawn)
            axes[1, j].plot(f, translation[j], label=legend_label(label), **drawn)
    for j, force in enumerate(_FORCES):
        sym = _SYMBOL[force]
        axes[0, j].set_title(rf"${sym}$ → rotation (break {breaks[j]:.1f} Hz)", fontsize=10)
        axes[1, j].set_title(rf"${sym}$ → other translations", fontsize=10)
        for row in range(2):
            ax = axes[row, j]
            style_frequency_axis(ax)
            log_scale(ax, "y")
            ax.axvline(breaks[j], color="0.5", linestyle=":", linewidth=1.0, zorder=1)
        axes[1, j].set_xlabel(axis_label("Frequency", "Hz"))
    axes[0, 0].set_ylabel(r"max$_k\ |\theta_k/f_j|\ /\ \sqrt{|x_j/f_j|\,|\theta_k/\tau_k|}$")
    axes[1, 0].set_ylabel(r"max$_{i\neq j}\ |p_i/f_j|\ /\ \sqrt{|p_i/f_i|\,|p_j/f_j|}$")
    handles, texts = axes[0, 0].get_legend_handles_labels()
    for d in hidden:  # in the legend, in its style, with the bound of its values
        handles.append(Line2D([], [], **styles[d]))
        texts.append(f"{legend_label(labels[d])} (below {_bound(round_off)}: round-off, "
                     "not drawn)")
    outside_legend(fig, handles=handles, labels=texts, where="lower center", ncols=len(drives))
    if title:
        fig.suptitle(title, fontsize=11)
    return fig, FigureData.from_columns(columns)
