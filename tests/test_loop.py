"""The closed loop of Fig. 9: structure, poles where they were placed, stability.

The loop built by :func:`stagedecouple.loop.closed.closed_loop` is checked against an
independent build with python-control (``control.interconnect`` of the plant,
the two controllers, the force split and the summing junctions ``e = r − y``),
continuous and sampled; against the pole-assignment target on a stage whose
axes are decoupled by construction; and for stability.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import LOOP_INPUTS, LOOP_OUTPUTS, ClosedLoop, closed_loop
from stagedecouple.loop.design import (
    PIDController,
    design_axis_controllers,
    design_pid,
    nominal_axis_models,
)
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_state_space

POLE_HZ = 20.0
"""Sec. V-B: every designed closed-loop pole at 20 Hz."""

W = 2.0 * np.pi * POLE_HZ
FS = 10e3
"""Sample rate of the sampled loop, Hz."""


def _drives() -> list[Drive]:
    return [
        FixedHeight("cor"),
        FixedHeight("cog"),
        FixedHeight(-0.033),
        Hybrid(form="c"),
        Hybrid(form="d"),
    ]


DRIVE_IDS = ["cor", "cog", "fixed-0.033", "hyb-c", "hyb-d"]

ALL_DRIVES = [
    FixedHeight("cor"),
    FixedHeight("cog"),
    FixedHeight(-0.015),
    FixedHeight(-0.033),
    FixedHeight(-0.051),
    FixedHeight(0.0),
    Hybrid(),
    Hybrid(form="c"),
    Hybrid(low=0.0, high="cog", cutoff_hz=16.0),
]
ALL_IDS = ["cor", "cog", "-0.015", "-0.033", "-0.051", "0.0", "hyb-d", "hyb-c", "hyb-16Hz"]


# --------------------------------------------------------------------------- helpers


def _response(loop: ClosedLoop, f_hz: np.ndarray) -> np.ndarray:
    """``C (λI − A)⁻¹ B + D`` of ``loop.system``, λ = jω or e^{jωT}; ``[out, in, f]``."""
    s = loop.system
    lam = 2j * np.pi * f_hz
    if s.dt is not None:
        lam = np.exp(lam * s.dt)
    n = s.A.shape[0]
    x = np.linalg.solve(lam[:, None, None] * np.eye(n) - s.A, np.broadcast_to(s.B, (lam.size,
                                                                                  *s.B.shape)))
    g = s.C @ x + s.D
    return np.moveaxis(g, 0, -1)


def _named(sys: Any, inputs: list[str], outputs: list[str]) -> Any:
    sys.update_names(inputs=inputs, outputs=outputs)
    return sys


def _reference_loop(
    params: StageParameters,
    drive: Drive,
    controllers: tuple[PIDController, PIDController],
    dt: float | None = None,
) -> Any:
    """Fig. 9 built with python-control from its blocks, independently of loop.py.

    Continuous: the plant's state space, the controllers' transfer functions and the
    split's state space, interconnected. Sampled (``dt``): the plant by ``c2d(…, 'zoh')``,
    the controllers and the split by ``c2d(…, 'tustin')``, interconnected in discrete time.
    """
    c1, c2 = controllers
    plant = plant_state_space(params).to_control()
    k1 = c1.to_control()
    k2 = c2.to_control()
    split_model = drive.split(params)
    split = (
        control.ss([], [], [], split_model.D)  # a constant ratio: no states, only gains
        if split_model.A.shape[0] == 0
        else control.ss(split_model.A, split_model.B, split_model.C, split_model.D)
    )
    if dt is not None:
        # Tustin of the controllers in state-space form: the same bilinear map as on the
        # transfer function, but the z-polynomials of a PID with an integrator nearly cancel
        # near z = 1 and lose ~8 digits at 0.1 Hz (their c2d gives 1e-8..7e-8 relative
        # differences there, the state-space route ~1e-10).
        plant = control.c2d(plant, dt, "zoh")
        k1 = control.c2d(control.ss(k1), dt, "tustin")
        k2 = control.c2d(control.ss(k2), dt, "tustin")
        split = control.c2d(split, dt, "tustin") if split.nstates else split
    plant = _named(plant, ["f_x1", "f_x2", "tau_y"], ["x_m", "theta_y"])
    k1 = _named(k1, ["e_x"], ["f_x"])
    k2 = _named(k2, ["e_theta"], ["tau_y"])
    split = _named(split, ["f_x"], ["f_x1", "f_x2"])
    sum_x = control.summing_junction(inputs=["x_ref", "-x_m"], output="e_x")
    sum_t = control.summing_junction(inputs=["theta_ref", "-theta_y"], output="e_theta")
    return control.interconnect(
        [plant, k1, k2, split, sum_x, sum_t],
        inplist=list(LOOP_INPUTS),
        outlist=list(LOOP_OUTPUTS),
    )


def _reference_response(sys: Any, f_hz: np.ndarray) -> np.ndarray:
    lam = 2j * np.pi * f_hz
    if control.isdtime(sys, strict=True):
        lam = np.exp(lam * sys.dt)
    return np.asarray(sys(lam))


def _max_rel(got: np.ndarray, want: np.ndarray) -> float:
    assert got.shape == want.shape, (got.shape, want.shape)
    return float(np.max(np.abs(got - want) / np.abs(want)))


# --------------------------------------------------------------------------- structure


@pytest.mark.parametrize("drive", _drives(), ids=DRIVE_IDS)
def test_continuous_loop_equals_python_control_interconnect(
    stage: StageParameters, drive: Drive
) -> None:
    controllers = design_axis_controllers(stage, pole_hz=POLE_HZ)
    loop = closed_loop(stage, drive, controllers=controllers, loop=CONTINUOUS)
    ref = _reference_loop(stage, drive, controllers)
    assert (ref.ninputs, ref.noutputs) == (2, 7)
    assert not loop.sampled
    f = np.logspace(-1.0, 3.0, 120)
    got, want = _response(loop, f), _reference_response(ref, f)
    assert got.shape == (7, 2, f.size)
    assert _max_rel(got, want) < 1e-9
    # same number of states: nothing hidden, nothing lost
    assert loop.system.A.shape[0] == ref.nstates


@pytest.mark.parametrize("drive", _drives(), ids=DRIVE_IDS)
def test_sampled_loop_equals_python_control_c2d_interconnect(
    stage: StageParameters, drive: Drive
) -> None:
    controllers = design_axis_controllers(stage, pole_hz=POLE_HZ)
    loop = closed_loop(stage, drive, controllers=controllers, loop=LoopSettings(sample_rate_hz=FS))
    assert loop.sampled
    assert loop.system.dt == pytest.approx(1.0 / FS, rel=1e-15)
    ref = _reference_loop(stage, drive, controllers, dt=1.0 / FS)
    assert ref.dt == pytest.approx(1.0 / FS, rel=1e-15)
    f = np.logspace(-1.0, np.log10(0.4 * FS), 120)  # up to 4 kHz, below Nyquist
    assert _max_rel(_response(loop, f), _reference_response(ref, f)) < 1e-9


def test_sampled_loop_differs_from_continuous_near_nyquist(table1: StageParameters) -> None:
    """The test above can fail: the sampled loop is a different system from the continuous one."""
    cont = closed_loop(table1, Hybrid(), loop=CONTINUOUS)
    samp = closed_loop(table1, Hybrid(), loop=LoopSettings(sample_rate_hz=FS))
    f_low = np.array([0.5, 1.0])
    f_high = np.array([2e3, 4e3])
    # x_m / x* alike far below the sample rate, quite different near Nyquist
    assert _max_rel(_response(samp, f_low)[0, 0], _response(cont, f_low)[0, 0]) < 1e-3
    assert _max_rel(_response(samp, f_high)[0, 0], _response(cont, f_high)[0, 0]) > 1e-2


def test_error_is_reference_minus_output(stage: StageParameters) -> None:
    g = _response(closed_loop(stage, Hybrid(), loop=CONTINUOUS), np.logspace(-1.0, 3.0, 50))
    y, e = g[0:2], g[5:7]
    np.testing.assert_allclose(e, np.eye(2)[:, :, None] - y, rtol=0, atol=1e-12)


@pytest.mark.parametrize("height", ["cor", "cog", -0.033, 0.05])
def test_fixed_height_split_keeps_its_ratio_in_the_loop(
    stage: StageParameters, height: str | float
) -> None:
    """Eq. (1) inside the loop: f_x1 / (f_x1 + f_x2) = a at every frequency."""
    drive = FixedHeight(height)  # type: ignore[arg-type]
    (a,) = drive.constant_ratios(stage)
    g = _response(closed_loop(stage, drive, loop=CONTINUOUS), np.logspace(-1.0, 3.0, 40))
    f1, f2 = g[2], g[3]
    np.testing.assert_allclose(f1 / (f1 + f2), a, rtol=1e-10)


def test_sampled_rate_is_validated(table1: StageParameters) -> None:
    for bad in (0.0, -10e3, float("nan"), float("inf")):
        with pytest.raises(InputError, match="sample_rate_hz"):
            closed_loop(table1, FixedHeight("cor"), loop=LoopSettings(sample_rate_hz=bad))


def test_to_control_names_the_signals(table1: StageParameters) -> None:
    for rate in (None, FS):
        sys = closed_loop(table1, Hybrid(), loop=LoopSettings(sample_rate_hz=rate)).to_control()
        assert sys.input_labels == list(LOOP_INPUTS)
        assert sys.output_labels == list(LOOP_OUTPUTS)
        assert control.isdtime(sys, strict=True) == (rate is not None)


# --------------------------------------------------------------------------- hybrid forms


@pytest.mark.parametrize("rate", [None, FS], ids=["continuous", "sampled"])
def test_hybrid_forms_c_and_d_give_the_same_loop(
    stage: StageParameters, rate: float | None
) -> None:
    """Fig. 7(c) and 7(d) are the same inputs → outputs map, though 7(c) has more states."""
    loop_c = closed_loop(stage, Hybrid(form="c"), loop=LoopSettings(sample_rate_hz=rate))
    loop_d = closed_loop(stage, Hybrid(form="d"), loop=LoopSettings(sample_rate_hz=rate))
    # 4 first-order high-pass filters against 1
    assert loop_c.system.A.shape[0] == loop_d.system.A.shape[0] + 3
    f = np.logspace(-1.0, 3.5, 150)
    assert _max_rel(_response(loop_c, f), _response(loop_d, f)) < 1e-9
    # and the hybrid is not simply another fixed height (the comparison can fail)
    loop_cor = closed_loop(stage, FixedHeight("cor"), loop=LoopSettings(sample_rate_hz=rate))
    assert _max_rel(_response(loop_cor, f)[1, 0], _response(loop_d, f)[1, 0]) > 0.1


# --------------------------------------------------------------------------- pole placement


def _decoupled(params: StageParameters) -> StageParameters:
    """CoG at the CoR (L_g2 = 0) and x measured at the CoR (L_m = 0)."""
    return params.replace(L_g2=0.0, L_m=0.0)


def _coefficient_rel_err(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(np.real(got) - want) / np.abs(want)))


def test_decoupled_cor_loop_has_every_pole_at_20_hz(stage: StageParameters) -> None:
    """L_g2 = L_m = 0 and the CoR drive: g12 = g21 = 0, and both nominal axis models are
    exact (J_hf = J_y, the x row is the total mass on K_x1), so each SISO loop's characteristic
    polynomial is exactly the target (s + ω)⁴ and the loop's is (s + ω)⁸.

    We compare *coefficients*, not eigenvalues: an m-fold root perturbed by ε in the matrix
    moves by ~ε^(1/m), so the computed eigenvalues of a 4-fold root are only accurate to
    about (1e-16)^(1/4) ~ 1e-4 relative, while the symmetric functions of the eigenvalues
    (the coefficients of np.poly) are well conditioned and come out to ~1e-14.
    """
    p = _decoupled(stage)
    loop = closed_loop(p, FixedHeight("cor"), loop=CONTINUOUS.with_(pole_hz=POLE_HZ))
    assert loop.system.A.shape == (8, 8)
    want = np.poly(np.full(8, -W))
    assert _coefficient_rel_err(np.poly(loop.system.A), want) < 1e-6
    # the eigenvalues themselves are only near -ω (the 4-fold root is ill conditioned)
    eig = np.linalg.eigvals(loop.system.A)
    assert np.max(np.abs(eig + W)) / W < 0.05


@pytest.mark.parametrize(
    "drive, n_filter",
    [(FixedHeight(-0.033), 0), (FixedHeight(0.05), 0),
     (Hybrid(cutoff_hz=16.0), 1), (Hybrid(cutoff_hz=16.0, form="c"), 4)],
    ids=["fixed-0.033", "fixed+0.05", "hyb-d", "hyb-c"],
)
def test_decoupled_stage_one_way_coupling_keeps_the_poles(
    stage: StageParameters, drive: Drive, n_filter: int
) -> None:
    """With L_g2 = L_m = 0 but L_fx ≠ 0, g21 ≠ 0 while g12 = 0: the loop is block
    triangular (x drives θ_y, never back), so its poles are those of the two SISO loops,
    (s + ω)⁸, plus the complementary filter's own poles at -2π f_c (the split always sums
    to f_x*, so the filter states reach only θ_y)."""
    p = _decoupled(stage)
    loop = closed_loop(p, drive, loop=CONTINUOUS.with_(pole_hz=POLE_HZ))
    assert loop.system.A.shape[0] == 8 + n_filter
    wc = 2.0 * np.pi * 16.0
    want = np.poly(np.r_[np.full(8, -W), np.full(n_filter, -wc)])
    assert _coefficient_rel_err(np.poly(loop.system.A), want) < 1e-6


def test_coupled_stage_poles_are_not_at_20_hz(stage: StageParameters) -> None:
    """The same comparison fails when the coupling is real (so the tests above can fail)."""
    loop = closed_loop(stage, FixedHeight("cor"), loop=CONTINUOUS.with_(pole_hz=POLE_HZ))
    want = np.poly(np.full(8, -W))
    assert _coefficient_rel_err(np.poly(loop.system.A), want) > 1e-3


@pytest.mark.parametrize("pole_hz", [10.0, 35.0])
def test_decoupled_loop_follows_pole_hz(table1: StageParameters, pole_hz: float) -> None:
    loop = closed_loop(_decoupled(table1), FixedHeight("cor"),
                       loop=CONTINUOUS.with_(pole_hz=pole_hz))
    want = np.poly(np.full(8, -2.0 * np.pi * pole_hz))
    assert _coefficient_rel_err(np.poly(loop.system.A), want) < 1e-6


@pytest.mark.parametrize("drive", [FixedHeight("cor"), FixedHeight(-0.033)], ids=["cor", "fixed"])
def test_sampled_decoupled_poles_map_approximately_to_exp_sT(
    stage: StageParameters, drive: Drive
) -> None:
    """The sampled loop's poles are near z = e^{-ωT}, but not at it.

    The ZOH plant with a Tustin controller is not the pole map z = e^{sT}: the hold acts
    like a half-sample delay, which shifts the characteristic polynomial by O(ωT) (ωT =
    0.0126 at 10 kHz). The 4-fold root then splits by ~O(ωT)^(1/4) — tens of percent of ω
    — so single poles are a poor measure; the centroid of the s-plane equivalents
    ln(z)/T (a symmetric function of the roots, well conditioned) moves only by O(ωT). We
    require the centroid within 1.5 % of -ω at 10 kHz (measured ≈ 0.7–0.8 %), every pole
    within |z − e^{-ωT}| < (1 − e^{-ωT}) of its target, and first-order convergence: ten
    times the sample rate gives a centroid error 5–20 times smaller.
    """
    p = _decoupled(stage)

    def centroid_error(rate: float) -> tuple[float, float]:
        loop = closed_loop(p, drive, loop=LoopSettings(pole_hz=POLE_HZ, sample_rate_hz=rate))
        z = np.linalg.eigvals(loop.system.A)
        assert z.size == 8
        s = np.log(z.astype(complex)) * rate
        z0 = np.exp(-W / rate)
        spread = float(np.max(np.abs(z - z0)) / (1.0 - z0))
        return float(abs(np.mean(s) + W) / W), spread

    err_10k, spread_10k = centroid_error(FS)
    err_100k, _ = centroid_error(10.0 * FS)
    assert err_10k < 0.015
    assert spread_10k < 1.0
    assert 5.0 < err_10k / err_100k < 20.0


# --------------------------------------------------------------------------- stability


@pytest.mark.parametrize("rate", [None, FS], ids=["continuous", "sampled"])
@pytest.mark.parametrize("drive", ALL_DRIVES, ids=ALL_IDS)
def test_every_drive_is_stable_with_the_default_design(
    stage: StageParameters, drive: Drive, rate: float | None
) -> None:
    loop = closed_loop(stage, drive, loop=LoopSettings(sample_rate_hz=rate))
    st = loop.stability()
    assert st.stable
    assert st.describe().startswith("stable")
    # independently: python-control's poles of the same system
    poles = loop.to_control().poles()
    if rate is None:
        assert np.max(poles.real) < 0.0
    else:
        assert np.max(np.abs(poles)) < 1.0
    assert st.poles.size == loop.system.A.shape[0]
    assert 0.0 < st.min_damping <= 1.0


def _negated(c: PIDController) -> PIDController:
    return PIDController(b2=-c.b2, b1=-c.b1, b0=-c.b0, a1=c.a1)


@pytest.mark.parametrize("rate", [None, FS], ids=["continuous", "sampled"])
def test_wrong_sign_controllers_are_unstable(stage: StageParameters, rate: float | None) -> None:
    """Positive feedback: the integrator alone makes the loop diverge."""
    c1, c2 = design_axis_controllers(stage, pole_hz=POLE_HZ)
    loop = closed_loop(stage, Hybrid(), controllers=(_negated(c1), _negated(c2)),
                       loop=LoopSettings(sample_rate_hz=rate))
    st = loop.stability()
    assert not st.stable
    assert "UNSTABLE" in st.describe()
    poles = loop.to_control().poles()
    if rate is None:
        assert np.max(poles.real) > 0.0
    else:
        assert np.max(np.abs(poles)) > 1.0


@pytest.mark.parametrize("pole_hz, rate", [(2000.0, 1e3), (300.0, 1e3)])
def test_poles_beyond_the_sample_rate_are_unstable(
    stage: StageParameters, pole_hz: float, rate: float
) -> None:
    """Poles designed in continuous time at or above the Nyquist frequency cannot survive
    sampling: the same design is stable in continuous time and unstable when sampled."""
    assert closed_loop(stage, FixedHeight("cor"),
                       loop=CONTINUOUS.with_(pole_hz=pole_hz)).stability().stable
    loop = closed_loop(stage, FixedHeight("cor"),
                       loop=LoopSettings(pole_hz=pole_hz, sample_rate_hz=rate))
    st = loop.stability()
    assert not st.stable
    assert np.max(np.abs(st.poles)) > 1.0
    assert st.describe() == "UNSTABLE: a closed-loop pole is outside the stability region"


def test_stability_describe_badly_damped(table1: StageParameters) -> None:
    """A loop with a lightly damped pole pair is stable but reported as badly damped."""
    decoupled = _decoupled(table1)  # so that the placed poles are the loop's poles
    x_axis, pitch_axis = nominal_axis_models(decoupled)
    zeta = 0.02
    pair = W * (-zeta + 1j * np.sqrt(1 - zeta**2))
    c1 = design_pid(x_axis, roots=[pair, np.conj(pair), -W, -W])
    c2 = design_pid(pitch_axis, pole_hz=POLE_HZ)
    st = closed_loop(decoupled, FixedHeight("cor"), controllers=(c1, c2),
                     loop=CONTINUOUS).stability()
    assert st.stable
    assert st.badly_damped
    assert st.min_damping == pytest.approx(zeta, rel=1e-6)
    assert st.describe() == f"stable but badly damped (minimum damping ratio {zeta:.3f})"


# --------------------------------------------------------------------------- other controllers


@dataclass(frozen=True)
class _Gain:
    """A pure proportional controller: numerator [k], denominator [1]."""

    k: float

    @property
    def numerator(self) -> np.ndarray:
        return np.array([self.k])

    @property
    def denominator(self) -> np.ndarray:
        return np.array([1.0])

    def to_control(self) -> Any:
        return control.tf([self.k], [1.0])


def test_proportional_controllers_add_no_spurious_poles(table1: StageParameters) -> None:
    gains = (_Gain(2e4), _Gain(300.0))
    loop = closed_loop(table1, FixedHeight("cor"), controllers=gains, loop=CONTINUOUS)
    ref = _reference_loop(table1, FixedHeight("cor"), gains)  # type: ignore[arg-type]
    f = np.logspace(-1.0, 3.0, 50)
    assert _max_rel(_response(loop, f), _reference_response(ref, f)) < 1e-9  # this holds
    assert np.max(ref.poles().real) < 0.0
    assert loop.stability().stable  # this does not


def test_loop_accepts_a_pole_assignment_controller(table1: StageParameters) -> None:
    from stagedecouple.loop.design import closed_loop_polynomial, solve_diophantine

    x_axis, pitch_axis = nominal_axis_models(table1)
    acl = closed_loop_polynomial(pole_hz=POLE_HZ, order=4)
    c1 = solve_diophantine(x_axis.denominator, x_axis.numerator, acl, integrator=True)
    c2 = solve_diophantine(pitch_axis.denominator, pitch_axis.numerator, acl, integrator=True)
    loop = closed_loop(table1, FixedHeight("cor"), controllers=(c1, c2), loop=CONTINUOUS)  # type: ignore[arg-type]
    want = closed_loop(table1, FixedHeight("cor"), loop=CONTINUOUS)
    f = np.logspace(-1.0, 3.0, 50)
    assert _max_rel(_response(loop, f), _response(want, f)) < 1e-9
