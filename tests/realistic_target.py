r"""An independent generator of the logs a real target writes, for a stage the project never saw.

Everything stagedecouple measures has so far been proven on logs its own model made. This
module is a second, separate implementation of the whole experiment, written from the
paper's equations and not from the package: it imports nothing of ``stagedecouple`` (only
numpy and scipy), so a bug shared by the package's model, loop, drive or simulation code
cannot hide here. It reads the excitation the package writes (``stagedecouple excitation``:
``excitation.csv`` or ``.mat``) and writes the log ``stagedecouple estimate --log`` reads.

The true stage
--------------
The x / θ_y model of the paper (eqs. 3–7, Table I): generalized coordinates
``q = (x_g1, θ_y)``, ``M q̈ + C q̇ + K q = B u`` with

    M = [[M_x1 + M_x2, M_x2 L_g2], [M_x2 L_g2, J_y + M_x2 L_g2²]]
    C = diag(C_x1, C_y),    K = diag(K_x1, K_y − M_x2 g L_g2)

inputs ``(f_x1, f_x2, τ_y)``: a force at height ``h`` enters as ``(1, h)``, the torque as
``(0, 1)``; outputs ``x_m = x_g1 + L_m θ_y`` and ``θ_y``. The two motors sit at their own
heights ``L_fx1``, ``L_fx2``.

*Unmodelled dynamics* (:class:`FlexibleMode`): a payload of mass ``m_f`` whose horizontal
position ``x_f`` is tied by a spring ``k_f`` and a damper ``c_f`` (a lightly damped flexure)
to the stage's point at height ``h_f``, ``x_g1 + h_f θ_y``. The coordinates become
``(x_g1, θ_y, x_f)``; the flexure adds ``k_f v vᵀ`` to K and ``c_f v vᵀ`` to C with
``v = (−1, −h_f, 1)``, ``m_f`` to M, and the payload's weight riding at height ``h_f`` adds
``−m_f g h_f`` to the pitch stiffness (as the stage's own weight does, ``−M_x2 g L_g2``).
``k_f = m_f ω_f²``, ``c_f = 2 ζ_f m_f ω_f`` (ω_f: the flexure's frequency with the stage held).
Below the mode the stage moves as one rigid body whose parameters
(:func:`rigid_equivalent`) are what a scale and a CAD model would give: ``M_x2 + m_f``, the
combined CoG and inertia. The sensors do not see ``x_f``.

The loop, sample by sample
--------------------------
Exact zero-order-hold discretization at the loop rate (``expm`` of the augmented matrix
``[[A, B], [0, 0]] T``). At loop sample k: the sensors are read at ``k T`` (white noise
added, then quantized to a step), the two controllers (a PID with lead per axis, designed
here on the rigid-body inertias, Tustin) compute ``f_x*``, ``τ_y*`` from the references (0)
and the readings, the excitation is added (``r_fx`` to ``f_x*``, ``r_tau`` to ``τ_y*``),
``f_x* + r_fx`` is split ``f_x1 = a f_x``, ``f_x2 = (1 − a) f_x`` (or by a first-order
complementary-filter hybrid, ``a(s) = a_low + (a_high − a_low) s/(s + ω_c)``, Tustin), and the
commands ``(f_x1, f_x2, τ_y)`` are logged at sample k. The plant receives them
``delay_samples`` later (0 by default), clipped by the amplifiers and scaled by the motor
gains if asked, and holds them over one period: the command computed at sample k is applied
over ``[k T, (k + 1) T)`` (at delay 0 the project's convention: a clean log gives the sampled
model's FRF). The log holds the *commands*, never the clipped or scaled forces.

The log
-------
``time_s,experiment,r_fx,r_tau,f_x1,f_x2,tau_y,x_m,theta_y`` after ``# sample_rate_hz``,
``# period_samples`` and ``# L_fx`` lines (CSV, ``repr`` of every number), or the same
columns and scalars as MATLAB variables (``.mat``, scipy.io.savemat). Each experiment is run
from rest. What a real target gets wrong, each an option of :class:`Target`: logging every
k-th loop sample (``decimation``; the header's rate and period are then the log's, and a
``# loop_rate_hz`` line gives the loop's if ``loop_rate_line``), a wrong ``# L_fx`` or none,
``x_m`` in µm, ``time_s`` since boot in float32, an extra text column, samples of a partial
period before and after the experiment.

Nothing here is part of the package: it lives beside the tests, which import it as
``from realistic_target import ...`` (pytest puts ``tests/`` on ``sys.path``, the rootdir
conftest has no package), and ``tests/realistic_table.py`` runs it through the pipeline.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from scipy import linalg, signal
from scipy.io import loadmat, savemat

FloatArray = NDArray[np.float64]

G_STANDARD = 9.80665
"""Standard gravity, m/s²."""

STAGE_KEYS = ("M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y", "L_m", "L_g2",
              "L_fx1", "L_fx2", "g")
"""The keys of a stage, in the order of a stage file's ``[stage]`` table."""

TABLE_I: Mapping[str, float] = MappingProxyType({
    "M_x1": 0.077, "C_x1": 430.0, "K_x1": 11000.0, "M_x2": 5.3, "J_y": 0.10, "C_y": 1.6,
    "K_y": 1200.0, "L_m": -0.028, "L_g2": -0.051, "L_fx1": 0.021, "L_fx2": -0.078,
    "g": G_STANDARD,
})
"""The paper's Table I (the motor heights are the package's; the paper gives none)."""

UNSEEN_STAGE: Mapping[str, float] = MappingProxyType({
    "M_x1": 0.12, "C_x1": 300.0, "K_x1": 15000.0, "M_x2": 7.1, "J_y": 0.14, "C_y": 2.1,
    "K_y": 1500.0, "L_m": -0.02, "L_g2": -0.04, "L_fx1": 0.03, "L_fx2": -0.09,
    "g": G_STANDARD,
})
"""A stage that is not Table I: every parameter changed, motors at +30 and −90 mm."""

HEIGHT_WHILE_MEASURING = -0.033
"""The default virtual height of f_x while measuring, m (the README's ``--lfx -0.033``)."""

LOG_COLUMNS = ("time_s", "experiment", "r_fx", "r_tau", "f_x1", "f_x2", "tau_y", "x_m",
               "theta_y")

OMIT: Literal["omit"] = "omit"
"""``Target(header_L_fx=OMIT)``: the log has no ``# L_fx`` line."""


# --------------------------------------------------------------------------- the stage


def stage_matrices(stage: Mapping[str, float]) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(M, C, K)`` of the x / θ_y model, coordinates ``(x_g1, θ_y)``.

    Examples
    --------
    >>> m, c, k = stage_matrices(TABLE_I)
    >>> round(float(np.linalg.det(m)), 6)  # (M_x1 + M_x2) J_y + M_x1 M_x2 L_g2²
    0.538761
    """
    s = stage
    m = np.array([[s["M_x1"] + s["M_x2"], s["M_x2"] * s["L_g2"]],
                  [s["M_x2"] * s["L_g2"], s["J_y"] + s["M_x2"] * s["L_g2"] ** 2]])
    c = np.diag([s["C_x1"], s["C_y"]])
    k = np.diag([s["K_x1"], s["K_y"] - s["M_x2"] * s["g"] * s["L_g2"]])
    return m, c, k


@dataclass(frozen=True)
class FlexibleMode:
    """A payload on a lightly damped horizontal flexure, tied to the stage at a height.

    Parameters
    ----------
    mass_kg : float
        The payload's mass m_f, kg.
    frequency_hz : float
        The flexure's natural frequency with the stage held, Hz.
    damping_ratio : float
        Its damping ratio ζ_f.
    height_m : float
        Where it is tied to the stage (and where its weight rides), m above the CoR.
    """

    mass_kg: float = 0.3
    frequency_hz: float = 350.0
    damping_ratio: float = 0.02
    height_m: float = 0.05

    def matrices(self, stage: Mapping[str, float]) -> tuple[FloatArray, FloatArray, FloatArray]:
        """``(M, C, K)`` of the stage with the payload, coordinates ``(x_g1, θ_y, x_f)``.

        Examples
        --------
        >>> m, c, k = FlexibleMode().matrices(TABLE_I)
        >>> m.shape, bool(np.allclose(k, k.T))
        ((3, 3), True)
        """
        m2, c2, k2 = stage_matrices(stage)
        w = 2.0 * math.pi * self.frequency_hz
        kf = self.mass_kg * w**2
        cf = 2.0 * self.damping_ratio * self.mass_kg * w
        v = np.array([-1.0, -self.height_m, 1.0])
        m = np.zeros((3, 3))
        m[:2, :2] = m2
        m[2, 2] = self.mass_kg
        c = np.zeros((3, 3))
        c[:2, :2] = c2
        c += cf * np.outer(v, v)
        k = np.zeros((3, 3))
        k[:2, :2] = k2
        k += kf * np.outer(v, v)
        k[1, 1] -= self.mass_kg * stage["g"] * self.height_m
        return m, c, k


def rigid_equivalent(stage: Mapping[str, float], mode: FlexibleMode | None) -> dict[str, float]:
    """The stage as one rigid body (the payload locked to it): what a scale and CAD give.

    ``M_x2 + m_f``, the combined CoG height and the combined inertia about it; the rest
    unchanged. Without a mode, the stage itself.

    Examples
    --------
    >>> r = rigid_equivalent(TABLE_I, FlexibleMode(mass_kg=0.7, height_m=0.0))
    >>> round(r["M_x2"], 3), round(r["L_g2"], 5)
    (6.0, -0.04505)
    """
    out = {key: float(stage[key]) for key in STAGE_KEYS}
    if mode is None:
        return out
    m2, mf, h = stage["M_x2"], mode.mass_kg, mode.height_m
    mass = m2 + mf
    moment = m2 * stage["L_g2"] + mf * h
    inertia = stage["J_y"] + m2 * stage["L_g2"] ** 2 + mf * h**2  # about the CoR
    out["M_x2"] = mass
    out["L_g2"] = moment / mass
    out["J_y"] = inertia - mass * out["L_g2"] ** 2
    return out


def plant_state_space(
    stage: Mapping[str, float], mode: FlexibleMode | None = None
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(A, B, C)``: states ``(q, q̇)``, inputs ``(f_x1, f_x2, τ_y)``, outputs ``(x_m, θ_y)``.

    Examples
    --------
    >>> a, b, c = plant_state_space(UNSEEN_STAGE)
    >>> a.shape, b.shape, c.shape
    ((4, 4), (4, 3), (2, 4))
    """
    m, c, k = mode.matrices(stage) if mode is not None else stage_matrices(stage)
    n = m.shape[0]
    forces = np.zeros((n, 3))
    forces[:2, 0] = (1.0, stage["L_fx1"])
    forces[:2, 1] = (1.0, stage["L_fx2"])
    forces[:2, 2] = (0.0, 1.0)
    m_inv = np.linalg.inv(m)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-m_inv @ k, -m_inv @ c]])
    b = np.vstack([np.zeros((n, 3)), m_inv @ forces])
    out = np.zeros((2, 2 * n))
    out[0, 0], out[0, 1], out[1, 1] = 1.0, stage["L_m"], 1.0
    return a, b, out


def plant_frf(stage: Mapping[str, float], L_fx: float, frequency_hz: Any) -> NDArray[Any]:
    """The continuous G(jω) ``[output, input, f]``, inputs ``(f_x, τ_y)`` with f_x at ``L_fx``.

    ``E (M s² + C s + K)⁻¹ [[1, 0], [L_fx, 1]]`` with ``E = [[1, L_m], [0, 1]]``.

    Examples
    --------
    >>> plant_frf(TABLE_I, 0.0, [1.0, 10.0]).shape
    (2, 2, 2)
    """
    m, c, k = stage_matrices(stage)
    s = 2j * math.pi * np.asarray(frequency_hz, dtype=float)
    e = np.array([[1.0, stage["L_m"]], [0.0, 1.0]])
    b = np.array([[1.0, 0.0], [L_fx, 1.0]])
    g = np.array([e @ np.linalg.solve(m * si**2 + c * si + k, b) for si in s])
    return np.moveaxis(g, 0, -1)


def zoh(a: FloatArray, b: FloatArray, period_s: float) -> tuple[FloatArray, FloatArray]:
    """Exact zero-order-hold discretization: ``expm([[A, B], [0, 0]] T)``.

    Examples
    --------
    >>> ad, bd = zoh(np.array([[0.0]]), np.array([[1.0]]), 0.5)
    >>> float(ad[0, 0]), float(bd[0, 0])
    (1.0, 0.5)
    """
    n, m = b.shape
    aug = np.zeros((n + m, n + m))
    aug[:n, :n], aug[:n, n:] = a, b
    e = linalg.expm(aug * period_s)
    return e[:n, :n], e[:n, n:]


def zoh_frf(
    stage: Mapping[str, float], L_fx: float, frequency_hz: Any, sample_rate_hz: float,
    mode: FlexibleMode | None = None,
) -> NDArray[Any]:
    """The sampled plant ``C (zI − A_d)⁻¹ B_d`` ``[output, input, f]``, inputs ``(f_x, τ_y)``.

    f_x at ``L_fx`` (the motor columns mixed by the ratio of that height).

    Examples
    --------
    >>> zoh_frf(UNSEEN_STAGE, -0.033, [5.0], 10e3).shape
    (2, 2, 1)
    """
    a, b, c = plant_state_space(stage, mode)
    ratio = ratio_for_height(stage, L_fx)
    ad, bd = zoh(a, b, 1.0 / sample_rate_hz)
    bd2 = np.column_stack([ratio * bd[:, 0] + (1.0 - ratio) * bd[:, 1], bd[:, 2]])
    z = np.exp(2j * math.pi * np.asarray(frequency_hz, dtype=float) / sample_rate_hz)
    eye = np.eye(ad.shape[0])
    g = np.array([c @ np.linalg.solve(zi * eye - ad, bd2) for zi in z])
    return np.moveaxis(g, 0, -1)


def ratio_for_height(stage: Mapping[str, float], height_m: float) -> float:
    """The thrust ratio a that puts ``a L_fx1 + (1 − a) L_fx2`` at ``height_m``.

    Examples
    --------
    >>> round(ratio_for_height(UNSEEN_STAGE, -0.033), 6)
    0.475
    """
    return (height_m - stage["L_fx2"]) / (stage["L_fx1"] - stage["L_fx2"])


# --------------------------------------------------------------------------- the target


@dataclass(frozen=True)
class HybridSplit:
    """The complementary-filter hybrid, ``a(s) = a_low + (a_high − a_low) s/(s + ω_c)``.

    Parameters
    ----------
    a_low, a_high : float
        Thrust ratio below and above the cutoff.
    cutoff_hz : float
        ω_c / 2π, Hz.
    """

    a_low: float
    a_high: float
    cutoff_hz: float


@dataclass(frozen=True)
class Target:
    """A real-time target measuring a stage: the truth, the loop and how it logs.

    Parameters
    ----------
    stage : mapping
        The true stage (:data:`STAGE_KEYS`, SI units); default :data:`UNSEEN_STAGE`.
    L_fx : float
        The virtual height of the fixed split while measuring, m; the ratio is
        ``ratio_for_height(stage, L_fx)`` (ignored with ``hybrid``).
    hybrid : HybridSplit, optional
        Run this hybrid split instead of the fixed ratio.
    loop_rate_hz : float
        The loop's sample rate, Hz (the excitation's must match).
    delay_samples : int
        Loop samples between computing a command and applying it.
    decimation : int
        Log every this many loop samples.
    noise_x_m, noise_theta_rad : float
        RMS white noise on the x_m (m) and θ_y (rad) readings.
    quantum_x_m, quantum_theta_rad : float
        Quantization step of the readings (0: none).
    clip : (float, float, float), optional
        Amplifier limits of the applied f_x1, f_x2 (N) and τ_y (N·m).
    motor_gains : (float, float, float)
        Applied = gain × (clipped) command, per channel.
    flexible : FlexibleMode, optional
        Unmodelled dynamics: the payload on a flexure.
    bandwidth_hz : float
        Crossover of the target's own PID controllers, Hz.
    header_L_fx : float or "omit", optional
        What the ``# L_fx`` line says; default the truth (a hybrid's low-frequency height).
    x_m_unit : {"m", "um"}
        The unit x_m is logged in.
    time_since_boot_s : float, optional
        Log ``time_s`` as float32 seconds since boot, starting at this value.
    text_column : str, optional
        Name of an extra column of text (``ok`` on every row).
    loop_rate_line : bool
        Write a ``# loop_rate_hz = ...`` line.
    partial_samples : (int, int)
        Log samples of a partial period before the excitation starts and after it ends.
    """

    stage: Mapping[str, float] = field(default_factory=lambda: dict(UNSEEN_STAGE))
    L_fx: float = HEIGHT_WHILE_MEASURING
    hybrid: HybridSplit | None = None
    loop_rate_hz: float = 10e3
    delay_samples: int = 0
    decimation: int = 1
    noise_x_m: float = 0.0
    noise_theta_rad: float = 0.0
    quantum_x_m: float = 0.0
    quantum_theta_rad: float = 0.0
    clip: tuple[float, float, float] | None = None
    motor_gains: tuple[float, float, float] = (1.0, 1.0, 1.0)
    flexible: FlexibleMode | None = None
    bandwidth_hz: float = 40.0
    header_L_fx: float | Literal["omit"] | None = None
    x_m_unit: Literal["m", "um"] = "m"
    time_since_boot_s: float | None = None
    text_column: str | None = None
    loop_rate_line: bool = False
    partial_samples: tuple[int, int] = (0, 0)

    def __post_init__(self) -> None:
        missing = [key for key in STAGE_KEYS if key not in self.stage]
        if missing:
            raise ValueError(f"the stage lacks {', '.join(missing)}")
        object.__setattr__(self, "stage",
                           MappingProxyType({k: float(self.stage[k]) for k in STAGE_KEYS}))
        if self.delay_samples < 0 or self.decimation < 1:
            raise ValueError("delay_samples must be >= 0 and decimation >= 1")
        if self.x_m_unit not in ("m", "um"):
            raise ValueError(f"x_m_unit must be 'm' or 'um', got {self.x_m_unit!r}")

    def with_(self, **changes: Any) -> Target:
        """A copy with some fields changed.

        Examples
        --------
        >>> Target().with_(delay_samples=1).delay_samples
        1
        """
        return replace(self, **changes)

    @property
    def ratio(self) -> float:
        """The fixed thrust ratio a (the hybrid's ``a_low`` with a hybrid)."""
        if self.hybrid is not None:
            return self.hybrid.a_low
        return ratio_for_height(self.stage, self.L_fx)

    @property
    def true_L_fx(self) -> float:
        """The virtual height at low frequency, m: the truth of the ``# L_fx`` line."""
        a = self.ratio
        return a * self.stage["L_fx1"] + (1.0 - a) * self.stage["L_fx2"]

    def rigid_stage(self) -> dict[str, float]:
        """The stage the pipeline should find: :func:`rigid_equivalent` of the truth."""
        return rigid_equivalent(self.stage, self.flexible)


def _tustin(num: Any, den: Any, rate_hz: float) -> tuple[list[float], list[float]]:
    b, a = signal.bilinear(num, den, fs=rate_hz)
    b, a = np.atleast_1d(b) / a[0], np.atleast_1d(a) / a[0]
    return [float(v) for v in b], [float(v) for v in a]


def axis_controller(inertia: float, bandwidth_hz: float, rate_hz: float
                    ) -> tuple[list[float], list[float]]:
    """A PID with lead for a mass (or inertia) line, Tustin: ``(b, a)`` in z⁻¹.

    ``C(s) = k (1 + ω_i/s)(1 + s/ω_z)/(1 + s/ω_p)`` with ``ω_z = ω_c/3``, ``ω_p = 3 ω_c``,
    ``ω_i = ω_c/10`` and ``k = inertia ω_c²/3``: unit loop gain at ω_c on ``1/(inertia s²)``,
    about 47° of phase margin.

    Examples
    --------
    >>> b, a = axis_controller(1.0, 40.0, 10e3)
    >>> len(b), len(a), round(a[0], 12)
    (3, 3, 1.0)
    """
    wc = 2.0 * math.pi * bandwidth_hz
    wz, wp, wi = wc / 3.0, 3.0 * wc, wc / 10.0
    k = inertia * wc**2 / 3.0
    num = k * np.polymul([1.0, wi], [1.0 / wz, 1.0])
    den = np.polymul([1.0, 0.0], [1.0 / wp, 1.0])
    return _tustin(num, den, rate_hz)


class _Loop:
    """The target's loop: plant, controllers, split, delay; one :meth:`step` a sample."""

    def __init__(self, target: Target) -> None:
        t = target
        self.target = t
        dt = 1.0 / t.loop_rate_hz
        a, b, _ = plant_state_space(t.stage, t.flexible)
        self.ad, self.bd = zoh(a, b, dt)
        self.n = int(self.ad.shape[0])
        self.L_m = t.stage["L_m"]
        m, _, _ = stage_matrices(rigid_equivalent(t.stage, t.flexible))
        self.cx = axis_controller(float(m[0, 0]), t.bandwidth_hz, t.loop_rate_hz)
        self.ct = axis_controller(float(m[1, 1]), t.bandwidth_hz, t.loop_rate_hz)
        if t.hybrid is not None:
            wc = 2.0 * math.pi * t.hybrid.cutoff_hz
            self.hp: tuple[list[float], list[float]] | None = _tustin([1.0, 0.0], [1.0, wc],
                                                                      t.loop_rate_hz)
        else:
            self.hp = None
        self.gains = np.array(t.motor_gains, dtype=float)
        self.clip = None if t.clip is None else np.array(t.clip, dtype=float)

    @property
    def size(self) -> int:
        """The length of the flat state: plant, 2 + 2 controller, 1 filter, 3 a delay."""
        return self.n + 5 + 3 * self.target.delay_samples

    def step(self, z: FloatArray, r_fx: float, r_tau: float, n_x: float, n_t: float,
             linear: bool = False) -> tuple[FloatArray, tuple[float, ...]]:
        """One loop sample from flat state ``z``: the next state and what is logged."""
        t, n = self.target, self.n
        x = z[:n]
        xm = float(x[0]) + self.L_m * float(x[1]) + n_x
        th = float(x[1]) + n_t
        if not linear:
            if t.quantum_x_m > 0.0:
                xm = t.quantum_x_m * round(xm / t.quantum_x_m)
            if t.quantum_theta_rad > 0.0:
                th = t.quantum_theta_rad * round(th / t.quantum_theta_rad)
        sx1, sx2, st1, st2, sh = (float(v) for v in z[n:n + 5])
        (b0, b1, b2), (_, a1, a2) = self.cx
        e = -xm
        f_star = b0 * e + sx1
        sx1, sx2 = b1 * e - a1 * f_star + sx2, b2 * e - a2 * f_star
        (b0, b1, b2), (_, a1, a2) = self.ct
        e = -th
        tau_star = b0 * e + st1
        st1, st2 = b1 * e - a1 * tau_star + st2, b2 * e - a2 * tau_star
        f_x = f_star + r_fx
        tau = tau_star + r_tau
        if self.hp is None:
            f1 = self.target.ratio * f_x
            sh = 0.0
        else:
            assert t.hybrid is not None
            (h0, h1), (_, g1) = self.hp
            high = h0 * f_x + sh
            sh = h1 * f_x - g1 * high
            f1 = t.hybrid.a_low * f_x + (t.hybrid.a_high - t.hybrid.a_low) * high
        f2 = f_x - f1
        command = np.array([f1, f2, tau])
        d = t.delay_samples
        if d:
            queue = z[n + 5:]
            applied = queue[:3].copy()
            queue = np.concatenate([queue[3:], command])
        else:
            applied = command
            queue = z[n + 5:n + 5]
        if not linear:
            if self.clip is not None:
                applied = np.clip(applied, -self.clip, self.clip)
            applied = applied * self.gains
        x_next = self.ad @ x + self.bd @ applied
        z_next = np.concatenate([x_next, [sx1, sx2, st1, st2, sh], queue])
        return z_next, (f1, f2, tau, xm, th)

    def closed_loop_matrix(self) -> FloatArray:
        """The linear loop's state matrix (no noise, clipping, quantization or gain errors).

        Found column by column from :meth:`step` itself, so it is the loop simulated.
        """
        columns = []
        for k in range(self.size):
            e = np.zeros(self.size)
            e[k] = 1.0
            columns.append(self.step(e, 0.0, 0.0, 0.0, 0.0, linear=True)[0])
        return np.column_stack(columns)

    def run(self, r_fx: FloatArray, r_tau: FloatArray, noise_x: FloatArray,
            noise_t: FloatArray) -> FloatArray:
        """``[f_x1, f_x2, tau_y, x_m, theta_y]`` at every loop sample, from rest."""
        z = np.zeros(self.size)
        out = np.empty((5, r_fx.size))
        for k in range(r_fx.size):
            z, logged = self.step(z, float(r_fx[k]), float(r_tau[k]), float(noise_x[k]),
                                  float(noise_t[k]))
            out[:, k] = logged
        return out


def spectral_radius(target: Target) -> float:
    """The largest eigenvalue modulus of the target's linear closed loop (< 1: stable).

    Examples
    --------
    >>> spectral_radius(Target()) < 1.0
    True
    """
    return float(np.max(np.abs(np.linalg.eigvals(_Loop(target).closed_loop_matrix()))))


# --------------------------------------------------------------------------- excitation


@dataclass(frozen=True, eq=False)
class Excitation:
    """The two experiments' excitations at the loop rate, as ``stagedecouple excitation`` wrote.

    Parameters
    ----------
    sample_rate_hz : float
        Their sample rate, Hz.
    period_samples : int
        Samples a period.
    signals : ((r_fx, r_tau), (r_fx, r_tau))
        Experiment 1 and 2, each a whole number of periods.
    """

    sample_rate_hz: float
    period_samples: int
    signals: tuple[tuple[FloatArray, FloatArray], tuple[FloatArray, FloatArray]]

    def periods(self) -> int:
        """The periods each experiment plays."""
        return int(self.signals[0][0].size // self.period_samples)


def read_excitation(path: str | os.PathLike[str]) -> Excitation:
    """Read ``excitation.csv`` or ``excitation.mat`` (``time_s,experiment,r_fx,r_tau``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> text = ("# sample_rate_hz = 4.0\\n# period_samples = 2\\ntime_s,experiment,r_fx,r_tau\\n"
    ...         "0,1,1,0\\n0.25,1,-1,0\\n0,2,0,1\\n0.25,2,0,-1\\n")
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = pathlib.Path(d) / "e.csv"
    ...     _ = p.write_text(text)
    ...     e = read_excitation(p)
    >>> e.period_samples, e.signals[1][1].tolist()
    (2, [1.0, -1.0])
    """
    path = Path(path)
    meta: dict[str, float] = {}
    if path.suffix.lower() == ".mat":
        variables = loadmat(path)
        meta = {k: float(np.ravel(variables[k])[0]) for k in ("sample_rate_hz", "period_samples")}
        columns = {k: np.ravel(variables[k]).astype(float)
                   for k in ("experiment", "r_fx", "r_tau")}
    else:
        lines = path.read_text().splitlines()
        header = next(i for i, line in enumerate(lines) if not line.startswith("#"))
        for line in lines[:header]:
            key, _, value = line[1:].partition("=")
            if key.strip() in ("sample_rate_hz", "period_samples") and value:
                meta[key.strip()] = float(value)
        names = [name.strip() for name in lines[header].split(",")]
        table = np.loadtxt(lines[header + 1:], delimiter=",", ndmin=2)
        columns = {k: table[:, names.index(k)] for k in ("experiment", "r_fx", "r_tau")}
    pairs = []
    for j in (1.0, 2.0):
        rows = columns["experiment"] == j
        pairs.append((columns["r_fx"][rows].copy(), columns["r_tau"][rows].copy()))
    return Excitation(meta["sample_rate_hz"], round(meta["period_samples"]),
                      (pairs[0], pairs[1]))


# --------------------------------------------------------------------------- the log


def simulate(target: Target, excitation: Excitation, periods: int | None = None,
             seed: int = 0) -> list[dict[str, FloatArray]]:
    """Run both experiments at the loop rate: per experiment the logged signals, SI units.

    ``periods`` (default the excitation's) whole periods are played, the first period
    repeated; ``partial_samples`` adds loop samples at rest before and of the excitation
    after (``decimation`` times the log samples). Keys: ``r_fx, r_tau, f_x1, f_x2, tau_y,
    x_m, theta_y`` (the readings the controller used, noise and quantization included).

    Examples
    --------
    >>> n = 100
    >>> r = np.cos(2 * np.pi * 5 * np.arange(n) / n)
    >>> e = Excitation(10e3, n, ((r, 0 * r), (0 * r, r)))
    >>> out = simulate(Target(), e, periods=2)
    >>> out[0]["x_m"].shape
    (200,)
    """
    t = target
    if abs(excitation.sample_rate_hz - t.loop_rate_hz) > 1e-9 * t.loop_rate_hz:
        raise ValueError(f"the excitation is at {excitation.sample_rate_hz} Hz, the loop at "
                         f"{t.loop_rate_hz} Hz")
    n = excitation.period_samples
    periods = excitation.periods() if periods is None else periods
    loop = _Loop(t)
    rho = float(np.max(np.abs(np.linalg.eigvals(loop.closed_loop_matrix()))))
    if rho >= 1.0:
        raise ValueError(f"the target's loop is unstable (spectral radius {rho:.6g})")
    rng = np.random.default_rng(seed)
    before, after = (k * t.decimation for k in t.partial_samples)
    records = []
    for r_fx0, r_tau0 in excitation.signals:
        reps = periods + math.ceil(after / n)
        r_fx = np.tile(r_fx0[:n], reps)[: periods * n + after]
        r_tau = np.tile(r_tau0[:n], reps)[: periods * n + after]
        r_fx = np.concatenate([np.zeros(before), r_fx])
        r_tau = np.concatenate([np.zeros(before), r_tau])
        noise_x = rng.normal(0.0, 1.0, r_fx.size) * t.noise_x_m
        noise_t = rng.normal(0.0, 1.0, r_fx.size) * t.noise_theta_rad
        out = loop.run(r_fx, r_tau, noise_x, noise_t)
        records.append({"r_fx": r_fx, "r_tau": r_tau, "f_x1": out[0], "f_x2": out[1],
                        "tau_y": out[2], "x_m": out[3], "theta_y": out[4]})
    return records


def log_columns(target: Target, records: list[dict[str, FloatArray]]
                ) -> dict[str, NDArray[Any]]:
    """The log's columns from :func:`simulate`'s records: decimated, units and time as logged.

    Examples
    --------
    >>> rec = [{k: np.arange(4.0) for k in LOG_COLUMNS[2:]}] * 2
    >>> cols = log_columns(Target(decimation=2, x_m_unit="um"), rec)
    >>> cols["time_s"].tolist(), cols["x_m"].tolist()
    ([0.0, 0.0002, 0.0, 0.0002], [0.0, 2000000.0, 0.0, 2000000.0])
    """
    t = target
    rate = t.loop_rate_hz / t.decimation
    parts: dict[str, list[NDArray[Any]]] = {name: [] for name in LOG_COLUMNS}
    offset = 0
    for j, record in enumerate(records, start=1):
        size = record["r_fx"][:: t.decimation].size
        for name in LOG_COLUMNS[2:]:
            x = record[name][:: t.decimation]
            parts[name].append(x * 1e6 if name == "x_m" and t.x_m_unit == "um" else x)
        parts["experiment"].append(np.full(size, j))
        if t.time_since_boot_s is None:
            parts["time_s"].append(np.arange(size) / rate)
        else:
            since = t.time_since_boot_s + (offset + np.arange(size)) / rate
            parts["time_s"].append(since.astype(np.float32).astype(float))
        offset += size + round(rate)  # a second between the experiments
    return {name: np.concatenate(parts[name]) for name in LOG_COLUMNS}


def header(target: Target, period_samples: int) -> dict[str, float]:
    """The ``# key = value`` lines of the log (MAT scalars), in order.

    Examples
    --------
    >>> header(Target(decimation=2, loop_rate_line=True), 10000)
    {'sample_rate_hz': 5000.0, 'period_samples': 5000, 'L_fx': -0.033, 'loop_rate_hz': 10000.0}
    """
    t = target
    if period_samples % t.decimation:
        raise ValueError(f"decimation {t.decimation} does not divide the period of "
                         f"{period_samples} samples")
    out: dict[str, float] = {"sample_rate_hz": t.loop_rate_hz / t.decimation,
                             "period_samples": period_samples // t.decimation}
    if t.header_L_fx is None:
        out["L_fx"] = round(t.true_L_fx, 12)
    elif t.header_L_fx != OMIT:
        out["L_fx"] = float(t.header_L_fx)
    if t.loop_rate_line:
        out["loop_rate_hz"] = t.loop_rate_hz
    return out


def write_log(target: Target, path: str | os.PathLike[str],
              excitation: Excitation | str | os.PathLike[str], periods: int | None = None,
              seed: int = 0) -> Path:
    """Simulate the target playing ``excitation`` and write its log (``.mat``: MATLAB, else CSV).

    Parameters
    ----------
    target : Target
        The stage, loop and logging.
    path : str or os.PathLike
        The log file to write.
    excitation : Excitation or path
        The excitation, or ``excitation.csv`` / ``.mat`` written by ``stagedecouple
        excitation``.
    periods : int, optional
        Periods each experiment plays; default the excitation's.
    seed : int
        Seed of the sensor noise.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> n = 100
    >>> r = np.cos(2 * np.pi * 5 * np.arange(n) / n)
    >>> e = Excitation(10e3, n, ((r, 0 * r), (0 * r, r)))
    >>> with tempfile.TemporaryDirectory() as d:
    ...     p = write_log(Target(), pathlib.Path(d) / "log.csv", e, periods=2)
    ...     p.read_text().splitlines()[2]
    '# L_fx = -0.033'
    """
    exc = excitation if isinstance(excitation, Excitation) else read_excitation(excitation)
    records = simulate(target, exc, periods, seed)
    meta = header(target, exc.period_samples)
    columns = log_columns(target, records)
    path = Path(path)
    names = list(LOG_COLUMNS)
    if path.suffix.lower() == ".mat":
        data: dict[str, Any] = {k: float(v) for k, v in meta.items()}
        data.update(columns)
        if target.text_column:
            data[target.text_column] = np.array(["ok"] * columns["time_s"].size)
        savemat(path, data, oned_as="column")
        return path
    lines = [f"# {key} = {value!r}" for key, value in meta.items()]
    lines.append(f"# realistic target: {describe(target)}")
    texts = [[str(int(v)) if name == "experiment" else repr(float(v)) for v in columns[name]]
             for name in names]
    if target.text_column:
        names.append(target.text_column)
        texts.append(["ok"] * columns["time_s"].size)
    lines.append(",".join(names))
    lines.extend(",".join(cells) for cells in zip(*texts, strict=True))
    path.write_text("\n".join(lines) + "\n")
    return path


def describe(target: Target) -> str:
    """One line saying what is not the default about a target (for the log's comment).

    Examples
    --------
    >>> describe(Target(delay_samples=1))
    'delay_samples 1'
    """
    base = Target()
    changed = [f"{name} {getattr(target, name)!r}".replace("=", ":")
               for name in Target.__dataclass_fields__
               if name != "stage" and getattr(target, name) != getattr(base, name)]
    return ", ".join(changed) or "clean"


def stage_toml(stage: Mapping[str, float]) -> str:
    """A stagedecouple stage file's text (``[stage]``, every key).

    Examples
    --------
    >>> stage_toml(TABLE_I).splitlines()[:2]
    ['[stage]', 'M_x1 = 0.077']
    """
    return "\n".join(["[stage]", *(f"{k} = {float(stage[k])!r}" for k in STAGE_KEYS)]) + "\n"


def true_stage_file(target: Target, path: str | os.PathLike[str]) -> Path:
    """Write the true stage (its rigid equivalent with a flexible mode) as a stage file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     text = true_stage_file(Target(), pathlib.Path(d) / "t.toml").read_text()
    >>> "L_fx2 = -0.09" in text
    True
    """
    path = Path(path)
    path.write_text(stage_toml(target.rigid_stage()))
    return path


def known_stage_file(target: Target, path: str | os.PathLike[str]) -> Path:
    """Write what is known before the fit: Table I with the true M_x2, g, L_fx1, L_fx2.

    The start of a fit tens of percent from the truth (as tests/test_cli_identify.py does).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     text = known_stage_file(Target(), pathlib.Path(d) / "k.toml").read_text()
    >>> "M_x2 = 7.1" in text and "K_y = 1200.0" in text
    True
    """
    truth = target.rigid_stage()
    known = dict(TABLE_I)
    for key in ("M_x2", "g", "L_fx1", "L_fx2"):
        known[key] = truth[key]
    path = Path(path)
    path.write_text(stage_toml(known))
    return path
