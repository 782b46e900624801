r"""Fitting the stage parameters to a measured FRF, and the self-tuning hybrid drive.

The paper tunes its hybrid drive (Sec. IV-B) with the CoG height ``L_g2`` and the
break frequency of g21, but the CoG moves with the payload and "is hard to
estimate precisely by CAD". :func:`identify` recovers the physical parameters
from a 2×2 FRF measured at one fixed virtual height ``L_fx``; :func:`tune`
turns them into the drive.

What a fixed-height FRF can tell
--------------------------------
The plant (:mod:`stagedecouple.model.plant`) is ``M q̈ + C q̇ + K q = B u``,
``y = E q`` with ``q = (x_g1, θ_y)``::

    M = [[M_x1 + M_x2,  M_x2 L_g2        ],      C = diag(C_x1, C_y)
         [M_x2 L_g2,    J_y + M_x2 L_g2² ]]      K = diag(K_x1, K_y − M_x2 g L_g2)

    E = [[1, L_m], [0, 1]],    columns of B for (f_x, τ_y): (1, L_fx), (0, 1)

so the measured ``G(s) = E (M s² + C s + K)⁻¹ [[1, 0], [L_fx, 1]]``. With
``L_fx`` known, G fixes ``E A(s)⁻¹`` and hence exactly eight numbers: the
three entries of the symmetric M, the two of C, the two of K and ``L_m``.

* **Mass matrix.** Three numbers ``M_11 = M_x1 + M_x2``, ``M_12 = M_x2 L_g2``,
  ``M_22 = J_y + M_x2 L_g2²`` for four unknowns ``M_x1, M_x2, L_g2, J_y``: at
  most three of them can be fitted, the fourth must be known. The default
  takes ``M_x2`` from a scale. Then ``M_x1 = M_11 − M_x2`` is a small
  difference of two large numbers (0.077 kg of 5.377 kg in Table I): it is
  the least certain parameter, and its standard error says so. An error
  ``δ`` in the weighed ``M_x2`` goes straight into ``M_x1`` (``−δ``), and
  ``L_g2 = M_12 / M_x2`` takes the relative error ``−δ/M_x2``.
* **Stiffness.** ``K_y`` and ``g`` enter only through ``K_y − M_x2 g L_g2``, so
  ``g`` cannot be fitted; ``K_y`` is fitted with ``g`` known.
* **Motor heights.** ``L_fx1`` and ``L_fx2`` do not enter a fixed-height FRF at
  all (only ``L_fx`` does), so they cannot be fitted either.

The default fitted set is the eight ``M_x1, C_x1, K_x1, J_y, C_y, K_y, L_m,
L_g2``; ``M_x2``, ``g``, ``L_fx1``, ``L_fx2`` are inputs.

* **Some entries only.** An analyzer may give only some of g11…g22. With
  ``H = A(s)⁻¹`` (entries h11, h12, h22), ``g22 = h22``, ``g21 = h12 + L_fx h22``,
  ``g12 = h12 + L_m h22`` and ``g11 = h11 + L_m h12 + L_fx g12``. θ_y alone (g21,
  g22) does not depend on ``L_m``; g22 alone leaves besides one scale of the x
  axis; g21 alone fixes the seven others; g11 or g12 alone leave one combination
  each; any other two entries fix all eight. :func:`determinable` finds this
  numerically for any fit set (the rank of the Jacobian), and :func:`identify`
  fits what is determined and holds the rest at the known values.

The fit
-------
Nonlinear least squares (:func:`scipy.optimize.least_squares`, trust-region
reflective) on the complex log error of every entry ``ij`` at every line ``f``,

    r_ij(f) = log(G_model,ij(f) / G_meas,ij(f)),

whose real part is the log-magnitude error and whose imaginary part the phase
error, wrapped to (−π, π]; both parts enter, each multiplied by a weight
``w_ij(f)``. The model is the stage driven at the fixed height ``L_fx``: the
zero-order-hold plant seen by a sampled controller
(:func:`stagedecouple.experiment.measurement.sampled_model_frf`) when the FRF has a sample
rate (the hold is part of what was measured), the continuous plant otherwise.

Weights. A coherence γ² of one entry says how far its output was above the
noise: for the per-period noise-to-signal ratio ``ν = (1 − γ²)/γ²`` the log
error of that entry has variance ∝ ν. Pass 1 uses

    w = 1 / sqrt(ν + ε²),    ε = 1e-3,

i.e. ``sqrt(γ²/(1 − γ²))`` with a soft clip at 1/ε (a noiseless FRF, γ² = 1,
gets uniform weights). The coherence alone misjudges a closed-loop
measurement, though: ``G = [Y_1 Y_2] [U_1 U_2]⁻¹`` mixes both experiments, so
each entry carries the noise of the other experiment too, which its own
coherence does not see (on the default measurement the error of g11 at low
frequency is ~10× what its coherence predicts); weighting by coherence alone
made the standard errors up to ~15× too small. Pass 2 therefore calibrates the
coherence shape with the residuals of pass 1 (a feasible generalized least
squares step): the variance of ``r_ij(f)`` is taken as

    v_ij(f) = (ν_ij(f) + ε²) · mean_{f' near f} |r_ij(f')|² / (ν_ij(f') + ε²)

(a running mean over 17 neighbouring lines), and the fit is repeated from the
pass-1 solution with ``w = 1 / sqrt(v)``. An FRF without coherence gets
``w = 1`` and one pass. Weights are scaled to unit mean square, so
:attr:`Identification.residual` reads as a typical log-magnitude / phase error.

With the FRF's own standard deviations σ (``gij_std``, from the spread over the
periods) the weights are ``|G|/σ`` instead (the relative variance floored at 1e-6 and
averaged over 9 lines), and the fit then goes on from that solution on the linear error
``(G_model − G_meas)/σ``: at lines where the signal is near the noise the log of a noisy
number is biased, the linear error of an average over periods is not, and it is the error
the verdict (:class:`FitVerdict`) judges.

Parametrization. Positive quantities (masses, inertia, damping, stiffness) are
fitted as their logarithms, heights linearly in units of 0.01 m, so all
unknowns are of order one and stay physical: log bounds keep each positive
quantity within a factor 10³ of its start, heights within ±1 m. A trial point
that :class:`~stagedecouple.model.parameters.StageParameters` rejects (e.g. a
statically unstable pitch, ``K_y − M_x2 g L_g2 ≤ 0``) gets a large residual
instead of an exception, so the trust region shrinks back. ``x_scale="jac"``.

Standard errors come from the Jacobian J at the solution (in the fitted
coordinates x):

    cov_x = s² (JᵀJ)⁻¹,    s² = Σ e² / (m − n),

for m weighted residuals e and n parameters, mapped to SI units through the
parametrization: ``σ = value · σ_x`` for a log parameter (delta method),
``σ = 0.01 m · σ_x`` for a height. Over repeated measurements they match the
spread of the estimates to within a factor of about 2.5 (the damping ``C_y`` is
the most optimistic one: its information sits on the few lines of the pitch
resonance, where the loop suppresses the plant input and the noise of G peaks
more sharply than a running mean resolves).

Reference: R. Pintelon and J. Schoukens, *System Identification: A Frequency
Domain Approach*, 2nd ed., Wiley 2012 (the logarithmic least-squares cost,
and FRF measurement in closed loop through the excitation).
"""

from __future__ import annotations

import difflib
import math
from collections.abc import Callable, Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.ndimage import uniform_filter1d
from scipy.optimize import least_squares

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import FixedHeight, Hybrid, ratio_for_height
from stagedecouple.errors import InputError
from stagedecouple.experiment.fit_checks import (
    check_height,
    check_units,
    expected_cost,
    misfit_band,
)
from stagedecouple.experiment.frf import ENTRIES, FRF
from stagedecouple.experiment.measurement import sampled_model_frf
from stagedecouple.loop.frequency import response_for_heights
from stagedecouple.model.parameters import StageParameters, parameter_names
from stagedecouple.model.plant import break_frequency_hz

DEFAULT_FIT = ("M_x1", "C_x1", "K_x1", "J_y", "C_y", "K_y", "L_m", "L_g2")
"""The parameters fitted by default; ``M_x2``, ``g``, ``L_fx1`` and ``L_fx2`` are known."""
DELAY = "delay"
"""The name that fits the target's delay (samples of the FRF's sample rate) with the stage."""
DELAY_LIMIT = 100.0
"""A fitted delay stays within [0, 100] samples."""

LOG_PARAMETERS = ("M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y")
"""Positive quantities, fitted as their natural logarithm."""
HEIGHT_PARAMETERS = ("L_m", "L_g2")
"""Heights, fitted linearly in units of :data:`HEIGHT_UNIT_M`."""
HEIGHT_UNIT_M = 0.01
"""Scale of a fitted height, m (heights of a stage are centimetres)."""
MASS_MATRIX_UNKNOWNS = ("M_x1", "M_x2", "L_g2", "J_y")
"""Four unknowns behind the three numbers of the mass matrix: at most three can be fitted."""

COHERENCE_FLOOR = 1e-3
"""ε: the relative noise floor of a coherence weight ``1/sqrt((1 − γ²)/γ² + ε²)``."""
CALIBRATION_LINES = 17
"""Width (in lines) of the running mean that calibrates the pass-2 variances."""
LOG_RANGE = math.log(1e3)
"""A positive parameter stays within a factor e^LOG_RANGE = 10³ of its start."""
HEIGHT_LIMIT_M = 1.0
"""A fitted height stays within ±1 m of the CoR."""
PENALTY = 1e3
"""Log error charged, on every line, for a trial point that is not a valid stage."""
LINEAR_PENALTY = 1e6
"""The same for the linear pass: an error of a million standard deviations on every line."""
PROGRESS_EVERY = 10
"""``progress`` is called every this many model evaluations."""
MAX_NFEV = 200
"""Iterations (function evaluations apart from the Jacobian's) allowed per pass."""
STD_FLOOR = 1e-6
"""The smallest relative standard deviation a line is given (rounding, a noiseless record)."""
STD_LINES = 9
"""Width (in lines) of the running mean of the relative variances that weights the fit."""
CONSISTENT_FACTOR = 1.5
"""A fit is consistent when its cost per line is at most this many times the expected."""
DIAGNOSIS_GAIN = 4.0
"""A likely cause is named when fitting it lowers the cost by at least this factor."""

ProgressCallback = Callable[[int, float], None]


def _refuse_fit_set(fit: Sequence[str] | str | None) -> tuple[str, ...]:
    """The fitted names, checked for identifiability, or an :class:`InputError`."""
    if fit is None:
        return DEFAULT_FIT
    if isinstance(fit, str):  # "M_x1, L_g2" from a command line
        names = tuple(n for n in fit.replace(",", " ").split() if n)
    else:
        names = tuple(fit)
    if not names:
        raise InputError("nothing to fit: the set of fitted parameters is empty")
    known = (*parameter_names(), DELAY)
    seen: set[str] = set()
    for name in names:
        if not isinstance(name, str):
            raise InputError(f"fitted parameter names must be strings, got {name!r}")
        if name not in known:
            close = difflib.get_close_matches(name, known, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(
                f"unknown parameter {name!r} in the fit set{hint}; "
                f"the stage parameters are {', '.join(known[:-1])}, and {DELAY} (the "
                f"target's delay, samples)"
            )
        if name in seen:
            raise InputError(f"parameter {name!r} appears twice in the fit set")
        seen.add(name)
    if "g" in seen:
        raise InputError(
            "g cannot be fitted: it enters the FRF only through the net pitch stiffness "
            "K_y - M_x2 g L_g2, together with K_y; give g and fit K_y"
        )
    for motor in ("L_fx1", "L_fx2"):
        if motor in seen:
            raise InputError(
                f"{motor} cannot be fitted: the motor heights do not enter an FRF measured at "
                f"a fixed virtual height, only L_fx does"
            )
    if all(n in seen for n in MASS_MATRIX_UNKNOWNS):
        raise InputError(
            "M_x1, M_x2, L_g2 and J_y cannot all be fitted: the FRF fixes only the three "
            "numbers of the mass matrix (M_x1 + M_x2, M_x2 L_g2, J_y + M_x2 L_g2^2); "
            "give one of them (e.g. M_x2, weighed on a scale)"
        )
    return names


def _to_x(name: str, value: float) -> float:
    """A parameter value in the fitted coordinate (log, height / 0.01 m, delay in samples)."""
    if name == DELAY:
        return value
    return math.log(value) if name in LOG_PARAMETERS else value / HEIGHT_UNIT_M


def _from_x(name: str, x: float) -> float:
    if name == DELAY:
        return x
    return math.exp(x) if name in LOG_PARAMETERS else x * HEIGHT_UNIT_M


def _start_vector(names: Sequence[str], start: StageParameters, delay: float = 0.0
                  ) -> FloatArray:
    x0 = np.empty(len(names))
    for k, name in enumerate(names):
        if name == DELAY:
            x0[k] = min(max(delay, 0.0), DELAY_LIMIT)
            continue
        value = getattr(start, name)
        if name in LOG_PARAMETERS and value <= 0.0:
            raise InputError(
                f"the start value of {name} must be positive to fit it (it is fitted on a log "
                f"scale), got {value!r}"
            )
        if name in HEIGHT_PARAMETERS and abs(value) >= HEIGHT_LIMIT_M:
            raise InputError(
                f"the start value of {name} must lie within ±{HEIGHT_LIMIT_M:g} m of the CoR, "
                f"got {value!r}"
            )
        x0[k] = _to_x(name, value)
    return x0


def _bounds(names: Sequence[str], x0: FloatArray, delay_low: float = 0.0
            ) -> tuple[FloatArray, FloatArray]:
    limit = HEIGHT_LIMIT_M / HEIGHT_UNIT_M
    lower = np.array([x - LOG_RANGE if n in LOG_PARAMETERS else delay_low if n == DELAY
                      else -limit for n, x in zip(names, x0, strict=True)])
    upper = np.array([x + LOG_RANGE if n in LOG_PARAMETERS else DELAY_LIMIT if n == DELAY
                      else limit for n, x in zip(names, x0, strict=True)])
    return lower, upper


def _std_variance(frf: FRF) -> FloatArray:
    """The variance of ``log(G_model / G_meas)`` per entry and line from the FRF's ``std``.

    ``(σ/|G|)²``, floored at :data:`STD_FLOOR`², then a running mean over
    :data:`STD_LINES` lines (the spread over a few periods is itself noisy; a noise
    spectrum is smooth).
    """
    assert frf.std is not None
    g = np.abs(np.asarray(frf.response))
    with np.errstate(divide="ignore", invalid="ignore"):
        relative = np.where(g > 0.0, (np.asarray(frf.std) / np.where(g > 0.0, g, 1.0)) ** 2,
                            np.inf)
    relative = np.where(np.isfinite(relative), np.maximum(relative, STD_FLOOR**2), np.inf)
    width = min(STD_LINES, relative.shape[-1])
    finite = np.isfinite(relative)
    smooth = uniform_filter1d(np.where(finite, relative, 0.0), size=width, axis=-1,
                              mode="nearest")
    count = uniform_filter1d(finite.astype(float), size=width, axis=-1, mode="nearest")
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(finite & (count > 0), smooth / np.where(count > 0, count, 1.0), np.inf)
    return np.asarray(out, dtype=float)


def _coherence_variance(frf: FRF) -> FloatArray:
    """``ν + ε²`` per entry and line, with ``ν = (1 − γ²)/γ²``; ones without coherence."""
    if frf.coherence is None:
        return np.ones(frf.response.shape)
    coh = np.asarray(frf.coherence, dtype=float)
    with np.errstate(divide="ignore", over="ignore"):  # γ² = 5e-324: ν = inf, a zero weight
        nsr = np.where(coh > 0.0, (1.0 - coh) / np.where(coh > 0.0, coh, 1.0), np.inf)
    return np.asarray(nsr + COHERENCE_FLOOR**2, dtype=float)


def _weights(variance: FloatArray, usable: NDArray[np.bool_], normalize: bool = True
             ) -> FloatArray:
    """``1/sqrt(variance)``, scaled to unit mean square over the usable entries unless the
    variances are absolute (``normalize=False``: the FRF's own standard deviations)."""
    w = np.where(usable & np.isfinite(variance), 1.0 / np.sqrt(variance), 0.0)
    mean_square = float(np.mean(w**2))
    if mean_square <= 0.0 or not math.isfinite(mean_square):
        raise InputError("the FRF has no usable line (every response is zero or has zero "
                         "coherence)")
    return np.asarray(w / math.sqrt(mean_square) if normalize else w, dtype=float)


def _calibrated_variance(base: FloatArray, log_error: ComplexArray) -> FloatArray:
    """Pass-2 variances: the coherence shape ``base`` scaled by the local residual ratio."""
    ratio = np.where(np.isfinite(base), np.abs(log_error) ** 2 / base, 0.0)
    width = min(CALIBRATION_LINES, base.shape[-1])
    local = uniform_filter1d(ratio, size=width, axis=-1, mode="reflect")
    scale = float(np.mean(local[np.isfinite(base)]))
    if not (math.isfinite(scale) and scale > 0.0):  # an exact fit: keep the coherence shape
        return base
    # a line whose neighbours fit exactly keeps a sliver of the mean ratio
    return np.asarray(base * np.maximum(local, 1e-12 * scale), dtype=float)


@dataclass(frozen=True)
class FitVerdict:
    """Whether a fit explains its FRF down to the noise the FRF carries.

    With the FRF's standard deviations σ (``std``, from the spread over periods) every
    weighted residual ``|G_model − G_meas| / σ`` has, for a right model, an expected square
    of one: the cost per line (the sum over the entries at one frequency) is then about
    the number of entries, times ``(m − n)/m`` for the n fitted parameters of m residuals and
    ``ν/(ν − 2)`` for variances estimated with ν degrees of freedom. A fit well above that
    is not explained by noise: the model misses something (a delay, a resonance, distortion,
    a wrong height) and its parameters are biased by it.

    Attributes
    ----------
    cost_per_line : float
        ``Σ e²`` of the weighted residuals over the lines, per line.
    expected_cost_per_line : float or None
        What noise alone gives; None where the FRF carries no standard deviation.
    consistent : bool or None
        ``cost_per_line <= CONSISTENT_FACTOR · expected``; None without a noise floor.
    """

    cost_per_line: float
    expected_cost_per_line: float | None
    consistent: bool | None

    @property
    def ratio(self) -> float | None:
        """The cost per line over the expected one (None without a noise floor).

        Examples
        --------
        >>> FitVerdict(8.0, 4.0, False).ratio
        2.0
        """
        if self.expected_cost_per_line is None or self.expected_cost_per_line <= 0.0:
            return None
        return self.cost_per_line / self.expected_cost_per_line

    def to_dict(self) -> dict[str, Any]:
        """``{"cost_per_line", "expected_cost_per_line", "consistent"}`` for JSON.

        Examples
        --------
        >>> FitVerdict(4.1, 4.0, True).to_dict()["consistent"]
        True
        """
        return {"cost_per_line": self.cost_per_line,
                "expected_cost_per_line": self.expected_cost_per_line,
                "consistent": self.consistent}


@dataclass(frozen=True)
class Identification:
    """The result of :func:`identify`.

    Attributes
    ----------
    parameters : StageParameters
        The fitted stage (the known values unchanged).
    fitted : tuple of str
        The names fitted, in the order given.
    standard_errors : dict
        Approximate 1-σ standard error of each fitted parameter, in its SI
        unit (``inf`` where the Jacobian does not determine it).
    residual : float
        RMS of the weighted residual (weights of unit mean square), i.e. a
        typical log-magnitude (neper) / phase (rad) error of the fit.
    break_frequency_hz : float or None
        The break frequency of g21 of the fitted stage (None if it has none).
    converged : bool
        The optimizer met its tolerance and no parameter sits on a bound.
    message : str
        What the optimizer said, and any bound that was hit.
    evaluations : int
        Model evaluations, the Jacobian's included.
    L_fx : float
        The virtual height (m) at which the FRF was taken to be measured.
    held : tuple of str
        Names asked for that the FRF's entries cannot determine, held at the
        known stage's values (:func:`determinable`); empty for a full 2×2 FRF.
    note : str
        One line saying what the entries measured cannot determine (empty for a
        full 2×2 FRF).
    delay_samples : float
        The target's delay the model used (fitted when ``"delay"`` is in ``fitted``),
        samples of the FRF's sample rate; 0 for a continuous FRF.
    fit : FitVerdict or None
        The cost per line against what the FRF's noise explains.
    warnings : tuple of str
        What the FRF's estimator noticed and what the fit suggests (one line each, naming
        the likely cause); empty when nothing was noticed.
    """

    parameters: StageParameters
    fitted: tuple[str, ...]
    standard_errors: dict[str, float]
    residual: float
    break_frequency_hz: float | None
    converged: bool
    message: str
    evaluations: int
    L_fx: float
    _: KW_ONLY
    held: tuple[str, ...] = ()
    note: str = ""
    delay_samples: float = 0.0
    fit: FitVerdict | None = None
    warnings: tuple[str, ...] = ()

    @property
    def consistent(self) -> bool | None:
        """Whether the fit is explained by the FRF's noise (None: no noise floor to judge by).

        Examples
        --------
        >>> Identification(StageParameters(), (), {}, 0.0, None, True, "", 0, 0.0).consistent
        """
        return None if self.fit is None else self.fit.consistent

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (a standard error that is not finite becomes None).

        Examples
        --------
        >>> ident = Identification(StageParameters(), ("L_g2",), {"L_g2": 1e-4}, 0.01,
        ...                        13.4, True, "ok", 12, 0.0)
        >>> sorted(ident.to_dict())  # doctest: +NORMALIZE_WHITESPACE
        ['L_fx', 'break_frequency_hz', 'converged', 'delay_samples', 'evaluations', 'fit',
         'fitted', 'held', 'message', 'note', 'parameters', 'residual', 'standard_errors',
         'warnings']
        """
        return {
            "held": list(self.held),
            "note": self.note,
            "parameters": self.parameters.to_dict(),
            "fitted": list(self.fitted),
            "standard_errors": {
                k: (v if math.isfinite(v) else None) for k, v in self.standard_errors.items()
            },
            "residual": self.residual,
            "break_frequency_hz": self.break_frequency_hz,
            "converged": self.converged,
            "message": self.message,
            "evaluations": self.evaluations,
            "L_fx": self.L_fx,
            "delay_samples": self.delay_samples,
            "fit": None if self.fit is None else self.fit.to_dict(),
            "warnings": list(self.warnings),
        }


class _Problem:
    """The weighted log-error residual of one FRF, with an evaluation counter."""

    def __init__(
        self,
        frf: FRF,
        known: StageParameters,
        names: tuple[str, ...],
        l_fx: float,
        progress: ProgressCallback | None,
        delay_samples: float = 0.0,
    ) -> None:
        self.frf = frf
        self.known = known
        self.names = names
        self.delay_samples = delay_samples
        self.frequency_hz = np.asarray(frf.frequency_hz, dtype=float)
        self.sample_rate_hz = frf.sample_rate_hz
        self.l_fx = l_fx
        self.drive = FixedHeight(l_fx)
        g = np.asarray(frf.response, dtype=complex)
        self.usable = np.abs(g) > 0.0
        self.measured = np.where(self.usable, g, 1.0)
        self.weights = np.ones(g.shape)
        self.sigma: FloatArray | None = None
        """σ of each entry and line for the linear pass (the smoothed relative σ times |G|),
        else None."""
        self.progress = progress
        self.evaluations = 0
        self.best_cost = math.inf

    def parameters(self, x: FloatArray) -> StageParameters:
        changes = {n: _from_x(n, float(v)) for n, v in zip(self.names, x, strict=True)
                   if n != DELAY}
        return self.known.replace(**changes)

    def delay(self, x: FloatArray) -> float:
        """The delay of a trial point, samples: fitted, or the known one."""
        return float(x[self.names.index(DELAY)]) if DELAY in self.names else self.delay_samples

    def model(self, params: StageParameters, delay: float = 0.0) -> ComplexArray:
        """The model FRF ``[output, input, line]`` of a stage at the measured height.

        The zero-order-hold plant at the FRF's sample rate, with ``delay`` samples from
        the commands to the sensors (``e^{−jω d T}``); the continuous plant without one.
        """
        if self.sample_rate_hz is None:
            g = response_for_heights(params, [self.l_fx], self.frequency_hz)[0]
            return np.asarray(g, dtype=complex)
        held = sampled_model_frf(params, self.drive, self.frequency_hz, self.sample_rate_hz)
        if delay == 0.0:
            return held
        turn = np.exp(-2j * np.pi * self.frequency_hz * delay / self.sample_rate_hz)
        return np.asarray(held * turn, dtype=complex)

    def log_error(self, x: FloatArray) -> ComplexArray | None:
        """``log(G_model / G_meas)`` (zero where unusable), or None for an invalid trial."""
        return self._error(x, lambda g: np.log(g / self.measured))

    def linear_error(self, x: FloatArray) -> ComplexArray | None:
        """``(G_model − G_meas)/σ`` with :attr:`sigma` (zero where unusable), or None for an
        invalid trial."""
        assert self.sigma is not None
        sigma = self.sigma
        return self._error(x, lambda g: (g - self.measured) / sigma)

    def _error(self, x: FloatArray, of: Callable[[ComplexArray], ComplexArray]
               ) -> ComplexArray | None:
        """``of(G_model)`` at a trial point, zero where unusable; None where the trial is not
        a valid stage or the error is not finite."""
        try:
            params = self.parameters(x)
        except (InputError, OverflowError):
            return None
        with np.errstate(all="ignore"):
            err = of(self.model(params, self.delay(x)))
        if not np.all(np.isfinite(err[self.usable])):
            return None
        return np.asarray(np.where(self.usable, err, 0.0), dtype=complex)

    def residual(self, x: FloatArray) -> FloatArray:
        """Weighted real and imaginary parts, stacked: the vector least squares sees (the log
        error, or the linear error over σ once :attr:`sigma` is set)."""
        if self.sigma is None:
            err = self.log_error(x)
            penalty = self.weights * PENALTY
            if err is not None:
                err = self.weights * err
        else:
            err = self.linear_error(x)
            penalty = np.full(self.weights.shape, LINEAR_PENALTY)
        if err is None:
            out = np.concatenate([penalty.ravel(), penalty.ravel()])
        else:
            e = err.ravel()
            out = np.concatenate([e.real, e.imag])
        self.evaluations += 1
        cost = 0.5 * float(out @ out)
        self.best_cost = min(self.best_cost, cost)
        if self.progress is not None and self.evaluations % PROGRESS_EVERY == 0:
            self.progress(self.evaluations, self.best_cost)
        return np.asarray(out, dtype=float)

    def solve(self, x0: FloatArray, bounds: tuple[FloatArray, FloatArray]) -> Any:
        self.best_cost = math.inf
        return least_squares(
            self.residual, x0, bounds=bounds, method="trf", x_scale="jac",
            ftol=1e-10, xtol=1e-10, gtol=1e-10, max_nfev=MAX_NFEV,
        )


def _standard_errors(
    names: tuple[str, ...], params: StageParameters, jac: FloatArray, residual: FloatArray
) -> dict[str, float]:
    """``sqrt(diag(s² (JᵀJ)⁻¹))`` mapped to SI units through the parametrization."""
    m, n = jac.shape
    inf = dict.fromkeys(names, math.inf)
    if m <= n:
        return inf
    s2 = float(residual @ residual) / (m - n)
    _, sing, vt = np.linalg.svd(jac, full_matrices=False)
    if sing.size == 0 or sing[-1] <= sing[0] * 1e-12:
        return inf
    var_x = s2 * np.sum((vt / sing[:, None]) ** 2, axis=0)  # diag(V S⁻² Vᵀ)
    out = {}
    for name, v in zip(names, var_x, strict=True):
        sx = math.sqrt(float(v))
        if name == DELAY:
            out[name] = sx
            continue
        value = getattr(params, name)
        out[name] = abs(value) * sx if name in LOG_PARAMETERS else HEIGHT_UNIT_M * sx
    return out


IDENTIFIABILITY_TOLERANCE = 1e-6
"""A fitted direction is undetermined when the smallest singular value of the column-scaled
Jacobian (continuous model, central differences) is below this share of the largest: an
exact null sits below 1e-8, the weakest determined direction of a single entry near 2e-4."""
KEEP_ORDER = ("L_g2", "J_y", "K_y", "C_y", "K_x1", "C_x1", "L_m", "M_x1", "M_x2")
"""The order in which a subset of the FRF keeps parameters fitted: what tuning needs first."""


@dataclass(frozen=True)
class Determinable:
    """What the entries of an FRF determine of a fit set (:func:`determinable`).

    Attributes
    ----------
    entries : tuple of str
        The entries measured.
    fitted : tuple of str
        The names that can be fitted together, in the order asked.
    unused : tuple of str
        Names the entries do not depend on at all.
    entangled : tuple of str
        Names the entries depend on only in combination with the fitted ones
        (one undetermined combination each).
    """

    entries: tuple[str, ...]
    fitted: tuple[str, ...]
    unused: tuple[str, ...]
    entangled: tuple[str, ...]

    @property
    def held(self) -> tuple[str, ...]:
        """Every name that is not fitted."""
        return self.unused + self.entangled

    def describe(self, known: StageParameters) -> str:
        """One line: what the entries cannot determine and what is held.

        Parameters
        ----------
        known : StageParameters
            The stage whose values the held names keep.

        Examples
        --------
        >>> Determinable(("g21", "g22"), ("J_y",), ("L_m",), ()).describe(StageParameters())
        'the FRF holds only g21, g22: they do not depend on L_m (held at L_m = -0.028)'
        """
        only = f"the FRF holds only {', '.join(self.entries)}"
        they, does = ("they", "do") if len(self.entries) > 1 else ("it", "does")
        if not self.held:
            return f"{only}: {they} determine{'' if they == 'they' else 's'} every fitted parameter"
        parts = []
        if self.unused:
            parts.append(f"{does} not depend on {', '.join(self.unused)}")
        if self.entangled:
            parts.append(f"cannot separate {', '.join(self.entangled)} from the other "
                         f"fitted parameters")
        values = ", ".join(f"{name} = {getattr(known, name):.6g}" for name in self.held)
        return f"{only}: {they} {'; and '.join(parts)} (held at {values})"


def determinable(
    frf: FRF,
    known: StageParameters,
    *,
    fit: Sequence[str] | None = None,
    L_fx: float | None = None,
    start: StageParameters | None = None,
) -> Determinable:
    """Which of a fit set the measured entries of an FRF determine.

    The Jacobian of the log model (the continuous plant at the FRF's frequencies
    and at ``L_fx``; the zero-order hold changes nothing of what is identifiable)
    with respect to the fitted coordinates, at the start, by central differences.
    Names are kept greedily in :data:`KEEP_ORDER` (then as given) while the
    column-scaled Jacobian of the kept ones keeps full rank
    (:data:`IDENTIFIABILITY_TOLERANCE`); a name whose column is zero is *unused*,
    one that would close a null combination is *entangled*. For the stage of
    :mod:`stagedecouple.model.plant`: g21 and g22 (θ_y only) do not depend on L_m;
    g22 alone leaves one more combination; g12 alone and g11 alone one each; any
    two entries other than (g21, g22) determine the default eight.

    Parameters
    ----------
    frf : FRF
        The measurement; only its entries, frequencies and L_fx are used.
    known : StageParameters
        The stage with the known values, and the start unless ``start`` is given.
    fit : sequence of str, optional
        The names asked for; default :data:`DEFAULT_FIT`.
    L_fx : float, optional
        The virtual height of the measurement, m; default ``frf.L_fx``.
    start : StageParameters, optional
        Where to evaluate the Jacobian; default ``known``.

    Examples
    --------
    >>> f = np.geomspace(1.0, 1000.0, 60)
    >>> g = response_for_heights(StageParameters(), [0.0], f)[0]
    >>> d = determinable(FRF(f, g, entries=("g21", "g22"), L_fx=0.0), StageParameters())
    >>> d.unused, d.entangled, len(d.fitted)
    (('L_m',), (), 7)
    """
    names = _refuse_fit_set(fit)
    height = L_fx if L_fx is not None else frf.L_fx
    if height is None:
        raise InputError("determinable needs L_fx (the virtual height of the measurement)")
    continuous = FRF(frf.frequency_hz, np.ones(frf.response.shape),
                     entries=frf.entries, L_fx=float(height))
    problem = _Problem(continuous, known, names, float(height), None)
    x0 = _start_vector(names, start if start is not None else known)
    step = 1e-5
    columns = []
    for k in range(len(names)):
        e = np.zeros(len(names))
        e[k] = step
        plus, minus = problem.log_error(x0 + e), problem.log_error(x0 - e)
        if plus is None or minus is None:
            raise InputError("the start of the fit is too close to an invalid stage to judge "
                             "what the FRF's entries determine")
        d = ((plus - minus) / (2.0 * step))[problem.usable]
        columns.append(np.concatenate([d.real, d.imag]))
    jac = np.array(columns).T
    norms = np.linalg.norm(jac, axis=0)
    order = sorted(range(len(names)), key=lambda k: (
        KEEP_ORDER.index(names[k]) if names[k] in KEEP_ORDER else len(KEEP_ORDER), k))
    kept: list[int] = []
    unused: list[str] = []
    entangled: list[str] = []
    for k in order:
        if norms[k] <= 1e-12 * float(norms.max()):
            unused.append(names[k])
            continue
        trial = [*kept, k]
        scaled = jac[:, trial] / norms[trial]
        singular = np.linalg.svd(scaled, compute_uv=False)
        if singular[-1] < IDENTIFIABILITY_TOLERANCE * singular[0]:
            entangled.append(names[k])
        else:
            kept.append(k)
    fitted = tuple(names[k] for k in sorted(kept))
    in_order = tuple(n for n in names if n in unused), tuple(n for n in names if n in entangled)
    return Determinable(frf.entries, fitted, *in_order)


def identify(
    frf: FRF,
    known: StageParameters,
    *,
    fit: Sequence[str] | None = None,
    L_fx: float | None = None,
    start: StageParameters | None = None,
    progress: ProgressCallback | None = None,
    delay_samples: float | None = None,
    source: str | None = None,
) -> Identification:
    """Fit the physical stage parameters to a measured 2×2 FRF.

    Minimizes ``Σ w² |log(G_model/G_meas)|²`` over every entry and line (real
    part: log-magnitude error, imaginary part: phase error) with coherence
    weights, in two passes; see the module docstring for the weights, the
    parametrization, the standard errors and which parameters can be fitted.

    Parameters
    ----------
    frf : FRF
        The measurement, ``[output, input, line]`` with outputs (x_m, θ_y) and
        inputs (f_x, τ_y), measured with f_x at one fixed virtual height. With
        :attr:`FRF.sample_rate_hz` set, the model includes the zero-order hold
        (:func:`stagedecouple.experiment.measurement.sampled_model_frf`); otherwise it is
        the continuous plant. An FRF of some entries only (:attr:`FRF.entries`) fits
        what they determine (:func:`determinable`) and holds the rest at ``known``'s
        values, saying so in :attr:`Identification.note`.
    known : StageParameters
        The values that are not fitted (``M_x2``, ``g``, ``L_fx1``, ``L_fx2``
        by default), and the start of the fitted ones unless ``start`` is given.
    fit : sequence of str, optional
        The names to fit; default :data:`DEFAULT_FIT`. A string is split at
        commas and spaces.
    L_fx : float, optional
        The virtual height (m) at which f_x was applied; overrides ``frf.L_fx``.
    start : StageParameters, optional
        Start values of the fitted parameters (its other values are ignored).
    progress : callable, optional
        Called as ``progress(evaluations, cost)`` every
        :data:`PROGRESS_EVERY` model evaluations, with the best cost
        ``½ Σ e²`` of the current pass so far.
    delay_samples : float, optional
        The target's delay from its logged commands to its sensors, samples of the FRF's
        sample rate; default the FRF's own ``delay_samples``, else 0. With ``"delay"`` in
        the fit set it is the start of the fitted delay.
    source : str, optional
        The FRF's file name, for messages.

    Returns
    -------
    Identification
        ``converged`` is False (no exception) when the optimizer did not meet
        its tolerance or a parameter ended on a bound.

    Raises
    ------
    InputError
        No virtual height (neither ``L_fx`` nor ``frf.L_fx``), a fit set that
        is empty, names an unknown parameter, or asks for what an FRF cannot
        tell (``g``, ``L_fx1``, ``L_fx2``, or all four of ``M_x1``, ``M_x2``,
        ``L_g2``, ``J_y``), a start value that cannot be fitted (a positive
        quantity that is not, a height beyond ±1 m), start values that with
        the known ones are not a valid stage, or too few lines for the
        parameters; logged forces that put the virtual point elsewhere than
        ``L_fx`` or that show a hybrid running
        (:func:`~stagedecouple.experiment.fit_checks.check_height`); an output a
        power of 10³ off the model (a unit, :func:`~stagedecouple.experiment.fit_checks.check_units`).

    Examples
    --------
    A small noiseless measurement of Table I at the CoR, fitted from a start
    25 % off:

    >>> from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, noiseless
    >>> p = StageParameters()
    >>> settings = noiseless(MeasurementSettings(f_max_hz=200.0, resolution_hz=2.0, periods=1))
    >>> frf = measure_frf(p, FixedHeight("cor"), settings=settings)
    >>> start = p.replace(J_y=0.125, K_y=900.0, L_g2=-0.04, C_x1=500.0)
    >>> ident = identify(frf, known=p, start=start)
    >>> ident.converged, ident.fitted[-1], round(ident.parameters.L_g2, 6)
    (True, 'L_g2', -0.051)
    >>> round(ident.parameters.J_y, 6), round(ident.break_frequency_hz, 3)
    (0.1, 13.437)
    >>> identify(frf, known=p, fit=["K_y", "g"])
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: g cannot be fitted: it enters the FRF only through the net pitch stiffness K_y - M_x2 g L_g2, together with K_y; give g and fit K_y
    """  # noqa: E501
    names = _refuse_fit_set(fit)
    height = L_fx if L_fx is not None else frf.L_fx
    if height is None:
        raise InputError(
            "the virtual height L_fx at which f_x was applied while measuring is needed to fit "
            "the FRF: pass L_fx (m), or give it in the FRF file ('# L_fx = ...')"
        )
    if isinstance(height, bool) or not math.isfinite(height):
        raise InputError(f"L_fx must be a finite height in m, got {height!r}")
    height = float(height)
    delay = frf.delay_samples if delay_samples is None else delay_samples
    delay = 0.0 if delay is None else float(delay)
    if not (math.isfinite(delay) and delay >= 0.0):
        raise InputError(f"delay_samples must be a number >= 0 (samples), got {delay!r}")
    if frf.sample_rate_hz is None and (DELAY in names or delay != 0.0):
        raise InputError("a delay (delay_samples, or 'delay' in the fit set) needs the FRF's "
                         "sample_rate_hz: it counts samples of the loop")
    where = source or "the FRF"
    check_height(frf, known, height, where)
    held: tuple[str, ...] = ()
    note = ""
    if frf.entries != ENTRIES:
        stage_names = tuple(n for n in names if n != DELAY)
        analysis = determinable(frf, known, fit=stage_names, L_fx=height, start=start)
        if not analysis.fitted:
            raise InputError(f"the FRF holds only {', '.join(frf.entries)}, which determines "
                             f"none of {', '.join(names)}")
        names = (*analysis.fitted, *((DELAY,) if DELAY in names else ()))
        held = analysis.held
        note = analysis.describe(known)
    x0 = _start_vector(names, start if start is not None else known, delay)
    bounds = _bounds(names, x0)
    problem = _Problem(frf, known, names, height, progress, delay)
    try:
        start_stage = problem.parameters(x0)
    except InputError as err:
        raise InputError(f"the start of the fit is not a valid stage: {err}") from None
    m = 2 * int(np.count_nonzero(problem.usable))
    if m <= len(names):
        raise InputError(
            f"the FRF has {m} usable real residuals (2 per entry and line) for "
            f"{len(names)} fitted parameters; it needs more lines"
        )
    check_units(problem.measured, problem.model(start_stage, problem.delay(x0)),
                problem.usable, where)

    if frf.std is not None:
        relative = _std_variance(frf)
        problem.weights = _weights(relative, problem.usable, normalize=False)
        sol = problem.solve(x0, bounds)
        if sol.status > 0:  # then the linear error the verdict judges, from the log fit on
            problem.sigma = np.sqrt(relative) * np.abs(problem.measured)
            sol = problem.solve(sol.x, bounds)
    else:
        base = _coherence_variance(frf)
        problem.weights = _weights(base, problem.usable)
        sol = problem.solve(x0, bounds)
        if frf.coherence is not None and sol.status > 0:
            pass1_error = problem.log_error(sol.x)
            if pass1_error is not None:
                problem.weights = _weights(_calibrated_variance(base, pass1_error),
                                           problem.usable)
                sol = problem.solve(sol.x, bounds)

    params = problem.parameters(sol.x)
    residual = np.asarray(sol.fun, dtype=float)
    at_bound = [n for n, a in zip(names, sol.active_mask, strict=True) if a != 0]
    converged = bool(sol.status > 0) and not at_bound
    message = str(sol.message)
    if at_bound:
        message = f"{message.rstrip('.')}; {', '.join(at_bound)} ended on a bound of the search"
    try:
        brk: float | None = break_frequency_hz(params)
    except InputError:
        brk = None
    verdict, line_cost = _verdict(frf, problem, sol.x, len(names))
    warnings = [*frf.warnings]
    if verdict.consistent is False and line_cost is not None:
        warnings.extend(_diagnose(problem, sol.x, verdict, line_cost))
    elif verdict.consistent is None:
        warnings.append(
            "the FRF carries no standard deviations (gij_std columns: `stagedecouple estimate` "
            "writes them), so the fit cannot be checked against its noise floor"
            if frf.std is None else
            "the FRF's standard deviations come without '# periods_averaged' (or from fewer "
            "than 3 periods), so what noise alone would leave is not known: the fit is "
            "weighted by them but not judged")
    weights_rms = math.sqrt(float(np.mean(problem.weights**2)))
    log_error = problem.log_error(sol.x)  # the typical log error, whichever pass ended
    typical = math.inf if log_error is None else math.sqrt(
        float(np.mean(np.abs(problem.weights * log_error) ** 2)) / 2.0) / weights_rms
    return Identification(
        parameters=params,
        fitted=names,
        standard_errors=_standard_errors(names, params, np.asarray(sol.jac), residual),
        residual=typical,
        break_frequency_hz=brk,
        converged=converged,
        message=message,
        evaluations=problem.evaluations,
        L_fx=height,
        held=held,
        note=note,
        delay_samples=problem.delay(sol.x),
        fit=verdict,
        warnings=tuple(warnings),
    )


def fitted_response(identification: Identification, frf: FRF) -> ComplexArray:
    """The identified model at the FRF's lines: what the fit compared with the measurement.

    The zero-order-hold plant at the FRF's sample rate (the continuous one without),
    driven at the identification's height, with its delay.

    Parameters
    ----------
    identification : Identification
        The result of :func:`identify` on ``frf``.
    frf : FRF
        The measurement.

    Examples
    --------
    >>> from stagedecouple.experiment.measurement import MeasurementSettings, measure_frf, noiseless
    >>> settings = noiseless(MeasurementSettings(f_max_hz=50.0, resolution_hz=5.0, periods=1))
    >>> frf = measure_frf(StageParameters(), FixedHeight("cor"), settings=settings)
    >>> ident = identify(frf, known=StageParameters(), fit=["L_g2"])
    >>> bool(np.max(np.abs(fitted_response(ident, frf) / frf.response - 1.0)) < 1e-3)
    True
    """
    problem = _Problem(frf, identification.parameters, (), identification.L_fx, None,
                       identification.delay_samples)
    return problem.model(identification.parameters, identification.delay_samples)


def _line_cost(problem: _Problem, x: FloatArray) -> FloatArray:
    """``Σ_ij |G_model − G_meas|² / σ²`` of each line, with the FRF's own σ (floored)."""
    frf = problem.frf
    assert frf.std is not None
    g = problem.model(problem.parameters(x), problem.delay(x))
    sigma = np.maximum(np.asarray(frf.std), STD_FLOOR * np.abs(problem.measured))
    with np.errstate(all="ignore"):
        squares = np.abs(g - problem.measured) ** 2 / sigma**2
    return np.asarray(np.where(problem.usable, squares, 0.0).sum(axis=(0, 1)), dtype=float)


def _verdict(frf: FRF, problem: _Problem, x: FloatArray, parameters: int
             ) -> tuple[FitVerdict, FloatArray | None]:
    """The fit's cost per line against the noise floor, and the cost of each line.

    The cost is ``|G_model − G_meas|²/σ²`` with each line's own σ (not the log error the
    fit minimizes: at lines of low signal to noise the log of a noisy number is far from
    normal, while the linear error of an average over periods is); with σ from P periods
    each term is F(2, 2(P − 1)) distributed, of mean (P − 1)/(P − 2). Fewer than three
    periods give no verdict.
    """
    periods = frf.periods_averaged
    if frf.std is None or periods is None or periods < 3:
        return FitVerdict(math.nan, None, None), None
    line_cost = _line_cost(problem, x)
    lines = line_cost.size
    cost = float(line_cost.sum()) / lines
    expected = expected_cost(int(np.count_nonzero(problem.usable)), parameters, periods) / lines
    return FitVerdict(cost, expected, bool(cost <= CONSISTENT_FACTOR * expected)), line_cost


def _diagnose(problem: _Problem, x: FloatArray, verdict: FitVerdict, line_cost: FloatArray
              ) -> list[str]:
    """One line for an inconsistent fit, and the likely causes the residual points to."""
    ratio = verdict.ratio or math.inf
    out = [f"the fit's cost per line is {ratio:.3g} times what the FRF's noise explains: "
           f"the model does not describe this measurement, and its parameters are biased"]
    rate = problem.sample_rate_hz
    if rate is not None and DELAY not in problem.names:
        trial = _Problem(problem.frf, problem.known, (*problem.names, DELAY), problem.l_fx,
                         None, problem.delay_samples)
        trial.weights = problem.weights
        x1 = np.append(x, problem.delay_samples)
        low, high = _bounds(trial.names, x1, delay_low=-2.0)
        x1 = np.clip(x1, low, high)
        sol = trial.solve(x1, (low, high))
        refit = float(_line_cost(trial, sol.x).sum()) / line_cost.size
        found = float(sol.x[-1])
        if refit * DIAGNOSIS_GAIN <= verdict.cost_per_line and abs(
                found - problem.delay_samples) > 0.05:
            extra = found - problem.delay_samples
            fraction = abs(extra - round(extra)) > 0.2
            cause = ("a hold shorter than the FRF's sample time: the loop ran faster than it "
                     "logged (give '# loop_rate_hz')" if extra < 0 and fraction else
                     "the delay given is too large" if extra < 0 else
                     "a fraction of a sample also comes from a loop faster than its log "
                     "('# loop_rate_hz')" if fraction else
                     "an I/O delay of the target")
            out.append(
                f"the phase misfit grows with frequency like {abs(extra):.2f} samples "
                f"({1e6 * abs(extra) / rate:.0f} us) {'more' if extra > 0 else 'less'} delay "
                f"between the logged commands and the sensors than the model has (fitting it "
                f"lowers the cost {verdict.cost_per_line / refit:.3g} times): {cause}; give "
                f"--delay-samples {max(found, 0.0):.3g} or fit it (--fit ...,delay)")
            return out
    band = misfit_band(problem.frequency_hz, line_cost,
                       verdict.expected_cost_per_line or 0.0)
    if band is not None:
        out.append(f"{100 * band[2]:.0f} % of the excess misfit sits at {band[0]:g}-{band[1]:g} "
                   f"Hz: a resonance or another dynamic the 2-DOF model lacks there?")
    return out


@dataclass(frozen=True)
class Tuning:
    """The self-tuned hybrid drive of a stage (Sec. IV-B with identified parameters).

    Attributes
    ----------
    a_cor : float
        Thrust ratio that puts the virtual height at the CoR (L_fx = 0), eq. (2).
    a_cog : float
        Thrust ratio that puts it at the fitted CoG (L_fx = L_g2).
    cutoff_hz : float
        Cutoff of the complementary filter: the break frequency of g21.
    L_g2 : float
        The CoG height used, m.
    """

    a_cor: float
    a_cog: float
    cutoff_hz: float
    L_g2: float

    def drive(self) -> Hybrid:
        """The hybrid drive: CoR below ``cutoff_hz``, the fitted CoG above it.

        Examples
        --------
        >>> Tuning(0.79, 0.27, 13.4, -0.051).drive().label
        'hybrid (0.0 mm, -51.0 mm, 13.40 Hz)'
        """
        return Hybrid(low=0.0, high=float(self.L_g2), cutoff_hz=float(self.cutoff_hz))

    def to_dict(self) -> dict[str, float]:
        """``{"a_cor", "a_cog", "cutoff_hz", "L_g2"}`` for JSON.

        Examples
        --------
        >>> Tuning(0.79, 0.27, 13.4, -0.051).to_dict()["cutoff_hz"]
        13.4
        """
        return {"a_cor": self.a_cor, "a_cog": self.a_cog, "cutoff_hz": self.cutoff_hz,
                "L_g2": self.L_g2}


def tune(identification_or_params: Identification | StageParameters) -> Tuning:
    """The hybrid drive tuned to an identified (or given) stage.

    ``a_cor = (0 − L_fx2)/(L_fx1 − L_fx2)``, ``a_cog = (L_g2 − L_fx2)/(L_fx1 − L_fx2)``
    (eq. 2) and the cutoff at the break frequency of g21
    (:func:`stagedecouple.model.plant.break_frequency_hz`).

    Parameters
    ----------
    identification_or_params : Identification or StageParameters
        An identification (its fitted stage is used) or a stage.

    Returns
    -------
    Tuning
        The ratios, the cutoff and the CoG height; :meth:`Tuning.drive` is
        the hybrid drive.

    Raises
    ------
    InputError
        The stage has no break frequency (``L_g2 = 0`` or ``M_x2 ≤ M_x1``).
    TypeError
        The argument is neither an Identification nor a StageParameters.

    Examples
    --------
    >>> t = tune(StageParameters())
    >>> round(t.a_cor, 4), round(t.a_cog, 4), round(t.cutoff_hz, 3), t.L_g2
    (0.7879, 0.2727, 13.437, -0.051)
    """
    if isinstance(identification_or_params, Identification):
        params = identification_or_params.parameters
    elif isinstance(identification_or_params, StageParameters):
        params = identification_or_params
    else:
        raise TypeError(
            f"tune needs an Identification or StageParameters, got "
            f"{type(identification_or_params).__name__}"
        )
    return Tuning(
        a_cor=ratio_for_height(params, 0.0),
        a_cog=ratio_for_height(params, params.L_g2),
        cutoff_hz=break_frequency_hz(params),
        L_g2=params.L_g2,
    )

