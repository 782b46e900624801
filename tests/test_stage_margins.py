"""Margins per loop of the 6-DOF loop (loop/stage_margins.py): python-control as the oracle,
the 2-DOF margins as the symmetric stage's special case, the loop on a true plant."""

from __future__ import annotations

import math
from dataclasses import replace

import control
import numpy as np
import pytest

from stagedecouple.drive.drives import parse_drive
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    distribution_system,
)
from stagedecouple.errors import InputError
from stagedecouple.loop.closed import closed_loop, controller_system
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.margins import loop_margins, margins_from_sampled, margins_from_state_space
from stagedecouple.loop.settings import CONTINUOUS, LoopSettings
from stagedecouple.loop.stage_loop import axis_controllers, stage_loop
from stagedecouple.loop.stage_margins import (
    OnPlant,
    loop_gain,
    plant_stage_loop,
    stage_disk_margins,
    stage_loop_margins,
    stage_margins,
)
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.rigid_file import example_stage, symmetric_stage

P = StageParameters()
ST = example_stage()
AXES = ("x", "y", "z", "theta_x", "theta_y", "theta_z")
SIX = {"cor": PointDrive("cor"), "cog": PointDrive("cog"), "hybrid": HybridPointDrive(),
       "exact": ExactPointDrive()}
TWO = {name: parse_drive(name=name) for name in SIX}


def _control_loop_gain(stage, drive, axis: str, loop: LoopSettings, others: str = "closed"):
    """L_k by python-control alone: G = pose · plant · z^-N · T, the controllers on the
    diagonal, ``control.feedback`` with c_k (and with "open" every other) left out."""
    k = AXES.index(axis)
    controllers = [controller_system(c).to_control() for c in axis_controllers(stage, loop)]
    plant = control.ss(*(np.asarray(m) for m in (stage.plant().A, stage.plant().B,
                                                  stage.plant().C, stage.plant().D)))
    t = distribution_system(stage, drive)
    dist = control.ss(t.A, t.B, t.C, t.D) if t.n_states else control.ss([], [], [], t.D)
    n_act = len(stage.actuators)
    if loop.sample_rate_hz is not None:
        dt = 1.0 / loop.sample_rate_hz
        plant = control.sample_system(plant, dt, method="zoh")
        dist = control.sample_system(dist, dt, method="tustin") if t.n_states else \
            control.ss([], [], [], t.D, dt)
        controllers = [control.sample_system(c, dt, method="tustin") for c in controllers]
        if loop.delay_samples:
            z = control.tf([1.0], [1.0] + [0.0] * loop.delay_samples, dt)
            dist = control.append(*[control.ss(z)] * n_act) * dist
    pose = np.asarray(stage.pose_map())
    g = control.ss([], [], [], pose, plant.dt) * plant * dist
    zero = control.ss([], [], [], [[0.0]], g.dt)
    diag = control.append(*[zero if (j == k or others == "open") else controllers[j]
                            for j in range(len(AXES))])
    closed = control.feedback(g, diag)
    return controllers[k] * closed[k, k]


@pytest.mark.parametrize("loop", [CONTINUOUS, LoopSettings(delay_samples=2)],
                         ids=["continuous", "delayed"])
@pytest.mark.parametrize("name", ["cog", "hybrid"])
def test_loop_gain_is_python_controls(name: str, loop: LoopSettings) -> None:
    drive = SIX[name]
    for axis in ("x", "theta_y", "z"):
        ours = loop_gain(ST, distribution_system(ST, drive), axis, loop=loop)
        ref = _control_loop_gain(ST, drive, axis, loop)
        f = np.geomspace(0.05, 4900.0, 400)
        a = ours.frequency_response(f)[0, 0]
        b = np.asarray(ref.frequency_response(2 * np.pi * f).complex).ravel()
        assert np.abs(a - b).max() <= 1e-9 * np.abs(b).max(), axis


@pytest.mark.parametrize("loop", [CONTINUOUS, LoopSettings(delay_samples=1)],
                         ids=["continuous", "delayed"])
def test_margins_are_python_controls(loop: LoopSettings) -> None:
    drive = SIX["hybrid"]
    ours = stage_margins(ST, distribution_system(ST, drive), loop=loop)
    for axis in (AXES if loop.sample_rate_hz is None else ("x", "theta_z")):
        ref = _control_loop_gain(ST, drive, axis, loop)
        f = np.geomspace(0.1, 4999.0 if loop.sample_rate_hz else 1e4, 6000)
        if loop.sample_rate_hz is None:  # the polynomial method
            gm, pm, _, wpc, wgc, _ = control.stability_margins(ref)
            rel = 1e-6
        else:  # a sampled loop of 40 states: python-control's FRD method on a dense grid
            gm, pm, _, wpc, wgc, _ = control.stability_margins(control.frd(ref, 2 * np.pi * f))
            rel = 1e-4
        m = ours[axis]
        assert m.phase_margin_deg == pytest.approx(pm, rel=rel), axis
        assert m.gain_crossover_hz == pytest.approx(wgc / (2 * np.pi), rel=rel), axis
        if math.isinf(m.gain_margin):
            assert not np.isfinite(gm) or gm > 1e6
        else:
            assert m.gain_margin == pytest.approx(gm, rel=rel), axis
            assert m.phase_crossover_hz == pytest.approx(wpc / (2 * np.pi), rel=rel), axis
        # the modulus margin: min |1 + L| on a fine grid, never below ours
        resp = np.asarray(ref.frequency_response(2 * np.pi * f).complex).ravel()
        assert m.modulus_margin <= np.abs(1 + resp).min() * (1 + 1e-9)
        assert m.modulus_margin == pytest.approx(np.abs(1 + resp).min(), rel=1e-3)


@pytest.mark.parametrize("loop", [CONTINUOUS, LoopSettings(pole_hz=30.0, delay_samples=1,
                                                            nominal_model="rigid")],
                         ids=["continuous", "delayed"])
@pytest.mark.parametrize("name", ["cor", "hybrid", "exact"])
def test_symmetric_stage_with_the_others_open_is_the_two_dof_margins(
        name: str, loop: LoopSettings) -> None:
    """The 2-DOF margins are L_x = g11 c1, L_θ = g22 c2 (the other loop open)."""
    st = symmetric_stage(P)
    two = loop_margins(closed_loop(P, TWO[name], loop=loop))
    six = stage_loop_margins(st, distribution_system(st, SIX[name]), loop=loop, others="open")
    for key in ("margins", "margins_sampled"):
        if two[key] is None:
            assert six[key] is None
            continue
        for axis in ("x", "theta_y"):
            for field in ("phase_margin_deg", "gain_crossover_hz", "gain_margin",
                          "phase_crossover_hz", "modulus_margin"):
                a, b = two[key][axis][field], six[key][axis][field]
                if a is None:
                    assert b is None, (key, axis, field)
                else:
                    assert b == pytest.approx(a, rel=1e-9), (key, axis, field)


def test_symmetric_stage_loop_at_a_time_is_the_two_by_two_formula() -> None:
    """With the other loops closed, L_x = c1 (g11 − g12 c2 g21 / (1 + c2 g22)) of the 2-DOF
    FRF; for the exact drive (g21 = 0) that is g11 c1, the 2-DOF margin itself."""
    st = symmetric_stage(P)
    f = np.geomspace(0.5, 2000.0, 200)
    c1, c2 = (controller_system(c).frequency_response(f)[0, 0]
              for c in design_axis_controllers(P))
    for name in ("cor", "hybrid", "exact"):
        g = drive_frequency_response(P, [TWO[name]], f).response[0]
        lx = c1 * (g[0, 0] - g[0, 1] * c2 * g[1, 0] / (1 + c2 * g[1, 1]))
        lt = c2 * (g[1, 1] - g[1, 0] * c1 * g[0, 1] / (1 + c1 * g[0, 0]))
        t = distribution_system(st, SIX[name])
        for axis, ref in (("x", lx), ("theta_y", lt)):
            ours = loop_gain(st, t, axis, loop=CONTINUOUS).frequency_response(f)[0, 0]
            assert np.abs(ours - ref).max() <= 1e-9 * np.abs(ref).max(), (name, axis)
    two = loop_margins(closed_loop(P, TWO["exact"], loop=CONTINUOUS))["margins"]
    six = stage_margins(st, distribution_system(st, SIX["exact"]), loop=CONTINUOUS)
    for axis in ("x", "theta_y"):
        assert six[axis].phase_margin_deg == pytest.approx(two[axis]["phase_margin_deg"],
                                                           rel=1e-9)
        assert six[axis].gain_crossover_hz == pytest.approx(two[axis]["gain_crossover_hz"],
                                                            rel=1e-9)
    # the CoR drive couples x and θ_y: closing θ_y moves the x loop's phase margin
    cor = stage_margins(st, distribution_system(st, SIX["cor"]), loop=CONTINUOUS)
    cor_open = stage_margins(st, distribution_system(st, SIX["cor"]), loop=CONTINUOUS,
                             others="open")
    assert abs(cor["x"].phase_margin_deg - cor_open["x"].phase_margin_deg) > 0.1


@pytest.mark.parametrize("loop", [CONTINUOUS, LoopSettings(delay_samples=2)],
                         ids=["continuous", "delayed"])
def test_margins_from_the_parts_are_the_wired_loop_gains(loop: LoopSettings) -> None:
    """stage_margins evaluates L_k from the parts; the wired loop gain gives the same."""
    t = distribution_system(ST, SIX["hybrid"])
    ours = stage_margins(ST, t, loop=loop)
    for axis in ("y", "theta_x"):
        g = loop_gain(ST, t, axis, loop=loop)
        ref = margins_from_state_space(g) if g.dt is None else margins_from_sampled(g)
        for field in ("phase_margin_deg", "gain_crossover_hz", "modulus_margin",
                      "gain_margin", "phase_crossover_hz"):
            a, b = getattr(ref, field), getattr(ours[axis], field)
            if math.isnan(a):
                assert math.isnan(b), field
            else:
                assert b == a if math.isinf(a) else b == pytest.approx(a, rel=1e-9), field


@pytest.mark.parametrize("loop", [CONTINUOUS, LoopSettings(delay_samples=1)],
                         ids=["continuous", "delayed"])
def test_disk_margins_are_python_controls(loop: LoopSettings) -> None:
    drive = SIX["hybrid"]
    ours = stage_disk_margins(ST, distribution_system(ST, drive), loop=loop)
    for axis in ("x", "theta_z"):
        ref = _control_loop_gain(ST, drive, axis, loop)
        w = 2 * np.pi * np.geomspace(0.1, 4999.0 if loop.sample_rate_hz else 1e4, 6000)
        dm, dgm_db, dpm = control.disk_margins(ref, w)
        d = ours[axis]
        # ours refines the peak of |S - T| between grid points: never above the grid's
        assert d.disk_margin <= dm * (1 + 1e-12)
        assert d.disk_margin == pytest.approx(dm, rel=1e-5), axis
        assert 20 * np.log10(d.gain_margin) == pytest.approx(dgm_db, rel=1e-5), axis
        assert d.phase_margin_deg == pytest.approx(dpm, rel=1e-5), axis
        # a disk margin guarantees no more than the classical margins of the same loop
        m = stage_margins(ST, distribution_system(ST, drive), loop=loop)[axis]
        assert d.phase_margin_deg <= m.phase_margin_deg + 1e-9
        assert d.gain_margin <= m.gain_margin


def test_a_delay_lowers_each_phase_margin_as_its_crossover_says() -> None:
    t = distribution_system(ST, SIX["exact"])
    m0 = stage_margins(ST, t, loop=LoopSettings(), others="open")
    m1 = stage_margins(ST, t, loop=LoopSettings(delay_samples=1), others="open")
    for axis in AXES:
        assert m1[axis].gain_crossover_hz == pytest.approx(m0[axis].gain_crossover_hz,
                                                           rel=1e-12)
        lost = 360.0 * m0[axis].gain_crossover_hz / 10e3
        assert m0[axis].phase_margin_deg - m1[axis].phase_margin_deg == pytest.approx(
            lost, rel=1e-9)


def test_loop_on_its_own_stage_is_stage_loop() -> None:
    t = distribution_system(ST, SIX["hybrid"])
    a = stage_loop(ST, t).disturbed
    b = plant_stage_loop(ST, t, plant=ST).disturbed
    c = plant_stage_loop(ST, t, plant=replace(ST, mass_kg=ST.mass_kg)).disturbed
    for m in ("A", "B", "C", "D"):
        assert np.array_equal(getattr(a, m), getattr(b, m))
        assert np.array_equal(getattr(a, m), getattr(c, m))


def test_heavier_true_stage_lowers_the_crossover_of_the_designed_loop() -> None:
    """The controllers are designed on the nominal stage; a heavier true stage has less
    loop gain above its suspension, so the x and y loops cross over lower."""
    t = distribution_system(ST, SIX["cog"])
    heavy = replace(ST, mass_kg=1.5 * ST.mass_kg)
    nominal = stage_margins(ST, t, loop=CONTINUOUS)
    true = stage_margins(ST, t, plant=heavy, loop=CONTINUOUS)
    for axis in ("x", "y"):
        assert true[axis].gain_crossover_hz < nominal[axis].gain_crossover_hz
    # and the loop run on it is the loop of the heavy stage under the nominal design
    ref = stage_loop(heavy, t, controllers=axis_controllers(ST, CONTINUOUS), loop=CONTINUOUS)
    ours = plant_stage_loop(ST, t, plant=heavy, loop=CONTINUOUS)
    f = np.array([1.0, 20.0, 300.0])
    assert np.allclose(ours.system.frequency_response(f), ref.system.frequency_response(f),
                       rtol=1e-12, atol=0.0)


def test_a_true_stage_with_other_signals_is_refused() -> None:
    fewer = replace(ST, actuators=ST.actuators[:-1])
    with pytest.raises(InputError, match="actuators"):
        OnPlant(ST, fewer)


def test_bad_arguments_are_refused() -> None:
    t = distribution_system(ST, SIX["cor"])
    with pytest.raises(InputError, match="others must be one of closed, open"):
        stage_margins(ST, t, others="half")
    with pytest.raises(InputError, match="axis must be one of"):
        loop_gain(ST, t, "w")
    with pytest.raises(InputError, match="one controller a task axis"):
        loop_gain(ST, t, "x", controllers=axis_controllers(ST)[:5])


class _PoleOnTheGrid:
    """A loop gain 3/(j f) whose evaluation is infinite, or undefined, at 1 Hz."""

    dt = None

    def __init__(self, at_one_hz: complex) -> None:
        self.at_one_hz = at_one_hz

    def evaluate(self, lam: np.ndarray) -> np.ndarray:
        f = np.abs(lam) / (2.0 * np.pi)
        with np.errstate(divide="ignore"):
            gain = 3.0 / (1j * f)
        return np.where(np.isclose(f, 1.0), self.at_one_hz, gain)[None, None, :]


def test_an_infinite_or_undefined_loop_gain_is_not_the_best_margin() -> None:
    from stagedecouple.loop.stage_margins import _disk_margins

    grid = np.array([0.1, 0.5, 1.0, 2.0, 10.0])
    smooth = _PoleOnTheGrid(3.0 / 1j)  # the gain itself at 1 Hz
    infinite = _PoleOnTheGrid(complex(np.inf, 0.0))
    (want,), (got,) = _disk_margins([smooth], [grid]), _disk_margins([infinite], [grid])
    # |L| → ∞ is |(1 − L)/(1 + L)| → 1: not the worst point, the margin as without it
    assert np.isfinite(got.disk_margin) and got.disk_margin == pytest.approx(want.disk_margin)
    (unknown,) = _disk_margins([_PoleOnTheGrid(complex(np.nan, np.nan))], [grid])
    assert np.isnan(unknown.disk_margin) and np.isnan(unknown.gain_margin)
