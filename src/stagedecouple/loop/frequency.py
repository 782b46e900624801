"""Batched frequency responses of the stage under any number of drives.

The plant is evaluated once per frequency through the adjugate of the 2×2
dynamic stiffness ``A(s) = M s² + C s + K``; a drive then only chooses the
input direction ``(1, L_fx(s))`` of the x-force, so N drives × F frequencies
cost a few complex multiplications per point. Data are laid out
``[design, output, input, frequency]`` with outputs (x_m, θ_y) and inputs
(f_x, τ_y), in SI units (m/N, rad/N, m/(N·m), rad/(N·m)); frequencies are in Hz.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.drive.drives import Drive, DriveKind, RepeatedStage, design_label
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import compliance

INPUTS = ("f_x", "tau_y")
OUTPUTS = ("x_m", "theta_y")
UNITS = {"g11": "m/N", "g21": "rad/N", "g12": "m/(N·m)", "g22": "rad/(N·m)"}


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
    f = np.atleast_1d(np.asarray(frequency_hz, dtype=float))
    if f.ndim != 1 or f.size == 0:
        raise InputError(f"{name} must be a non-empty list of frequencies in Hz")
    if not np.all(np.isfinite(f)) or np.any(f <= 0.0):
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
    comp = np.ascontiguousarray(compliance(params.to_dict(), 2j * np.pi * f))  # [2, 2, F]
    out = np.empty((h.shape[0], 2, 2, f.size), dtype=complex)
    # column 0: E A⁻¹ (1, L_fx)ᵀ, column 1: E A⁻¹ (0, 1)ᵀ, written in place, a few designs
    # at a time so that the product is still in the cache when the sum reads it
    step = max(1, (1 << 20) // (64 * f.size))
    real = np.isrealobj(h) and h.shape[1] == 1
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
    """The 2×2 response of the stage under several drives.

    Attributes
    ----------
    frequency_hz : ndarray, shape (F,)
    response : ndarray, shape (N, 2, 2, F)
        ``[design, output, input, frequency]``; outputs (x_m, θ_y), inputs (f_x, τ_y).
    labels : tuple of str
        One label per design (drive).
    kinds : tuple of DriveKind, optional
        The kind of each design's drive (figures style by it); None if unknown.
    """

    frequency_hz: FloatArray
    response: ComplexArray
    labels: tuple[str, ...]
    kinds: tuple[DriveKind, ...] | None = None

    def entry(self, name: str) -> ComplexArray:
        """One transfer function, ``"g11"``, ``"g12"``, ``"g21"`` or ``"g22"``, as ``[N, F]``.

        Parameters
        ----------
        name : str
            ``"g11"`` (x_m/f_x), ``"g12"`` (x_m/τ_y), ``"g21"`` (θ_y/f_x) or
            ``"g22"`` (θ_y/τ_y).
        """
        if name not in UNITS:
            raise InputError(f"unknown transfer function {name!r}; choose g11, g12, g21 or g22")
        return self.response[:, int(name[1]) - 1, int(name[2]) - 1, :]

    def to_dict(self, design: int = 0) -> dict[str, Any]:
        """The JSON form of one design: magnitudes (SI) and phases (degrees) of g11…g22.

        Parameters
        ----------
        design : int, optional
            Index of the drive in :attr:`labels` (default 0, the first).

        Examples
        --------
        >>> from stagedecouple.drive.drives import FixedHeight
        >>> r = frequency_response(StageParameters(), [FixedHeight("cor")], [10.0])
        >>> sorted(r.to_dict())
        ['frequency_hz', 'g11', 'g12', 'g21', 'g22', 'label']
        """
        out: dict[str, Any] = {
            "label": self.labels[design],
            "frequency_hz": self.frequency_hz.tolist(),
        }
        for name in ("g11", "g12", "g21", "g22"):
            g = self.entry(name)[design]
            out[name] = {
                "magnitude": np.abs(g).tolist(),
                "phase_deg": np.degrees(np.angle(g)).tolist(),
            }
        return out


    def to_control(self, design: int = 0, name: str | None = None) -> Any:
        """One design as a :class:`control.FrequencyResponseData` (2 outputs, 2 inputs).

        ``omega = 2π f`` in rad/s, the response ``[output, input, frequency]``,
        inputs ``f_x``, ``tau_y`` and outputs ``x_m``, ``theta_y``;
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
        >>> r = frequency_response(StageParameters(), [FixedHeight("cor")], [1.0, 10.0])
        >>> sys = r.to_control()
        >>> sys.name, sys.input_labels, sys.output_labels
        ('CoR', ['f_x', 'tau_y'], ['x_m', 'theta_y'])
        """
        import control

        if not -len(self.labels) <= design < len(self.labels):
            raise InputError(f"design {design} is not one of the {len(self.labels)} designs")
        return control.frd(self.response[design], 2.0 * np.pi * self.frequency_hz,
                           inputs=list(INPUTS), outputs=list(OUTPUTS),
                           name=self.labels[design].replace(".", "_") if name is None else name)


def frequency_response(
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
    >>> r = frequency_response(p, [FixedHeight("cor"), Hybrid()], [1.0, 1000.0])
    >>> r.response.shape
    (2, 2, 2, 2)
    >>> r.labels
    ('CoR', 'hybrid (0.0 mm, -51.0 mm, 13.44 Hz)')
    """
    f = as_frequencies(frequency_hz)
    heights = virtual_heights(params, drives, np.asarray(2j * np.pi * f, dtype=complex))
    return FrequencyResponse(f, response_for_heights(params, heights, f),
                             tuple(design_label(d, params) for d in drives),
                             tuple(d.kind for d in drives))
