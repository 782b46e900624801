"""Batched frequency responses of the stage under any number of drives.

The plant is evaluated once per frequency through the adjugate of the 2×2
dynamic stiffness ``A(s) = M s² + C s + K``; a drive then only chooses the
input direction ``(1, L_fx(s))`` of the x-force, so N drives × F frequencies
cost a few complex multiplications per point. Data are laid out
``[design, output, input, frequency]`` with outputs (x_m, θ_y) and inputs
(f_x, τ_y), in SI units (m/N, rad/N, m/(N·m), rad/(N·m)); frequencies are in Hz. A
:class:`FrequencyResponse` carries its signals (those of :mod:`stagedecouple.model.two_dof`)
and is read by name, ``entry("theta_y/f_x")``; the paper's ``g11`` … ``g22`` are aliases of
the model's (:data:`~stagedecouple.model.two_dof.ENTRY_ALIASES`).
"""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import KW_ONLY, dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, DriveKind, RepeatedStage, design_label
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.protocol import Signal, ratio_unit, signal_names
from stagedecouple.model.two_dof import ENTRY_ALIASES, ENTRY_UNITS, SENSORS, WRENCH

INPUTS = signal_names(WRENCH)
"""The input names of the stage's responses (its virtual wrench)."""
OUTPUTS = signal_names(SENSORS)
"""The output names of the stage's responses (its sensors)."""
UNITS = ENTRY_UNITS
"""The unit of each alias of :data:`~stagedecouple.model.two_dof.ENTRY_ALIASES`."""


def as_frequencies(frequency_hz: ArrayLike, name: str = "frequency") -> FloatArray:
    """A 1-D array of positive, finite frequencies in Hz, or an :class:`InputError`.

    Parameters
    ----------
    frequency_hz : array_like
        The frequencies to check, Hz.
    name : str, optional
        The parameter name the error message uses (default ``"frequency"``).

    Examples
    --------
    >>> as_frequencies([1, 10])
    array([ 1., 10.])
    """
    f = np.asarray(frequency_hz, dtype=float)
    if f.ndim != 1:
        f = np.atleast_1d(f)
    if f.ndim != 1 or f.size == 0:
        raise InputError(f"{name} must be a non-empty list of frequencies in Hz")
    if not (f.min() > 0.0 and f.max() < np.inf):  # NaN fails both (two passes, not four)
        bad = float(f[~(np.isfinite(f) & (f > 0.0))][0])
        raise InputError(f"{name} must be positive and finite (Hz), got {bad!r}")
    return f


def response_for_heights(
    params: StageParameters, heights: ArrayLike, frequency_hz: ArrayLike
) -> ComplexArray:
    """G(j2πf) for virtual heights L_fx (m), constant ``[N]`` or frequency dependent ``[N, F]``.

    Returns ``[N, 2, 2, F]``: column 0 is the response to f_x applied at
    L_fx, column 1 to τ_y.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    heights : array_like
        Virtual actuation heights L_fx above the CoR, m: ``[N]`` constant, or
        ``[N, F]`` one per frequency.
    frequency_hz : array_like
        Frequencies, Hz, shape ``(F,)``.

    Examples
    --------
    >>> g = response_for_heights(StageParameters(), [0.0, -0.051], [1.0, 100.0])
    >>> g.shape
    (2, 2, 2, 2)
    """
    f = as_frequencies(frequency_hz)
    h = np.asarray(heights)
    if h.ndim == 1:
        h = h[:, None]
    if h.ndim != 2 or h.shape[1] not in (1, f.size):
        raise InputError(f"heights must be shaped [N] or [N, {f.size}], got {np.shape(heights)}")
    return _response(params, h, np.asarray(2j * np.pi * f, dtype=complex))


def _entries(params: StageParameters) -> tuple[float, ...]:
    """``(M00, M11, M01, C00, C11, K00, K11, L_m)``: the entries of the stage's M, C, K and E.

    Those of :func:`stagedecouple.model.plant.stage_matrices` (M symmetric, C and K
    diagonal, ``E = [[1, L_m], [0, 1]]``), computed as it computes them.
    """
    m2, lg = params.M_x2, params.L_g2
    return (params.M_x1 + m2, params.J_y + m2 * (lg * lg), m2 * lg, params.C_x1, params.C_y,
            params.K_x1, params.K_y - m2 * params.g * lg, params.L_m)


def _compliance(params: StageParameters, s: ComplexArray) -> ComplexArray:
    """``compliance(params.to_dict(), s)`` of one stage, ``[2, 2, F]``, bit for bit.

    The same operations in the same order on the entries of M, C, K and E
    (:func:`_entries`), so that the 2×2 stacks, the adjugate and the einsum reduce to a
    dozen operations on ``[F]`` rows: stacking Table I into arrays and the einsum were
    most of a single design's time. ``tests/test_speed_frequency.py`` checks it against
    :func:`~stagedecouple.model.plant.compliance` bit for bit on random stages.
    """
    m00, m11, m01, c00, c11, k00, k11, l_m = _entries(params)
    a = np.empty((3, s.size), dtype=complex)  # a00, a11 and a01 = a10 of A = M s² + C s + K
    np.multiply(np.array([[m00], [m11], [m01]]), np.square(s), out=a)
    a[:2] += np.array([[c00], [c11]]) * s
    a[:2] += np.array([[k00], [k11]])
    det = a[0] * a[1]
    det -= a[2] * a[2]
    comp = np.empty((2, 2, s.size), dtype=complex)  # E A⁻¹: row 1 is A⁻¹'s, row 0 adds L_m row 1
    np.divide(a[1], det, out=comp[0, 0])
    np.divide(np.negative(a[2], out=a[2]), det, out=comp[1, 0])
    np.divide(a[0], det, out=comp[1, 1])
    comp[0, 0] += l_m * comp[1, 0]
    np.multiply(l_m, comp[1, 1], out=comp[0, 1])
    comp[0, 1] += comp[1, 0]  # −a01 / det, the same quotient as −a10 / det
    return comp


_TWO_PI_J = 2j * np.pi
"""``j 2π``: ``s = j 2π f`` rad/s."""

_KERNEL: list[Any] = []
"""The compiled response unit (``loop._freqkernel``) or None, whether numpy's complex
product is fused, and the unit's ``frequencies`` (or None), found at the first response."""


def _kernel() -> tuple[Any, bool]:
    """The compiled unit (None where it is not built) and numpy's way of multiplying."""
    if not _KERNEL:
        from stagedecouple._compiled import extension

        x = np.exp(1j * np.arange(1.0, 17.0)) * np.pi  # products that fused FMAs round apart
        y = np.exp(-0.7j * np.arange(1.0, 17.0)) * np.e
        plain = x.real * y.real - x.imag * y.imag
        unit = extension("loop._freqkernel")
        # a unit built before its frequencies() (an editable install not rebuilt): responses only
        _KERNEL.extend([unit, bool(np.any((x * y).real != plain)),
                        getattr(unit, "frequencies", None)])
    return _KERNEL[0], _KERNEL[1]


def _points(frequency_hz: ArrayLike, compiled: bool = True) -> tuple[FloatArray, ComplexArray]:
    """:func:`as_frequencies` and ``s = 2j * np.pi * f``, bit for bit.

    The compiled unit, where it is built (``compiled``), checks the frequencies and writes
    ``s`` in one pass; it defers to :func:`as_frequencies` for what it does not take (not
    1-D, empty) and for the error that names a bad frequency.
    """
    if not _KERNEL:
        _kernel()
    points = _KERNEL[2] if compiled else None
    if points is not None:
        f = np.asarray(frequency_hz, dtype=float)
        if f.ndim == 1 and f.size:
            s = np.empty(f.size, dtype=complex)
            if points(np.ascontiguousarray(f), s, f.size):
                return f, s
    f = as_frequencies(frequency_hz)
    return f, np.multiply(f, _TWO_PI_J)


def _response(params: StageParameters, h: ArrayLike, s: ComplexArray,
              compiled: bool = True) -> ComplexArray:
    """:func:`response_for_heights` of checked heights ``[N, 1]`` or ``[N, F]`` at ``s = j2πf``.

    The compiled unit where it is built (``compiled``), numpy's numbers bit for bit.
    """
    h = np.asarray(h)
    n, width = h.shape
    real = width == 1 and h.dtype.kind != "c"  # np.isrealobj, without its call
    kernel, fused = _kernel() if compiled else (None, False)
    if kernel is not None and (real or width == s.size):  # not complex constants
        out = np.empty((n, 2, 2, s.size), dtype=complex)
        kernel.response(_entries(params), np.ascontiguousarray(s, dtype=complex),
                        np.ascontiguousarray(h, dtype=float if real else complex), out,
                        n, s.size, width, not real, fused)
        return out
    comp = _compliance(params, s)  # [2, 2, F]
    out = np.empty((h.shape[0], 2, 2, s.size), dtype=complex)
    # column 0: E A⁻¹ (1, L_fx)ᵀ, column 1: E A⁻¹ (0, 1)ᵀ, written in place, a few designs
    # at a time so that the product is still in the cache when the sum reads it
    step = max(1, (1 << 20) // (64 * s.size))
    comp_f = comp.view(np.float64)
    for i in range(0, h.shape[0], step):
        o, hh = out[i:i + step], h[i:i + step]
        if real:  # a real height scales real and imaginary parts alike: contiguous float rows
            o_f = o.view(np.float64)
            np.multiply(hh[:, :, None], comp_f[None, :, 1, :], out=o_f[:, :, 0, :])
            np.add(o_f[:, :, 0, :], comp_f[None, :, 0, :], out=o_f[:, :, 0, :])
        else:
            np.multiply(hh[:, None, :], comp[None, :, 1, :], out=o[:, :, 0, :])
            np.add(o[:, :, 0, :], comp[None, :, 0, :], out=o[:, :, 0, :])
        o[:, :, 1, :] = comp[None, :, 1, :]
    return out


def virtual_heights(
    params: StageParameters, drives: Sequence[Drive], s: ComplexArray
) -> FloatArray | ComplexArray:
    """L_fx(s) of every drive, m: ``[N, 1]`` (real) if every one is constant, else ``[N, F]``.

    The numbers of ``Drive.virtual_height``, each kind's drives stacked into its
    batch form (``batch_type``, grouped as it requires) and evaluated together by
    :meth:`~stagedecouple.drive.base.DriveBatch.virtual_height`: fixed heights are
    their resolved heights, hybrids come from their filter polynomials by Horner's
    rule (:meth:`~stagedecouple.drive.hybrid.HybridBatch.ratio`), the exact drive
    from its split.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    drives : sequence of Drive
        The drives, one design each.
    s : ndarray of complex, shape (F,)
        Complex frequencies, rad/s.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> p = StageParameters()
    >>> s = 2j * np.pi * np.array([1e-3, 1e6])
    >>> h = virtual_heights(p, [FixedHeight("cor"), Hybrid()], s)
    >>> np.round(h.real * 1e3, 2) + 0.0   # the hybrid: the CoR at DC, the CoG at high frequency
    array([[  0.,   0.],
           [  0., -51.]])
    """
    if len(drives) == 1:  # one design a call: its batch of one as it is, no grouping or copy
        d = drives[0]
        h = d.batch_type.stack([d], [params]).virtual_height(RepeatedStage(params, 1), s)
        if h.dtype == np.float64 and h.shape == (1, 1):
            return h
        if h.dtype == np.complex128 and h.shape == (1, s.size):
            return h
    groups: dict[tuple[Any, ...], list[int]] = {}
    for i, d in enumerate(drives):
        groups.setdefault((d.batch_type, *d.batch_type.group(d)), []).append(i)
    parts = []
    for (batch_type, *_), members in groups.items():
        batch = batch_type.stack([drives[i] for i in members], [params] * len(members))
        parts.append((members, batch.virtual_height(RepeatedStage(params, len(members)), s)))
    if all(np.isrealobj(h) and h.shape[1] == 1 for _, h in parts):
        out: FloatArray | ComplexArray = np.empty((len(drives), 1))
    else:
        out = np.empty((len(drives), s.size), dtype=complex)
    for members, h in parts:
        out[members] = h
    return out


@dataclass(frozen=True)
class FrequencyResponse:
    """The response of the stage's outputs to its inputs under several drives, by name.

    Attributes
    ----------
    frequency_hz : ndarray, shape (F,)
    response : ndarray, shape (N, P, M, F)
        ``[design, output, input, frequency]``, in the units of the outputs over those of
        the inputs; by default ``P = M = 2``: outputs (x_m, θ_y), inputs (f_x, τ_y).
    labels : tuple of str
        One label per design (drive).
    kinds : tuple of DriveKind, optional
        The kind of each design's drive (figures style by it); None if unknown.
    output_signals, input_signals : tuple of Signal, optional
        The outputs (first signal axis) and inputs (second), with their units; default
        the 2-DOF stage's sensors and virtual wrench (:mod:`stagedecouple.model.two_dof`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [1.0, 10.0])
    >>> r.outputs, r.inputs, r.unit("theta_y/f_x")
    (('x_m', 'theta_y'), ('f_x', 'tau_y'), 'rad/N')
    >>> bool(np.all(r.entry("theta_y/f_x") == r.entry("g21")))
    True
    """

    frequency_hz: FloatArray
    response: ComplexArray
    labels: tuple[str, ...]
    _: KW_ONLY
    kinds: tuple[DriveKind, ...] | None = None
    output_signals: tuple[Signal, ...] = SENSORS
    input_signals: tuple[Signal, ...] = WRENCH

    def __post_init__(self) -> None:
        """Refuse a response whose signal axes are not those of its signals."""
        shape = np.shape(self.response)
        want = (len(self.output_signals), len(self.input_signals))
        if len(shape) != 4 or shape[1:3] != want or shape[3] != np.size(self.frequency_hz):
            raise InputError(f"a response of {want[0]} outputs and {want[1]} inputs at "
                             f"{np.size(self.frequency_hz)} frequencies must be shaped "
                             f"[design, {want[0]}, {want[1]}, {np.size(self.frequency_hz)}], "
                             f"got {shape}")

    @property
    def outputs(self) -> tuple[str, ...]:
        """The output names, in the order of the response's output axis."""
        return signal_names(self.output_signals)

    @property
    def inputs(self) -> tuple[str, ...]:
        """The input names, in the order of the response's input axis."""
        return signal_names(self.input_signals)

    def position(self, output: str, input: str | None = None) -> tuple[int, int]:
        """The ``(output, input)`` position of an entry in :attr:`response`, by name.

        ``"OUTPUT/INPUT"`` (``"theta_y/f_x"``), the output and input apart, or one of the
        2-DOF stage's aliases ``g11`` … ``g22``
        (:data:`~stagedecouple.model.two_dof.ENTRY_ALIASES`).

        Parameters
        ----------
        output : str
            The output's name, or the entry's when ``input`` is not given.
        input : str, optional
            The input's name.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [1.0])
        >>> r.position("theta_y", "f_x"), r.position("x_m/tau_y"), r.position("g21")
        ((1, 0), (0, 1), (1, 0))
        """
        if input is None:
            alias = ENTRY_ALIASES.get(output)
            if alias is not None:
                output, input = alias
            elif "/" in output:
                output, _, input = output.partition("/")
            else:
                choices = ", ".join([*(f"{o}/{i}" for o in self.outputs for i in self.inputs),
                                     *ENTRY_ALIASES])
                raise InputError(f"unknown transfer function {output!r}; choose {choices}")
        outputs, inputs = self.outputs, self.inputs
        if output not in outputs:
            raise InputError(f"unknown output {output!r}; the response's outputs are "
                             f"{', '.join(outputs)}")
        if input not in inputs:
            raise InputError(f"unknown input {input!r}; the response's inputs are "
                             f"{', '.join(inputs)}")
        return outputs.index(output), inputs.index(input)

    def entry(self, output: str, input: str | None = None) -> ComplexArray:
        """One transfer function of every design by name, ``[N, F]``.

        ``entry("theta_y", "f_x")``, ``entry("theta_y/f_x")`` and ``entry("g21")`` are the
        same: output θ_y over input f_x.

        Parameters
        ----------
        output : str
            The output's name (``"theta_y"``), or the entry's (``"theta_y/f_x"``, or an
            alias ``"g11"`` (x_m/f_x), ``"g12"`` (x_m/τ_y), ``"g21"`` (θ_y/f_x), ``"g22"``
            (θ_y/τ_y)) when ``input`` is not given.
        input : str, optional
            The input's name (``"f_x"``).

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [1.0])
        >>> r.entry("x_m", "tau_y").shape
        (1, 1)
        """
        i, j = self.position(output, input)
        return self.response[:, i, j, :]

    def unit(self, output: str, input: str | None = None) -> str:
        """The unit of one entry, output unit over input unit (``"m/(N·m)"``).

        Parameters
        ----------
        output : str
            The output's name, or the entry's when ``input`` is not given.
        input : str, optional
            The input's name.

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [1.0])
        >>> r.unit("g12"), r.unit("theta_y", "tau_y")
        ('m/(N·m)', 'rad/(N·m)')
        """
        i, j = self.position(output, input)
        return ratio_unit(self.output_signals[i].unit, self.input_signals[j].unit)

    def to_dict(self, design: int = 0) -> dict[str, Any]:
        """The JSON form of one design: magnitudes (SI) and phases (degrees) of each entry.

        The 2-DOF stage's entries under their aliases ``g11`` … ``g22``, any other
        signals' as ``"OUTPUT/INPUT"``.

        Parameters
        ----------
        design : int, optional
            Index of the drive in :attr:`labels` (default 0, the first).

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [10.0])
        >>> sorted(r.to_dict())
        ['frequency_hz', 'g11', 'g12', 'g21', 'g22', 'label']
        """
        out: dict[str, Any] = {
            "label": self.labels[design],
            "frequency_hz": self.frequency_hz.tolist(),
        }
        two_dof = self.outputs == OUTPUTS and self.inputs == INPUTS
        names = tuple(ENTRY_ALIASES) if two_dof else tuple(
            f"{o}/{i}" for o in self.outputs for i in self.inputs)
        for name in names:
            g = self.entry(name)[design]
            out[name] = {
                "magnitude": np.abs(g).tolist(),
                "phase_deg": np.degrees(np.angle(g)).tolist(),
            }
        return out


    def to_control(self, *, design: int = 0, name: str | None = None) -> Any:
        """One design as a :class:`control.FrequencyResponseData`, its signals by name.

        ``omega = 2π f`` in rad/s, the response ``[output, input, frequency]``, inputs
        :attr:`inputs` and outputs :attr:`outputs` (by default ``f_x``, ``tau_y`` and
        ``x_m``, ``theta_y``);
        :meth:`stagedecouple.experiment.frf.FRF.from_control` reads it back.

        Parameters
        ----------
        design : int, optional
            Index of the drive in :attr:`labels` (default 0, the first).
        name : str, optional
            The python-control system name; the drive's label by default, each ``.``
            written ``_`` (python-control reserves the dot for signal paths).

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = drive_frequency_response(StageParameters(), [FixedHeight("cor")], [1.0, 10.0])
        >>> sys = r.to_control()
        >>> sys.name, sys.input_labels, sys.output_labels
        ('CoR', ['f_x', 'tau_y'], ['x_m', 'theta_y'])
        """
        import control

        if not -len(self.labels) <= design < len(self.labels):
            raise InputError(f"design {design} is not one of the {len(self.labels)} designs")
        return control.frd(self.response[design], 2.0 * np.pi * self.frequency_hz,
                           inputs=list(self.inputs), outputs=list(self.outputs),
                           name=self.labels[design].replace(".", "_") if name is None else name)


def drive_frequency_response(
    params: StageParameters, drives: Sequence[Drive], frequency_hz: ArrayLike
) -> FrequencyResponse:
    """The 2×2 frequency response of the stage under each drive, in one batched call.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    drives : sequence of Drive
        The drives (thrust distributions) to compare, one design each.
    frequency_hz : array_like
        Frequencies, Hz, positive.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> p = StageParameters()
    >>> r = drive_frequency_response(p, [FixedHeight("cor"), Hybrid()], [1.0, 1000.0])
    >>> r.response.shape
    (2, 2, 2, 2)
    >>> r.labels
    ('CoR', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)')
    """
    if len(drives) == 1:
        one = _one_design(params, drives[0], frequency_hz)
        if one is not None:
            return one
    f, s = _points(frequency_hz)
    heights = virtual_heights(params, drives, s)
    designs = [_design(d, params) for d in drives]
    return FrequencyResponse(f, _response(params, heights, s),
                             tuple([label for label, _ in designs]),
                             kinds=tuple([kind for _, kind in designs]))


_FLOAT, _COMPLEX = np.dtype(float), np.dtype(complex)


def _one_design(params: StageParameters, drive: Drive,
                frequency_hz: ArrayLike) -> FrequencyResponse | None:
    """:func:`drive_frequency_response` of one drive through the compiled unit, or None.

    The general path's steps (:func:`_points`, the drive's batch of one, :func:`_response`'s
    kernel call) in one frame, bit for bit: a single design's call is mostly its Python.
    None where the unit is not built, or the frequencies or the heights are not its own
    (the general path then decides, and names what is wrong).
    """
    if not _KERNEL:
        _kernel()
    kernel, fused, points = _KERNEL
    f = np.asarray(frequency_hz, dtype=float)
    if points is None or f.ndim != 1 or not f.size:
        return None
    n_f = f.size
    s = np.empty(n_f, dtype=complex)
    if not points(np.ascontiguousarray(f), s, n_f):
        return None
    h = drive.batch_type.stack([drive], [params]).virtual_height(RepeatedStage(params, 1), s)
    if h.shape == (1, 1) and h.dtype is _FLOAT:
        complex_h = False
    elif h.shape == (1, n_f) and h.dtype is _COMPLEX:
        complex_h = True
    else:
        return None
    out = np.empty((1, 2, 2, n_f), dtype=complex)
    kernel.response(_entries(params), s, np.ascontiguousarray(h), out, 1, n_f, h.shape[1],
                    complex_h, fused)
    label, kind = _design(drive, params)
    return FrequencyResponse(f, out, (label,), kinds=(kind,))


@functools.lru_cache(maxsize=1024)
def _labelled(drive: Drive, params: StageParameters) -> tuple[str, DriveKind]:
    """:func:`_design` of hashable values, cached by value (``==`` and ``hash``)."""
    return design_label(drive, params), drive.kind


def _design(drive: Drive, params: StageParameters) -> tuple[str, DriveKind]:
    """A design's label and kind: :func:`design_label` and ``drive.kind``.

    Pure functions of two immutable values (frozen dataclasses of numbers and names), so
    they are cached by value: a hybrid's label resolves its cutoff on the stage, most of a
    single design's time on the call's Python path. A drive that cannot be hashed is
    labelled afresh.
    """
    try:
        return _labelled(drive, params)
    except TypeError:  # unhashable fields
        return design_label(drive, params), drive.kind
