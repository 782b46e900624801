"""Step responses of the closed loop and their metrics (the step test of Fig. 10).

A step in ``x*`` (100 µm in the paper) with ``θ_y* = 0``. The reference is
constant after t = 0, so the loop's response at the sample instants obeys an
exact recursion ``x[k+1] = Φ x[k] + γ``, ``y[k] = C x[k] + δ``:

* a **sampled** loop (:func:`stagedecouple.loop.closed.closed_loop` with a sample
  rate) already is that recursion, ``Φ = A``, ``γ = B r``;
* a **continuous** loop is sampled exactly (zero-order hold of the constant
  reference, :func:`stagedecouple.model.expm.expm` of the augmented matrices,
  the stack at once) on the output grid.

The recursion is evaluated for many loops at once by doubling: with the
augmented ``Φ̃ = [[Φ, γ], [0, 1]]``, the states at samples ``[0, 2^j)`` give
those at ``[2^j, 2^(j+1))`` in one batched matrix product, and ``Φ̃`` is
squared, so N loops × K samples cost ``log2 K`` stacked products instead of a
Python loop over samples.

Sweeps need only the metrics of the step test, not its samples:
:func:`step_test_metrics` (:func:`fused_step_metrics`) forms the block product
a few designs at a time, inside one core's L2 cache, and keeps only each
block's maxima and minima; it gives the numbers of :func:`step_metrics` of
:func:`step_signals` (settling times exactly, the rest to the last bits of the
products) at a third of the cost and a small fraction of the memory. The
compiled kernel also ends the test of a loop it proves stable as soon as a
bound on all later samples (their distance from the last block's) shows that
none can raise a peak or leave the settling band: the same numbers (the 0.4 s
test of ``benchmarks/bench_step.py``'s grid: 14 µs a design for the kernel,
against 23 µs forming every sample).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from stagedecouple._checks import memory
from stagedecouple._compiled import extension
from stagedecouple._typing import BoolArray, FloatArray
from stagedecouple.drive.drives import DriveKind, design_label
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import LOOP_INPUTS, LOOP_OUTPUTS, ClosedLoop
from stagedecouple.loop.settings import StepTest
from stagedecouple.model.expm import expm
from stagedecouple.model.lti import StateSpace, is_stable

_RATE_HZ = StepTest().output_rate_hz
"""The output rate of continuous loops unless told, Hz (:class:`StepTest`'s)."""

SETTLING_BAND = 0.02
"""Settling is within ±2 % of the step."""

def recursion_response(
    phi: NDArray[np.float64], gamma: NDArray[np.float64], n_samples: int
) -> NDArray[np.float64]:
    """States ``x[0..K)`` of ``x[k+1] = Φ x[k] + γ``, ``x[0] = 0``, for N systems at once.

    Parameters
    ----------
    phi : ndarray, shape (N, n, n)
    gamma : ndarray, shape (N, n)
    n_samples : int
        K, the number of samples returned (k = 0 … K − 1).

    Returns
    -------
    ndarray, shape (N, n, K)

    Examples
    --------
    >>> x = recursion_response(np.array([[[0.5]]]), np.array([[1.0]]), 4)
    >>> x[0, 0]
    array([0.  , 1.  , 1.5 , 1.75])
    """
    n_sys, n = gamma.shape
    aug = np.zeros((n_sys, n + 1, n + 1))
    aug[:, :n, :n] = phi
    aug[:, :n, n] = gamma
    aug[:, n, n] = 1.0
    states = np.zeros((n_sys, n + 1, 1))
    states[:, n, 0] = 1.0
    while states.shape[-1] < n_samples:
        states = np.concatenate([states, aug @ states], axis=-1)
        aug = aug @ aug
    return states[:, :n, :n_samples]


def output_response(
    phi: NDArray[np.float64],
    gamma: NDArray[np.float64],
    c: NDArray[np.float64],
    delta: NDArray[np.float64],
    n_samples: int,
    block: int = 64,
) -> NDArray[np.float64]:
    """Outputs ``y[k] = C x[k] + δ`` of ``x[k+1] = Φ x[k] + γ``, ``x[0] = 0``, for N systems.

    The same numbers as ``C @ recursion_response(Φ, γ, K) + δ``, computed in
    blocks of ``L = block`` samples: with ``Φ̃ = [[Φ, γ], [0, 1]]`` and
    ``C̃ = [C, δ]``, the outputs of block b are ``[C̃ Φ̃^0; …; C̃ Φ̃^(L−1)] z_b``
    with the block starts ``z_b = Φ̃^(L b) e``. One batched product then gives
    every sample, and no state history is kept: a few times faster than the
    state recursion when there are fewer outputs than states. Only the rows
    ``C̃ Φ̃^i`` are formed (by doubling), never the powers ``Φ̃^i`` themselves.

    Parameters
    ----------
    phi : ndarray, shape (N, n, n)
    gamma : ndarray, shape (N, n)
    c : ndarray, shape (N, p, n)
    delta : ndarray, shape (N, p)
    n_samples : int
    block : int
        Samples a block.

    Returns
    -------
    ndarray, shape (N, p, K)
        A transposed view of the time-major result (no copy is made);
        ``np.ascontiguousarray`` it where a contiguous array is needed.

    Examples
    --------
    >>> y = output_response(np.array([[[0.5]]]), np.array([[1.0]]), np.array([[[2.0]]]),
    ...                     np.array([[0.0]]), 4, block=2)
    >>> y[0, 0]
    array([0. , 2. , 3. , 3.5])
    """
    n_sys, n = gamma.shape
    m = n + 1
    aug = np.zeros((n_sys, m, m))
    aug[:, :n, :n] = phi
    aug[:, :n, n] = gamma
    aug[:, n, n] = 1.0
    n_out = c.shape[1]
    # rows[:, i·p + r] = (C̃ Φ̃^i)[r] for i < L, doubling: [C̃ Φ̃^0..2^j−1] then times Φ̃^(2^j)
    rows = np.concatenate([c, delta[:, :, None]], axis=2)
    square = aug
    while rows.shape[1] < block * n_out:
        rows = np.concatenate([rows, rows @ square], axis=1)
        square = square @ square
    rows_t = np.ascontiguousarray(np.swapaxes(rows[:, :block * n_out], 1, 2))  # (N, m, L·p)
    n_blocks = -(-n_samples // block)
    starts = np.zeros((n_sys, 1, m))  # z_bᵀ, one row a block, doubling as for the rows
    starts[:, 0, n] = 1.0
    square_t = np.swapaxes(np.linalg.matrix_power(aug, block), 1, 2)  # (Φ̃^L)ᵀ
    while starts.shape[1] < n_blocks:
        starts = np.concatenate([starts, starts @ square_t], axis=1)
        square_t = square_t @ square_t
    y = starts[:, :n_blocks] @ rows_t  # [N, B, L·p], time-ordered rows of p outputs
    out: NDArray[np.float64] = y.reshape(n_sys, n_blocks * block, n_out)[:, :n_samples]
    return out.transpose(0, 2, 1)


@dataclass(frozen=True)
class StepMetrics:
    """The numbers of the step test (Table II and more), SI units in the names.

    Parameters
    ----------
    stable : bool
        Whether the loop is stable; if not, every other field is None.
    peak_theta_error_urad : float or None
        The peak pitch error |e_θ|, µrad (1e-6 rad).
    x_final_um : float or None
        x at the end of the test, µm (1e-6 m).
    x_overshoot_percent : float or None
        The overshoot of x beyond the step, percent of the step.
    settling_time_s : float or None
        Time to settle into ±2 % of the step, s; None where x never settles.
    peak_force_n : dict of str to float, or None
        The peak forces |f_x1| and |f_x2| of the two x motors (keys ``"f_x1"``, ``"f_x2"``), N.
    peak_torque_nm : float or None
        The peak pitch torque |τ_y|, N·m.
    """

    stable: bool
    peak_theta_error_urad: float | None
    x_final_um: float | None
    x_overshoot_percent: float | None
    settling_time_s: float | None
    peak_force_n: dict[str, float] | None
    peak_torque_nm: float | None

    @classmethod
    def of(
        cls, time_s: FloatArray, signals: Mapping[str, FloatArray], step_m: float, stable: bool
    ) -> StepMetrics:
        """The metrics of one step test: the batch of one of :func:`step_metrics`.

        Parameters
        ----------
        time_s : ndarray, shape (K,)
            The sample instants.
        signals : mapping
            ``[K]`` arrays of at least :data:`STEP_SIGNALS`.
        step_m : float
            The step in x*, m.
        stable : bool
            Whether the loop is stable (if not, every metric is None).

        Examples
        --------
        >>> t = np.linspace(0.0, 1.0, 101)
        >>> x = 1e-4 * (1 - np.exp(-t / 0.05))
        >>> sig = {"x_m": x, "e_theta": 2e-6 * np.sin(t), "f_x1": x, "f_x2": -x, "tau_y": x}
        >>> m = StepMetrics.of(t, sig, 1e-4, True)
        >>> round(m.settling_time_s, 2), m.x_overshoot_percent
        (0.2, 0.0)
        """
        batch = {k: np.asarray(v)[None] for k, v in signals.items()}
        return _metrics_of(step_metrics(time_s, batch, np.array([stable]), step_m), 0)

    @property
    def peak_motor_force_n(self) -> float | None:
        """The larger of the two x motors' peak forces, N (the sweep metric of that name)."""
        return None if self.peak_force_n is None else max(self.peak_force_n.values())

    def to_dict(self) -> dict[str, Any]:
        """A JSON-ready dictionary (``None`` where the loop is unstable or never settles)."""
        return {
            "stable": self.stable,
            "peak_theta_error_urad": self.peak_theta_error_urad,
            "x_final_um": self.x_final_um,
            "x_overshoot_percent": self.x_overshoot_percent,
            "settling_time_s": self.settling_time_s,
            "peak_force_n": self.peak_force_n,
            "peak_torque_nm": self.peak_torque_nm,
        }


@dataclass(frozen=True)
class StepResponse:
    """Signals of one step test at the sample instants ``time_s``.

    Parameters
    ----------
    label : str
        The label of the loop's drive (no unit).
    step_m : float
        The step in x*, m.
    time_s : ndarray, shape (K,)
        The sample instants, s.
    signals : dict of str to ndarray
        Each of :data:`stagedecouple.loop.closed.LOOP_OUTPUTS` (x_m, θ_y, f_x1, f_x2, τ_y,
        e_x, e_θ) to its samples, shape (K,), in SI units (m, rad, N, N, N·m, m, rad).
    metrics : StepMetrics
        The metrics of the test (units in their names).
    kind : DriveKind, optional
        The kind of the loop's drive (figures style by it); None if unknown.
    """

    label: str
    step_m: float
    time_s: FloatArray
    signals: dict[str, FloatArray]
    metrics: StepMetrics
    kind: DriveKind | None = None

    def to_rows(self) -> tuple[list[str], FloatArray]:
        """Column names (with units) and the samples, for CSV."""
        units = {"x_m": "m", "theta_y": "rad", "f_x1": "N", "f_x2": "N", "tau_y": "N_m",
                 "e_x": "m", "e_theta": "rad"}
        names = ["time_s"] + [f"{k}_{units[k]}" for k in LOOP_OUTPUTS]
        data = np.column_stack([self.time_s] + [self.signals[k] for k in LOOP_OUTPUTS])
        return names, data


STEP_METRICS = (
    "stable",
    "peak_theta_error_urad",
    "x_final_um",
    "x_overshoot_percent",
    "settling_time_s",
    "peak_f_x1_n",
    "peak_f_x2_n",
    "peak_motor_force_n",
    "peak_torque_nm",
)
"""The metrics of :func:`step_metrics` (``peak_motor_force_n``: the larger motor's peak)."""

STEP_SIGNALS = ("x_m", "f_x1", "f_x2", "tau_y", "e_theta")
"""The loop outputs the metrics are computed from."""

METRIC_SIGNALS: dict[str, tuple[str, ...]] = {
    "stable": (),
    "peak_theta_error_urad": ("e_theta",),
    "x_final_um": ("x_m",),
    "x_overshoot_percent": ("x_m",),
    "settling_time_s": ("x_m",),
    "peak_f_x1_n": ("f_x1",),
    "peak_f_x2_n": ("f_x2",),
    "peak_motor_force_n": ("f_x1", "f_x2"),
    "peak_torque_nm": ("tau_y",),
}
"""Which of :data:`STEP_SIGNALS` each of :data:`STEP_METRICS` is computed from."""


def step_signals(
    loops: StateSpace,
    step_m: float,
    duration_s: float,
    *,
    output_rate_hz: float = _RATE_HZ,
    outputs: Sequence[str] = LOOP_OUTPUTS,
    step_input: str = LOOP_INPUTS[0],
) -> tuple[FloatArray, dict[str, FloatArray], BoolArray]:
    """Time, the named outputs ``{name: [N, K]}`` of the step test, and which loops are stable.

    ``loops`` is a stack ``[N, …]`` of loops with named signals (those of Fig. 9:
    inputs x*, θ_y* first, outputs :data:`LOOP_OUTPUTS`, the names assumed where the
    stack has none; or a stage model's loop, :mod:`stagedecouple.loop.stage_loop`); the
    step is on the input ``step_input``, every other input zero. A sampled loop is its
    own recursion, a continuous one is sampled exactly on the output grid. Unstable
    loops are not simulated; their signals are NaN.

    Parameters
    ----------
    loops : StateSpace
        The loops, batch shape ``(N,)``.
    step_m : float
        The step, in the unit of ``step_input`` (m for x*).
    duration_s : float
        Length of the response, s.
    output_rate_hz : float
        The output rate of continuous loops, Hz (a sampled loop keeps its own).
    outputs : sequence of str
        Which outputs to return, by name.
    step_input : str
        The input stepped, by name (default ``x_ref``, the step test of Fig. 10).

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> loop = closed_loop(StageParameters(), FixedHeight("cor"))
    >>> t, y, ok = step_signals(loop.system[None], 100e-6, 0.4, outputs=["x_m"])
    >>> t.size, y["x_m"].shape, ok
    (4001, (1, 4001), array([ True]))
    """
    rows = signal_indices(loops.outputs or LOOP_OUTPUTS, outputs, "output")
    column = signal_indices(loops.inputs or LOOP_INPUTS, [step_input], "input")[0]
    phi, gamma, c, delta, n_samples, dt, ok = _step_recursion(loops, step_m, duration_s,
                                                               output_rate_hz, rows,
                                                               column=column)
    y = output_response(phi, gamma, c, delta, n_samples)
    y[~ok] = np.nan
    time_s = np.arange(n_samples, dtype=np.float64) * dt
    return time_s, {name: y[:, i] for i, name in enumerate(outputs)}, ok


def _step_recursion(
    loops: StateSpace, step_m: float, duration_s: float, output_rate_hz: float,
    rows: Sequence[int], stability: bool = True, *, column: int = 0,
) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, int, float, BoolArray]:
    """``Φ, γ, C, δ`` of the step test's recursion, K, dt, stable.

    The step of ``step_m`` is on input ``column`` (0: x*), the outputs are ``rows``.
    With ``stability`` the loops are tested (eigenvalues) and the unstable ones
    zeroed, so that numpy never overflows; without it every loop is kept and
    ``stable`` is all True (the compiled kernel proves stability itself).
    """
    dt = loops.dt if loops.dt is not None else 1.0 / output_rate_hz
    n_samples = round(duration_s / dt) + 1
    ok = is_stable(loops) if stability else np.ones(loops.batch_shape, dtype=bool)
    b = loops.B[..., column] * step_m
    if loops.dt is not None:
        phi, gamma = (loops.A.copy() if stability else loops.A), b
    else:
        n = loops.n_states
        aug = np.zeros((loops.A.shape[0], n + 1, n + 1))
        aug[:, :n, :n] = loops.A * dt
        aug[:, :n, n] = b * dt
        e = expm(aug)
        phi, gamma = e[:, :n, :n], e[:, :n, n]
    if stability:  # an unstable loop would overflow; it is not simulated
        phi[~ok] = 0.0
        gamma[~ok] = 0.0
    return (phi, gamma, loops.C[:, rows], (loops.D[..., column] * step_m)[:, rows], n_samples,
            dt, ok)


def signal_indices(names: Sequence[str], wanted: Sequence[str], what: str) -> list[int]:
    """The positions of ``wanted`` among a loop's signal ``names``; an unknown one refused.

    Parameters
    ----------
    names : sequence of str
        The loop's inputs or outputs.
    wanted : sequence of str
        The signals asked for.
    what : str
        ``"input"`` or ``"output"``, for the message.

    Examples
    --------
    >>> signal_indices(LOOP_OUTPUTS, ["e_theta", "x_m"], "output")
    [6, 0]
    """
    names = tuple(names)
    for name in wanted:
        if name not in names:
            raise InputError(f"the loop has no {what} {name!r}; its {what}s: {', '.join(names)}")
    return [names.index(name) for name in wanted]


def step_metrics(
    time_s: FloatArray, signals: Mapping[str, FloatArray], stable: BoolArray, step_m: float
) -> dict[str, FloatArray]:
    """The metrics of Table II and more for N step tests at once, one array ``[N]`` each.

    Parameters
    ----------
    time_s : ndarray, shape (K,)
        The sample instants.
    signals : mapping
        ``[N, K]`` arrays of at least :data:`STEP_SIGNALS`.
    stable : ndarray of bool, shape (N,)
        Which loops are stable; the others get NaN.
    step_m : float
        The step in x*, m.

    Returns
    -------
    dict
        :data:`STEP_METRICS` to arrays; ``settling_time_s`` (into ±2 %) is NaN
        where the response never settles; ``stable`` is 1.0 or 0.0.

    Examples
    --------
    >>> t = np.linspace(0.0, 1.0, 101)
    >>> x = 1e-4 * (1 - np.exp(-t / 0.05))
    >>> sig = {"x_m": x, "e_theta": 2e-6 * np.sin(t), "f_x1": x, "f_x2": -x, "tau_y": x}
    >>> m = step_metrics(t, {k: v[None] for k, v in sig.items()}, np.array([True]), 1e-4)
    >>> round(float(m["settling_time_s"][0]), 2), float(m["x_overshoot_percent"][0])
    (0.2, 0.0)
    """
    x = signals["x_m"]
    ratio = x / step_m
    outside = np.abs(ratio - 1.0) > SETTLING_BAND
    last = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)  # last sample outside
    settled = np.where(outside.any(axis=1), time_s[np.minimum(last + 1, time_s.size - 1)],
                       time_s[0])
    settled = np.where(outside[:, -1] | ~stable, np.nan, settled)
    with np.errstate(invalid="ignore"):
        f1, f2 = (np.max(np.abs(signals[k]), axis=1) for k in ("f_x1", "f_x2"))
        return {
            "stable": stable.astype(float),
            "peak_theta_error_urad": np.max(np.abs(signals["e_theta"]), axis=1) * 1e6,
            "x_final_um": x[:, -1] * 1e6,
            # in the direction of the step, so a negative step overshoots like a positive one
            "x_overshoot_percent": np.maximum(0.0, (np.max(ratio, axis=1) - 1.0) * 100.0),
            "settling_time_s": settled,
            "peak_f_x1_n": f1,
            "peak_f_x2_n": f2,
            "peak_motor_force_n": np.maximum(f1, f2),
            "peak_torque_nm": np.max(np.abs(signals["tau_y"]), axis=1),
        }


FUSED_BLOCK = 64
"""Samples a block in :func:`fused_step_metrics` (fewer, longer rows for the reductions)."""

COMPILED_BLOCK = 32
"""Samples a block of the compiled kernel in :func:`step_test_metrics` and :func:`step_peaks`:
its test ends at a tile of blocks, so shorter blocks end it sooner, against more block
starts to form (32 ran 6 % faster than 64 and 16 % faster than 16 on the 0.4 s test)."""

STEP_NEEDS = "x" + "a" * (len(STEP_SIGNALS) - 1)
"""What :func:`_assemble_metrics` takes of each of :data:`STEP_SIGNALS` (``need`` of
:func:`_extremes_compiled`): how far x passes the step and its settling, the peaks of the rest."""


def _cache_bytes() -> int:
    """The L2 cache of one core (2 MiB if it cannot be read): the kernel's working set."""
    size = 0
    try:
        size = int(os.sysconf("SC_LEVEL2_CACHE_SIZE"))
    except (AttributeError, ValueError, OSError):
        try:  # Linux without glibc's names (and some VMs): sysfs
            text = Path("/sys/devices/system/cpu/cpu0/cache/index2/size").read_text().strip()
            scale = {"K": 1 << 10, "M": 1 << 20}.get(text[-1:].upper(), 1)
            size = int(text.rstrip("KkMm")) * scale
        except (OSError, ValueError):
            size = 0
    return size if size >= 256 << 10 else 2 << 20


def _settle_test(x: FloatArray, step_m: float) -> BoolArray:
    """Outside ±2 % of the step, the very expression of :func:`step_metrics`."""
    out: BoolArray = np.abs(x / step_m - 1.0) > SETTLING_BAND
    return out


MAX_KERNEL_OUTPUTS = 16
"""The outputs the compiled step kernel forms in one call (its ``MAX_P``)."""

Kernel = Literal["auto", "c", "numpy"]
"""Which implementation of the fused step test runs: ``"c"`` the compiled kernel
(``stagedecouple.loop._stepkernel``, built at install), ``"numpy"`` the pure-numpy one,
``"auto"`` the compiled one where it is built and the loop fits it (at most 39 states,
:data:`MAX_KERNEL_OUTPUTS` outputs, a power-of-two block), else numpy. Both give the same
numbers (the same products in the same order; ``tests/test_speed_kernel.py`` checks them
against each other and against :func:`step_metrics`)."""


def compiled_kernel() -> Any | None:
    """The compiled step-test kernel module, or None where it was not built.

    Examples
    --------
    >>> compiled_kernel() is None or hasattr(compiled_kernel(), "step_extremes")
    True
    """
    return extension("loop._stepkernel")


def _use_compiled(kernel: Kernel, n: int, p: int, block: int) -> Any | None:
    """The compiled module if ``kernel`` asks for it and the loop fits it, else None."""
    if kernel not in ("auto", "c", "numpy"):
        raise InputError(f"kernel must be 'auto', 'c' or 'numpy', got {kernel!r}")
    if kernel == "numpy":
        return None
    module = compiled_kernel()
    fits = (n + 1 <= 40 and p <= MAX_KERNEL_OUTPUTS
            and block >= 1 and block & (block - 1) == 0 and block <= 4096)
    if kernel == "c" and (module is None or not fits):
        raise InputError("kernel 'c': " + ("the compiled kernel is not built (pip install "
                                            "-e . builds it)" if module is None else
                                            "the loop does not fit it (n <= 39, "
                                            f"{MAX_KERNEL_OUTPUTS} outputs, "
                                            "a power-of-two block)"))
    return module if fits else None


def _extremes_compiled(
    module: Any, phi: FloatArray, gamma: FloatArray, c: FloatArray, delta: FloatArray,
    n_samples: int, step_m: float, block: int, need: str | None = None,
    target: str | None = None,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64], BoolArray]:
    """Extremes of every output, x at the end, last sample outside the band, certified stable.

    ``need`` (one code an output) lets the test of a loop proven stable end early,
    each output where no later sample of it can change what the metrics take of it
    (each at its own tile of blocks): ``"a"`` the peak
    ``max(hi, −lo)``; ``"x"`` (output 0 only) the farthest x goes past the step in
    its direction, and the last sample outside the band. The extremes a code does
    not need (``lo`` of x for an upward step, ``hi`` and ``lo`` themselves but for
    the peak) are then those of the samples formed of that output, and where output 0
    is not ``"x"`` and its test ended early the last sample outside the band is not
    known (−2); None forms every sample.
    ``target`` runs a narrower unit than the widest this CPU has (``"baseline"``,
    ``"avx2"``; the tests compare them); None the widest, ``module.target()``.
    """
    n_sys, n = gamma.shape
    p = c.shape[1]
    hi, lo = np.empty((n_sys, p)), np.empty((n_sys, p))
    x_final = np.empty(n_sys)
    last = np.empty(n_sys, dtype=np.int64)
    certain = np.empty(n_sys, dtype=np.uint8)
    f64 = np.float64
    module.step_extremes(
        np.ascontiguousarray(phi, dtype=f64), np.ascontiguousarray(gamma, dtype=f64),
        np.ascontiguousarray(c, dtype=f64), np.ascontiguousarray(delta, dtype=f64),
        n_sys, n, p, n_samples, block, float(step_m), SETTLING_BAND, hi, lo, x_final, last,
        certain, need, *(() if target is None else (target,)))
    return hi, lo, x_final, last, certain.astype(bool)


def _extremes_numpy(
    phi: FloatArray, gamma: FloatArray, c: FloatArray, delta: FloatArray, n_samples: int,
    step_m: float, block: int, designs_at_once: int | None,
) -> tuple[FloatArray, FloatArray, FloatArray, NDArray[np.int64]]:
    """What :func:`_extremes_compiled` computes (but stability), in numpy: block products."""
    n_sys, n = gamma.shape
    m = n + 1
    p = c.shape[1]
    n_blocks = -(-n_samples // block)
    tail = n_samples - (n_blocks - 1) * block  # samples of the last block that exist
    if designs_at_once is None:
        per_design = 8 * (block * p * (n_blocks + m) + n_blocks * m + 4 * m * m)
        designs_at_once = max(1, _cache_bytes() // per_design)
    sub = max(1, min(designs_at_once, n_sys))
    high = np.empty((n_sys, p))
    low = np.empty((n_sys, p))
    x_final = np.empty(n_sys)
    last = np.full(n_sys, -1, dtype=np.int64)
    buffer = np.empty((sub, block * p, n_blocks))  # the samples of a few designs, reused
    for s0 in range(0, n_sys, sub):
        s1 = min(s0 + sub, n_sys)
        k = s1 - s0
        aug = np.zeros((k, m, m))
        aug[:, :n, :n] = phi[s0:s1]
        aug[:, :n, n] = gamma[s0:s1]
        aug[:, n, n] = 1.0
        # rows[:, i·p + r] = (C̃ Φ̃^i)[r] for i < L, by doubling, in place
        rows = np.empty((k, block * p, m))
        rows[:, :p, :n] = c[s0:s1]
        rows[:, :p, n] = delta[s0:s1]
        square = aug
        have = p
        while have < block * p:
            step = min(have, block * p - have)
            np.matmul(rows[:, :step], square, out=rows[:, have:have + step])
            have += step
            square = square @ square  # Φ̃^(2^j): Φ̃^L at the end if L is a power of two
        # the block starts z_b = Φ̃^(L b) e, by doubling
        starts = np.empty((k, n_blocks, m))
        starts[:, 0] = 0.0
        starts[:, 0, n] = 1.0
        if block & (block - 1):
            square = np.linalg.matrix_power(aug, block)
        # C order: numpy hands a transposed view in a stack to a slow loop, not to BLAS
        square_t = np.ascontiguousarray(np.swapaxes(square, 1, 2))
        have = 1
        while have < n_blocks:
            step = min(have, n_blocks - have)
            np.matmul(starts[:, :step], square_t, out=starts[:, have:have + step])
            have += step
            if have < n_blocks:
                square_t = square_t @ square_t
        product = np.matmul(rows, np.ascontiguousarray(np.swapaxes(starts, 1, 2)),
                            out=buffer[:k])
        y = product.reshape(k, block, p, n_blocks)  # [i, r, b]
        y[:, tail:, :, -1] = y[:, tail - 1:tail, :, -1]  # pad with the last sample
        block_high = np.max(y, axis=1)  # [k, p, B]
        block_low = np.min(y, axis=1)
        high[s0:s1] = block_high.max(axis=2)
        low[s0:s1] = block_low.min(axis=2)
        x_final[s0:s1] = y[:, tail - 1, 0, -1]
        outside = (_settle_test(block_high[:, 0], step_m)
                   | _settle_test(block_low[:, 0], step_m))  # [k, B]: blocks with a sample out
        last_block = n_blocks - 1 - np.argmax(outside[:, ::-1], axis=1)
        samples = _settle_test(y[np.arange(k), :, 0, last_block], step_m)  # [k, L]
        found = last_block * block + block - 1 - np.argmax(samples[:, ::-1], axis=1)
        last[s0:s1] = np.where(outside.any(axis=1), np.minimum(found, n_samples - 1), -1)
    return high, low, x_final, last


def _assemble_metrics(
    high: FloatArray, low: FloatArray, x_final: FloatArray, last: NDArray[np.int64],
    stable: BoolArray, n_samples: int, dt: float, step_m: float,
) -> dict[str, FloatArray]:
    """:data:`STEP_METRICS` from the extremes (rows of :data:`STEP_SIGNALS`) of each loop."""
    time_s = np.arange(n_samples, dtype=np.float64) * dt
    with np.errstate(invalid="ignore", over="ignore"):
        peak = np.maximum(high, -low)
        settled = np.where(last >= 0, time_s[np.minimum(last + 1, n_samples - 1)], time_s[0])
        settled = np.where(_settle_test(x_final, step_m) | ~stable, np.nan, settled)
        x_top = (high[:, 0] if step_m > 0 else low[:, 0]) / step_m
        out = {
            "stable": stable.astype(float),
            "peak_theta_error_urad": peak[:, 4] * 1e6,
            "x_final_um": x_final * 1e6,
            "x_overshoot_percent": np.maximum(0.0, (x_top - 1.0) * 100.0),
            "settling_time_s": settled,
            "peak_f_x1_n": peak[:, 1].copy(),
            "peak_f_x2_n": peak[:, 2].copy(),
            "peak_motor_force_n": np.maximum(peak[:, 1], peak[:, 2]),
            "peak_torque_nm": peak[:, 3].copy(),
        }
    for key, value in out.items():
        if key != "stable":
            value[~stable] = np.nan
    return out


def fused_step_metrics(
    phi: FloatArray, gamma: FloatArray, c: FloatArray, delta: FloatArray, n_samples: int,
    dt: float, stable: BoolArray, step_m: float, *, block: int = FUSED_BLOCK,
    designs_at_once: int | None = None, kernel: Kernel = "auto",
) -> dict[str, FloatArray]:
    """:func:`step_metrics` of the outputs of :func:`output_response`, without keeping them.

    ``c`` and ``delta`` are the rows of :data:`STEP_SIGNALS` (x_m, f_x1, f_x2, τ_y, e_θ).
    The block product of :func:`output_response` is reduced as it is formed: the
    maxima and minima of each block are all the metrics need. The compiled
    kernel forms it in registers, design by design; the numpy kernel a few
    designs at a time (``designs_at_once``, by default as many as fit one core's
    L2 cache), so that its samples never leave the cache. ``max |y|`` is
    ``max(max y, −min y)``; the overshoot is ``max x / step`` (division by a
    number of one sign is monotone in floating point, so these are the same
    numbers as the reference's); and since ``|x/step − 1| > 0.02`` is, sample by
    sample, a monotone test on x in each direction, a block holds a sample
    outside the band exactly when its maximum or its minimum is outside: only
    the last such block is tested sample by sample for the settling time.
    The same numbers as ``step_metrics(*step_signals(...))``, the samples to
    the last bits of the products (``tests/test_speed_kernel.py``).

    Parameters
    ----------
    phi : ndarray, shape (N, n, n)
        The recursion's state matrices Φ, one per loop (dimensionless, per sample).
    gamma : ndarray, shape (N, n)
        The recursion's constant term ``γ`` (what the step adds each sample), states' units.
    c : ndarray, shape (N, 5, n)
        The output rows of :data:`STEP_SIGNALS`, states to outputs (m, N, N, N·m, rad).
    delta : ndarray, shape (N, 5)
        The outputs' constant feedthrough ``δ`` of the step, in m, N, N, N·m, rad.
    n_samples : int
        K, the number of samples of the test (k = 0 … K − 1).
    dt : float
        The sample time, s.
    stable : ndarray of bool, shape (N,)
        Which loops are stable; the others get NaN.
    step_m : float
        The step in x*, m.
    block : int
        Samples a block (dimensionless).
    designs_at_once : int, optional
        Loops a sub-batch of the numpy kernel; ``None``: as many as fit one core's L2 cache.
    kernel : {"auto", "c", "numpy"}
        The implementation (:data:`Kernel`).

    Returns
    -------
    dict
        :data:`STEP_METRICS` to arrays of shape (N,), as :func:`step_metrics`.

    Examples
    --------
    >>> phi, gamma = np.array([[[0.5]]]), np.array([[0.5e-4]])  # x[k+1] = x[k]/2 + 50 µm
    >>> c, delta = np.ones((1, 5, 1)), np.zeros((1, 5))          # every output is x
    >>> m = fused_step_metrics(phi, gamma, c, delta, 8, 1e-3, np.array([True]), 1e-4, block=4)
    >>> round(float(m["settling_time_s"][0]), 6), round(float(m["x_final_um"][0]), 5)
    (0.006, 99.21875)
    """
    stable = np.asarray(stable, dtype=bool).copy()
    module = _use_compiled(kernel, gamma.shape[1], c.shape[1], block)
    if module is not None:
        high, low, x_final, last, _ = _extremes_compiled(module, phi, gamma, c, delta,
                                                         n_samples, step_m, block, STEP_NEEDS)
    else:
        high, low, x_final, last = _extremes_numpy(phi, gamma, c, delta, n_samples, step_m,
                                                   block, designs_at_once)
    return _assemble_metrics(high, low, x_final, last, stable, n_samples, dt, step_m)


def step_test_metrics(
    loops: StateSpace, step_m: float, duration_s: float, *, output_rate_hz: float = _RATE_HZ,
    kernel: Kernel = "auto", metrics: Sequence[str] | None = None,
) -> dict[str, FloatArray]:
    """``step_metrics(*step_signals(loops, …))`` without the signals: :func:`fused_step_metrics`.

    With the compiled kernel, the loops it proves stable (``‖Φ^M‖ < 1/2`` for a
    power M it forms anyway) need no eigenvalues; the others are decided by
    :func:`~stagedecouple.model.lti.is_stable`, as on the numpy path. With
    ``metrics`` the compiled kernel forms only the outputs those metrics are
    computed from (:data:`METRIC_SIGNALS`), whose test may then end sooner; each
    output's samples are formed apart, so the metrics are the same numbers.

    Parameters
    ----------
    loops : StateSpace
        The loops of Fig. 9 (inputs x*, θ_y* first, outputs :data:`LOOP_OUTPUTS`),
        batch shape ``(N,)``, sampled (``dt`` in s) or continuous.
    step_m : float
        The step in x*, m (θ_y* = 0).
    duration_s : float
        Length of the step test, s.
    output_rate_hz : float
        The sample rate of continuous loops, Hz (a sampled loop keeps its own).
    kernel : {"auto", "c", "numpy"}
        The implementation (:data:`Kernel`).
    metrics : sequence of str, optional
        Names from :data:`STEP_METRICS`: only these (and ``stable``) are returned;
        ``None``: all of them.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> loop = closed_loop(StageParameters(), FixedHeight("cor"))
    >>> m = step_test_metrics(loop.system[None], 100e-6, 0.4)
    >>> round(float(m["x_final_um"][0]), 3)
    100.0
    >>> sorted(step_test_metrics(loop.system[None], 100e-6, 0.4, metrics=["x_final_um"]))
    ['stable', 'x_final_um']
    """
    if isinstance(metrics, str):
        raise InputError(f"metrics must be a list of names, got the string {metrics!r}")
    wanted = STEP_METRICS if metrics is None else ("stable", *metrics)
    unknown = sorted(set(wanted) - set(STEP_METRICS))
    if unknown:
        raise InputError(f"unknown metric {unknown[0]!r}; choose from {', '.join(STEP_METRICS)}")
    used = sorted({STEP_SIGNALS.index(s) for k in wanted for s in METRIC_SIGNALS[k]}) or [4]
    every = [LOOP_OUTPUTS.index(name) for name in STEP_SIGNALS]
    module = _use_compiled(kernel, loops.n_states, len(every), COMPILED_BLOCK)
    if module is None:
        phi, gamma, c, delta, n_samples, dt, ok = _step_recursion(loops, step_m, duration_s,
                                                                   output_rate_hz, every)
        out = fused_step_metrics(phi, gamma, c, delta, n_samples, dt, ok, step_m,
                                 kernel="numpy")
        return {k: out[k] for k in STEP_METRICS if k in wanted}
    phi, gamma, c, delta, n_samples, dt, _ = _step_recursion(loops, step_m, duration_s,
                                                              output_rate_hz,
                                                              [every[k] for k in used],
                                                              stability=False)
    need = "".join(STEP_NEEDS[k] for k in used)
    if need[0] != "x":
        need = "a" * len(need)  # "x" is output 0's code only
    formed = _extremes_compiled(module, phi, gamma, c, delta, n_samples, step_m,
                                COMPILED_BLOCK, need)
    ok = formed[4]
    if not ok.all():  # not proven stable: decided by the eigenvalues
        ok[~ok] = is_stable(loops[~ok])
    if len(used) == len(STEP_SIGNALS):
        high, low, x_final, last = formed[:4]
    else:  # the outputs not formed are NaN, and so are the metrics of them, not returned
        high, low = np.full((ok.size, len(STEP_SIGNALS)), np.nan), np.full(
            (ok.size, len(STEP_SIGNALS)), np.nan)
        high[:, used], low[:, used] = formed[0], formed[1]
        x_final, last = (formed[2], formed[3]) if used[0] == 0 else (
            np.full(ok.size, np.nan), np.full(ok.size, -1, dtype=np.int64))
    out = _assemble_metrics(high, low, x_final, last, ok, n_samples, dt, step_m)
    return out if metrics is None else {k: out[k] for k in STEP_METRICS if k in wanted}


def step_peaks(
    loops: StateSpace, step_m: float, duration_s: float, *, output_rate_hz: float = _RATE_HZ,
    outputs: Sequence[str] = ("e_theta",), step_input: str = LOOP_INPUTS[0],
    kernel: Kernel = "auto",
) -> tuple[dict[str, FloatArray], BoolArray]:
    """``max |y|`` of the named outputs over the step test, ``{name: [N]}``, and stability.

    The numbers of ``np.max(np.abs(step_signals(loops, …)[1][name]), axis=1)``
    without the signals (NaN for unstable loops): the compiled step kernel on the batch,
    :data:`MAX_KERNEL_OUTPUTS` outputs a call (more go in groups), the test of a loop it
    proves stable ended where no later sample can raise a peak, the loops it does not
    prove stable decided by their eigenvalues. Loops the kernel does not take (more than
    39 states) and ``kernel="numpy"`` go through :func:`step_signals`.

    Parameters
    ----------
    loops : StateSpace
        The loops, batch shape ``(N,)``, sampled (``dt`` in s) or continuous; the names of
        their signals (Fig. 9's, :data:`LOOP_OUTPUTS`, where they have none).
    step_m : float
        The step, in the unit of ``step_input`` (m for x*).
    duration_s : float
        Length of the step test, s.
    output_rate_hz : float
        The sample rate of continuous loops, Hz (a sampled loop keeps its own).
    outputs : sequence of str
        The outputs whose peaks are wanted, in their SI units (m, rad, N, N·m).
    step_input : str
        The input stepped (every other input zero); default x*.
    kernel : {"auto", "c", "numpy"}
        The implementation (:data:`Kernel`).

    Examples
    --------
    >>> from stagedecouple.drive.drives import Hybrid
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> loop = closed_loop(StageParameters(), Hybrid())
    >>> peaks, ok = step_peaks(loop.system[None], 100e-6, 0.4)
    >>> round(float(peaks["e_theta"][0]) * 1e6, 1), ok
    (15.1, array([ True]))
    """
    outputs = list(outputs)
    rows = signal_indices(loops.outputs or LOOP_OUTPUTS, outputs, "output")
    column = signal_indices(loops.inputs or LOOP_INPUTS, [step_input], "input")[0]
    module = _use_compiled(kernel, loops.n_states, min(len(rows), MAX_KERNEL_OUTPUTS),
                           COMPILED_BLOCK)
    if module is None or not rows:
        _, y, ok = step_signals(loops, step_m, duration_s, output_rate_hz=output_rate_hz,
                                outputs=outputs, step_input=step_input)
        with np.errstate(invalid="ignore"):
            return {name: np.max(np.abs(y[name]), axis=1) for name in outputs}, ok
    phi, gamma, c, delta, n_samples, _, _ = _step_recursion(
        loops, step_m, duration_s, output_rate_hz, rows, stability=False, column=column)
    peak = np.empty((gamma.shape[0], len(rows)))
    ok = np.ones(gamma.shape[0], dtype=bool)
    for first in range(0, len(rows), MAX_KERNEL_OUTPUTS):
        part = slice(first, first + MAX_KERNEL_OUTPUTS)
        high, low, _, _, certain = _extremes_compiled(
            module, phi, gamma, c[:, part], delta[:, part], n_samples, step_m, COMPILED_BLOCK,
            "a" * c[:, part].shape[1])
        peak[:, part] = np.maximum(high, -low)
        ok &= certain
    if not ok.all():  # not proven stable: decided by the eigenvalues
        ok[~ok] = is_stable(loops[~ok])
    peak[~ok] = np.nan
    return {name: peak[:, i] for i, name in enumerate(outputs)}, ok


def _metrics_of(metrics: Mapping[str, FloatArray], i: int) -> StepMetrics:
    """The :class:`StepMetrics` of design ``i`` of :func:`step_metrics`."""
    if not metrics["stable"][i]:
        return StepMetrics(False, None, None, None, None, None, None)
    settling = float(metrics["settling_time_s"][i])
    return StepMetrics(
        stable=True,
        peak_theta_error_urad=float(metrics["peak_theta_error_urad"][i]),
        x_final_um=float(metrics["x_final_um"][i]),
        x_overshoot_percent=float(metrics["x_overshoot_percent"][i]),
        settling_time_s=None if math.isnan(settling) else settling,
        peak_force_n={"f_x1": float(metrics["peak_f_x1_n"][i]),
                      "f_x2": float(metrics["peak_f_x2_n"][i])},
        peak_torque_nm=float(metrics["peak_torque_nm"][i]),
    )


def loop_step_responses(
    loops: Sequence[ClosedLoop],
    *,
    test: StepTest = StepTest(),
) -> list[StepResponse]:
    """The step test for many closed loops at once (batched where their sizes agree).

    Parameters
    ----------
    loops : sequence of ClosedLoop
        The loops.
    test : StepTest
        The step in x* (m; θ_y* stays 0), the length of the response (s), and the
        sample rate of the returned signals for continuous loops (Hz); a sampled
        loop is returned at its own rate.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight, Hybrid
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> p = StageParameters()
    >>> loops = [closed_loop(p, d) for d in (FixedHeight("cor"), Hybrid())]
    >>> [round(r.metrics.x_final_um, 3) for r in loop_step_responses(loops)]
    [100.0, 100.0]
    """
    step_m, duration_s, output_rate_hz = test.step_m, test.duration_s, test.output_rate_hz
    results: list[StepResponse | None] = [None] * len(loops)
    groups: dict[tuple[int, float | None], list[int]] = {}
    for i, loop in enumerate(loops):
        groups.setdefault((loop.system.n_states, loop.system.dt), []).append(i)
    for (_, loop_dt), members in groups.items():
        dt = loop_dt if loop_dt is not None else 1.0 / output_rate_hz
        memory(f"a step test of duration_s = {duration_s:g} at {1 / dt:g} Hz",
               8.0 * len(members) * (len(LOOP_OUTPUTS) + 2) * (duration_s / dt + 65))
        stack = [loops[i].system for i in members]
        a, b, c, d = (np.stack([getattr(s, m) for s in stack]) for m in "ABCD")
        system = StateSpace(a, b, c, d, dt=loop_dt)
        time_s, signals, ok = step_signals(system, step_m, duration_s,
                                              output_rate_hz=output_rate_hz)
        metrics = step_metrics(time_s, signals, ok, step_m)
        for j, i in enumerate(members):
            one = {k: v[j] for k, v in signals.items()}
            results[i] = StepResponse(design_label(loops[i].drive, loops[i].params), step_m,
                                      time_s, one,
                                      _metrics_of(metrics, j), loops[i].drive.kind)
    return [r for r in results if r is not None]


def loop_step_response(loop: ClosedLoop, *, test: StepTest = StepTest()) -> StepResponse:
    """The step test of one closed loop; see :func:`loop_step_responses`.

    Parameters
    ----------
    loop : ClosedLoop
        The loop.
    test : StepTest
        The step in x* (m; θ_y* stays 0), the length of the response (s), and the
        sample rate of the returned signals for a continuous loop (Hz); a sampled
        loop is returned at its own rate.

    Examples
    --------
    >>> from stagedecouple.drive.drives import FixedHeight
    >>> from stagedecouple.loop.closed import closed_loop
    >>> from stagedecouple.model.parameters import StageParameters
    >>> r = loop_step_response(closed_loop(StageParameters(), FixedHeight("cor")))
    >>> r.metrics.stable, round(r.metrics.x_final_um, 2)
    (True, 100.0)
    """
    return loop_step_responses([loop], test=test)[0]
