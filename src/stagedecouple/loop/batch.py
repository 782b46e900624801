"""The batched engine: N closed-loop designs built, sampled and simulated as stacked arrays.

The one-at-a-time path (:func:`stagedecouple.loop.closed.closed_loop`, then
:func:`stagedecouple.loop.timeresp.step_responses`) costs about a millisecond of
Python per design to *build* a loop. Here every step is an operation on
arrays with a leading design axis, so 10,000 designs cost little more than
one:

1. plant matrices ``[N, 4, 4]`` … from the stage arrays (the same formulas as
   :mod:`stagedecouple.model.plant`);
2. the two PID controllers of Fig. 9 in closed form (the formulas of
   :func:`stagedecouple.loop.design.design_pid` on the nominal axis models of
   :func:`stagedecouple.loop.design.nominal_axis_models`);
3. the force split of the drive (fixed height, hybrid of Fig. 7(d) of any
   filter order, exact), in controllable canonical form as
   :func:`scipy.signal.tf2ss` builds it;
4. the sampled loop (controllers and split by Tustin, plant by zero-order
   hold, batched :func:`scipy.linalg.expm` and :func:`numpy.linalg.solve`),
   or the continuous loop sampled exactly;
5. the step test by the block recursion of
   :func:`stagedecouple.loop.timeresp.output_response`, and its metrics.

The tests check it against the one-at-a-time path to 1e-9 relative.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import NDArray
from scipy import linalg

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import LOOP_OUTPUTS
from stagedecouple.loop.timeresp import SETTLING_BAND, output_response
from stagedecouple.model.parameters import StageParameters, parameter_names

Array = NDArray[np.float64]
DriveKind = Literal["fixed", "hybrid", "exact"]

METRICS = (
    "stable",
    "peak_theta_error_urad",
    "x_final_um",
    "x_overshoot_percent",
    "settling_time_s",
    "peak_force_n",
    "peak_g21_rad_per_n",
)
"""The metrics :func:`evaluate` can compute (``peak_force_n`` is max(|f_x1|, |f_x2|))."""


@dataclass(frozen=True)
class Designs:
    """N closed-loop designs of one drive kind, as arrays of length N.

    ``stage`` holds every :class:`~stagedecouple.model.parameters.StageParameters`
    field; ``low`` is the fixed height (or the hybrid's low height), ``high``
    the hybrid's high height, both in metres and already resolved (no
    "cog"); ``cutoff_hz`` the hybrid's cutoff; ``pole_hz`` the closed-loop
    pole frequency of the controllers, which are designed on each design's own
    stage. The exact drive is built on each design's own stage.
    """

    stage: Mapping[str, Array]
    kind: DriveKind
    low: Array
    high: Array
    cutoff_hz: Array
    pole_hz: Array
    filter_order: int = 1

    def __post_init__(self) -> None:
        missing = sorted(set(parameter_names()) - set(self.stage))
        if missing:
            raise InputError(f"designs: missing stage parameter {missing[0]!r}")
        if self.kind not in ("fixed", "hybrid", "exact"):
            raise InputError(f"designs: unknown drive kind {self.kind!r}")
        sizes = {np.shape(v) for v in (*self.stage.values(), self.low, self.high,
                                      self.cutoff_hz, self.pole_hz)}
        if len(sizes) != 1 or len(next(iter(sizes))) != 1:
            raise InputError(f"designs: every array must be 1-D of one length, got {sizes}")

    @property
    def n(self) -> int:
        """The number of designs."""
        return int(self.pole_hz.shape[0])

    def select(self, index: slice | NDArray[np.int64]) -> Designs:
        """A subset of the designs (a chunk)."""
        return Designs(
            {k: v[index] for k, v in self.stage.items()}, self.kind, self.low[index],
            self.high[index], self.cutoff_hz[index], self.pole_hz[index], self.filter_order,
        )


def designs_from(
    stages: Sequence[StageParameters], drives: Sequence[Drive], pole_hz: float | Sequence[float]
) -> Designs:
    """Designs from one-at-a-time objects (each drive resolved on its own stage).

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [Hybrid(), Hybrid(cutoff_hz=16.0)], 20.0)
    >>> d.kind, d.n, np.round(d.cutoff_hz, 2)
    ('hybrid', 2, array([13.44, 16.  ]))
    """
    if len(stages) != len(drives):
        raise InputError("designs_from: one stage per drive")
    poles = np.broadcast_to(np.asarray(pole_hz, dtype=float), (len(drives),)).copy()
    resolved = [d.resolved(p) for d, p in zip(drives, stages, strict=True)]
    kinds = {type(d) for d in resolved}
    if len(kinds) != 1:
        raise InputError("designs_from: all drives must be of one kind")
    stage = {k: np.array([getattr(p, k) for p in stages]) for k in parameter_names()}
    zeros = np.zeros(len(drives))
    first = resolved[0]
    if isinstance(first, FixedHeight):
        low = np.array([float(d.height) for d in resolved if isinstance(d, FixedHeight)])
        return Designs(stage, "fixed", low, zeros, zeros + 1.0, poles)
    if isinstance(first, Hybrid):
        hybrids = [d for d in resolved if isinstance(d, Hybrid)]
        orders = {d.filter_order for d in hybrids}
        if len(orders) != 1:
            raise InputError("designs_from: all hybrids must have one filter order")
        return Designs(
            stage, "hybrid", np.array([float(d.low) for d in hybrids]),
            np.array([float(d.high) for d in hybrids]),
            np.array([d.cutoff(p) for d, p in zip(hybrids, stages, strict=True)]), poles,
            orders.pop(),
        )
    if isinstance(first, ExactDecoupling):
        for d, p in zip(resolved, stages, strict=True):
            if isinstance(d, ExactDecoupling) and d.model != p:
                raise InputError("designs_from: the engine builds the exact drive on each "
                                 "design's own stage")
        return Designs(stage, "exact", zeros, zeros, zeros + 1.0, poles)
    raise InputError(f"designs_from: unsupported drive {first!r}")


@dataclass(frozen=True)
class Batch:
    """Stacked systems ``[N, …]``; ``dt`` is None in continuous time."""

    A: Array
    B: Array
    C: Array
    D: Array
    dt: float | None = None


def _companion(den: Array) -> Array:
    """Controllable canonical A of monic denominators ``[N, n+1]`` (scipy's tf2ss layout)."""
    n_sys, order = den.shape[0], den.shape[1] - 1
    a = np.zeros((n_sys, order, order))
    a[:, 0, :] = -den[:, 1:]
    a[:, 1:, :-1] = np.eye(order - 1)
    return a


def _tf(num: Array, den: Array) -> Batch:
    """Realize biproper or strictly proper ``num/den`` (``[N, n+1]``, den monic) like tf2ss."""
    n_sys, order = den.shape[0], den.shape[1] - 1
    d = num[:, :1]
    b = np.zeros((n_sys, order, 1))
    b[:, 0, 0] = 1.0
    c = (num[:, 1:] - d * den[:, 1:])[:, None, :]
    return Batch(_companion(den), b, c, d[:, :, None])


def plant_batch(stage: Mapping[str, Array]) -> Batch:
    """The plant of :func:`stagedecouple.model.plant.plant_state_space` for N stages."""
    m1, m2, lg = stage["M_x1"], stage["M_x2"], stage["L_g2"]
    n = m1.shape[0]
    m11, m12, m22 = m1 + m2, m2 * lg, stage["J_y"] + m2 * lg**2
    det = m11 * m22 - m12**2
    minv = np.stack([np.stack([m22, -m12], -1), np.stack([-m12, m11], -1)], -2) / det[:, None, None]
    k = np.zeros((n, 2, 2))
    k[:, 0, 0] = stage["K_x1"]
    k[:, 1, 1] = stage["K_y"] - m2 * stage["g"] * lg
    c = np.zeros((n, 2, 2))
    c[:, 0, 0] = stage["C_x1"]
    c[:, 1, 1] = stage["C_y"]
    bq = np.zeros((n, 2, 3))
    bq[:, 0, :2] = 1.0
    bq[:, 1, 0], bq[:, 1, 1], bq[:, 1, 2] = stage["L_fx1"], stage["L_fx2"], 1.0
    a = np.zeros((n, 4, 4))
    a[:, :2, 2:] = np.eye(2)
    a[:, 2:, :2] = -minv @ k
    a[:, 2:, 2:] = -minv @ c
    b = np.zeros((n, 4, 3))
    b[:, 2:, :] = minv @ bq
    cc = np.zeros((n, 2, 4))
    cc[:, 0, 0], cc[:, 0, 1], cc[:, 1, 1] = 1.0, stage["L_m"], 1.0
    return Batch(a, b, cc, np.zeros((n, 2, 3)))


def pid_polynomials(
    m: Array, c: Array, k: Array, pole_hz: Array
) -> tuple[Array, Array]:
    """Numerators ``[b2, b1, b0]`` and denominators ``[1, a1, 0]`` placing 4 poles at −2π f.

    The closed form of :func:`stagedecouple.loop.design.design_pid` for ``1/(m s² + c s + k)``:
    ``a1 = 4ω − c/m``, ``b2 = 6 m ω² − k − c a1``, ``b1 = 4 m ω³ − k a1``, ``b0 = m ω⁴``.

    Examples
    --------
    >>> num, den = pid_polynomials(np.array([1.0]), np.array([0.0]), np.array([0.0]),
    ...                            np.array([1 / (2 * np.pi)]))
    >>> num, den
    (array([[6., 4., 1.]]), array([[1., 4., 0.]]))
    """
    w = 2.0 * np.pi * pole_hz
    a1 = 4.0 * w - c / m
    num = np.stack([6.0 * m * w**2 - k - c * a1, 4.0 * m * w**3 - k * a1, m * w**4], -1)
    den = np.stack([np.ones_like(a1), a1, np.zeros_like(a1)], -1)
    return num, den


def _split_batch(d: Designs) -> Batch:
    """The force split ``f_x* → (f_x1*, f_x2*)`` of each design."""
    s = d.stage
    span = s["L_fx1"] - s["L_fx2"]
    n = d.n
    if d.kind == "fixed":
        a = (d.low - s["L_fx2"]) / span
        return Batch(np.zeros((n, 0, 0)), np.zeros((n, 0, 1)), np.zeros((n, 2, 0)),
                     np.stack([a, 1.0 - a], -1)[:, :, None])
    if d.kind == "hybrid":
        order = d.filter_order
        split_power = (order + 1) // 2
        w = 2.0 * np.pi * d.cutoff_hz
        den = np.stack([math.comb(order, j) * w ** (order - j) for j in range(order, -1, -1)], -1)
        num = den.copy()
        num[:, order - split_power + 1:] = 0.0
        hp = _tf(num, den)
        a_r = (d.low - s["L_fx2"]) / span
        gain = (d.high - s["L_fx2"]) / span - a_r
        c = np.concatenate([gain[:, None, None] * hp.C, -gain[:, None, None] * hp.C], axis=1)
        top = a_r + gain * hp.D[:, 0, 0]
        return Batch(hp.A, hp.B, c, np.stack([top, 1.0 - top], -1)[:, :, None])
    mt = s["M_x1"] + s["M_x2"]
    num = np.stack([s["M_x2"] * s["L_g2"] / mt, np.zeros(n), np.zeros(n)], -1)
    den = np.stack([np.ones(n), s["C_x1"] / mt, s["K_x1"] / mt], -1)
    h = _tf(num, den)
    a0 = (h.D[:, 0, 0] - s["L_fx2"]) / span
    c = np.concatenate([h.C, -h.C], axis=1) / span[:, None, None]
    return Batch(h.A, h.B, c, np.stack([a0, 1.0 - a0], -1)[:, :, None])


def controller_batch(d: Designs) -> Batch:
    """``K: (e_x, e_θ) → (f_x1, f_x2, τ_y)``: c1 and the split beside c2, for every design."""
    s = d.stage
    mt = s["M_x1"] + s["M_x2"]
    j_hf = s["J_y"] + s["M_x1"] * s["M_x2"] / mt * s["L_g2"] ** 2
    k_pitch = s["K_y"] - s["M_x2"] * s["g"] * s["L_g2"]
    c1 = _tf(*pid_polynomials(mt, s["C_x1"], s["K_x1"], d.pole_hz))
    c2 = _tf(*pid_polynomials(j_hf, s["C_y"], k_pitch, d.pole_hz))
    sp = _split_batch(d)
    n, n1, ns, n2 = d.n, 2, sp.A.shape[1], 2
    size = n1 + ns + n2
    a = np.zeros((n, size, size))
    a[:, :n1, :n1] = c1.A
    a[:, n1:n1 + ns, :n1] = sp.B @ c1.C
    a[:, n1:n1 + ns, n1:n1 + ns] = sp.A
    a[:, n1 + ns:, n1 + ns:] = c2.A
    b = np.zeros((n, size, 2))
    b[:, :n1, 0] = c1.B[:, :, 0]
    b[:, n1:n1 + ns, 0] = sp.B[:, :, 0] * c1.D[:, 0, :]
    b[:, n1 + ns:, 1] = c2.B[:, :, 0]
    c = np.zeros((n, 3, size))
    c[:, :2, :n1] = sp.D @ c1.C
    c[:, :2, n1:n1 + ns] = sp.C
    c[:, 2, n1 + ns:] = c2.C[:, 0, :]
    dd = np.zeros((n, 3, 2))
    dd[:, :2, 0] = sp.D[:, :, 0] * c1.D[:, 0, :]
    dd[:, 2, 1] = c2.D[:, 0, 0]
    return Batch(a, b, c, dd)


def zoh(system: Batch, dt: float) -> Batch:
    """Zero-order-hold sampling of every system (batched :func:`scipy.linalg.expm`)."""
    n_sys, n, m = system.B.shape
    aug = np.zeros((n_sys, n + m, n + m))
    aug[:, :n, :n] = system.A * dt
    aug[:, :n, n:] = system.B * dt
    e = linalg.expm(aug)
    return Batch(e[:, :n, :n], e[:, :n, n:], system.C, system.D, dt)


def tustin(system: Batch, dt: float) -> Batch:
    """Tustin (bilinear) sampling, as :func:`scipy.signal.cont2discrete` with ``"bilinear"``."""
    n = system.A.shape[1]
    eye = np.eye(n)
    ima = eye - 0.5 * dt * system.A
    ad = np.asarray(np.linalg.solve(ima, eye + 0.5 * dt * system.A), dtype=np.float64)
    bd = np.asarray(np.linalg.solve(ima, dt * system.B), dtype=np.float64)
    cd = np.swapaxes(np.linalg.solve(np.swapaxes(ima, 1, 2), np.swapaxes(system.C, 1, 2)), 1, 2)
    dd = system.D + 0.5 * system.C @ bd
    return Batch(ad, bd, cd, dd, dt)


def close_batch(plant: Batch, k: Batch) -> Batch:
    """The loops of :func:`~stagedecouple.loop.closed.closed_loop` (inputs x*, θ_y*)."""
    ap, bp, cp = plant.A, plant.B, plant.C
    ak, bk, ck, dk = k.A, k.B, k.C, k.D
    n_sys, np_, nk = ap.shape[0], ap.shape[1], ak.shape[1]
    a = np.zeros((n_sys, np_ + nk, np_ + nk))
    a[:, :np_, :np_] = ap - bp @ dk @ cp
    a[:, :np_, np_:] = bp @ ck
    a[:, np_:, :np_] = -bk @ cp
    a[:, np_:, np_:] = ak
    b = np.concatenate([bp @ dk, bk], axis=1)
    c = np.zeros((n_sys, 7, np_ + nk))
    c[:, :2, :np_] = cp
    c[:, 2:5, :np_] = -dk @ cp
    c[:, 2:5, np_:] = ck
    c[:, 5:, :np_] = -cp
    d = np.concatenate([np.zeros((n_sys, 2, 2)), dk, np.broadcast_to(np.eye(2), (n_sys, 2, 2))],
                       axis=1)
    return Batch(a, b, c, d, plant.dt)


def closed_loops(designs: Designs, sample_rate_hz: float | None = 10e3) -> Batch:
    """The closed loops of all designs, sampled at ``sample_rate_hz`` or continuous (None).

    Examples
    --------
    >>> d = designs_from([StageParameters()], [FixedHeight("cor")], 20.0)
    >>> closed_loops(d).A.shape
    (1, 8, 8)
    """
    plant = plant_batch(designs.stage)
    k = controller_batch(designs)
    if sample_rate_hz is not None:
        dt = 1.0 / sample_rate_hz
        plant, k = zoh(plant, dt), tustin(k, dt)
    return close_batch(plant, k)


def stable(loops: Batch) -> NDArray[np.bool_]:
    """Which loops are stable (eigenvalues in the left half-plane, or inside the unit circle)."""
    poles = np.linalg.eigvals(loops.A)
    inside = poles.real < 0.0 if loops.dt is None else np.abs(poles) < 1.0
    return np.asarray(np.all(inside, axis=1), dtype=bool)


def step_signals(
    loops: Batch,
    step_m: float,
    duration_s: float,
    output_rate_hz: float = 10e3,
    outputs: Sequence[str] = LOOP_OUTPUTS,
) -> tuple[Array, dict[str, Array], NDArray[np.bool_]]:
    """Time, the named outputs ``{name: [N, K]}`` of the step test, and stability.

    Unstable loops are not simulated; their signals are NaN.
    """
    rows = [LOOP_OUTPUTS.index(name) for name in outputs]
    reference = np.array([step_m, 0.0])
    dt = loops.dt if loops.dt is not None else 1.0 / output_rate_hz
    n_samples = round(duration_s / dt) + 1
    ok = stable(loops)
    if loops.dt is not None:
        phi, gamma = loops.A.copy(), loops.B @ reference
    else:
        n = loops.A.shape[1]
        aug = np.zeros((loops.A.shape[0], n + 1, n + 1))
        aug[:, :n, :n] = loops.A * dt
        aug[:, :n, n] = (loops.B @ reference) * dt
        e = linalg.expm(aug)
        phi, gamma = e[:, :n, :n], e[:, :n, n]
    phi[~ok] = 0.0
    gamma[~ok] = 0.0
    y = output_response(phi, gamma, loops.C[:, rows], (loops.D @ reference)[:, rows], n_samples)
    y[~ok] = np.nan
    time_s = np.arange(n_samples, dtype=np.float64) * dt
    return time_s, {name: y[:, i] for i, name in enumerate(outputs)}, ok


_STEP_OUTPUTS = ("x_m", "f_x1", "f_x2", "e_theta")


def step_metrics(
    time_s: Array, signals: Mapping[str, Array], ok: NDArray[np.bool_], step_m: float
) -> dict[str, Array]:
    """The metrics of :func:`~stagedecouple.loop.timeresp.step_metrics`, for all designs."""
    x = signals["x_m"]
    ratio = x / step_m
    outside = np.abs(ratio - 1.0) > SETTLING_BAND
    last = outside.shape[1] - 1 - np.argmax(outside[:, ::-1], axis=1)  # last sample outside
    settled = np.where(outside.any(axis=1), time_s[np.minimum(last + 1, time_s.size - 1)],
                       time_s[0])
    settled = np.where(outside[:, -1] | ~ok, np.nan, settled)
    forces = np.maximum(np.max(np.abs(signals["f_x1"]), axis=1),
                        np.max(np.abs(signals["f_x2"]), axis=1))
    with np.errstate(invalid="ignore"):
        return {
            "stable": ok.astype(float),
            "peak_theta_error_urad": np.max(np.abs(signals["e_theta"]), axis=1) * 1e6,
            "x_final_um": x[:, -1] * 1e6,
            "x_overshoot_percent": np.maximum(0.0, (np.max(ratio, axis=1) - 1.0) * 100.0),
            "settling_time_s": settled,
            "peak_force_n": forces,
        }


def peak_g21(designs: Designs, band_hz: tuple[float, float] = (1.0, 1000.0),
             points: int = 200) -> Array:
    """max |g21(j2πf)| over a log grid of the band, rad/N, for every design (continuous model).

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [FixedHeight("cor"), FixedHeight("cog")], 20.0)
    >>> bool(peak_g21(d)[0] > 0)
    True
    """
    f = np.geomspace(band_hz[0], band_hz[1], points)
    s = 2j * np.pi * f
    plant = plant_batch(designs.stage)
    pencil = s[None, :, None, None] * np.eye(4) - plant.A[:, None]
    rhs = np.broadcast_to(plant.B[:, None], (designs.n, f.size, 4, 3))
    resolvent = np.linalg.solve(pencil, rhs)
    p = plant.C[:, None] @ resolvent  # [N, F, 2, 3]
    split = _split_batch(designs)
    if split.A.shape[1]:
        ns = split.A.shape[1]
        pen = s[None, :, None, None] * np.eye(ns) - split.A[:, None]
        sol = np.linalg.solve(pen, np.broadcast_to(split.B[:, None], (designs.n, f.size, ns, 1)))
        sr = split.C[:, None] @ sol + split.D[:, None]
    else:
        sr = np.broadcast_to(split.D[:, None], (designs.n, f.size, 2, 1))
    g21 = p[:, :, 1, 0] * sr[:, :, 0, 0] + p[:, :, 1, 1] * sr[:, :, 1, 0]
    return np.asarray(np.max(np.abs(g21), axis=1), dtype=float)


def evaluate(
    designs: Designs,
    metrics: Sequence[str] = ("peak_theta_error_urad",),
    step_m: float = 100e-6,
    duration_s: float = 0.4,
    sample_rate_hz: float | None = 10e3,
    band_hz: tuple[float, float] = (1.0, 1000.0),
) -> dict[str, Array]:
    """The requested metrics of every design, as arrays of length N (``stable`` always).

    Examples
    --------
    >>> d = designs_from([StageParameters()] * 2, [Hybrid(), Hybrid(cutoff_hz=16.0)], 20.0)
    >>> np.round(evaluate(d)["peak_theta_error_urad"], 1)
    array([15.1, 19.5])
    """
    unknown = sorted(set(metrics) - set(METRICS))
    if unknown:
        raise InputError(f"unknown metric {unknown[0]!r}; choose from {', '.join(METRICS)}")
    out: dict[str, Array] = {}
    step_keys = set(metrics) - {"peak_g21_rad_per_n"}
    loops = closed_loops(designs, sample_rate_hz)
    if step_keys:
        t, signals, ok = step_signals(loops, step_m, duration_s, outputs=_STEP_OUTPUTS)
        all_metrics = step_metrics(t, signals, ok, step_m)
        out["stable"] = all_metrics["stable"]
        for key in metrics:
            if key in all_metrics:
                out[key] = all_metrics[key]
    else:
        out["stable"] = stable(loops).astype(float)
    if "peak_g21_rad_per_n" in metrics:
        out["peak_g21_rad_per_n"] = peak_g21(designs, band_hz)
    return out
