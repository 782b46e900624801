"""A measured (or simulated) frequency response of the stage, and its CSV file.

:class:`FRF` is the door for a user's own measurement: the response of named
outputs to named inputs at a list of frequencies in Hz, laid out ``[output, input,
frequency]``, read by name (``frf.entry("theta_y", "f_x")``, ``frf.entry("theta_y/f_x")``).
Its outputs and inputs default to the 2-DOF stage's (x_m in m, θ_y in rad; f_x in N,
τ_y in N·m), whose entries also go by the paper's names ``g11`` (m/N), ``g12``
(m/(N·m)), ``g21`` (rad/N) and ``g22`` (rad/(N·m)); any other number of named
signals, with their units, is an FRF too (:attr:`FRF.outputs`, :attr:`FRF.inputs`).
It may carry the coherence of each entry, the virtual height ``L_fx`` at which the
x-force was applied while measuring, and the sample rate of the controller that
measured it (then the plant seen includes the zero-order hold).

The file is plain CSV, one row per frequency::

    # L_fx = -0.033
    # sample_rate_hz = 10000.0
    # any other comment line is kept
    frequency_hz,g11_re,g11_im,g12_re,g12_im,g21_re,g21_im,g22_re,g22_im,coh_11,...
    1.0,-4.1e-05,-2.3e-07,...

Comment lines (``#``) come before the header. ``# key = value`` lines with
the keys ``L_fx`` (metres), ``sample_rate_hz`` (Hz), ``delay_samples`` (the
target's delay from its logged commands to its sensors, samples of
``sample_rate_hz``), ``thrust_ratio`` (the share ``f_x1 / (f_x1 + f_x2)`` the
logged forces showed) and ``periods_averaged`` (behind the standard deviations)
set those fields; ``# warning: …`` lines are :attr:`FRF.warnings` (what the
estimator noticed in the log); every other comment is kept, in order, in
:attr:`FRF.comments`. The header names
the columns, in any order: ``frequency_hz`` and, for each entry measured, its
real and imaginary parts (``g21_re,g21_im``) or, as analyzers write them, its
magnitude in dB or linear and its phase in degrees (``g21_mag_db,g21_phase_deg``
or ``g21_mag,g21_phase_deg``); the coherence columns ``coh_11``…``coh_22`` are
optional (for every entry given, or none). A file may give a subset of the four
entries (:attr:`FRF.entries`; the others are NaN). Unknown columns are refused,
so a typo does not pass silently. A MATLAB file (``.mat``) holds the same data
as variables (:func:`read_frf`). :func:`write_frf` writes every number with :func:`repr`, so
:func:`read_frf` gives back the same floats, bit for bit.

An FRF of other signals is written with two more comment lines naming them, with their
units, and columns named by entry (``output/input``)::

    # outputs = x [m], y [m], theta_z [rad]
    # inputs = f_x [N], tau_z [N·m]
    frequency_hz,x/f_x_re,x/f_x_im,...,coh_x/f_x,...,x/f_x_std,...

(CSV only; a ``.mat`` file holds the 2-DOF stage's entries.)

Every problem with a file is an :class:`~stagedecouple.errors.InputError`
naming the file and the 1-based line (comment lines counted), e.g.
``frf.csv:7: column g21_im: 'abc' is not a number``.
"""

from __future__ import annotations

import difflib
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from stagedecouple._typing import ComplexArray, FloatArray
from stagedecouple.errors import InputError
from stagedecouple.io.atomic import write_text_atomic
from stagedecouple.io.inputs import (
    MIB,
    check_comma_separated,
    check_rows,
    lines_after_header,
    read_regular_file,
)
from stagedecouple.model.protocol import ratio_unit, signal_names
from stagedecouple.model.two_dof import ENTRY_ALIASES, ENTRY_UNITS, SENSORS, WRENCH

# The model's names (stagedecouple.model.two_dof, which imports neither the drives nor scipy).
OUTPUTS = signal_names(SENSORS)
"""The 2-DOF stage's output names (its sensors), the default of :attr:`FRF.outputs`."""
INPUTS = signal_names(WRENCH)
"""The 2-DOF stage's input names (its virtual wrench), the default of :attr:`FRF.inputs`."""
OUTPUT_UNITS = tuple(signal.unit for signal in SENSORS)
"""The units of :data:`OUTPUTS`."""
INPUT_UNITS = tuple(signal.unit for signal in WRENCH)
"""The units of :data:`INPUTS`."""
ENTRIES = tuple(ENTRY_ALIASES)
"""The 2-DOF stage's entries by the paper's names: ``gij`` is output i over input j."""
ENTRY_SIGNALS = ENTRY_ALIASES
"""Each of :data:`ENTRIES` as its ``(output, input)`` names
(:data:`stagedecouple.model.two_dof.ENTRY_ALIASES`)."""


UNITS = ENTRY_UNITS
"""The unit of each of :data:`ENTRIES` (``"rad/N"`` for ``g21``)."""

FREQUENCY_COLUMN = "frequency_hz"
RESPONSE_COLUMNS = tuple(f"{g}_{part}" for g in ENTRIES for part in ("re", "im"))
COHERENCE_COLUMNS = ("coh_11", "coh_12", "coh_21", "coh_22")
STD_COLUMNS = tuple(f"{g}_std" for g in ENTRIES)
METADATA_KEYS = ("L_fx", "sample_rate_hz", "delay_samples", "thrust_ratio", "thrust_ratio_spread",
                 "periods_averaged")
"""The ``# key = value`` comment lines that set fields of :class:`FRF`."""
SIGNAL_KEYS = ("outputs", "inputs")
"""The ``# outputs = name [unit], …`` and ``# inputs = …`` lines of an FRF of other signals
than the 2-DOF stage's (its columns are then ``output/input_re`` …)."""
WARNING_PREFIX = "warning:"
"""A comment line that starts so is one of :attr:`FRF.warnings`."""

_METADATA_LINE = re.compile(r"([A-Za-z_][A-Za-z0-9_]*)\s*=\s*(.*)")


def _metadata(text: str) -> tuple[str, str] | None:
    """``(key, value)`` if a comment's text is ``key = value``, else None."""
    match = _METADATA_LINE.fullmatch(text)
    return (match.group(1), match.group(2).strip()) if match else None


def _near_metadata_key(key: str) -> str | None:
    """The metadata key that ``key`` misspells (case, ``-`` or spaces), if any."""
    squash = key.lower().replace("_", "").replace("-", "")
    for known in METADATA_KEYS:
        if key != known and squash == known.lower().replace("_", ""):
            return known
    return None


def _as_float_field(name: str, value: float | None, positive: bool) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int | float | np.floating | np.integer):
        raise InputError(f"{name} must be a number or None, got {value!r}")
    number = float(value)
    if not math.isfinite(number):
        raise InputError(f"{name} must be finite, got {number!r}")
    if positive and number <= 0.0:
        raise InputError(f"{name} must be positive, got {number!r}")
    return number


def _read_only(array: Any, dtype: type, name: str) -> Any:
    try:
        out: np.ndarray[Any, Any] = np.array(array, dtype=dtype, copy=True)
    except (TypeError, ValueError) as err:
        raise InputError(f"{name} must be an array of {dtype.__name__} numbers ({err})") from None
    out.flags.writeable = False
    return out


@dataclass(frozen=True, eq=False, init=False)
class FRF:
    """A frequency response of named outputs to named inputs at a list of frequencies.

    The arrays are stored as read-only NumPy copies (``float`` and
    ``complex``), the comments as a tuple. Two FRFs are equal (``==``) when
    every number and every field is.

    Parameters
    ----------
    frequency_hz : array_like, shape (F,)
        Frequencies in Hz: positive, finite, strictly increasing.
    response : array_like, shape (P, M, F)
        Complex ``[output, input, frequency]``, in the units of ``outputs`` over those
        of ``inputs``; by default ``P = M = 2``: outputs (x_m [m], θ_y [rad]), inputs
        (f_x [N], τ_y [N·m]).
    coherence : array_like, shape (P, M, F), optional
        Coherence of each entry, real, in [0, 1].
    L_fx : float, optional
        The virtual height (m above the CoR) at which f_x was applied while
        measuring.
    sample_rate_hz : float, optional
        The sample rate of the controller that measured the data; the plant
        seen then includes the zero-order hold. No frequency may lie above
        its Nyquist frequency.
    comments : tuple of str
        Other metadata, one line each (written as ``#`` lines of the file).
    entries : tuple of str, optional
        The transfer functions measured (default all), by name: ``"output/input"``,
        or for the 2-DOF stage's signals :data:`ENTRIES` (``"g21"``), its canonical
        names (:attr:`entry_names`); the others hold NaN in ``response`` and ``coherence``.
    std : array_like, shape (P, M, F), optional
        Standard deviation of each entry's estimate, ``sqrt(E|Ĝ − G|²)``, in the
        entry's unit (from the spread over the periods of a measurement).
    periods_averaged : int, optional
        The periods behind ``std`` (its degrees of freedom: ``periods_averaged − 1``).
    delay_samples : float, optional
        The target's delay from its logged commands to its logged sensors, in samples
        of ``sample_rate_hz`` (which must then be set), when it is known.
    thrust_ratio : float, optional
        The share ``f_x1 / (f_x1 + f_x2)`` of the logged forces while measuring (with
        the stage's motor heights it gives the virtual height, eq. 2).
    thrust_ratio_spread : float, optional
        How far that share varied over the lines (0 at a fixed height; a hybrid running
        makes it depend on frequency).
    warnings : tuple of str
        What the estimator noticed (one line each; written as ``# warning: …``).
    outputs, inputs : tuple of str, optional
        The names of the outputs (first axis) and of the inputs (second axis); default
        :data:`OUTPUTS`, :data:`INPUTS`.
    output_units, input_units : tuple of str, optional
        Their SI units; default :data:`OUTPUT_UNITS`, :data:`INPUT_UNITS` for the
        2-DOF names, else ``""`` (unknown) each.

    Raises
    ------
    InputError
        A field of the wrong shape or with a bad value; the message names it.

    Examples
    --------
    >>> import numpy as np
    >>> f = np.array([1.0, 10.0, 100.0])
    >>> g = np.ones((2, 2, 3), dtype=complex)
    >>> frf = FRF(f, g, L_fx=-0.033, comments=("simulated",))
    >>> frf.entry("g21").shape, frf.L_fx
    ((3,), -0.033)
    >>> FRF(f, g, entries=("g21", "g22")).response[0, 0]
    array([nan+nanj, nan+nanj, nan+nanj])
    >>> three = FRF(f, np.ones((1, 3, 3)), outputs=("x",), inputs=("f1", "f2", "f3"),
    ...             output_units=("m",), input_units=("N", "N", "N"))
    >>> three.entry("x", "f2").shape, three.unit("x/f3"), three.entry_names[:2]
    ((3,), 'm/N', ('x/f1', 'x/f2'))
    >>> FRF([2.0, 1.0], g[:, :, :2])
    Traceback (most recent call last):
    ...
    stagedecouple.errors.InputError: frequency_hz must be strictly increasing: 1.0 Hz follows 2.0 Hz
    """

    frequency_hz: FloatArray
    response: ComplexArray
    coherence: FloatArray | None = None
    L_fx: float | None = None
    sample_rate_hz: float | None = None
    comments: tuple[str, ...] = ()
    entries: tuple[str, ...] = ENTRIES
    std: FloatArray | None = None
    periods_averaged: int | None = None
    delay_samples: float | None = None
    thrust_ratio: float | None = None
    thrust_ratio_spread: float | None = None
    warnings: tuple[str, ...] = ()
    outputs: tuple[str, ...] = OUTPUTS
    inputs: tuple[str, ...] = INPUTS
    output_units: tuple[str, ...] = OUTPUT_UNITS
    input_units: tuple[str, ...] = INPUT_UNITS

    def __init__(
        self,
        frequency_hz: ArrayLike,
        response: ArrayLike,
        *,
        coherence: ArrayLike | None = None,
        L_fx: float | None = None,
        sample_rate_hz: float | None = None,
        comments: Sequence[str] = (),
        entries: Sequence[str] | None = None,
        std: ArrayLike | None = None,
        periods_averaged: int | None = None,
        delay_samples: float | None = None,
        thrust_ratio: float | None = None,
        thrust_ratio_spread: float | None = None,
        warnings: Sequence[str] = (),
        outputs: Sequence[str] = OUTPUTS,
        inputs: Sequence[str] = INPUTS,
        output_units: Sequence[str] | None = None,
        input_units: Sequence[str] | None = None,
    ) -> None:
        outs = _check_names("outputs", outputs)
        ins = _check_names("inputs", inputs)
        two_dof = outs == OUTPUTS and ins == INPUTS
        out_units = _check_units("output_units", output_units, outs,
                                 OUTPUT_UNITS if two_dof else None)
        in_units = _check_units("input_units", input_units, ins,
                                INPUT_UNITS if two_dof else None)
        object.__setattr__(self, "outputs", outs)
        object.__setattr__(self, "inputs", ins)
        object.__setattr__(self, "output_units", out_units)
        object.__setattr__(self, "input_units", in_units)
        present = _check_entries(entries, self.entry_names, self._index)
        absent = _absent_mask(present, self._index, (len(outs), len(ins)))
        f = _read_only(frequency_hz, float, "frequency_hz")
        if f.ndim != 1 or f.size == 0:
            raise InputError(f"frequency_hz must be a non-empty 1-D array, got shape {f.shape}")
        bad = ~(np.isfinite(f) & (f > 0.0))
        if np.any(bad):
            raise InputError(f"frequency_hz must be positive and finite, got {float(f[bad][0])!r}")
        steps = np.diff(f) <= 0.0
        if np.any(steps):
            i = int(np.argmax(steps))
            raise InputError(
                f"frequency_hz must be strictly increasing: {float(f[i + 1])!r} Hz follows "
                f"{float(f[i])!r} Hz"
            )
        g = _read_only(response, complex, "response")
        shape = (len(outs), len(ins), f.size)
        if g.shape != shape:
            raise InputError(
                f"response must be shaped [output, input, frequency] = {shape}, "
                f"got {g.shape}"
            )
        if not np.all(np.isfinite(g[~absent])):
            raise InputError("response must be finite (no NaN or inf)")
        if np.any(absent):
            g = np.where(absent[:, :, None], complex(np.nan, np.nan), g)
            g.flags.writeable = False
        coh = None
        if coherence is not None:
            coh = _read_only(coherence, float, "coherence")
            if coh.shape != shape:
                raise InputError(f"coherence must be shaped {shape}, got {coh.shape}")
            outside = ~((coh >= 0.0) & (coh <= 1.0)) & ~absent[:, :, None]  # NaN is outside
            if np.any(absent):
                coh = np.where(absent[:, :, None], np.nan, coh)
                coh.flags.writeable = False
            if np.any(outside):
                raise InputError(f"coherence must lie in [0, 1], got {float(coh[outside][0])!r}")
        l_fx = _as_float_field("L_fx", L_fx, positive=False)
        rate = _as_float_field("sample_rate_hz", sample_rate_hz, positive=True)
        if rate is not None and f[-1] > rate / 2.0:
            raise InputError(
                f"sample_rate_hz = {rate!r} puts the Nyquist frequency at {rate / 2.0!r} Hz, "
                f"below the highest frequency_hz {float(f[-1])!r} Hz"
            )
        object.__setattr__(self, "frequency_hz", f)
        object.__setattr__(self, "response", g)
        object.__setattr__(self, "coherence", coh)
        object.__setattr__(self, "L_fx", l_fx)
        object.__setattr__(self, "sample_rate_hz", rate)
        object.__setattr__(self, "comments", _check_comments(comments))
        object.__setattr__(self, "entries", present)
        object.__setattr__(self, "std", _check_std(std, f.size, absent))
        if periods_averaged is not None and (
                isinstance(periods_averaged, bool)
                or not isinstance(periods_averaged, int | np.integer) or periods_averaged < 1):
            raise InputError(f"periods_averaged must be a whole number >= 1, got "
                             f"{periods_averaged!r}")
        object.__setattr__(self, "periods_averaged",
                           None if periods_averaged is None else int(periods_averaged))
        delay = _as_float_field("delay_samples", delay_samples, positive=False)
        if delay is not None and (delay < 0.0 or rate is None):
            raise InputError(f"delay_samples must be >= 0 and needs sample_rate_hz, got "
                             f"{delay!r} at sample_rate_hz = {rate!r}")
        object.__setattr__(self, "delay_samples", delay)
        object.__setattr__(self, "thrust_ratio",
                           _as_float_field("thrust_ratio", thrust_ratio, positive=False))
        spread = _as_float_field("thrust_ratio_spread", thrust_ratio_spread, positive=False)
        if spread is not None and spread < 0.0:
            raise InputError(f"thrust_ratio_spread must be >= 0, got {spread!r}")
        object.__setattr__(self, "thrust_ratio_spread", spread)
        object.__setattr__(self, "warnings", _check_warnings(warnings))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, FRF):
            return NotImplemented
        return (
            self.entries == other.entries
            and self.outputs == other.outputs
            and self.inputs == other.inputs
            and self.output_units == other.output_units
            and self.input_units == other.input_units
            and np.array_equal(self.frequency_hz, other.frequency_hz)
            and np.array_equal(self.response, other.response, equal_nan=True)
            and _same_optional(self.coherence, other.coherence)
            and self.L_fx == other.L_fx
            and self.sample_rate_hz == other.sample_rate_hz
            and self.comments == other.comments
            and _same_optional(self.std, other.std)
            and self.periods_averaged == other.periods_averaged
            and self.delay_samples == other.delay_samples
            and self.thrust_ratio == other.thrust_ratio
            and self.thrust_ratio_spread == other.thrust_ratio_spread
            and self.warnings == other.warnings
        )

    __hash__ = None  # type: ignore[assignment]  # holds arrays

    @property
    def omega(self) -> FloatArray:
        """The frequencies in rad/s, ``2π f``."""
        return np.asarray(2.0 * np.pi * self.frequency_hz, dtype=float)

    @property
    def entry_names(self) -> tuple[str, ...]:
        """Every entry's canonical name, ``[output, input]`` in row order.

        :data:`ENTRIES` (``g11`` …) for the 2-DOF stage's signals, else
        ``"output/input"``.

        Examples
        --------
        >>> import numpy as np
        >>> FRF([1.0], np.ones((2, 2, 1))).entry_names
        ('g11', 'g12', 'g21', 'g22')
        >>> FRF([1.0], np.ones((2, 1, 1)), outputs=("x", "y"), inputs=("u",)).entry_names
        ('x/u', 'y/u')
        """
        if self.outputs == OUTPUTS and self.inputs == INPUTS:
            return ENTRIES
        return tuple(f"{out}/{inp}" for out in self.outputs for inp in self.inputs)

    @cached_property
    def _index(self) -> dict[str, tuple[int, int]]:
        """Every accepted name of an entry (canonical, ``"output/input"``) to its
        ``(output, input)`` position."""
        index = {f"{out}/{inp}": (i, j) for i, out in enumerate(self.outputs)
                 for j, inp in enumerate(self.inputs)}
        for name, key in zip(self.entry_names, list(index.values()), strict=True):
            index[name] = key
        return index

    def position(self, output: str, input: str | None = None) -> tuple[int, int]:
        """The ``(output, input)`` position of an entry in :attr:`response`, by name.

        For a numeric kernel that must index positionally: resolve it once, here.

        Parameters
        ----------
        output : str
            The output's name (``"theta_y"``), or the entry's (``"theta_y/f_x"``,
            ``"g21"``) when ``input`` is not given.
        input : str, optional
            The input's name (``"f_x"``).

        Examples
        --------
        >>> import numpy as np
        >>> frf = FRF([1.0], np.ones((2, 2, 1)))
        >>> frf.position("theta_y", "f_x"), frf.position("g12")
        ((1, 0), (0, 1))
        """
        name = output if input is None else f"{output}/{input}"
        key = self._index.get(name)
        if key is None:
            if input is None and "/" not in name:
                choices = ", ".join(self.entry_names)
                raise InputError(f"unknown transfer function {name!r}; choose {choices}")
            out, _, inp = name.partition("/")
            if out not in self.outputs:
                raise InputError(f"unknown output {out!r}; the FRF's outputs are "
                                 f"{', '.join(self.outputs)}")
            raise InputError(f"unknown input {inp!r}; the FRF's inputs are "
                             f"{', '.join(self.inputs)}")
        return key

    def entry(self, output: str, input: str | None = None) -> ComplexArray:
        """One transfer function by name, shape ``(F,)``.

        ``entry("theta_y", "f_x")``, ``entry("theta_y/f_x")`` and, for the 2-DOF
        stage, ``entry("g21")`` are the same: output θ_y over input f_x (``gij`` is
        output i over input j; see :data:`UNITS`).

        Parameters
        ----------
        output : str
            The output's name, or the entry's name when ``input`` is not given.
        input : str, optional
            The input's name.

        Examples
        --------
        >>> import numpy as np
        >>> g = np.arange(4).reshape(2, 2, 1) + 0j
        >>> frf = FRF([1.0], g)
        >>> frf.entry("g12"), frf.entry("x_m", "tau_y"), frf.entry("theta_y/f_x")
        (array([1.+0.j]), array([1.+0.j]), array([2.+0.j]))
        """
        i, j = self.position(output, input)
        name = self.entry_names[i * len(self.inputs) + j]
        if name not in self.entries:
            raise InputError(f"the FRF has no {name}: it holds {', '.join(self.entries)}")
        out: ComplexArray = self.response[i, j, :]
        return out

    def unit(self, output: str, input: str | None = None) -> str:
        """The unit of one entry, ``output unit / input unit`` (``"rad/N"``).

        Parameters
        ----------
        output : str
            The output's name, or the entry's name when ``input`` is not given.
        input : str, optional
            The input's name.

        Examples
        --------
        >>> import numpy as np
        >>> FRF([1.0], np.ones((2, 2, 1))).unit("x_m", "tau_y")
        'm/(N·m)'
        """
        i, j = self.position(output, input)
        return ratio_unit(self.output_units[i], self.input_units[j])

    def select(self, mask: ArrayLike) -> FRF:
        """The FRF at the frequencies where ``mask`` (boolean, shape ``(F,)``) is true.

        Parameters
        ----------
        mask : array_like of bool
            Which frequencies to keep, shape ``(F,)``.

        Examples
        --------
        >>> import numpy as np
        >>> frf = FRF([1.0, 2.0, 3.0], np.ones((2, 2, 3)))
        >>> frf.select(frf.frequency_hz != 2.0).frequency_hz
        array([1., 3.])
        """
        keep = np.asarray(mask)
        if keep.dtype != bool or keep.shape != self.frequency_hz.shape:
            raise InputError(
                f"mask must be a boolean array of shape {self.frequency_hz.shape}, "
                f"got {keep.dtype} of shape {keep.shape}"
            )
        if not np.any(keep):
            raise InputError("mask selects no frequency")
        return FRF(
            self.frequency_hz[keep],
            self.response[:, :, keep],
            coherence=None if self.coherence is None else self.coherence[:, :, keep],
            L_fx=self.L_fx,
            sample_rate_hz=self.sample_rate_hz,
            comments=self.comments,
            entries=self.entries,
            std=None if self.std is None else self.std[:, :, keep],
            periods_averaged=self.periods_averaged,
            delay_samples=self.delay_samples,
            thrust_ratio=self.thrust_ratio,
            thrust_ratio_spread=self.thrust_ratio_spread,
            warnings=self.warnings,
            **self._signals(),
        )

    def _signals(self) -> dict[str, tuple[str, ...]]:
        """The names and units, as keywords of :class:`FRF`."""
        return {"outputs": self.outputs, "inputs": self.inputs,
                "output_units": self.output_units, "input_units": self.input_units}

    def band(self, f_min_hz: float, f_max_hz: float) -> FRF:
        """The FRF at the frequencies ``f_min_hz <= f <= f_max_hz`` (Hz).

        Parameters
        ----------
        f_min_hz, f_max_hz : float
            The band to keep, Hz, both ends included.

        Examples
        --------
        >>> import numpy as np
        >>> frf = FRF([1.0, 10.0, 100.0, 1000.0], np.ones((2, 2, 4)))
        >>> frf.band(5.0, 100.0).frequency_hz
        array([ 10., 100.])
        """
        if not f_min_hz <= f_max_hz:
            raise InputError(
                f"band: f_min_hz = {f_min_hz!r} must not exceed f_max_hz = {f_max_hz!r}"
            )
        keep = (self.frequency_hz >= f_min_hz) & (self.frequency_hz <= f_max_hz)
        if not np.any(keep):
            raise InputError(
                f"band {f_min_hz!r}–{f_max_hz!r} Hz holds no frequency of the FRF "
                f"({float(self.frequency_hz[0])!r}–{float(self.frequency_hz[-1])!r} Hz)"
            )
        return self.select(keep)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: frequencies, magnitudes (SI) and phases (degrees), metadata.

        Examples
        --------
        >>> import numpy as np
        >>> sorted(FRF([1.0], np.ones((2, 2, 1))).to_dict())  # doctest: +NORMALIZE_WHITESPACE
        ['L_fx', 'coherence', 'comments', 'delay_samples', 'frequency_hz', 'g11', 'g12', 'g21',
         'g22', 'periods_averaged', 'sample_rate_hz', 'std', 'thrust_ratio', 'thrust_ratio_spread',
         'warnings']
        """
        out: dict[str, Any] = {"frequency_hz": self.frequency_hz.tolist()}
        if self.entry_names != ENTRIES:
            out.update(self._signals())
        for name in self.entry_names:
            if name not in self.entries:
                out[name] = None
                continue
            g = self.entry(name)
            out[name] = {
                "magnitude": np.abs(g).tolist(),
                "phase_deg": np.degrees(np.angle(g)).tolist(),
            }
        out["coherence"] = (
            None
            if self.coherence is None
            else {name: self.coherence[self.position(name)].tolist() for name in self.entries}
        )
        out["std"] = (
            None
            if self.std is None
            else {name: self.std[self.position(name)].tolist() for name in self.entries}
        )
        out["L_fx"] = self.L_fx
        out["sample_rate_hz"] = self.sample_rate_hz
        out["delay_samples"] = self.delay_samples
        out["thrust_ratio"] = self.thrust_ratio
        out["thrust_ratio_spread"] = self.thrust_ratio_spread
        out["periods_averaged"] = self.periods_averaged
        out["comments"] = list(self.comments)
        out["warnings"] = list(self.warnings)
        return out

    def to_control(self, *, discrete: bool = False, name: str = "frf") -> Any:
        """The data as a :class:`control.FrequencyResponseData`.

        ``omega`` is ``2π f`` in rad/s; the response keeps the layout
        ``[output, input, frequency]``; signals are named :attr:`outputs` and
        :attr:`inputs` (by default ``x_m``, ``theta_y`` and ``f_x``, ``tau_y``).
        :meth:`from_control` is the way back.

        Parameters
        ----------
        name : str, optional
            The python-control system name (default ``"frf"``).
        discrete : bool
            If True, give the FRD the timebase ``dt = 1 / sample_rate_hz``
            (which must be set). By default the FRD is continuous time: the
            numbers are the same, and python-control 0.10 cannot evaluate a
            discrete-time FRD with ``drive_frequency_response`` (it asks the FRD for
            its value at ``z = exp(jωT)``, which an FRD refuses); ``sys.eval``
            works either way.

        Examples
        --------
        >>> import numpy as np
        >>> frf = FRF([1.0, 10.0], np.ones((2, 2, 2)))
        >>> sys = frf.to_control()
        >>> sys.noutputs, sys.ninputs, sys.input_labels
        (2, 2, ['f_x', 'tau_y'])
        >>> bool(np.array_equal(sys.omega, 2 * np.pi * frf.frequency_hz))
        True
        """
        import control

        if discrete and self.sample_rate_hz is None:
            raise InputError("to_control(discrete=True) needs sample_rate_hz")
        if self.entries != self.entry_names:
            raise InputError(f"to_control needs all {len(self.entry_names)} entries; the FRF "
                             f"holds only "
                             f"{', '.join(self.entries)}")
        dt = 1.0 / self.sample_rate_hz if discrete and self.sample_rate_hz is not None else 0
        return control.frd(
            self.response, self.omega, dt=dt, inputs=list(self.inputs),
            outputs=list(self.outputs), name=name,
        )

    @classmethod
    def from_control(
        cls,
        frd: Any,
        *,
        L_fx: float | None = None,
        sample_rate_hz: float | None = None,
        comments: Sequence[str] = (),
    ) -> FRF:
        """An FRF from a :class:`control.FrequencyResponseData`.

        Frequencies are ``omega / 2π``, sorted (python-control keeps the order
        it was given). A 2×2 FRD is the 2-DOF stage's: inputs and outputs named
        ``f_x``, ``tau_y``, ``x_m``, ``theta_y`` (as :meth:`to_control` names them)
        are taken by name, in any order, other names by position. Any other FRD keeps
        its own signal names (units unknown). Each frequency is chosen, where a
        float allows, so that ``2π f`` gives ``omega`` back bit for bit (then
        ``to_control()`` evaluates at the same points). A discrete-time FRD (``dt > 0``) sets
        ``sample_rate_hz = 1 / dt`` unless given; a given one must agree.

        Parameters
        ----------
        frd : control.FrequencyResponseData
            The FRD, frequencies ``omega`` in rad/s; 2×2: inputs (f_x [N], τ_y [N·m]),
            outputs (x_m [m], θ_y [rad]).
        L_fx : float, optional
            The virtual height at which f_x was applied, m above the CoR.
        sample_rate_hz : float, optional
            Sample rate of the measuring controller, Hz; by default ``1 / dt`` of a
            discrete-time FRD, else none.
        comments : sequence of str, optional
            Other metadata, one line each.

        Examples
        --------
        >>> import control, numpy as np
        >>> sys = control.frd(np.ones((2, 2, 2)), [2.0, 20.0])
        >>> FRF.from_control(sys).frequency_hz
        array([0.31830989, 3.18309886])
        """
        import control

        if not isinstance(frd, control.FrequencyResponseData):
            raise TypeError(
                f"from_control needs a control.FrequencyResponseData, got "
                f"{type(frd).__name__} (control.frd(system, omega) makes one)"
            )
        data = np.asarray(frd.frdata)
        signals: dict[str, Any] = {}
        if data.shape[:2] != (len(OUTPUTS), len(INPUTS)):
            signals = {"outputs": tuple(frd.output_labels), "inputs": tuple(frd.input_labels)}

        def order_of(labels: list[str], ours: tuple[str, ...]) -> list[int]:
            # signals named as ours, in any order, are taken by name; others by position
            if sorted(labels) == sorted(ours):
                return [labels.index(name) for name in ours]
            return list(range(len(ours)))

        if not signals:
            data = data[np.ix_(order_of(list(frd.output_labels), OUTPUTS),
                               order_of(list(frd.input_labels), INPUTS))]
        omega = np.asarray(frd.omega, dtype=float)
        order = np.argsort(omega, kind="stable")
        dt = frd.dt
        if isinstance(dt, int | float) and not isinstance(dt, bool) and dt > 0:
            rate = 1.0 / float(dt)
            if sample_rate_hz is None:
                sample_rate_hz = rate
            elif not math.isclose(sample_rate_hz, rate, rel_tol=1e-9):
                raise InputError(
                    f"sample_rate_hz = {sample_rate_hz!r} disagrees with the FRD's "
                    f"dt = {dt!r} s ({rate!r} Hz)"
                )
        return cls(
            _hz_from_rad_s(omega[order]),
            data[:, :, order],
            L_fx=L_fx,
            sample_rate_hz=sample_rate_hz,
            comments=tuple(comments),
            **signals,
        )


def _hz_from_rad_s(omega: FloatArray) -> FloatArray:
    """``omega / 2π``, nudged by one ulp where that makes ``2π f == omega`` exactly."""
    two_pi = 2.0 * np.pi
    f = omega / two_pi
    for direction in (np.inf, -np.inf):
        off = two_pi * f != omega
        nudged = np.nextafter(f, direction)
        fix = off & (two_pi * nudged == omega)
        f = np.where(fix, nudged, f)
    return np.asarray(f, dtype=float)


def _check_comments(comments: Sequence[str]) -> tuple[str, ...]:
    if isinstance(comments, str) or not isinstance(comments, Sequence):
        raise InputError(f"comments must be a tuple of strings, got {comments!r}")
    out = []
    for i, text in enumerate(comments):
        if not isinstance(text, str):
            raise InputError(f"comments[{i}] must be a string, got {text!r}")
        if "\n" in text or "\r" in text:
            raise InputError(f"comments[{i}] must be one line, got {text!r}")
        text = text.strip()
        meta = _metadata(text)
        if meta is not None and (meta[0] in (*METADATA_KEYS, *SIGNAL_KEYS)
                                 or _near_metadata_key(meta[0])):
            raise InputError(
                f"comments[{i}] {text!r} would be read back as metadata; "
                f"use the fields {', '.join(METADATA_KEYS)}"
            )
        if text.lower().startswith(WARNING_PREFIX):
            raise InputError(f"comments[{i}] {text!r} would be read back as a warning; "
                             f"use the field warnings")
        out.append(text)
    return tuple(out)


def _check_warnings(warnings: Sequence[str]) -> tuple[str, ...]:
    if isinstance(warnings, str) or not isinstance(warnings, Sequence):
        raise InputError(f"warnings must be a tuple of strings, got {warnings!r}")
    out = []
    for i, text in enumerate(warnings):
        if not isinstance(text, str) or "\n" in text or "\r" in text or not text.strip():
            raise InputError(f"warnings[{i}] must be one line of text, got {text!r}")
        out.append(text.strip())
    return tuple(out)


def _check_std(std: ArrayLike | None, size: int, absent: Any) -> FloatArray | None:
    """The standard deviations, read-only, NaN where an entry is absent; or None."""
    if std is None:
        return None
    sd = _read_only(std, float, "std")
    if sd.shape != (*absent.shape, size):
        raise InputError(f"std must be shaped {(*absent.shape, size)}, got {sd.shape}")
    bad = ~(np.isfinite(sd) & (sd >= 0.0)) & ~absent[:, :, None]
    if np.any(bad):
        raise InputError(f"std must be finite and >= 0, got {float(sd[bad][0])!r}")
    if np.any(absent):
        sd = np.where(absent[:, :, None], np.nan, sd)
        sd.flags.writeable = False
    out: FloatArray = sd
    return out


def _same_optional(a: FloatArray | None, b: FloatArray | None) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return bool(np.array_equal(a, b, equal_nan=True))


def _check_names(what: str, names: Sequence[str]) -> tuple[str, ...]:
    """Signal names: a non-empty tuple of distinct, non-empty strings without ``/``."""
    if isinstance(names, str) or not isinstance(names, Sequence) or not names:
        raise InputError(f"{what} must be a non-empty tuple of names, got {names!r}")
    out = tuple(names)
    for name in out:
        if not isinstance(name, str) or not name or "/" in name or name != name.strip():
            raise InputError(f"{what}: {name!r} is not a signal name (text, no '/')")
    if len(set(out)) != len(out):
        raise InputError(f"{what} name a signal twice: {', '.join(out)}")
    return out


def _check_units(what: str, units: Sequence[str] | None, names: tuple[str, ...],
                 default: tuple[str, ...] | None) -> tuple[str, ...]:
    """One unit a signal (``""`` where unknown)."""
    if units is None:
        return default if default is not None else ("",) * len(names)
    if isinstance(units, str) or not isinstance(units, Sequence) or len(units) != len(names) \
            or not all(isinstance(u, str) for u in units):
        raise InputError(f"{what} must be {len(names)} strings, one a signal, got {units!r}")
    return tuple(units)


def _check_entries(entries: Sequence[str] | None, names: tuple[str, ...],
                   index: dict[str, tuple[int, int]]) -> tuple[str, ...]:
    """The canonical names of the entries measured, in row order."""
    if entries is None:
        return names
    choices = ", ".join(names)
    if isinstance(entries, str) or not isinstance(entries, Sequence):
        raise InputError(f"entries must be a tuple of names ({choices}), got {entries!r}")
    unknown = [name for name in entries if name not in index]
    if unknown:
        raise InputError(f"entries: unknown transfer function {unknown[0]!r}; choose from "
                         f"{choices}")
    width = len(names) // len({i for i, _ in index.values()})
    chosen = {index[name] for name in entries}
    present = tuple(name for k, name in enumerate(names) if divmod(k, width) in chosen)
    if not present:
        raise InputError(f"entries must name at least one of {choices}")
    return present


def _absent_mask(present: tuple[str, ...], index: dict[str, tuple[int, int]],
                 shape: tuple[int, int]) -> Any:
    """``[output, input]``: True where an entry is not measured."""
    mask = np.ones(shape, dtype=bool)
    for name in present:
        mask[index[name]] = False
    return mask


# --------------------------------------------------------------------------- files


def write_frf(frf: FRF, path: str | os.PathLike[str]) -> Path:
    """Write an FRF atomically (a temporary file, then a rename): CSV, or MATLAB for ``.mat``.

    CSV: metadata first (``# L_fx = …``, ``# sample_rate_hz = …`` when set, then
    the comments), then the header and one row per frequency, the measured entries
    as ``_re``/``_im`` columns. Numbers are written with :func:`repr`, so
    :func:`read_frf` gives back the same floats. MATLAB (format 5): ``frequency_hz``,
    one complex vector per entry (``g11`` …), ``coh_11`` … and the scalars.

    Parameters
    ----------
    frf : FRF
        The FRF to write.
    path : str or os.PathLike
        The file to write; an existing file is replaced.

    Examples
    --------
    >>> import tempfile, pathlib, numpy as np
    >>> frf = FRF([1.0, 10.0], np.full((2, 2, 2), 1e-5 - 2e-6j), L_fx=-0.033,
    ...           comments=("bench 2",))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = write_frf(frf, pathlib.Path(d) / "frf.csv")
    ...     print(path.read_text())
    ...     read_frf(path) == frf
    # L_fx = -0.033
    # bench 2
    frequency_hz,g11_re,g11_im,g12_re,g12_im,g21_re,g21_im,g22_re,g22_im
    1.0,1e-05,-2e-06,1e-05,-2e-06,1e-05,-2e-06,1e-05,-2e-06
    10.0,1e-05,-2e-06,1e-05,-2e-06,1e-05,-2e-06,1e-05,-2e-06
    <BLANKLINE>
    True
    """
    named = frf.entry_names != ENTRIES
    if Path(path).suffix.lower() == ".mat":
        if named:
            raise InputError(f"{os.fspath(path)}: a MATLAB FRF file holds the 2-DOF stage's "
                             f"entries ({', '.join(ENTRIES)}); write this FRF as CSV")
        from stagedecouple.experiment.logs import write_mat

        variables: dict[str, Any] = {FREQUENCY_COLUMN: frf.frequency_hz}
        for name in frf.entries:
            i, j = frf.position(name)
            variables[name] = frf.entry(name)
            if frf.coherence is not None:
                variables[f"coh_{name[1:]}"] = frf.coherence[i, j]
            if frf.std is not None:
                variables[f"{name}_std"] = frf.std[i, j]
        variables.update(_metadata_values(frf))
        if frf.warnings:
            variables["warnings"] = np.array(frf.warnings, dtype=object)
        return write_mat(path, variables)
    lines = []
    if named:
        for key, names, units in (("outputs", frf.outputs, frf.output_units),
                                  ("inputs", frf.inputs, frf.input_units)):
            lines.append(f"# {key} = " + ", ".join(
                f"{name} [{unit}]" if unit else name for name, unit in zip(names, units,
                                                                          strict=True)))
    lines.extend(f"# {key} = {value!r}" for key, value in _metadata_values(frf).items())
    lines.extend(f"# {WARNING_PREFIX} {text}" for text in frf.warnings)
    lines.extend(f"# {text}" if text else "#" for text in frf.comments)
    index = [frf.position(name) for name in frf.entries]
    columns = [FREQUENCY_COLUMN, *(f"{name}_{part}" for name in frf.entries
                                   for part in ("re", "im"))]
    if frf.coherence is not None:
        columns.extend(_coherence_column(name) for name in frf.entries)
    if frf.std is not None:
        columns.extend(f"{name}_std" for name in frf.entries)
    lines.append(",".join(columns))
    g = frf.response
    for k, f in enumerate(frf.frequency_hz.tolist()):
        cells = [repr(f)]
        for i, j in index:
            z = complex(g[i, j, k])
            cells.extend((repr(z.real), repr(z.imag)))
        if frf.coherence is not None:
            cells.extend(repr(float(frf.coherence[i, j, k])) for i, j in index)
        if frf.std is not None:
            cells.extend(repr(float(frf.std[i, j, k])) for i, j in index)
        lines.append(",".join(cells))
    return write_text_atomic(path, "\n".join(lines) + "\n")


def _coherence_column(entry: str) -> str:
    """``coh_21`` for ``g21``; ``coh_theta/f_x`` for ``theta/f_x``."""
    return f"coh_{entry[1:]}" if entry in ENTRIES else f"coh_{entry}"


_SIGNAL_ITEM = re.compile(r"([^\s,\[\]/]+)\s*(?:\[([^\]]*)\])?")


def _parse_signals(where: str, key: str, value: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """``name [unit], …`` of an ``# outputs =`` / ``# inputs =`` line: names and units."""
    names, units = [], []
    for item in value.split(","):
        match = _SIGNAL_ITEM.fullmatch(item.strip())
        if match is None:
            raise InputError(f"{where}: {key}: {item.strip()!r} is not a signal "
                             f"(name [unit], the unit optional)")
        names.append(match.group(1))
        units.append((match.group(2) or "").strip())
    if len(set(names)) != len(names):
        raise InputError(f"{where}: {key} name a signal twice: {', '.join(names)}")
    return tuple(names), tuple(units)


def _named_layout(where: str, names: Sequence[str], outputs: tuple[str, ...],
                  inputs: tuple[str, ...]) -> dict[str, str]:
    """Entry ``output/input`` → ``"re"`` for the header of an FRF of named signals."""
    entries = [f"{out}/{inp}" for out in outputs for inp in inputs]
    have = set(names)
    known = {FREQUENCY_COLUMN, *(f"{g}_{part}" for g in entries for part in ("re", "im", "std")),
             *(_coherence_column(g) for g in entries)}
    unknown = [name for name in names if name not in known]
    if unknown:
        close = difflib.get_close_matches(unknown[0], sorted(known), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InputError(f"{where}: unknown column {unknown[0]!r}{hint}; the columns are "
                         f"{FREQUENCY_COLUMN}, each measured output/input as _re,_im, and "
                         f"optionally coh_output/input and output/input_std")
    layout = {g: "re" for g in entries if f"{g}_re" in have or f"{g}_im" in have}
    missing = [f"{g}_{part}" for g in layout for part in ("re", "im") if f"{g}_{part}" not in have]
    if FREQUENCY_COLUMN not in have:
        missing.insert(0, FREQUENCY_COLUMN)
    if missing:
        raise InputError(
            f"{where}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if not layout:
        raise InputError(f"{where}: no transfer function; give at least one output/input as "
                         f"output/input_re,output/input_im")
    for extra, what in ((_coherence_column, "coherence"), (lambda g: f"{g}_std",
                                                           "standard deviation")):
        given = [g for g in entries if extra(g) in have]
        stray = [g for g in given if g not in layout]
        if stray:
            raise InputError(f"{where}: column {extra(stray[0])} is the {what} of {stray[0]}, "
                             f"which the file does not give")
        if given and len(given) != len(layout):
            absent = [extra(g) for g in layout if g not in given]
            raise InputError(f"{where}: {what} columns are given for every entry or none; "
                             f"missing {', '.join(absent)}")
    return layout


def _metadata_values(frf: FRF) -> dict[str, float | int]:
    """The metadata fields that are set, in the order of :data:`METADATA_KEYS`."""
    values = {key: getattr(frf, key) for key in METADATA_KEYS}
    return {key: value for key, value in values.items() if value is not None}


def _parse_number(where: str, line: int, column: str, cell: str) -> float:
    try:
        value = float(cell)
    except ValueError:
        what = "an empty cell" if cell == "" else f"{cell!r}"
        raise InputError(f"{where}:{line}: column {column}: {what} is not a number") from None
    if not math.isfinite(value):
        raise InputError(f"{where}:{line}: column {column}: {cell!r} is not a finite number")
    return value


ENTRY_FORMS = ("re", "mag_db", "mag")
"""How a file may give an entry gij: ``gij_re``, ``gij_im``; ``gij_mag_db``,
``gij_phase_deg``; or ``gij_mag``, ``gij_phase_deg`` (linear magnitude)."""
ENTRY_COLUMNS = tuple(f"{g}_{part}" for g in ENTRIES
                      for part in ("re", "im", "mag_db", "mag", "phase_deg"))
_PARTNER = {"re": "im", "mag_db": "phase_deg", "mag": "phase_deg"}


def _layout(where: str, names: Sequence[str], complex_names: Sequence[str] = ()
            ) -> dict[str, str]:
    """Entry → the form it is given in (``re``, ``mag_db``, ``mag``, ``complex``).

    ``complex_names`` are the entries a MATLAB file holds as complex vectors.
    """
    have = set(names)
    layout: dict[str, str] = {}
    missing: list[str] = []
    for g in ENTRIES:
        forms = [form for form in ENTRY_FORMS if f"{g}_{form}" in have]
        if g in complex_names:
            forms.append("complex")
        if len(forms) > 1:
            given = ", ".join(f"{g}_{form}" if form != "complex" else g for form in forms)
            raise InputError(f"{where}: {g} is given twice ({given}); give it once, as "
                             f"{g}_re,{g}_im or {g}_mag_db,{g}_phase_deg")
        if forms:
            form = forms[0]
            if form != "complex" and f"{g}_{_PARTNER[form]}" not in have:
                missing.append(f"{g}_{_PARTNER[form]}")
            layout[g] = form
        elif f"{g}_im" in have:
            missing.append(f"{g}_re")
        elif f"{g}_phase_deg" in have:
            missing.append(f"{g}_mag_db (or {g}_mag)")
    if FREQUENCY_COLUMN not in have:
        missing.insert(0, FREQUENCY_COLUMN)
    if missing:
        raise InputError(
            f"{where}: missing column{'s' if len(missing) > 1 else ''} {', '.join(missing)}")
    if not layout:
        raise InputError(
            f"{where}: no transfer function; give at least one of g11, g12, g21, g22 as "
            f"gij_re,gij_im or gij_mag_db,gij_phase_deg (or gij_mag,gij_phase_deg)")
    coh = [name for name in COHERENCE_COLUMNS if name in have]
    stray = [name for name in coh if f"g{name[4:]}" not in layout]
    if stray:
        raise InputError(f"{where}: column {stray[0]} is the coherence of g{stray[0][4:]}, "
                         f"which the file does not give")
    wanted = [f"coh_{g[1:]}" for g in layout]
    if coh and len(coh) != len(wanted):
        absent = [name for name in wanted if name not in have]
        raise InputError(
            f"{where}: coherence columns are given for every entry or none; have "
            f"{', '.join(coh)}, missing {', '.join(absent)}")
    std = [name for name in STD_COLUMNS if name in have]
    stray = [name for name in std if name[:3] not in layout]
    if stray:
        raise InputError(f"{where}: column {stray[0]} is the standard deviation of "
                         f"{stray[0][:3]}, which the file does not give")
    if std and len(std) != len(layout):
        absent = [f"{g}_std" for g in layout if f"{g}_std" not in have]
        raise InputError(
            f"{where}: standard deviation columns are given for every entry or none; have "
            f"{', '.join(std)}, missing {', '.join(absent)}")
    return layout


def _parse_header(where: str, line: int, text: str) -> tuple[list[str], dict[str, str]]:
    check_comma_separated(f"{where}:{line}", text)
    names = [name.strip() for name in text.split(",")]
    try:
        float(names[0])
    except ValueError:
        pass
    else:
        raise InputError(
            f"{where}:{line}: a data row where the header was expected; the first line after "
            f"the comments must name the columns: {FREQUENCY_COLUMN},{','.join(RESPONSE_COLUMNS)}"
        )
    if "" in names:
        raise InputError(
            f"{where}:{line}: empty column name in the header (column {names.index('') + 1}; "
            f"a stray comma?)"
        )
    seen: set[str] = set()
    for name in names:
        if name in seen:
            raise InputError(f"{where}:{line}: column {name!r} appears twice in the header")
        seen.add(name)
    known = (FREQUENCY_COLUMN, *ENTRY_COLUMNS, *COHERENCE_COLUMNS, *STD_COLUMNS)
    unknown = [name for name in names if name not in known]
    if unknown:
        hints = []
        for name in unknown:
            close = difflib.get_close_matches(name, known, n=1)
            hints.append(f"{name!r} (did you mean {close[0]!r}?)" if close else repr(name))
        raise InputError(
            f"{where}:{line}: unknown column{'s' if len(unknown) > 1 else ''} "
            f"{', '.join(hints)}; the columns are {FREQUENCY_COLUMN}, each measured gij as "
            f"gij_re,gij_im or gij_mag_db,gij_phase_deg (or gij_mag,gij_phase_deg), and "
            f"optionally coh_ij and gij_std"
        )
    return names, _layout(f"{where}:{line}", names)


_METADATA_NEEDS = {"L_fx": "a finite number (m)", "sample_rate_hz": "a positive number (Hz)",
                   "delay_samples": "a number >= 0 (samples)",
                   "thrust_ratio": "a finite number (f_x1 / (f_x1 + f_x2))",
                   "thrust_ratio_spread": "a number >= 0",
                   "periods_averaged": "a whole number >= 1"}


def _metadata_value(where: str, key: str, number: float, text: str) -> float | int:
    """A metadata value checked for its key; ``where`` starts the message."""
    good = math.isfinite(number)
    if key == "sample_rate_hz":
        good = good and number > 0.0
    elif key in ("delay_samples", "thrust_ratio_spread"):
        good = good and number >= 0.0
    elif key == "periods_averaged":
        good = good and number >= 1.0 and number == round(number)
    if not good:
        raise InputError(f"{where}: {key} must be {_METADATA_NEEDS[key]}, got {text!r}")
    return int(number) if key == "periods_averaged" else number


def _parse_metadata(where: str, line: int, key: str, value: str) -> float | int:
    try:
        number = float(value)
    except ValueError:
        number = math.nan
    return _metadata_value(f"{where}:{line}", key, number, value)


FRF_FILE_LIMIT = 200 * MIB
"""The largest FRF file :func:`read_frf` reads, bytes (200 MiB: about a million lines, more
than :data:`FRF_LINE_LIMIT` allows)."""
FRF_LINE_LIMIT = 100_000
"""The most frequencies (lines) of an FRF :func:`read_frf` reads, the most ``frf --points``
writes. An identification's cost grows with lines × parameters (its Jacobian, each of its
evaluations: about 6 kB and 0.1 ms a line; 10⁶ lines took 4.7 GB and a minute), and a
fit of a dozen parameters needs hundreds of lines, not a million: decimate a finer FRF.
Counted on the file's bytes (a ``.mat`` file: the shapes its variables declare) before it is
parsed."""
FRF_LINE_ADVICE = (f"identification's cost grows with lines × parameters, and a dozen "
                   f"parameters need hundreds of lines: decimate it (keep every k-th line) to "
                   f"at most {FRF_LINE_LIMIT}")
FRF_MAT_COLUMNS = 17
"""The most numbers a line of an FRF holds: its frequency, four entries (two parts each), four
coherences, four standard deviations; the most elements of a ``.mat`` FRF is this many times
:data:`FRF_LINE_LIMIT`."""


def read_frf(path: str | os.PathLike[str]) -> FRF:
    """Read an FRF from a CSV file (the format of the module docstring) or a MATLAB file.

    A file named ``.mat`` (or starting as a MATLAB 5 file) is read with
    :func:`scipy.io.loadmat`: a vector ``frequency_hz``; each measured entry as a
    complex vector ``gij``, or ``gij_re``/``gij_im``, or ``gij_mag_db``
    (``gij_mag``)/``gij_phase_deg``; optionally ``coh_ij``; scalars ``L_fx`` and
    ``sample_rate_hz``. Other variables are ignored, but one whose name starts like
    an entry's and is none of these is refused (a typo).

    Parameters
    ----------
    path : str or os.PathLike
        The file to read.

    Raises
    ------
    InputError
        Missing or unreadable file, no header or no data rows, a missing,
        unknown or repeated column, an entry given half or twice, coherence
        columns for only some entries, a row with the wrong number of cells, a
        cell that is not a finite number, a negative magnitude, frequencies not
        positive or not strictly increasing, coherence outside [0, 1], a
        malformed or repeated ``L_fx`` / ``sample_rate_hz`` line, or a misspelt
        one (``# l_fx = …``). The message names the file and the 1-based line
        (a MATLAB file: the variable and element), and the column where there is one.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> text = ("# L_fx = 0.0\\n"
    ...         "frequency_hz,g11_re,g11_im,g12_re,g12_im,g21_re,g21_im,g22_re,g22_im\\n"
    ...         "10.0,-2.5e-4,-1e-6,0,0,1e-3,0,0,0\\n")
    >>> with tempfile.TemporaryDirectory() as d:
    ...     path = pathlib.Path(d) / "frf.csv"
    ...     _ = path.write_text(text)
    ...     frf = read_frf(path)
    ...     _ = path.write_text(text.replace("1e-3", "abc"))
    ...     try:
    ...         read_frf(path)
    ...     except InputError as err:
    ...         print(str(err).replace(str(path), "frf.csv"))
    ...     _ = path.write_text("frequency_hz,g21_mag_db,g21_phase_deg\\n10.0,-60,180\\n")
    ...     analyzer = read_frf(path)
    frf.csv:3: column g21_re: 'abc' is not a number
    >>> frf.entry("g11"), frf.L_fx
    (array([-0.00025-1.e-06j]), 0.0)
    >>> analyzer.entries, analyzer.entry("g21").round(12)
    (('g21',), array([-0.001+0.j]))
    """
    where = os.fspath(path)
    try:
        data = read_regular_file(path, FRF_FILE_LIMIT, what="FRF file")
        if Path(where).suffix.lower() == ".mat" or data.startswith(b"MATLAB 5.0"):
            return _read_frf_mat(where, data)
        check_rows(where, lines_after_header(data), FRF_LINE_LIMIT, "lines", FRF_LINE_ADVICE)
        text = data.decode("utf-8-sig")
    except FileNotFoundError:
        raise InputError(f"{where}: FRF file not found") from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"{where}: cannot read FRF file ({err})") from None

    metadata: dict[str, float | int] = {}
    metadata_line: dict[str, int] = {}
    signals: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {}
    comments: list[str] = []
    warnings: list[str] = []
    columns: list[str] | None = None
    layout: dict[str, str] = {}
    header_line = 0
    rows: list[tuple[int, list[float]]] = []
    for number, raw in enumerate(text.splitlines(), start=1):
        content = raw.strip()
        if not content:
            continue
        if content.startswith("#"):
            if columns is not None:
                raise InputError(
                    f"{where}:{number}: comment lines must come before the header "
                    f"(line {header_line})"
                )
            comment = content[1:].strip()
            meta = _metadata(comment)
            if meta is not None and meta[0] in METADATA_KEYS:
                key, value = meta
                if key in metadata:
                    raise InputError(
                        f"{where}:{number}: {key} is given twice (first on line "
                        f"{metadata_line[key]})"
                    )
                metadata[key] = _parse_metadata(where, number, key, value)
                metadata_line[key] = number
            elif meta is not None and meta[0] in SIGNAL_KEYS:
                if meta[0] in signals:
                    raise InputError(f"{where}:{number}: {meta[0]} is given twice")
                signals[meta[0]] = _parse_signals(f"{where}:{number}", meta[0], meta[1])
            elif meta is not None and (near := _near_metadata_key(meta[0])):
                raise InputError(
                    f"{where}:{number}: metadata key {meta[0]!r} is not understood; "
                    f"did you mean {near!r}?"
                )
            elif comment.lower().startswith(WARNING_PREFIX):
                warnings.append(comment[len(WARNING_PREFIX):].strip())
            else:
                comments.append(comment)
            continue
        if columns is None:
            if signals:
                if len(signals) != len(SIGNAL_KEYS):
                    absent = next(key for key in SIGNAL_KEYS if key not in signals)
                    raise InputError(f"{where}:{number}: the header of an FRF of named signals "
                                     f"needs a '# {absent} = …' line before it")
                check_comma_separated(f"{where}:{number}", content)
                columns = [name.strip() for name in content.split(",")]
                if len(set(columns)) != len(columns):
                    raise InputError(f"{where}:{number}: a column appears twice in the header")
                layout = _named_layout(f"{where}:{number}", columns, signals["outputs"][0],
                                       signals["inputs"][0])
            else:
                columns, layout = _parse_header(where, number, content)
            header_line = number
            continue
        cells = [cell.strip() for cell in content.split(",")]
        if len(cells) != len(columns):
            raise InputError(
                f"{where}:{number}: {len(cells)} cells, but the header (line {header_line}) "
                f"has {len(columns)} columns"
            )
        pairs = zip(columns, cells, strict=True)
        rows.append((number, [_parse_number(where, number, c, cell) for c, cell in pairs]))

    if columns is None:
        raise InputError(
            f"{where}: no header line; expected {FREQUENCY_COLUMN},{','.join(RESPONSE_COLUMNS)}"
            if not comments and not metadata
            else f"{where}: no header line after the comments"
        )
    if not rows:
        raise InputError(f"{where}:{header_line}: no data rows after the header")

    values = np.array([row for _, row in rows])  # [F, column]
    col = {name: values[:, k] for k, name in enumerate(columns)}
    rate_line = metadata_line.get("sample_rate_hz")
    return _frf_from_columns(
        where, col, layout, metadata, comments,
        lambda k: f"{where}:{rows[k][0]}", lambda k: f"line {rows[k][0]}",
        "" if rate_line is None else f" (line {rate_line})", warnings, signals)


def _frf_from_columns(
    where: str, col: dict[str, Any], layout: dict[str, str], metadata: dict[str, float | int],
    comments: Sequence[str], row: Any, row_name: Any, rate_where: str,
    warnings: Sequence[str] = (),
    signals: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] | None = None,
) -> FRF:
    """The checked FRF from named columns; ``row(k)`` starts a message about row k."""
    f = col[FREQUENCY_COLUMN]
    for k in range(f.size):
        if f[k] <= 0.0:
            raise InputError(
                f"{row(k)}: column {FREQUENCY_COLUMN}: {float(f[k])!r} is not positive"
            )
        if k > 0 and f[k] <= f[k - 1]:
            raise InputError(
                f"{row(k)}: column {FREQUENCY_COLUMN}: {float(f[k])!r} Hz does not "
                f"exceed {float(f[k - 1])!r} Hz on {row_name(k - 1)}; frequencies must be "
                f"strictly increasing"
            )
    rate = metadata.get("sample_rate_hz")
    if rate is not None and f[-1] > rate / 2.0:
        k = int(np.argmax(f > rate / 2.0))
        raise InputError(
            f"{row(k)}: column {FREQUENCY_COLUMN}: {float(f[k])!r} Hz is above the "
            f"Nyquist frequency {rate / 2.0!r} Hz of sample_rate_hz = {rate!r}{rate_where}"
        )
    names: dict[str, Any] = {}
    if signals:
        (outs, out_units), (ins, in_units) = signals["outputs"], signals["inputs"]
        names = {"outputs": outs, "inputs": ins, "output_units": out_units,
                 "input_units": in_units}
        position = {f"{out}/{inp}": (i, j) for i, out in enumerate(outs)
                    for j, inp in enumerate(ins)}
    else:
        outs, ins = OUTPUTS, INPUTS
        position = {g: (OUTPUTS.index(out), INPUTS.index(inp))
                    for g, (out, inp) in ENTRY_SIGNALS.items()}
    shape = (len(outs), len(ins), f.size)
    response = np.full(shape, complex(np.nan, np.nan))
    for g, form in layout.items():
        i, j = position[g]
        if form == "complex":
            response[i, j] = col[g]
        elif form == "re":
            response[i, j].real = col[f"{g}_re"]
            response[i, j].imag = col[f"{g}_im"]
        else:
            level = col[f"{g}_{form}"]
            if form == "mag":
                negative = level < 0.0
                if np.any(negative):
                    k = int(np.argmax(negative))
                    raise InputError(f"{row(k)}: column {g}_mag: {float(level[k])!r} is a "
                                     f"negative magnitude")
                magnitude = level
            else:
                with np.errstate(over="ignore"):
                    magnitude = 10.0 ** (level / 20.0)
                big = ~np.isfinite(magnitude)
                if np.any(big):
                    k = int(np.argmax(big))
                    raise InputError(f"{row(k)}: column {g}_mag_db: {float(level[k])!r} dB "
                                     f"is too large")
            response[i, j] = magnitude * np.exp(1j * np.radians(col[f"{g}_phase_deg"]))
    coherence = None
    if layout and _coherence_column(next(iter(layout))) in col:
        coherence = np.full(shape, np.nan)
        for g in layout:
            name = _coherence_column(g)
            c = col[name]
            outside = (c < 0.0) | (c > 1.0)
            if np.any(outside):
                k = int(np.argmax(outside))
                raise InputError(f"{row(k)}: column {name}: {float(c[k])!r} is outside [0, 1]")
            coherence[position[g]] = c
    std = None
    if layout and f"{next(iter(layout))}_std" in col:
        std = np.full(shape, np.nan)
        for g in layout:
            c = col[f"{g}_std"]
            negative = c < 0.0
            if np.any(negative):
                k = int(np.argmax(negative))
                raise InputError(f"{row(k)}: column {g}_std: {float(c[k])!r} is negative")
            std[position[g]] = c
    rate = metadata.get("sample_rate_hz")
    if "delay_samples" in metadata and rate is None:
        raise InputError(f"{where}: delay_samples is given without sample_rate_hz (the delay "
                         f"counts samples of the loop)")
    periods = metadata.get("periods_averaged")
    try:
        return FRF(
            f,
            response,
            coherence=coherence,
            L_fx=metadata.get("L_fx"),
            sample_rate_hz=rate,
            comments=tuple(comments),
            entries=tuple(layout),
            std=std,
            periods_averaged=None if periods is None else int(periods),
            delay_samples=metadata.get("delay_samples"),
            thrust_ratio=metadata.get("thrust_ratio"),
            thrust_ratio_spread=metadata.get("thrust_ratio_spread"),
            warnings=tuple(warnings),
            **names,
        )
    except InputError as err:  # every check above should have caught it first
        raise InputError(f"{where}: {err}") from None


def _read_frf_mat(where: str, data: bytes) -> FRF:
    from stagedecouple.experiment.logs import (
        MAT_TOTAL_SLACK,
        mat_contents,
        mat_scalar,
        mat_vector,
        read_mat_variables,
    )

    known = {FREQUENCY_COLUMN, *ENTRIES, *ENTRY_COLUMNS, *COHERENCE_COLUMNS, *STD_COLUMNS,
             *METADATA_KEYS, "warnings"}
    names = list(mat_contents(where, data))
    for name in names:
        if name not in known and (name[:3] in ENTRIES or name.startswith("coh")):
            close = difflib.get_close_matches(name, sorted(known), n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InputError(f"{where}: variable {name!r} is not understood{hint}")
    complex_names = [g for g in ENTRIES if g in names]
    layout = _layout(where, [n for n in names if n not in ENTRIES], complex_names)
    variables = read_mat_variables(where, data, names=known, limit=FRF_LINE_LIMIT,
                                   total=FRF_MAT_COLUMNS * FRF_LINE_LIMIT + MAT_TOTAL_SLACK,
                                   what="elements (lines)", advice=FRF_LINE_ADVICE)
    metadata: dict[str, float | int] = {}
    for key in METADATA_KEYS:
        if key in variables:
            value = mat_scalar(where, key, variables[key])
            metadata[key] = _metadata_value(f"{where}: variable {key}", key, value, repr(value))
    warnings = _mat_strings(where, "warnings", variables["warnings"]) if (
        "warnings" in variables) else ()
    col: dict[str, Any] = {}
    for name in (FREQUENCY_COLUMN, *ENTRY_COLUMNS, *ENTRIES, *COHERENCE_COLUMNS, *STD_COLUMNS):
        if name in variables:
            col[name] = mat_vector(where, name, variables[name], real=name not in ENTRIES)
    size = col[FREQUENCY_COLUMN].size
    for name, x in col.items():
        if x.size != size:
            raise InputError(f"{where}: variable {name} has {x.size} elements, "
                             f"{FREQUENCY_COLUMN} {size}; one value a frequency")
        bad = ~np.isfinite(x)
        if np.any(bad):
            k = int(np.argmax(bad))
            raise InputError(f"{where}: variable {name}, element {k + 1}: {x[k]!r} is not a "
                             f"finite number")
    if size == 0:
        raise InputError(f"{where}: variable {FREQUENCY_COLUMN} is empty")
    return _frf_from_columns(where, col, layout, metadata, (),
                             lambda k: f"{where}: element {k + 1}",
                             lambda k: f"element {k + 1}", "", warnings)


def _mat_strings(where: str, name: str, value: Any) -> tuple[str, ...]:
    """A MATLAB cell array (or char matrix) of lines as a tuple of str."""
    x = np.asarray(value)
    if x.dtype.kind in "US":
        return tuple(str(v).strip() for v in x.ravel() if str(v).strip())
    if x.dtype == object:
        out: list[str] = []
        for v in x.ravel():
            text = np.asarray(v)
            if text.dtype.kind not in "US":
                raise InputError(f"{where}: variable {name} must hold text, one line a cell")
            out.extend(str(t).strip() for t in text.ravel() if str(t).strip())
        return tuple(out)
    raise InputError(f"{where}: variable {name} must hold text, one line a cell")
