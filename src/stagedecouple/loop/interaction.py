r"""Interaction between the loops of Fig. 9: relative gain array and Gershgorin dominance.

The coupling between the x and θ_y loops is measured on the plant ``G`` (outputs
(x_m, θ_y), inputs (f_x, τ_y), laid out ``[..., output, input, frequency]``) and on the
compensated system ``Q = G diag(c1, c2)``: the relative gain array ``Λ = G ∘ (G⁻¹)ᵀ`` and
the Gershgorin (Direct Nyquist Array) column and row dominance ratios. Everything is
vectorized over frequency (Hz at the interface).

Contents
--------
:func:`relative_gain_array`, :func:`column_dominance`, :func:`row_dominance`
    Interaction measures of a 2×2 frequency response.
:func:`interaction_table`
    Per drive, the worst column-1 dominance and RGA deviation over a band.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, design_label
from stagedecouple.errors import InputError
from stagedecouple.io.tables import json_float
from stagedecouple.loop.frequency import as_frequencies, drive_frequency_response
from stagedecouple.model.parameters import StageParameters

__all__ = [
    "InteractionRow",
    "column_dominance",
    "interaction_table",
    "relative_gain_array",
    "row_dominance",
]


def _as_2x2(response: ArrayLike, name: str) -> ComplexArray:
    g = np.asarray(response, dtype=complex)
    if g.ndim < 3 or g.shape[-3:-1] != (2, 2):
        raise InputError(
            f"{name} must be laid out [..., output, input, frequency] with a 2×2 "
            f"plant, got shape {g.shape}"
        )
    return g


def _diagonal(controllers: ArrayLike | None, g: ComplexArray) -> ComplexArray:
    """The controller responses ``(c1, c2)`` broadcast to ``[..., 2, F]`` (ones if None)."""
    if controllers is None:
        return np.ones((*g.shape[:-3], 2, g.shape[-1]), dtype=complex)
    c = np.asarray(controllers, dtype=complex)
    if c.ndim < 2 or c.shape[-2] != 2 or c.shape[-1] != g.shape[-1]:
        raise InputError(
            f"controller responses must be shaped [2, {g.shape[-1]}] (c1, c2 at each "
            f"frequency), got {c.shape}"
        )
    return c


def relative_gain_array(response: ArrayLike) -> ComplexArray:
    r"""The relative gain array ``Λ = G ∘ (G⁻¹)ᵀ`` of a 2×2 frequency response.

    For a 2×2 ``G`` with the interaction quotient ``κ = g12 g21 / (g11 g22)``,

    .. math::

        λ_{11} = λ_{22} = \frac{g_{11} g_{22}}{g_{11} g_{22} - g_{12} g_{21}}
                        = \frac{1}{1 - κ},
        \qquad λ_{12} = λ_{21} = 1 - λ_{11} = \frac{-κ}{1 - κ},

    computed through ``κ`` so that a decoupled plant (``g12 g21 = 0``) gives
    ``λ11 = 1`` and ``λ12 = 0`` exactly. ``λ11 ≈ 1`` means closing the other loop
    hardly changes the gain of loop 1; the RGA is independent of input and output
    scaling (units) and of a diagonal controller.

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``[..., output, input, frequency]`` as in :mod:`stagedecouple.loop.frequency`.

    Returns
    -------
    ndarray, complex, shape (..., 2, 2, F)

    Examples
    --------
    >>> g = np.array([[[2.0], [1.0]], [[1.0], [1.0]]])     # det = 1, λ11 = 2
    >>> relative_gain_array(g)[..., 0].real
    array([[ 2., -1.],
           [-1.,  2.]])
    """
    g = _as_2x2(response, "response")
    kappa = (g[..., 0, 1, :] * g[..., 1, 0, :]) / (g[..., 0, 0, :] * g[..., 1, 1, :])
    l11 = 1.0 / (1.0 - kappa)
    l12 = -kappa / (1.0 - kappa)
    out = np.empty_like(g)
    out[..., 0, 0, :] = l11
    out[..., 1, 1, :] = l11
    out[..., 0, 1, :] = l12
    out[..., 1, 0, :] = l12
    return out


def column_dominance(response: ArrayLike, controllers: ArrayLike | None = None) -> FloatArray:
    r"""Gershgorin column-dominance ratios of ``Q = G diag(c1, c2)``.

    .. math::

        δ_j(ω) = \frac{\sum_{i \ne j} |q_{ij}(jω)|}{|q_{jj}(jω)|},
        \qquad q_{ij} = g_{ij} c_j .

    Column ``j`` of ``Q`` is multiplied by ``c_j`` alone, so ``c_j`` cancels:
    **column dominance is invariant to a diagonal controller** and equals that of the
    plant, ``δ_1 = |g21|/|g11|``, ``δ_2 = |g12|/|g22|`` (the ``controllers`` argument only
    changes rounding). It does depend on the output units (rows): with outputs
    (x_m [m], θ_y [rad]), ``δ_1`` is in rad/m and ``δ_2`` in m/rad.

    Criterion: ``δ_j(ω) < 1`` ⇔ the Gershgorin disc of column ``j`` of ``Q(jω)`` (centre
    ``q_jj``, radius ``r_j = Σ_{i≠j} |q_ij|``) excludes the origin, i.e. ``Q(jω)`` is column
    diagonally dominant. Rosenbrock's Direct Nyquist Array stability theorem asks the
    discs to exclude the critical point −1, i.e. ``I + Q`` dominant,
    ``r_j(ω) < |1 + q_jj(jω)|``, or ``δ_j(ω) |T_j(jω)| < 1`` with
    ``T_j = q_jj/(1 + q_jj)``
    (``LoopAnalysis.column_band_ratio`` of :mod:`stagedecouple.loop.analysis`). If that holds on the
    whole Nyquist contour, the closed loop is stable if and only if the Gershgorin bands
    (the discs swept along the contour) encircle −1, in total, as many times
    anticlockwise as ``Q`` has right-half-plane poles; and the bands then encircle −1
    exactly as the diagonal loops ``q_jj`` do. For this stage (a stable plant, controllers
    whose only pole off the left half plane is the integrator at ``s = 0``, around which
    the contour is indented) ``Q`` has no right-half-plane poles, so stable SISO loops
    then imply a stable 2×2 loop.
    Since ``|T_j| → 1`` where the loop gain is high, ``δ_j < 1`` is what that needs at low
    frequency; where ``|T_j| ≪ 1`` the plant need not be dominant.

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``G``, ``[..., output, input, frequency]``.
    controllers : array_like, shape (2, F), optional
        ``c1(jω)``, ``c2(jω)``; ``None`` for the plant alone.

    Returns
    -------
    ndarray, shape (..., 2, F)
        ``δ_1``, ``δ_2``.

    Examples
    --------
    >>> g = np.array([[[1.0], [0.1]], [[0.5], [2.0]]])
    >>> column_dominance(g)[:, 0]
    array([0.5 , 0.05])
    >>> column_dominance(g, [[10.0], [3.0j]])[:, 0]      # the same with a controller
    array([0.5 , 0.05])
    """
    g = _as_2x2(response, "response")
    c = _diagonal(controllers, g)
    q = g * c[..., None, :, :]  # q_ij = g_ij c_j
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack(
            [np.abs(q[..., 1, 0, :]) / np.abs(q[..., 0, 0, :]),
             np.abs(q[..., 0, 1, :]) / np.abs(q[..., 1, 1, :])],
            axis=-2,
        )


def row_dominance(response: ArrayLike, controllers: ArrayLike | None = None) -> FloatArray:
    r"""Gershgorin row-dominance ratios of ``Q = G diag(c1, c2)``.

    .. math::

        ρ_i(ω) = \frac{\sum_{j \ne i} |q_{ij}(jω)|}{|q_{ii}(jω)|},
        \qquad ρ_1 = \frac{|g_{12} c_2|}{|g_{11} c_1|},\quad
        ρ_2 = \frac{|g_{21} c_1|}{|g_{22} c_2|} .

    Unlike the column ratios these depend on the controllers (and on the input units,
    not on the output units). ``ρ_i < 1`` ⇔ the row-``i`` Gershgorin disc of ``Q(jω)``
    (centre ``q_ii``, radius ``Σ_{j≠i} |q_ij|``) excludes the origin; the row form of the
    Direct Nyquist Array test asks ``Σ_{j≠i} |q_ij| < |1 + q_ii|`` on the Nyquist contour
    (see :func:`column_dominance` for the theorem).

    Parameters
    ----------
    response : array_like, shape (..., 2, 2, F)
        ``G``, ``[..., output, input, frequency]``.
    controllers : array_like, shape (2, F), optional
        ``c1(jω)``, ``c2(jω)``; ``None`` for the plant alone.

    Returns
    -------
    ndarray, shape (..., 2, F)
        ``ρ_1``, ``ρ_2``.

    Examples
    --------
    >>> g = np.array([[[1.0], [0.1]], [[0.5], [2.0]]])
    >>> row_dominance(g)[:, 0]
    array([0.1 , 0.25])
    >>> row_dominance(g, [[10.0], [3.0]])[:, 0]
    array([0.03      , 0.83333333])
    """
    g = _as_2x2(response, "response")
    c = _diagonal(controllers, g)
    q = g * c[..., None, :, :]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.stack(
            [np.abs(q[..., 0, 1, :]) / np.abs(q[..., 0, 0, :]),
             np.abs(q[..., 1, 0, :]) / np.abs(q[..., 1, 1, :])],
            axis=-2,
        )


@dataclass(frozen=True)
class InteractionRow:
    """One drive's worst interaction over a band (a row of the report's table).

    Attributes
    ----------
    label : str
        The drive.
    band_hz : (float, float)
        Lowest and highest frequency of the grid, Hz.
    max_column1_dominance : float
        ``max δ_1 = max |g21|/|g11|`` over the band, rad/m.
    column1_dominance_hz : float
        Where, Hz.
    max_rga_deviation : float
        ``max |λ11 − 1|`` over the band.
    rga_deviation_hz : float
        Where, Hz.
    max_column2_dominance : float
        ``max δ_2 = max |g12|/|g22|``, m/rad (the same for every drive).
    """

    label: str
    band_hz: tuple[float, float]
    max_column1_dominance: float
    column1_dominance_hz: float
    max_rga_deviation: float
    rga_deviation_hz: float
    max_column2_dominance: float

    def to_dict(self) -> dict[str, Any]:
        """Plain values for JSON.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> row = interaction_table(StageParameters(), [FixedHeight("cor")], [1.0, 10.0])[0]
        >>> row.to_dict()["label"], row.to_dict()["band_hz"]
        ('CoR', [1.0, 10.0])
        """
        return {
            "label": self.label,
            "band_hz": list(self.band_hz),
            "max_column1_dominance": json_float(self.max_column1_dominance),
            "column1_dominance_hz": json_float(self.column1_dominance_hz),
            "max_rga_deviation": json_float(self.max_rga_deviation),
            "rga_deviation_hz": json_float(self.rga_deviation_hz),
            "max_column2_dominance": json_float(self.max_column2_dominance),
        }


def interaction_table(
    params: StageParameters, drives: Sequence[Drive], frequency_hz: ArrayLike
) -> tuple[InteractionRow, ...]:
    r"""Per drive, the worst column-1 dominance and RGA deviation over a frequency band.

    For each drive, over the grid ``frequency_hz`` (the band):
    ``max_ω δ_1(ω) = max |g21|/|g11|`` (the x column of ``G``; controller independent, see
    :func:`column_dominance`) and ``max_ω |λ11(jω) − 1|`` with
    ``λ11 = g11 g22 / (g11 g22 − g12 g21)``, in one batched frequency response.

    Parameters
    ----------
    params : StageParameters
        The stage.
    drives : sequence of Drive
        The drives to compare.
    frequency_hz : array_like
        The band, sampled densely enough to catch the peaks, Hz.

    Returns
    -------
    tuple of InteractionRow
        One per drive, in order.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> drives = [FixedHeight("cor"), FixedHeight("cog"), Hybrid()]
    >>> rows = interaction_table(StageParameters(), drives, np.logspace(0, 3, 3001))
    >>> [(r.label, round(r.max_column1_dominance, 1)) for r in rows]
    [('CoR', 18.0), ('CoG', 10.1), ('hybrid (0.0 mm, -51.0 mm, 13.44 Hz)', 1.6)]
    """
    if len(drives) == 0:
        raise InputError("give at least one drive")
    f = as_frequencies(frequency_hz)
    g = drive_frequency_response(params, drives, f).response  # [N, 2, 2, F]
    col = column_dominance(g)
    deviation = np.abs(relative_gain_array(g)[:, 0, 0, :] - 1.0)
    rows = []
    for n, drive in enumerate(drives):
        i = int(np.argmax(col[n, 0]))
        k = int(np.argmax(deviation[n]))
        rows.append(InteractionRow(
            design_label(drive, params), (float(f[0]), float(f[-1])), float(col[n, 0, i]),
            float(f[i]),
            float(deviation[n, k]), float(f[k]), float(col[n, 1].max()),
        ))
    return tuple(rows)
