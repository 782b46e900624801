r"""The loop analysis of Fig. 9 on a frequency grid: loop gains, S and T, margins, interaction.

Fig. 9 closes two single-input single-output loops on the 2×2 plant

    G(s) = [[g11, g12],      outputs (x_m, θ_y), inputs (f_x, τ_y),
            [g21, g22]]

where ``f_x`` is the total x-force *before* the drive splits it between the two motors, so
``g11`` and ``g21`` depend on the drive (for the hybrid drive through the frequency-dependent
virtual height ``L_fx(s)``), while ``g12`` and ``g22`` do not. On a grid, :func:`loop_analysis`
gathers for one drive the two SISO loop gains ``L_x = g11 c1`` and ``L_θ = g22 c2``
(:mod:`stagedecouple.loop.gains`), their sensitivities ``S = 1/(1 + L)`` and complementary
sensitivities ``T = L/(1 + L)``, their margins (:mod:`stagedecouple.loop.margins`) and the
interaction measures of ``G`` and ``Q = G diag(c1, c2)`` (:mod:`stagedecouple.loop.interaction`),
as a :class:`LoopAnalysis`.

Everything is vectorized over frequency; frequencies are in Hz at the interface (rad/s
only inside), magnitudes in SI units (m/N, rad/(N·m), ...).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, design_label
from stagedecouple.io.tables import json_float
from stagedecouple.loop.closed import ControllerLike, controller_system
from stagedecouple.loop.frequency import as_frequencies, drive_frequency_response
from stagedecouple.loop.gains import loop_controllers, loop_gains
from stagedecouple.loop.interaction import column_dominance, relative_gain_array, row_dominance
from stagedecouple.loop.margins import Margins, margins_from_state_space
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.model.parameters import StageParameters

__all__ = ["LoopAnalysis", "SisoLoop", "loop_analysis"]


def _complex_json(z: ComplexArray) -> dict[str, list[float]]:
    return {"magnitude": np.abs(z).tolist(), "phase_deg": np.degrees(np.angle(z)).tolist()}


def _controller_response(c: ControllerLike, frequency_hz: FloatArray) -> ComplexArray:
    numerator, denominator = getattr(c, "numerator", None), getattr(c, "denominator", None)
    if isinstance(numerator, np.ndarray | list | tuple) and denominator is not None:
        s = 2j * np.pi * frequency_hz
        num = np.polyval(np.asarray(numerator, dtype=float), s)
        den = np.polyval(np.asarray(denominator, dtype=float), s)
        return np.asarray(num / den, dtype=complex)
    system = controller_system(c, name="controller", dt=None)  # the analysis is continuous
    return np.asarray(system.frequency_response(frequency_hz)[0, 0], dtype=complex)


@dataclass(frozen=True)
class SisoLoop:
    """One SISO loop of Fig. 9 on a frequency grid.

    Attributes
    ----------
    name : str
        ``"x"`` or ``"theta_y"``.
    loop_gain : ndarray, complex, shape (F,)
        ``L = g11 c1`` or ``g22 c2``.
    sensitivity : ndarray, complex, shape (F,)
        ``S = 1/(1 + L)``.
    complementary_sensitivity : ndarray, complex, shape (F,)
        ``T = L/(1 + L)``.
    margins : Margins
        From the loop's state space (:func:`margins_from_system`), grid independent.
    peak_sensitivity : float
        ``max |S|`` over the grid.
    peak_sensitivity_hz : float
        Where it is attained on the grid, Hz.
    """

    name: str
    loop_gain: ComplexArray
    sensitivity: ComplexArray
    complementary_sensitivity: ComplexArray
    margins: Margins
    peak_sensitivity: float
    peak_sensitivity_hz: float

    def to_dict(self) -> dict[str, Any]:
        """JSON form: magnitude and phase (degrees) of L, S, T; margins; the peak."""
        return {
            "name": self.name,
            "loop_gain": _complex_json(self.loop_gain),
            "sensitivity": _complex_json(self.sensitivity),
            "complementary_sensitivity": _complex_json(self.complementary_sensitivity),
            "margins": self.margins.to_dict(),
            "peak_sensitivity": json_float(self.peak_sensitivity),
            "peak_sensitivity_hz": json_float(self.peak_sensitivity_hz),
        }


def _siso_loop(name: str, loop: ComplexArray, f: FloatArray, margins: Margins) -> SisoLoop:
    sensitivity = 1.0 / (1.0 + loop)
    complementary = loop / (1.0 + loop)
    k = int(np.argmax(np.abs(sensitivity)))
    return SisoLoop(
        name, loop, sensitivity, complementary, margins,
        float(np.abs(sensitivity[k])), float(f[k]),
    )


@dataclass(frozen=True)
class LoopAnalysis:
    """Loop and interaction analysis of Fig. 9 for one drive (build with :func:`loop_analysis`).

    Attributes
    ----------
    label : str
        The drive's label.
    frequency_hz : ndarray, shape (F,)
        The grid, Hz.
    plant : ndarray, complex, shape (2, 2, F)
        ``G`` under the drive, ``[output, input, frequency]``, outputs (x_m, θ_y),
        inputs (f_x, τ_y).
    controller_response : ndarray, complex, shape (2, F)
        ``c1(jω)``, ``c2(jω)``.
    x, theta : SisoLoop
        The x loop (``L_x = g11 c1``) and the θ_y loop (``L_θ = g22 c2``).
    rga : ndarray, complex, shape (2, 2, F)
        ``Λ = G ∘ (G⁻¹)ᵀ`` (:func:`relative_gain_array`).
    column_dominance : ndarray, shape (2, F)
        ``δ_j`` of ``Q = G diag(c1, c2)``, equal to the plant's (:func:`column_dominance`).
    row_dominance : ndarray, shape (2, F)
        ``ρ_i`` of ``Q`` (:func:`row_dominance`), controller dependent.
    column_band_ratio : ndarray, shape (2, F)
        ``Σ_{i≠j} |q_ij| / |1 + q_jj| = δ_j |T_j|``: below 1 where the column-``j``
        Gershgorin disc of ``Q`` excludes −1 (the Direct Nyquist Array condition).
    """

    label: str
    frequency_hz: FloatArray
    plant: ComplexArray
    controller_response: ComplexArray
    x: SisoLoop
    theta: SisoLoop
    rga: ComplexArray
    column_dominance: FloatArray
    row_dominance: FloatArray
    column_band_ratio: FloatArray

    @property
    def rga_11(self) -> ComplexArray:
        """``λ11(jω)``, shape (F,)."""
        return np.asarray(self.rga[0, 0], dtype=complex)

    @property
    def loops(self) -> tuple[SisoLoop, SisoLoop]:
        """``(x, theta)``."""
        return self.x, self.theta

    def to_dict(self) -> dict[str, Any]:
        """The JSON form (lists, floats, ``None`` for non-finite margins).

        Examples
        --------
        >>> import json
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> a = loop_analysis(StageParameters(), FixedHeight("cor"), [1.0, 10.0, 100.0])
        >>> sorted(json.loads(json.dumps(a.to_dict())))[:4]
        ['column_band_ratio', 'column_dominance', 'frequency_hz', 'label']
        """
        return {
            "label": self.label,
            "frequency_hz": self.frequency_hz.tolist(),
            "loops": {"x": self.x.to_dict(), "theta_y": self.theta.to_dict()},
            "rga": {
                f"lambda{i + 1}{j + 1}": _complex_json(self.rga[i, j])
                for i in range(2) for j in range(2)
            },
            "column_dominance": self.column_dominance.tolist(),
            "row_dominance": self.row_dominance.tolist(),
            "column_band_ratio": self.column_band_ratio.tolist(),
        }


def loop_analysis(
    params: StageParameters,
    drive: Drive,
    frequency_hz: ArrayLike,
    *,
    controllers: tuple[ControllerLike, ControllerLike] | None = None,
    loop: LoopSettings = LoopSettings(),
) -> LoopAnalysis:
    r"""Loop gains, sensitivities, margins and interaction measures of Fig. 9 for a drive.

    On the grid ``ω = 2π f``:

    * ``L_x = g11 c1``, ``L_θ = g22 c2`` (each loop with the other open), with ``G`` from
      :func:`stagedecouple.loop.frequency.drive_frequency_response` (``g11`` includes the drive's
      split, frequency dependent for a hybrid);
    * ``S = 1/(1 + L)``, ``T = L/(1 + L)`` (so ``S + T = 1``), and ``max |S|`` on the grid;
    * gain, phase and modulus margins from the loops' state spaces (the loops of
      :func:`loop_systems`, by :func:`margins_from_state_space`: the numbers of
      :func:`margins_from_system` without importing :mod:`control`), which do not depend
      on the grid;
    * ``Λ = G ∘ (G⁻¹)ᵀ``, ``λ11 = g11 g22 / (g11 g22 − g12 g21)``;
    * ``δ_j = Σ_{i≠j} |q_ij| / |q_jj|`` and ``ρ_i = Σ_{j≠i} |q_ij| / |q_ii|`` of
      ``Q = G diag(c1, c2)``: column dominance is invariant to the diagonal controller
      (column ``j`` scales by ``c_j``), so it is the plant's; row dominance is not. A
      value below 1 means the column (row) is diagonally dominant at that frequency: its
      Gershgorin disc excludes the origin. The Direct Nyquist Array stability argument
      needs the discs to exclude −1, ``Σ_{i≠j} |q_ij| < |1 + q_jj|``, reported as
      ``column_band_ratio = δ_j |T_j| < 1`` (see :func:`column_dominance`).

    Parameters
    ----------
    params : StageParameters
        The stage.
    drive : Drive
        The thrust distribution (CoR, CoG, fixed height, hybrid).
    frequency_hz : array_like
        Positive frequencies, Hz.
    controllers : (c1, c2), optional
        Continuous controllers in any :data:`~stagedecouple.loop.closed.ControllerLike`
        form (e.g. :class:`stagedecouple.loop.design.PIDController`, :func:`control.tf`);
        by default
        :func:`stagedecouple.loop.design.design_axis_controllers` at the loop's
        ``pole_hz`` on its ``nominal_model``.
    loop : LoopSettings
        The default design's pole frequency (Hz) and nominal model (the loop gains
        are continuous: its sample rate and delay are not used).

    Returns
    -------
    LoopAnalysis

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> a = loop_analysis(StageParameters(), Hybrid(), np.logspace(0, 3, 301))
    >>> m = a.x.margins
    >>> round(m.phase_margin_deg, 1), round(m.gain_crossover_hz, 2), m.gain_margin
    (57.2, 22.83, inf)
    >>> round(a.theta.margins.phase_margin_deg, 1)
    70.9
    >>> round(float(a.column_dominance[0].max()), 2)      # max |g21|/|g11|, rad/m
    1.63
    """
    f = as_frequencies(frequency_hz)
    c1, c2 = loop_controllers(params, controllers=controllers, loop=loop)
    response = drive_frequency_response(params, [drive], f)
    g = response.response[0]
    c = np.stack([_controller_response(c1, f), _controller_response(c2, f)])
    lx_sys, lt_sys = loop_gains(params, drive, (c1, c2), loop=CONTINUOUS)  # loop_systems'
    lx = response.entry("x_m/f_x")[0] * c[0]  # q_ij = g_ij c_j, the entries by name
    lt = response.entry("theta_y/tau_y")[0] * c[1]
    x = _siso_loop("x", lx, f, margins_from_state_space(lx_sys))
    theta = _siso_loop("theta_y", lt, f, margins_from_state_space(lt_sys))
    col = column_dominance(g, c)
    with np.errstate(divide="ignore", invalid="ignore"):
        band = np.stack([np.abs(response.entry("theta_y/f_x")[0] * c[0]) / np.abs(1.0 + lx),
                         np.abs(response.entry("x_m/tau_y")[0] * c[1]) / np.abs(1.0 + lt)])
    return LoopAnalysis(
        design_label(drive, params), f, g, c, x, theta, relative_gain_array(g), col,
        row_dominance(g, c), band,
    )
