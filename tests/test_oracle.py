"""The library against an independent oracle: the paper's equations and python-control.

Nothing of the oracle comes from the library's internals. It is built from

* the closed forms eqs. (3)–(7) of the paper, written out below (with the two typos of the
  text corrected: eq. (4) is θ_y/f_x and eq. (5) is x_m/τ_y, both over D(s));
* the linearized Lagrange model of Sec. III, ``M q̈ + C q̇ + K q = B u``, ``y = E q``, in a
  state-space realization of its own (generalized momenta, not velocities) that is checked
  against eqs. (3)–(7) here;
* the thrust distribution of eqs. (1)–(2) and the hybrid of Fig. 7, ``a(s) = a_r + (a_g −
  a_r) f_h(s)``, with the order-n complementary high-pass of the binomial split of
  ``(s + ω_c)^n`` (the s^k with k ≥ ⌈n/2⌉ go to the high-pass), and a cutoff that defaults
  to the break frequency of g21, found here by root finding on |g21_CoR| = |g21_CoG|;
* the exact drive, whose height zeroes the numerator of eq. (4);
* the loop of Fig. 9 assembled by :func:`control.interconnect`, sampled by
  :func:`control.sample_system` (controllers and split by Tustin, plant by ZOH) and
  simulated by :func:`control.forced_response`.

The only things taken from the library are its public results and the controllers ``c1``,
``c2`` of :func:`design_axis_controllers` (the design is not what is checked here; the loop
is). Stages are random but valid: every parameter of Table I scaled by ×0.5 … ×2 (heights
by ±50 %), derandomized so that CI sees the same examples on every run.

One disagreement was found (see ``DISAGREEMENTS`` below): the sampled loop with a dynamic
split missed the oracle by more than 1e-9 on some stages, because the library discretized the
whole controller block by one Tustin map. It now discretizes part by part, and the two stages
are checked against a 40-digit reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st
from scipy.optimize import brentq, linear_sum_assignment

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.loop.batch import designs_from, evaluate
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.timeresp import loop_step_response
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

# --------------------------------------------------------------------------- settings

QUICK = 25
"""Hypothesis examples of a quick (frequency-domain) property."""
QUICK_LOOP = 10
"""Hypothesis examples of a quick closed-loop property (each builds and simulates loops)."""
SLOW = 100
"""Hypothesis examples of the same frequency-domain properties, marked slow."""
SLOW_LOOP = 40
"""Hypothesis examples of the same closed-loop properties, marked slow."""
QUICK_BATCH = 5
"""Hypothesis examples of a batch of up to 6 designs (each design is an oracle loop)."""
SLOW_BATCH = 15
"""Hypothesis examples of a batch of up to 12 designs, marked slow."""


def _settings(examples: int) -> settings:
    return settings(
        max_examples=examples, deadline=None, derandomize=True, database=None,
        suppress_health_check=[HealthCheck.too_slow, HealthCheck.filter_too_much],
    )


STEP_M = 100e-6
"""The 100 µm x step of Sec. V-B."""
SAMPLE_RATE_HZ = 10e3
"""The sampled loop's rate, and the output grid of the continuous step."""
DURATION_S = 0.4
FREQS = np.logspace(-1.0, 4.0, 60)
"""Hz, for the frequency-domain comparisons."""

# --------------------------------------------------------------------------- random stages

DEFAULT = StageParameters()
_SCALED = ("M_x1", "C_x1", "K_x1", "M_x2", "J_y", "C_y", "K_y", "g")
_HEIGHTS = ("L_m", "L_g2", "L_fx1", "L_fx2")


def reals(low: float, high: float) -> st.SearchStrategy[float]:
    """Floats in [low, high], without subnormals (a height of 1e-310 m is not a stage)."""
    return st.floats(low, high, allow_subnormal=False)


@st.composite
def stages(draw: st.DrawFn) -> StageParameters:
    """A valid stage: Table I with every value ×0.5 … ×2 and every height ±50 %."""
    values = {name: getattr(DEFAULT, name) * draw(reals(0.5, 2.0)) for name in _SCALED}
    values |= {name: getattr(DEFAULT, name) * draw(reals(0.5, 1.5)) for name in _HEIGHTS}
    assume(values["L_fx1"] != values["L_fx2"])
    assume(values["K_y"] - values["M_x2"] * values["g"] * values["L_g2"] > 0.0)
    return StageParameters(**values)


heights = st.one_of(st.sampled_from(["cor", "cog"]), reals(-0.1, 0.05))
"""A virtual actuation height: a named point or metres."""

fixed_drives = st.builds(FixedHeight, heights)


@st.composite
def hybrid_drives(draw: st.DrawFn, order: int | None = None, form: str | None = None) -> Hybrid:
    """A hybrid of any order and form, with a given cutoff or the break frequency."""
    return Hybrid(
        low=draw(st.one_of(st.just("cor"), reals(-0.02, 0.02))),
        high=draw(st.one_of(st.just("cog"), reals(-0.09, -0.02))),
        cutoff_hz=draw(st.one_of(st.none(), reals(2.0, 80.0))),
        form=draw(st.sampled_from(["c", "d"])) if form is None else form,
        filter_order=draw(st.integers(1, 4)) if order is None else order,
    )


drives = st.one_of(fixed_drives, hybrid_drives(), st.just(ExactDecoupling()))
pole_frequencies = reals(12.0, 30.0)


# --------------------------------------------------------------------------- the oracle: plant


def closed_forms(p: StageParameters, L_fx: float) -> dict[str, list[float]]:
    """Numerators g11, g21, g12, g22 and the denominator D of eqs. (3)–(7), highest power first."""
    M1, C1, K1, M2 = p.M_x1, p.C_x1, p.K_x1, p.M_x2
    J, Cy, Ky, Lm, Lg, g = p.J_y, p.C_y, p.K_y, p.L_m, p.L_g2, p.g
    Lf = L_fx
    return {
        "g11": [J + Lf * Lm * M1 - (Lf - Lg) * (Lg - Lm) * M2,            # eq. (3)
                Cy + Lf * Lm * C1,
                Ky + Lf * Lm * K1 - Lg * M2 * g],
        "g21": [Lf * M1 + (Lf - Lg) * M2, Lf * C1, Lf * K1],              # eq. (4)
        "g12": [Lm * M1 + (Lm - Lg) * M2, Lm * C1, Lm * K1],              # eq. (5)
        "g22": [M1 + M2, C1, K1],                                         # eq. (6)
        "D": [(M1 + M2) * J + M1 * M2 * Lg**2,                            # eq. (7)
              (M1 + M2) * Cy + (J + M2 * Lg**2) * C1,
              (J + M2 * Lg**2) * K1 + (M1 + M2) * (Ky - M2 * Lg * g) + Cy * C1,
              Cy * K1 + C1 * (Ky - Lg * M2 * g),
              K1 * (Ky - Lg * M2 * g)],
    }


def closed_form_tf(p: StageParameters, L_fx: float) -> Any:
    """Eqs. (3)–(7) as a 2×2 :func:`control.tf`, inputs (f_x at L_fx, τ_y), outputs (x_m, θ_y)."""
    cf = closed_forms(p, L_fx)
    return control.tf([[cf["g11"], cf["g12"]], [cf["g21"], cf["g22"]]], [[cf["D"]] * 2] * 2)


def polynomial_bound(coeffs: list[float], s: np.ndarray) -> np.ndarray:
    """Σ |c_k| |s|^k: the scale of the rounding error of evaluating a polynomial at s."""
    return np.asarray(np.polyval(np.abs(coeffs), np.abs(s)), dtype=float)


def oracle_plant(p: StageParameters) -> Any:
    """The Lagrange model of Sec. III as a :class:`control.StateSpace`, states (q, M q̇).

    With the generalized momenta ``π = M q̇``: ``q̇ = M⁻¹ π``, ``π̇ = −K q − C M⁻¹ π + B u``.
    ``q = (x_g1, θ_y)``; a force at height h acts on q as ``(1, h)``; ``x_m = x_g1 + L_m θ_y``.
    """
    mass = np.array([[p.M_x1 + p.M_x2, p.M_x2 * p.L_g2],
                     [p.M_x2 * p.L_g2, p.J_y + p.M_x2 * p.L_g2**2]])
    damp = np.diag([p.C_x1, p.C_y])
    stiff = np.diag([p.K_x1, p.K_y - p.M_x2 * p.g * p.L_g2])
    forces = np.array([[1.0, 1.0, 0.0], [p.L_fx1, p.L_fx2, 1.0]])  # (f_x1, f_x2, τ_y) on q
    m_inv = np.linalg.inv(mass)
    a = np.block([[np.zeros((2, 2)), m_inv], [-stiff, -damp @ m_inv]])
    b = np.vstack([np.zeros((2, 3)), forces])
    c = np.hstack([np.array([[1.0, p.L_m], [0.0, 1.0]]), np.zeros((2, 2))])
    return control.ss(a, b, c, np.zeros((2, 3)), inputs=["f_x1", "f_x2", "tau_y"],
                      outputs=["x_m", "theta_y"], name="plant")


# --------------------------------------------------------------------------- the oracle: drives


def height_of(p: StageParameters, height: float | str) -> float:
    """'cor' is the CoR (0), 'cog' the CoG (L_g2), a number is metres above the CoR."""
    return {"cor": 0.0, "cog": p.L_g2}[height] if isinstance(height, str) else float(height)


def ratio_of(p: StageParameters, height: float) -> float:
    """Eq. (2) solved for a: ``L_fx = a L_fx1 + (1 − a) L_fx2``."""
    return (height - p.L_fx2) / (p.L_fx1 - p.L_fx2)


def oracle_break_frequency(p: StageParameters) -> float:
    """Hz where |g21| under the CoR drive equals |g21| under the CoG drive (eq. 4, Fig. 6)."""
    cor, cog = closed_forms(p, 0.0)["g21"], closed_forms(p, p.L_g2)["g21"]

    def gap(log_f: float) -> float:
        s = 2j * np.pi * 10.0**log_f
        return math.log(abs(np.polyval(cor, s))) - math.log(abs(np.polyval(cog, s)))

    return float(10.0 ** brentq(gap, -3.0, 5.0, xtol=1e-14, rtol=1e-15))


def oracle_highpass(cutoff_hz: float, order: int) -> Any:
    """f_h(s): the s^k, k ≥ ⌈n/2⌉, of (s + ω_c)^n over (s + ω_c)^n."""
    den = np.poly(np.full(order, -2.0 * np.pi * cutoff_hz))  # (s + ω_c)^n, highest power first
    num = den.copy()
    kept = order - math.ceil(order / 2) + 1  # s^n … s^⌈n/2⌉
    num[kept:] = 0.0
    return control.tf(num, den)


def oracle_ratio(p: StageParameters, drive: Drive) -> Any:
    """a(s) of a drive as a :func:`control.tf`, from the drive's public fields only."""
    if isinstance(drive, FixedHeight):
        return control.tf([ratio_of(p, height_of(p, drive.height))], [1.0])
    if isinstance(drive, Hybrid):
        a_r = ratio_of(p, height_of(p, drive.low))
        a_g = ratio_of(p, height_of(p, drive.high))
        cutoff = oracle_break_frequency(p) if drive.cutoff_hz is None else drive.cutoff_hz
        return a_r + (a_g - a_r) * oracle_highpass(cutoff, drive.filter_order)
    assert isinstance(drive, ExactDecoupling) and drive.model is None
    # eq. (4)'s numerator L_fx (M_t s² + C_x1 s + K_x1) − L_g2 M_x2 s² vanishes for this L_fx(s)
    height = control.tf([p.M_x2 * p.L_g2, 0.0, 0.0], [p.M_x1 + p.M_x2, p.C_x1, p.K_x1])
    return (height - p.L_fx2) / (p.L_fx1 - p.L_fx2)


def drive_columns(p: StageParameters, a: Any, s: np.ndarray) -> tuple[np.ndarray, ...]:
    """(θ/f_x1 · a, θ/f_x2 · (1 − a), x/f_x1 · a, x/f_x2 · (1 − a)) at s, from the oracle plant."""
    plant = oracle_plant(p)
    terms = []
    for out in (1, 0):  # θ_y, then x_m
        for inp, share in ((0, a), (1, 1 - a)):  # f_x1 = a f_x, f_x2 = (1 − a) f_x (eq. 1)
            terms.append(np.asarray(control.series(share, plant[out, inp])(s), dtype=complex))
    return tuple(terms)


# --------------------------------------------------------------------------- the oracle: loop

LOOP_SIGNALS = ["x_m", "theta_y", "f_x1", "f_x2", "tau_y", "e_x", "e_theta"]


@dataclass(frozen=True)
class OracleStep:
    """Metrics of the oracle's step test."""

    stable: bool
    poles: np.ndarray
    peak_theta_error_urad: float
    x_final_um: float
    peak_f_x1: float
    peak_f_x2: float
    peak_tau: float


def oracle_loop(p: StageParameters, drive: Drive, pole_hz: float, dt: float | None) -> Any:
    """Fig. 9 by :func:`control.interconnect`: c1 → split → plant ← c2, unity feedback.

    With ``dt`` the sampled loop: c1, c2 and the split by Tustin, the plant by ZOH.
    """
    c1_tf, c2_tf = (c.to_control() for c in design_axis_controllers(p, pole_hz=pole_hz))
    a_tf = oracle_ratio(p, drive)
    plant = oracle_plant(p)
    c1_ss, c2_ss, a_ss = (control.ss(g) for g in (c1_tf, c2_tf, a_tf))
    if dt is not None:
        # sampled as state space: python-control's Tustin of a *transfer function* that is a
        # pure gain returns k (z − 1)/(z − 1), a spurious state on the unit circle
        plant = control.sample_system(plant, dt, "zoh")
        c1_ss, c2_ss, a_ss = (control.sample_system(g, dt, "tustin") for g in (c1_ss, c2_ss, a_ss))
    timebase: Any = 0 if dt is None else dt
    c1 = control.ss(c1_ss, inputs=["e_x"], outputs=["f_x"], name="c1")
    c2 = control.ss(c2_ss, inputs=["e_theta"], outputs=["tau_y"], name="c2")
    share1 = control.ss(a_ss, inputs=["f_x"], outputs=["f_x1"], name="split")
    share2 = control.summing_junction(["f_x", "-f_x1"], "f_x2", name="rest", dt=timebase)
    err_x = control.summing_junction(["x_ref", "-x_m"], "e_x", name="ex", dt=timebase)
    err_t = control.summing_junction(["theta_ref", "-theta_y"], "e_theta", name="et", dt=timebase)
    return control.interconnect(
        [c1, c2, share1, share2, plant, err_x, err_t],
        inplist=["x_ref", "theta_ref"], outlist=LOOP_SIGNALS,
    )


def oracle_step(p: StageParameters, drive: Drive, pole_hz: float, dt: float | None
                ) -> OracleStep:
    """The 100 µm x step of the oracle loop on the grid t = k / 10 kHz, 0 ≤ t ≤ 0.4 s."""
    loop = oracle_loop(p, drive, pole_hz, dt)
    poles = np.asarray(loop.poles(), dtype=complex)
    stable = bool(np.all(poles.real < 0.0) if dt is None else np.all(np.abs(poles) < 1.0))
    if not stable:
        return OracleStep(False, poles, math.nan, math.nan, math.nan, math.nan, math.nan)
    t = np.arange(round(DURATION_S * SAMPLE_RATE_HZ) + 1) / SAMPLE_RATE_HZ
    u = np.vstack([np.full(t.size, STEP_M), np.zeros(t.size)])
    y = control.forced_response(loop, t, u).outputs
    sig = dict(zip(LOOP_SIGNALS, y, strict=True))
    return OracleStep(
        True, poles,
        peak_theta_error_urad=float(np.max(np.abs(sig["e_theta"])) * 1e6),
        x_final_um=float(sig["x_m"][-1] * 1e6),
        peak_f_x1=float(np.max(np.abs(sig["f_x1"]))),
        peak_f_x2=float(np.max(np.abs(sig["f_x2"]))),
        peak_tau=float(np.max(np.abs(sig["tau_y"]))),
    )


# --------------------------------------------------------------------------- comparisons


def assert_close_to_bound(got: np.ndarray, want: np.ndarray, bound: np.ndarray, rtol: float,
                          what: str) -> None:
    """``|got − want| ≤ rtol · bound`` pointwise, bound ≥ |want| the rounding scale of want.

    Where want has no cancellation, ``bound ≈ |want|`` and this is a plain relative test;
    near a zero of a numerator (a lightly damped zero of g11 can sit on the jω axis) it
    stays meaningful instead of dividing by almost nothing.
    """
    err = np.abs(np.asarray(got) - np.asarray(want))
    worst = int(np.argmax(err / bound))
    assert err[worst] <= rtol * bound[worst], (
        f"{what}: |got − want| = {err[worst]:.3e} > {rtol:g} × {bound[worst]:.3e} "
        f"(got {np.asarray(got)[worst]!r}, want {np.asarray(want)[worst]!r}, index {worst})"
    )


def assert_same_poles(got: np.ndarray, want: np.ndarray, rtol: float = 1e-6) -> None:
    """The same multiset of poles, paired by a minimum-distance matching.

    A pole of multiplicity m (a Jordan block) is only computable to about eps^(1/m) — the
    exact drive leaves the x loop exactly the nominal one, with its four poles at one point —
    but the mean of its cluster is as well conditioned as a simple pole: poles within 1e-2
    (relative) of each other are compared by the means of their clusters, at ``rtol``.
    """
    got, want = np.asarray(got, dtype=complex), np.asarray(want, dtype=complex)
    assert got.size == want.size, f"{got.size} poles, the oracle has {want.size}"
    rows, cols = linear_sum_assignment(np.abs(got[:, None] - want[None, :]))
    got = got[rows][np.argsort(cols)]
    scale = np.maximum(np.abs(want), 1e-3 * np.max(np.abs(want)))
    cluster = np.arange(want.size)
    for i in range(want.size):  # single linkage: join every pair closer than 1e-2
        for j in range(i):
            if abs(want[i] - want[j]) <= 1e-2 * max(scale[i], scale[j]):
                cluster[cluster == cluster[i]] = cluster[j]
    for c in np.unique(cluster):
        members = cluster == c
        g_mean, w_mean = got[members].mean(), want[members].mean()
        assert abs(g_mean - w_mean) <= rtol * scale[members].max(), (
            f"poles {np.sort_complex(got[members])}, "
            f"the oracle's {np.sort_complex(want[members])}"
        )
        assert np.all(np.abs(got[members] - w_mean) <= 2e-2 * scale[members].max())


def library_response(p: StageParameters, drive: Drive) -> np.ndarray:
    """The library's 2×2 response ``[output, input, frequency]`` under one drive."""
    return drive_frequency_response(p, [drive], FREQS).response[0]


S = 2j * np.pi * FREQS


# --------------------------------------------------------------------------- 1. the plant


def check_oracle_plant_is_the_paper(p: StageParameters, h: float) -> None:
    a = ratio_of(p, h)
    plant = oracle_plant(p)
    g = control.series(control.ss([], [], [], [[a, 0.0], [1.0 - a, 0.0], [0.0, 1.0]]), plant)
    cf = closed_forms(p, h)
    got = np.asarray(g(S), dtype=complex)
    for (i, j), name in np.ndenumerate(np.array([["g11", "g12"], ["g21", "g22"]])):
        want = np.polyval(cf[name], S) / np.polyval(cf["D"], S)
        bound = polynomial_bound(cf[name], S) / np.abs(np.polyval(cf["D"], S))
        assert_close_to_bound(got[i, j], want, bound, 1e-9, f"oracle plant {name}")


@_settings(QUICK)
@given(stages(), reals(-0.1, 0.05))
def test_oracle_plant_is_eqs_3_to_7(p: StageParameters, h: float) -> None:
    """The oracle's own Lagrange realization reproduces the paper's closed forms."""
    check_oracle_plant_is_the_paper(p, h)


def check_library_plant(p: StageParameters, h: float) -> None:
    a = ratio_of(p, h)
    lib = plant_state_space(p).to_control()
    assert list(lib.input_labels) == ["f_x1", "f_x2", "tau_y"]
    assert list(lib.output_labels) == ["x_m", "theta_y"]
    g = control.series(control.ss([], [], [], [[a, 0.0], [1.0 - a, 0.0], [0.0, 1.0]]), lib)
    got = np.asarray(g(S), dtype=complex)
    tf = closed_form_tf(p, h)
    want = np.asarray(tf(S), dtype=complex)
    cf = closed_forms(p, h)
    for (i, j), name in np.ndenumerate(np.array([["g11", "g12"], ["g21", "g22"]])):
        bound = polynomial_bound(cf[name], S) / np.abs(np.polyval(cf["D"], S))
        assert_close_to_bound(got[i, j], want[i, j], bound, 1e-9, f"plant_state_space {name}")


@_settings(QUICK)
@given(stages(), reals(-0.1, 0.05))
def test_plant_state_space_matches_eqs_3_to_7(p: StageParameters, h: float) -> None:
    """``plant_state_space`` with the input (1, L_fx) is eqs. (3)–(7) at every frequency."""
    check_library_plant(p, h)


@_settings(QUICK)
@given(stages(), st.lists(fixed_drives, min_size=1, max_size=4))
def test_fixed_height_frequency_response_matches_eqs_3_to_7(
    p: StageParameters, fixed: list[FixedHeight]
) -> None:
    """``drive_frequency_response`` of fixed heights (CoR, CoG, metres) is the closed forms."""
    got = drive_frequency_response(p, fixed, FREQS).response
    for k, drive in enumerate(fixed):
        h = height_of(p, drive.height)
        cf = closed_forms(p, h)
        want = np.asarray(closed_form_tf(p, h)(S), dtype=complex)
        for (i, j), name in np.ndenumerate(np.array([["g11", "g12"], ["g21", "g22"]])):
            bound = polynomial_bound(cf[name], S) / np.abs(np.polyval(cf["D"], S))
            assert_close_to_bound(got[k, i, j], want[i, j], bound, 1e-9,
                                  f"{drive.label}: {name}")


# --------------------------------------------------------------------------- 2. the drives


def check_drive_response(p: StageParameters, drive: Drive) -> None:
    a = oracle_ratio(p, drive)
    th1, th2, x1, x2 = drive_columns(p, a, S)
    got = library_response(p, drive)
    assert_close_to_bound(got[1, 0], th1 + th2, np.abs(th1) + np.abs(th2), 1e-9,
                          f"{drive.label}: g21")
    assert_close_to_bound(got[0, 0], x1 + x2, np.abs(x1) + np.abs(x2), 1e-9,
                          f"{drive.label}: g11")
    cf = closed_forms(p, 0.0)
    den = np.polyval(cf["D"], S)
    for (i, name) in ((0, "g12"), (1, "g22")):  # τ_y columns: no drive in them
        want = np.polyval(cf[name], S) / den
        assert_close_to_bound(got[i, 1], want, polynomial_bound(cf[name], S) / np.abs(den),
                              1e-9, f"{drive.label}: {name}")


@_settings(QUICK)
@given(stages(), hybrid_drives())
def test_hybrid_frequency_response_matches_oracle(p: StageParameters, drive: Hybrid) -> None:
    """g21 = θ/f_x1 · a(s) + θ/f_x2 · (1 − a(s)) with the oracle's a(s), any order and form."""
    check_drive_response(p, drive)


@pytest.mark.slow
@_settings(SLOW)
@given(stages(), drives)
def test_every_drive_frequency_response_matches_oracle_many(p: StageParameters, drive: Drive
                                                            ) -> None:
    check_drive_response(p, drive)


@_settings(QUICK)
@given(stages())
def test_exact_drive_g21_vanishes(p: StageParameters) -> None:
    """The exact drive: |g21| is rounding next to the CoR drive's; x_m/f_x is 1/(M_t s² + C s + K).

    With θ_y ≡ 0 the first Lagrange equation alone is left, ``(M_x1 + M_x2) ẍ_g1 + C_x1 ẋ_g1
    + K_x1 x_g1 = f_x``, and x_m = x_g1.
    """
    exact = library_response(p, ExactDecoupling())
    cor = library_response(p, FixedHeight("cor"))
    assert np.all(np.abs(exact[1, 0]) <= 1e-9 * np.abs(cor[1, 0]))
    th1, th2, x1, x2 = drive_columns(p, oracle_ratio(p, ExactDecoupling()), S)
    assert np.all(np.abs(th1 + th2) <= 1e-9 * (np.abs(th1) + np.abs(th2)))  # the oracle too
    z_x = [p.M_x1 + p.M_x2, p.C_x1, p.K_x1]
    assert_close_to_bound(exact[0, 0], 1.0 / np.polyval(z_x, S),
                          1.0 / np.abs(np.polyval(z_x, S)), 1e-9, "exact: g11")
    assert_close_to_bound(exact[0, 0], x1 + x2, np.abs(x1) + np.abs(x2), 1e-9, "exact: g11")


# --------------------------------------------------------------------------- physics: limits


@_settings(QUICK)
@given(stages(), reals(-0.1, 0.05))
def test_static_and_high_frequency_limits(p: StageParameters, h: float) -> None:
    """DC: springs only (f_x at height h on K_x1 and K_net); high frequency: eq. (7)'s s⁴."""
    k_net = p.K_y - p.M_x2 * p.g * p.L_g2
    span = abs(p.L_fx1 - p.L_fx2)
    dc, low, high = 1e-7, 1e-4, 1e9  # Hz
    r = drive_frequency_response(p, [FixedHeight(h), FixedHeight("cor"), FixedHeight("cog")],
                           [dc, low, high]).response
    s_low, s_high = 2j * np.pi * low, 2j * np.pi * high
    g = r[0, :, :, 0]
    assert g[1, 1] == pytest.approx(1.0 / k_net, rel=1e-6)                         # g22(0)
    assert g[0, 1] == pytest.approx(p.L_m / k_net, rel=1e-6)                       # g12(0)
    assert g[1, 0] == pytest.approx(h / k_net, rel=1e-6, abs=1e-9 * span / k_net)  # g21(0)
    assert g[0, 0] == pytest.approx(1.0 / p.K_x1 + h * p.L_m / k_net, rel=1e-6)    # g11(0)
    assert r[1, 0, 0, 0] == pytest.approx(1.0 / p.K_x1, rel=1e-6)                 # CoR: 1/K_x1
    # CoR drive: eq. (4)'s numerator loses L_fx K_x1 and L_fx C_x1 s, so g21(0) = 0 (to the
    # rounding of the virtual height, ~eps · span) and g21 rises like −L_g2 M_x2 s² / D(0)
    assert abs(r[1, 1, 0, 0]) <= 1e-12 * span / k_net
    d0 = p.K_x1 * k_net
    assert r[1, 1, 0, 1] / s_low**2 == pytest.approx(-p.L_g2 * p.M_x2 / d0, rel=1e-3)
    # high frequency: D(s) ~ [(M_x1 + M_x2) J_y + M_x1 M_x2 L_g2²] s⁴
    d4 = (p.M_x1 + p.M_x2) * p.J_y + p.M_x1 * p.M_x2 * p.L_g2**2
    assert r[0, 1, 1, 2] * s_high**2 == pytest.approx((p.M_x1 + p.M_x2) / d4, rel=1e-5)
    assert r[1, 1, 0, 2] * s_high**2 == pytest.approx(-p.L_g2 * p.M_x2 / d4, rel=1e-5)  # CoR
    assert r[2, 1, 0, 2] * s_high**2 == pytest.approx(p.L_g2 * p.M_x1 / d4, rel=1e-5)   # CoG
    # the trade-off of Fig. 6: CoR wins at low frequency, CoG by M_x2/M_x1 at high frequency
    assert abs(r[1, 1, 0, 1]) < 1e-3 * abs(r[2, 1, 0, 1])
    assert abs(r[1, 1, 0, 2] / r[2, 1, 0, 2]) == pytest.approx(p.M_x2 / p.M_x1, rel=1e-5)


@_settings(QUICK)
@given(stages(), hybrid_drives())
def test_hybrid_virtual_height_limits(p: StageParameters, drive: Hybrid) -> None:
    """L_fx(s) of a hybrid is its low height at DC and its high height at high frequency."""
    cutoff = oracle_break_frequency(p) if drive.cutoff_hz is None else drive.cutoff_hz
    w = 2.0 * np.pi * cutoff
    got = drive.virtual_height(p, np.array([1e-8j * w, 1e8j * w]))
    span = abs(p.L_fx1 - p.L_fx2)
    assert abs(got[0] - height_of(p, drive.low)) <= 1e-6 * span
    assert abs(got[1] - height_of(p, drive.high)) <= 1e-6 * span
    # at the cutoff the first-order pair is half way (|f_h| = 1/√2)
    if drive.filter_order == 1:
        mid = drive.virtual_height(p, np.array([1j * w]))[0]
        lo, hi = height_of(p, drive.low), height_of(p, drive.high)
        assert mid == pytest.approx(lo + (hi - lo) * 1j / (1j + 1.0), rel=1e-9, abs=1e-12)


@_settings(QUICK)
@given(stages())
def test_default_cutoff_is_the_break_frequency(p: StageParameters) -> None:
    """Hybrid(cutoff_hz=None) is Hybrid(cutoff_hz=f_b), f_b the root of |g21_CoR| = |g21_CoG|."""
    f_b = oracle_break_frequency(p)
    s = 2j * np.pi * np.array([0.1 * f_b, f_b, 10.0 * f_b])
    default = Hybrid().virtual_height(p, s)
    explicit = Hybrid(cutoff_hz=f_b).virtual_height(p, s)
    np.testing.assert_allclose(default, explicit, rtol=1e-9, atol=1e-12)


# --------------------------------------------------------------------------- 3. the loop


def check_poles(p: StageParameters, drive: Drive, pole_hz: float) -> None:
    loop = closed_loop(p, drive, loop=CONTINUOUS.with_(pole_hz=pole_hz))
    want = np.asarray(oracle_loop(p, drive, pole_hz, None).poles(), dtype=complex)
    if isinstance(drive, Hybrid) and drive.form == "c":
        # Fig. 7(c) filters one force four times: three filters' worth of states are
        # uncontrollable, fixed at the filter's poles −ω_c (n-fold)
        cutoff = oracle_break_frequency(p) if drive.cutoff_hz is None else drive.cutoff_hz
        hidden = np.full(3 * drive.filter_order, -2.0 * np.pi * cutoff, dtype=complex)
        want = np.concatenate([want, hidden])
    stability = loop.stability()
    assert_same_poles(stability.poles, want, rtol=1e-6)
    assert stability.stable == bool(np.all(want.real < 0.0))


@_settings(QUICK_LOOP)
@given(stages(), drives, pole_frequencies)
def test_closed_loop_poles_match_oracle(p: StageParameters, drive: Drive, pole_hz: float
                                        ) -> None:
    """The poles of Fig. 9 (continuous) equal those of the oracle's interconnected loop."""
    check_poles(p, drive, pole_hz)


@pytest.mark.slow
@_settings(SLOW_LOOP)
@given(stages(), drives, pole_frequencies)
def test_closed_loop_poles_match_oracle_many(p: StageParameters, drive: Drive, pole_hz: float
                                             ) -> None:
    check_poles(p, drive, pole_hz)


def check_metrics(got: dict[str, float], want: OracleStep, rtol: float,
                  cor: OracleStep | None = None) -> None:
    """Step metrics against the oracle's: all at ``rtol``, or, given ``cor``, the exact drive's.

    The exact drive's θ_y error and τ_y cancel to nothing in exact arithmetic (continuous
    loop) or to a ZOH residue a million times below the coupling it cancels (sampled loop);
    they are compared on the scale of that coupling, the CoR drive's θ_y error and torque.
    Its sampled final x is checked against a 40-digit reference in
    :func:`test_sampled_loop_matches_a_40_digit_reference_on_hard_stages`.
    """
    assert got["peak_f_x1"] == pytest.approx(want.peak_f_x1, rel=rtol)
    assert got["peak_f_x2"] == pytest.approx(want.peak_f_x2, rel=rtol)
    if cor is None:
        assert got["peak_theta_error_urad"] == pytest.approx(want.peak_theta_error_urad,
                                                             rel=rtol)
        assert got["peak_tau"] == pytest.approx(want.peak_tau, rel=rtol)
        assert got["x_final_um"] == pytest.approx(want.x_final_um, rel=rtol)
        return
    assert abs(got["peak_theta_error_urad"] - want.peak_theta_error_urad) <= (
        rtol * cor.peak_theta_error_urad)
    assert abs(got["peak_tau"] - want.peak_tau) <= rtol * cor.peak_tau


def library_metrics(p: StageParameters, drive: Drive, pole_hz: float, rate: float | None
                    ) -> dict[str, float] | None:
    """The library's step metrics (closed_loop + loop_step_response), None for an unstable loop."""
    m = loop_step_response(closed_loop(p, drive,
                                  loop=LoopSettings(pole_hz=pole_hz, sample_rate_hz=rate))).metrics
    if not m.stable:
        assert m.peak_theta_error_urad is None
        return None
    assert m.peak_theta_error_urad is not None and m.x_final_um is not None
    assert m.peak_force_n is not None and m.peak_torque_nm is not None
    return {"peak_theta_error_urad": m.peak_theta_error_urad, "x_final_um": m.x_final_um,
            "peak_f_x1": m.peak_force_n["f_x1"], "peak_f_x2": m.peak_force_n["f_x2"],
            "peak_tau": m.peak_torque_nm}


def check_step(p: StageParameters, drive: Drive, pole_hz: float, rate: float | None,
               rtol: float) -> None:
    dt = None if rate is None else 1.0 / rate
    want = oracle_step(p, drive, pole_hz, dt)
    got = library_metrics(p, drive, pole_hz, rate)
    assert (got is not None) == want.stable
    if got is None:
        return
    if isinstance(drive, ExactDecoupling):
        check_metrics(got, want, rtol, cor=oracle_step(p, FixedHeight("cor"), pole_hz, dt))
        if rate is None:
            assert got["x_final_um"] == pytest.approx(want.x_final_um, rel=rtol)
    else:
        check_metrics(got, want, rtol)


@_settings(QUICK_LOOP)
@given(stages(), drives, pole_frequencies)
def test_continuous_step_matches_oracle(p: StageParameters, drive: Drive, pole_hz: float
                                        ) -> None:
    """The 100 µm x step of the continuous loop: peak θ_y error, final x, peak forces, 1e-6."""
    check_step(p, drive, pole_hz, None, rtol=1e-6)


@pytest.mark.slow
@_settings(SLOW_LOOP)
@given(stages(), drives, pole_frequencies)
def test_continuous_step_matches_oracle_many(p: StageParameters, drive: Drive, pole_hz: float
                                             ) -> None:
    check_step(p, drive, pole_hz, None, rtol=1e-6)


@_settings(QUICK_LOOP)
@given(stages(), drives, pole_frequencies)
def test_sampled_step_matches_oracle(p: StageParameters, drive: Drive, pole_hz: float) -> None:
    """The 10 kHz loop (Tustin controllers and split, ZOH plant) against the oracle's, 1e-9."""
    check_step(p, drive, pole_hz, SAMPLE_RATE_HZ, rtol=1e-9)


@pytest.mark.slow
@_settings(SLOW_LOOP)
@given(stages(), drives, pole_frequencies)
def test_sampled_step_matches_oracle_many(p: StageParameters, drive: Drive, pole_hz: float
                                          ) -> None:
    check_step(p, drive, pole_hz, SAMPLE_RATE_HZ, rtol=1e-9)


# --------------------------------------------------------------------------- 4. the batch engine


@st.composite
def design_batches(draw: st.DrawFn, max_size: int) -> tuple[list[StageParameters], list[Drive],
                                                            list[float]]:
    """1 … max_size random designs of one drive kind (hybrids of one filter order and form)."""
    n = draw(st.integers(1, max_size))
    kind = draw(st.sampled_from(["fixed", "hybrid", "exact"]))
    ps = [draw(stages()) for _ in range(n)]
    if kind == "fixed":
        ds: list[Drive] = [draw(fixed_drives) for _ in range(n)]
    elif kind == "hybrid":
        order, form = draw(st.integers(1, 4)), draw(st.sampled_from(["c", "d"]))
        ds = [draw(hybrid_drives(order, form)) for _ in range(n)]
    else:
        ds = [ExactDecoupling()] * n
    return ps, ds, [draw(pole_frequencies) for _ in range(n)]


def check_batch(batch: tuple[list[StageParameters], list[Drive], list[float]],
                rate: float | None, rtol: float) -> None:
    ps, ds, poles = batch
    dt = None if rate is None else 1.0 / rate
    out = evaluate(designs_from(ps, ds, pole_hz=poles), metrics=("peak_theta_error_urad",),
                   loop=LoopSettings(sample_rate_hz=rate))
    assert out["peak_theta_error_urad"].shape == (len(ps),)
    for j, (p, drive, pole_hz) in enumerate(zip(ps, ds, poles, strict=True)):
        want = oracle_step(p, drive, pole_hz, dt)
        assert bool(out["stable"][j]) == want.stable
        if not want.stable:
            assert np.isnan(out["peak_theta_error_urad"][j])
            continue
        got = out["peak_theta_error_urad"][j]
        if isinstance(drive, ExactDecoupling):  # on the coupling's scale, see check_metrics
            cor = oracle_step(p, FixedHeight("cor"), pole_hz, dt)
            assert abs(got - want.peak_theta_error_urad) <= rtol * cor.peak_theta_error_urad
        else:
            assert got == pytest.approx(want.peak_theta_error_urad, rel=rtol)


@_settings(QUICK_LOOP)
@given(design_batches(max_size=1))
def test_batch_engine_one_design_matches_oracle(
    batch: tuple[list[StageParameters], list[Drive], list[float]]
) -> None:
    """``evaluate`` of N = 1 design, sampled at 10 kHz: the oracle's peak θ_y error, 1e-9."""
    check_batch(batch, SAMPLE_RATE_HZ, rtol=1e-9)


@_settings(QUICK_BATCH)
@given(design_batches(max_size=6))
def test_batch_engine_many_designs_match_oracle(
    batch: tuple[list[StageParameters], list[Drive], list[float]]
) -> None:
    """``evaluate`` of up to 6 mixed random stages at once: each the oracle's, 1e-9."""
    check_batch(batch, SAMPLE_RATE_HZ, rtol=1e-9)


@pytest.mark.slow
@_settings(SLOW_BATCH)
@given(design_batches(max_size=12), st.sampled_from([SAMPLE_RATE_HZ, None]))
def test_batch_engine_many_designs_match_oracle_many(
    batch: tuple[list[StageParameters], list[Drive], list[float]], rate: float | None
) -> None:
    """The same, sampled or continuous (1e-6 on the continuous loop, as for closed_loop)."""
    check_batch(batch, rate, rtol=1e-9 if rate else 1e-6)


# --------------------------------------------------------------------------- the disagreement
#
# The library's sampled loop (closed_loop(..., sample_rate_hz) and the batch engine alike)
# discretizes the whole controller block K: e → (f_x1, f_x2, τ_y) — c1, then the split, beside
# c2 — by one Tustin map. In that block the split's states are driven through c1's output row
# (entries ~1e8–1e9 next to ~1), so the small entries of the discrete matrices come out ~1e-11
# wrong (relative; normwise they are exact), and the error leaks into slow modes of the split
# that the step hardly excites, or that the exact drive cancels. Tustin of c1, c2 and the split
# one by one — the same transfer functions, as the oracle does — is exact to rounding: the
# same loop assembled from separately discretized blocks agrees with a 40-digit reference to
# 3e-15 (hybrid case) and 6e-10 (exact drive's θ_y residue). Fixed heights (no split states)
# agree with the oracle to 1e-14; hybrids and the exact drive do not always reach 1e-9:
# about 2 % of random hybrid designs miss it on the final x (the worst seen 7e-9), about 1 in 4
# exact-drive designs on the θ_y residue (the worst seen 2e-7).

DISAGREEMENTS = {
    "hybrid-final-x": (
        StageParameters(M_x1=0.13262, C_x1=380.82, K_x1=15639.0, M_x2=5.1, J_y=0.062661,
                        C_y=2.6864, K_y=1137.8, L_m=-0.035591, L_g2=-0.066603, L_fx1=0.01659,
                        L_fx2=-0.10153, g=15.684),
        Hybrid(low="cor", high=-0.0856, cutoff_hz=2.67, form="d", filter_order=2), 16.4,
        {"peak_theta_error_urad": 258.5215991321458, "x_final_um": 100.00673150948037},
    ),
    "exact-theta": (
        StageParameters(M_x1=0.0879, C_x1=294.029, K_x1=21436.164, M_x2=8.1458, J_y=0.175,
                        C_y=1.6579, K_y=2300.8126, L_m=-0.0414, L_g2=-0.0356, L_fx1=0.0205,
                        L_fx2=-0.0691, g=16.8544),
        ExactDecoupling(), 15.0,
        {"peak_theta_error_urad": 0.0004824932277361354, "x_final_um": 99.99999999679326},
    ),
}
"""Stages of the random ranges on which the library once missed the oracle by more than 1e-9
(7.1e-9 on the hybrid's final x, 1.9e-7 on the exact drive's peak θ_y error: one Tustin map of
the badly scaled joint block c1 → split, c2), with the sampled step by a 40-digit mpmath
simulation of the same loop (ZOH by ``mp.expm``, Tustin by an mp inverse, 4001 samples): what
both try to compute. Tustin part by part (:func:`~stagedecouple.loop.closed.sampled_parts`)
fixed it; the library is now nearer the reference than python-control's own loop."""


@pytest.mark.parametrize("path", ["closed_loop", "batch"])
@pytest.mark.parametrize("case", sorted(DISAGREEMENTS))
def test_sampled_loop_matches_a_40_digit_reference_on_hard_stages(case: str, path: str) -> None:
    """The sampled step to 1e-9 of the 40-digit reference on the two hard stages found."""
    p, drive, pole_hz, reference = DISAGREEMENTS[case]
    want = oracle_step(p, drive, pole_hz, 1.0 / SAMPLE_RATE_HZ)
    for key, ref in reference.items():  # the oracle is right, to the conditioning of each
        assert getattr(want, key) == pytest.approx(ref, rel=1e-8)
    if path == "closed_loop":
        got = library_metrics(p, drive, pole_hz, SAMPLE_RATE_HZ)
        assert got is not None
    else:
        out = evaluate(designs_from([p], [drive], pole_hz=pole_hz), metrics=tuple(reference))
        got = {k: float(out[k][0]) for k in reference}
    for key, ref in reference.items():
        assert got[key] == pytest.approx(ref, rel=1e-9)
