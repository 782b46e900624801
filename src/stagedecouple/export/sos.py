r"""Second-order sections of the sampled controller parts, discretized as the simulation does.

The sampled loop of Fig. 9 (:func:`stagedecouple.loop.closed.sampled_parts`)
discretizes c1, c2 and the force split by Tustin *part by part*; here each part
becomes a cascade of second-order sections, given in two equivalent forms built
from the same poles and zeros:

* ``sos``: the usual rows ``[b0, b1, b2, 1, a1, a2]`` in ``z⁻¹`` for direct form II
  transposed (:func:`scipy.signal.sosfilt`, MATLAB's ``sosfilt``), section ``i``

  .. math::

      y = b_0 x + s_1,\quad s_1 \leftarrow b_1 x - a_1 y + s_2,\quad
      s_2 \leftarrow b_2 x - a_2 y ;

* ``delta``: the same sections in ``ρ = z − 1`` (the δ operator without its 1/T),
  ``(β0 ρ² + β1 ρ + β2)/(ρ² + α1 ρ + α2)``, in the same direct form II transposed
  with each delay ``z⁻¹`` replaced by ``ρ⁻¹`` (an accumulator):

  .. math::

      y = β_0 x + s_1,\quad s_1 \leftarrow s_1 + (β_1 x - α_1 y + s_2),\quad
      s_2 \leftarrow s_2 + (β_2 x - α_2 y) .

  This is what the generated C code runs. At 10 kHz the poles and zeros of a
  20 Hz design lie within 0.5 % of ``z = 1``, where the ``z⁻¹`` coefficients
  cancel to the fifth digit (``1 + a1 + a2 ≈ 2e-5`` for the exact drive's split):
  in single precision their rounding moves the poles by a percent, while the ``ρ``
  coefficients are the small numbers themselves, each rounded only relatively.
  Measured on the 100 µm step of Table I in ``float`` (relative to the double
  simulation): the hybrid's peak θ_y error and torque are off by 7e-5 and 1.5e-4
  with ``z⁻¹`` sections, by 6e-8 and 7e-7 with ``ρ`` sections; the exact drive's
  loop goes unstable with ``z⁻¹`` sections, with ``ρ`` its motor forces agree to 1e-7
  (its peak θ_y error, 1.4 nrad, is at single precision's floor).

How the sections are formed keeps the numbers accurate:

* zeros, poles and gain come from the *continuous* part (the controllers' own
  polynomials, the split's state space), and are mapped by the bilinear map in
  pole–zero form, ``z = (2f_s + s)/(2f_s − s)`` (as :func:`scipy.signal.bilinear_zpk`;
  the same map as the simulation's state-space Tustin), and ``ρ = z − 1 =
  2s/(2f_s − s)`` directly, without the cancellation of ``z − 1``; no polynomial
  in ``z`` of degree above two is ever formed;
* a complex pole pair is one section, every real pole a section of its own
  (an integrator, ``s = 0``, maps to ``z = 1`` exactly: its section's
  denominator is exactly ``1 − z⁻¹``, and ``ρ`` with ``α2 = 0`` exactly, so it stays
  an exact integrator in single precision too);
* zeros are paired with the nearest poles (complex pairs first, as
  :func:`scipy.signal.zpk2sos` with ``pairing="nearest"``), so each section's gain
  is moderate; the gain of the filter is in the first section.

The force split of every drive is ``f_x1 = a(z) f_x*``, ``f_x2 = f_x* − f_x1``
(:mod:`stagedecouple.drive.split`), so one filter ``a(z)`` describes it — for a
hybrid the one-filter form of Fig. 7(d).

For the target's start and its anti-windup the sections also give their
feedthrough (:attr:`Sections.gain`, the output is ``gain · x`` plus what the states
give), their zeros in ``z`` (:meth:`Sections.zeros`), and the states of a filter
at rest: :func:`hold_states` (a controller holding an output with its error at
zero, the integrator carrying it) and :func:`steady_states` (a filter in steady
state under a constant input).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import RationalController, sample_rate
from stagedecouple.model.lti import StateSpace

__all__ = ["DELTA_FORM", "SOS_FORM", "Sections", "controller_sections", "hold_states",
           "split_sections", "steady_states", "tustin_sections"]

SOS_FORM = "direct form II transposed"
"""How each section is computed (as :func:`scipy.signal.sosfilt`)."""

DELTA_FORM = "direct form II transposed in rho = z - 1 (each delay an accumulator)"
"""How the ``delta`` sections are computed (what the C code runs)."""

_NEGLIGIBLE = 1e-14
"""A leading polynomial coefficient below this times the largest is rounding, not a term."""


@dataclass(frozen=True)
class Sections:
    """One SISO filter of the sampled controller as second-order sections.

    Parameters
    ----------
    name : str
        What the filter is (``"c1"``, ``"c2"``, ``"split"``).
    input, output : str
        The signals it reads and writes (``"e_x"``, ``"f_x"``, …).
    input_unit, output_unit : str
        Their SI units (``"m"``, ``"N"``, ``"rad"``, ``"N m"``).
    sos : ndarray, shape (n, 6)
        Rows ``[b0, b1, b2, 1, a1, a2]`` of ``(b0 + b1 z⁻¹ + b2 z⁻²)/(1 + a1 z⁻¹ + a2 z⁻²)``,
        in cascade order (the gain is in the first row).
    delta : ndarray, shape (n, 6)
        The same sections as rows ``[β0, β1, β2, 1, α1, α2]`` of
        ``(β0 ρ² + β1 ρ + β2)/(ρ² + α1 ρ + α2)``, ``ρ = z − 1``.
    """

    name: str
    input: str
    output: str
    input_unit: str
    output_unit: str
    sos: FloatArray
    delta: FloatArray

    @property
    def n_sections(self) -> int:
        """The number of sections (at least one: a gain is one section)."""
        return int(self.sos.shape[0])

    @property
    def gain(self) -> float:
        """The feedthrough ``Π β0``: the output is ``gain · x`` plus what the states give.

        Examples
        --------
        >>> tustin_sections([], [0.0], 1.0, 1e3).gain          # T/2 of the trapezoidal rule
        0.0005
        """
        return float(np.prod(self.delta[:, 0]))

    def zeros(self) -> ComplexArray:
        """The zeros in ``z`` of every section (``z = 1 + ρ`` of its numerator's roots).

        A section's padding (a missing root at ``ρ = −1``) is a zero at ``z = 0``.

        Examples
        --------
        >>> s = tustin_sections([-10.0], [0.0], 1.0, 1e3)
        >>> np.round(np.abs(s.zeros()), 6).tolist()
        [0.0, 0.99005]
        """
        out = [1.0 + np.roots(np.trim_zeros(row[:3], "f")) for row in self.delta]
        return np.asarray(np.concatenate(out), dtype=complex) if out else np.zeros(0, complex)

    def response(self, frequency_hz: ArrayLike, sample_rate_hz: float,
                 form: str = "sos") -> ComplexArray:
        """The filter's response at ``z = e^{j2πf/f_s}`` (product of the sections).

        Parameters
        ----------
        frequency_hz : array_like
            The frequencies, Hz.
        sample_rate_hz : float
            The sample rate, Hz.
        form : {"sos", "delta"}
            Which coefficients to evaluate (they describe the same filter).

        Examples
        --------
        >>> s = tustin_sections([], [0.0], 1.0, 1e3)          # the trapezoidal integrator
        >>> round(abs(complex(s.response([1.0], 1e3)[0])) * 2 * np.pi, 4)
        1.0
        >>> bool(np.allclose(s.response([1.0], 1e3), s.response([1.0], 1e3, "delta")))
        True
        """
        z = np.exp(2j * np.pi * np.atleast_1d(np.asarray(frequency_hz, dtype=float))
                   / sample_rate_hz)
        out = np.ones_like(z)
        if form == "delta":
            rho = z - 1.0
            for b0, b1, b2, _, a1, a2 in self.delta:
                out = out * (b0 * rho**2 + b1 * rho + b2) / (rho**2 + a1 * rho + a2)
        else:
            zi = 1.0 / z
            for b0, b1, b2, _, a1, a2 in self.sos:
                out = out * (b0 + b1 * zi + b2 * zi**2) / (1.0 + a1 * zi + a2 * zi**2)
        return np.asarray(out, dtype=complex)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: signals, units, both forms of the sections as lists of six numbers.

        Examples
        --------
        >>> tustin_sections([], [], 2.0, 1e3).to_dict()["sections"]
        [[2.0, 0.0, 0.0, 1.0, 0.0, 0.0]]
        """
        return {
            "name": self.name,
            "input": {"name": self.input, "unit": self.input_unit},
            "output": {"name": self.output, "unit": self.output_unit},
            "form": SOS_FORM,
            "sections": [[float(v) for v in row] for row in self.sos],
            "delta_form": DELTA_FORM,
            "delta_sections": [[float(v) for v in row] for row in self.delta],
        }


def _polynomial(coefficients: ArrayLike) -> FloatArray:
    """The polynomial without leading terms that are only rounding (highest power first)."""
    c = np.atleast_1d(np.asarray(coefficients, dtype=float))
    scale = float(np.max(np.abs(c), initial=0.0))
    keep = np.flatnonzero(np.abs(c) > _NEGLIGIBLE * scale)
    return c[keep[0]:] if keep.size else np.zeros(1)


def _zpk(num: ArrayLike, den: ArrayLike) -> tuple[ComplexArray, ComplexArray, float]:
    """Zeros, poles, gain of ``num/den`` (trailing zero coefficients are exact roots at 0)."""
    n, d = _polynomial(num), _polynomial(den)
    if not np.any(d):
        raise InputError("a filter's denominator is zero")
    return (np.asarray(np.roots(n), dtype=complex), np.asarray(np.roots(d), dtype=complex),
            float(n[0] / d[0]))


def _conjugate_groups(roots: ComplexArray) -> list[ComplexArray]:
    """Roots as complex pairs ``[r, r̄]`` and real singles ``[r]`` (imaginary parts below
    1e-12 of the magnitude are rounding)."""
    roots = np.asarray(roots, dtype=complex)
    tol = 1e-12 * np.maximum(np.abs(roots), 1e-300)
    real = np.abs(roots.imag) <= tol
    groups = [np.array([complex(r.real)]) for r in roots[real]]
    upper = roots[~real & (roots.imag > 0)]
    lower = list(roots[~real & (roots.imag < 0)])
    if len(upper) != len(lower):
        raise InputError("a filter's complex roots do not come in conjugate pairs")
    for r in upper:
        k = int(np.argmin([abs(c - np.conj(r)) for c in lower]))
        lower.pop(k)
        groups.append(np.array([r, np.conj(r)]))
    return groups


def _pair(zeros: list[ComplexArray], poles: list[ComplexArray]
          ) -> list[tuple[ComplexArray, ComplexArray]]:
    """Sections ``(zeros, poles)``: one a pole group, zeros to the nearest free section."""
    sections: list[tuple[list[complex], ComplexArray]] = [([], p) for p in poles]
    for group in sorted(zeros, key=lambda g: -len(g)):  # complex pairs first
        free = [i for i, (z, _) in enumerate(sections) if len(z) + len(group) <= 2]
        if not free:
            sections.append(([], np.zeros(0, dtype=complex)))
            free = [len(sections) - 1]
        distance = [float(np.min(np.abs(sections[i][1][:, None] - group[None, :])))
                    if sections[i][1].size else np.inf for i in free]
        sections[free[int(np.argmin(distance))]][0].extend(group.tolist())
    return [(np.array(z, dtype=complex), p) for z, p in sections]


def _rho(s_roots: ComplexArray, two_fs: float) -> ComplexArray:
    """``ρ = z − 1 = 2s/(2f_s − s)`` of continuous roots (``s = ∞`` gives −2)."""
    finite = np.isfinite(s_roots)
    out = np.full(s_roots.shape, -2.0 + 0j)
    out[finite] = 2.0 * s_roots[finite] / (two_fs - s_roots[finite])
    return out


def _row(roots: ComplexArray, pad: float) -> FloatArray:
    """``[1, −(r1 + r2), r1 r2]`` of up to two roots (missing ones are ``pad``)."""
    r = np.concatenate([roots, np.full(2 - roots.size, pad, dtype=complex)])
    return np.array([1.0, float(-(r[0] + r[1]).real) + 0.0, float((r[0] * r[1]).real) + 0.0])


def tustin_sections(
    zeros: ArrayLike, poles: ArrayLike, gain: float, sample_rate_hz: float,
    *,
    name: str = "filter", signals: tuple[str, str, str, str] = ("u", "y", "", ""),
) -> Sections:
    """A continuous ``k Π(s − z_i)/Π(s − p_i)`` (rad/s) by Tustin, as second-order sections.

    The bilinear map in pole–zero form, in ``z`` and in ``ρ = z − 1``; a section a
    complex pole pair or a real pole, zeros paired with the nearest poles (see the
    module docstring). Sections are ordered with the poles nearest ``z = 1`` last.

    Parameters
    ----------
    zeros, poles : array_like of complex
        The continuous zeros and poles, rad/s (not more zeros than poles).
    gain : float
        The continuous gain ``k`` (the ratio of the leading coefficients).
    sample_rate_hz : float
        The sample rate, Hz.
    name : str
        The filter's name.
    signals : (str, str, str, str)
        Input name, output name, input unit, output unit.

    Examples
    --------
    >>> s = tustin_sections([], [0.0, -100.0], 100.0, 1e3)
    >>> s.sos[-1, 3:].tolist(), s.delta[-1, 3:].tolist()     # the integrator, exactly
    ([1.0, -1.0, 0.0], [1.0, 1.0, 0.0])
    """
    fs = sample_rate(sample_rate_hz)
    z = np.atleast_1d(np.asarray(zeros, dtype=complex))
    p = np.atleast_1d(np.asarray(poles, dtype=complex))
    if z.size > p.size:
        raise InputError(f"{name}: more zeros than poles (an improper filter)")
    two_fs = 2.0 * fs
    gain_d = float((gain * np.prod(two_fs - z) / np.prod(two_fs - p)).real)
    if p.size == 0:  # a pure gain
        row = np.array([gain_d, 0.0, 0.0, 1.0, 0.0, 0.0])
        sos, delta = [row], [row]
    else:
        # zeros at s = ∞ (the relative degree) map to z = −1, ρ = −2
        infinite = [np.array([complex(np.inf)])] * (p.size - z.size)
        pairs = _pair(_conjugate_groups(z) + infinite, _conjugate_groups(p))
        pairs.sort(key=lambda zp: -float(np.min(np.abs(_rho(zp[1], two_fs)), initial=2.0)))
        sos, delta = [], []
        for i, (zs, ps) in enumerate(pairs):
            k = gain_d if i == 0 else 1.0
            rz, rp = _rho(zs, two_fs), _rho(ps, two_fs)
            sos.append(np.concatenate([k * _row(1.0 + rz, 0.0), _row(1.0 + rp, 0.0)]))
            delta.append(np.concatenate([k * _row(rz, -1.0), _row(rp, -1.0)]))
    out_sos, out_delta = (np.ascontiguousarray(np.array(m, dtype=float)) for m in (sos, delta))
    out_sos.setflags(write=False)
    out_delta.setflags(write=False)
    return Sections(name, signals[0], signals[1], signals[2], signals[3], out_sos, out_delta)


def controller_sections(
    controller: RationalController, sample_rate_hz: float, name: str,
    signals: tuple[str, str, str, str],
) -> Sections:
    """A SISO controller (c1 or c2) by Tustin, from its own polynomials in s.

    Parameters
    ----------
    controller : RationalController
        Numerator and denominator in s (rad/s), highest power first.
    sample_rate_hz : float
        The sample rate, Hz.
    name : str
        The filter's name (``"c1"``).
    signals : (str, str, str, str)
        Input name, output name, input unit, output unit.

    Examples
    --------
    >>> from stagedecouple.loop.design import design_axis_controllers
    >>> from stagedecouple.model.parameters import StageParameters
    >>> c1, _ = design_axis_controllers(StageParameters())
    >>> controller_sections(c1, 10e3, "c1", ("e_x", "f_x", "m", "N")).n_sections
    2
    """
    z, p, k = _zpk(controller.numerator, controller.denominator)
    return tustin_sections(z, p, k, sample_rate_hz, name=name, signals=signals)


def split_sections(split: StateSpace, sample_rate_hz: float) -> Sections:
    """The f_x1 share ``a(z)`` of a force split ``f_x* → (f_x1*, f_x2*)`` by Tustin.

    Every split of :mod:`stagedecouple.drive.split` has ``f_x2 = f_x* − f_x1``;
    a split that does not is refused.

    Parameters
    ----------
    split : StateSpace
        The continuous split, one system (no batch axes).
    sample_rate_hz : float
        The sample rate, Hz.

    Examples
    --------
    >>> from stagedecouple.drive.split import static_split
    >>> split_sections(static_split(0.25), 10e3).sos.tolist()
    [[0.25, 0.0, 0.0, 1.0, 0.0, 0.0]]
    """
    from scipy import signal

    if split.batch_shape or split.D.shape != (2, 1):
        raise InputError("a force split is one system f_x* -> (f_x1*, f_x2*)")
    c, d = split.C, split.D
    if not (np.allclose(c[1], -c[0], rtol=1e-12, atol=0.0)
            and abs(float(d[0, 0] + d[1, 0]) - 1.0) <= 1e-12):
        raise InputError("the force split does not satisfy f_x2 = f_x* - f_x1")
    signals = ("f_x", "f_x1", "N", "N")
    if split.n_states == 0:
        return tustin_sections([], [], float(d[0, 0]), sample_rate_hz, name="split",
                               signals=signals)
    num, den = signal.ss2tf(split.A, split.B, c[:1], d[:1])
    z, p, k = _zpk(num[0], den)
    return tustin_sections(z, p, k, sample_rate_hz, name="split", signals=signals)


def _rest(row: FloatArray, u: float, y: float) -> tuple[float, float]:
    """The states ``(w0, w1)`` of a ρ section that reads ``u`` and writes ``y`` and keeps them."""
    b0, b1, _, _, a1, _ = row
    return y - b0 * u, a1 * y - b1 * u


def _dc(row: FloatArray, name: str) -> float:
    """A section's steady-state gain (a section of a pure gain has no states to settle)."""
    b0, b1, b2, _, a1, a2 = (float(v) for v in row)
    if a2 != 0.0:
        return b2 / a2
    if a1 == b1 == b2 == 0.0:
        return b0
    raise InputError(f"{name}: a section with a pole at z = 1 has no steady state")


def steady_states(sections: Sections) -> FloatArray:
    """The states of the sections at rest under a constant input, per unit of that input.

    Row ``i`` is ``(w0, w1)`` of section ``i`` (the Kahan compensations are zero):
    with the states ``u · steady_states(s)`` and the input ``u`` the filter writes
    its steady-state output and its states stay.

    Parameters
    ----------
    sections : Sections
        A filter without a pole at ``z = 1`` (the force split).

    Examples
    --------
    >>> s = tustin_sections([], [-100.0], 100.0, 1e3)       # 100/(s + 100): dc gain 1
    >>> w = steady_states(s)
    >>> b0, b1, b2, _, a1, a2 = s.delta[0]
    >>> y = b0 * 1.0 + w[0, 0]                                # the output at u = 1
    >>> increments = (b1 - a1 * y + w[0, 1], b2 - a2 * y)   # what each step adds: nothing
    >>> round(float(y), 12), [abs(float(i)) < 1e-15 for i in increments]
    (1.0, [True, True])
    """
    out = np.zeros((sections.n_sections, 2))
    u = 1.0
    for i, row in enumerate(sections.delta):
        y = _dc(row, sections.name) * u
        out[i] = _rest(row, u, y)
        u = y
    return out


def hold_states(sections: Sections) -> FloatArray:
    """The states of a controller holding its output with its input at zero, per unit output.

    The integrator carries the output: the sections before it are at zero, it
    writes what the sections after it need for the output. With the states
    ``y · hold_states(s)`` and the input 0 the controller writes ``y`` and its
    states stay (Row ``i`` is ``(w0, w1)`` of section ``i``).

    Parameters
    ----------
    sections : Sections
        A controller with one integrator (a section whose denominator has ``α2 = 0``
        and whose numerator does not cancel it).

    Raises
    ------
    InputError
        Without an integrator (the controller cannot hold a force at zero error).

    Examples
    --------
    >>> s = tustin_sections([-10.0], [0.0, -50.0], 5.0, 1e3)
    >>> w = hold_states(s)
    >>> y = 0.0
    >>> for (b0, b1, b2, _, a1, a2), (w0, w1) in zip(s.delta, w):
    ...     y = b0 * y + w0
    >>> round(float(y), 12)
    1.0
    """
    rows = sections.delta
    integrators = [i for i, r in enumerate(rows) if r[5] == 0.0 and r[2] != 0.0]
    if not integrators:
        raise InputError(f"{sections.name}: no integrator, so it cannot hold an output at "
                         f"zero error (the bumpless start needs one)")
    m = integrators[-1]
    after = [_dc(r, sections.name) for r in rows[m + 1:]]
    out = np.zeros((sections.n_sections, 2))
    y = 1.0 / float(np.prod(after)) if after else 1.0
    out[m] = _rest(rows[m], 0.0, y)
    for i, gain in enumerate(after, start=m + 1):
        out[i] = _rest(rows[i], y, gain * y)
        y = gain * y
    return out
