"""Drives of the 6-DOF stage as virtual points: the distribution, the exact drive, the hybrid
at the crossover, the realizations of Fig. 7(c)/(d), and the drive forms."""

from __future__ import annotations

import numpy as np
import pytest

from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    axis_point_matrix,
    break_frequencies_hz,
    distribution,
    distribution_system,
    internal_forces,
    parse_point,
    point_drive_from_dict,
    point_matrix,
    right_inverse,
    task_response,
)
from stagedecouple.errors import InputError
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import example_stage
from test_rigid_body import random_stage

FREQ = np.logspace(-1, 3.5, 50)
ROT, FORCE = ("theta_x", "theta_y", "theta_z"), ("f_x", "f_y", "f_z")


def coupling(stage: RigidStage, drive: object, f: np.ndarray, j: int) -> np.ndarray:
    """‖rotation / f_j‖ over the three rotation outputs, ``[F]``."""
    r = task_response(stage, drive, f)  # type: ignore[arg-type]
    return np.sqrt(sum(np.abs(r.entry(f"{o}/{FORCE[j]}"))**2 for o in ROT))


STAGES = [example_stage(), random_stage(np.random.default_rng(11)),
          random_stage(np.random.default_rng(12))]


@pytest.mark.parametrize("stage", STAGES, ids=["example", "random11", "random12"])
def test_exact_drive_cancels_every_force_to_rotation_entry(stage: RigidStage) -> None:
    exact = task_response(stage, ExactPointDrive(), FREQ)
    cor = task_response(stage, PointDrive("cor"), FREQ)
    worst = 0.0
    for o in ROT:
        for i in FORCE:
            worst = max(worst, float(np.max(np.abs(exact.entry(f"{o}/{i}"))
                                            / np.abs(cor.entry(f"{o}/{i}")))))
    assert worst <= 1e-12
    # and through the actuators and sensors, relative to the column's translation
    chain = task_response(stage, ExactPointDrive(), FREQ, through_actuators=True)
    for i, o in zip(FORCE, ("x", "y", "z"), strict=True):
        for rot in ROT:
            assert np.max(np.abs(chain.entry(f"{rot}/{i}")) / np.abs(chain.entry(f"{o}/{i}"))) \
                < 1e-12


@pytest.mark.parametrize("stage", STAGES, ids=["example", "random11", "random12"])
def test_hybrid_beats_both_fixed_points_at_the_crossover(stage: RigidStage) -> None:
    breaks = break_frequencies_hz(stage)
    for j in range(3):
        f = np.array([breaks[j]])
        cor = coupling(stage, PointDrive("cor"), f, j)
        cog = coupling(stage, PointDrive("cog"), f, j)
        hyb = coupling(stage, HybridPointDrive(), f, j)
        assert cor == pytest.approx(cog, rel=1e-9)  # the definition of the crossover
        assert hyb < cor and hyb < cog
        # the CoR wins below, the CoG above
        lo, hi = np.array([breaks[j] / 10]), np.array([breaks[j] * 10])
        assert coupling(stage, PointDrive("cor"), lo, j) < coupling(stage, PointDrive("cog"), lo, j)
        assert coupling(stage, PointDrive("cog"), hi, j) < coupling(stage, PointDrive("cor"), hi, j)


@pytest.mark.parametrize("weights", [None, np.linspace(0.5, 4.0, 8)])
@pytest.mark.parametrize("drive", [PointDrive("cog"), HybridPointDrive(order=2),
                                   ExactPointDrive(), PointDrive((0.01, -0.02, 0.03))])
def test_distribution_realizes_the_virtual_point_without_internal_forces(
        drive: object, weights: np.ndarray | None) -> None:
    stage = random_stage(np.random.default_rng(5))
    s = 2j * np.pi * FREQ[::5]
    t = distribution(stage, drive, s, weights=weights)  # type: ignore[arg-type]
    b = stage.input_matrix()
    want = axis_point_matrix(drive.blend(stage).points(s))  # type: ignore[attr-defined]
    assert np.max(np.abs(b @ t - want)) < 1e-13
    null = internal_forces(b)
    assert null.shape == (8, 2)
    np.testing.assert_allclose(b @ null, 0.0, atol=1e-14)
    w = np.ones(8) if weights is None else weights
    assert np.max(np.abs(np.einsum("nk,n,fnw->fkw", null, w, t))) < 1e-12


def test_weights_spare_an_actuator_and_leave_the_task_plant() -> None:
    stage = example_stage()
    heavy = np.ones(8)
    heavy[0] = 100.0
    t1 = distribution(stage, PointDrive("cog"), [1j])[0]
    t2 = distribution(stage, PointDrive("cog"), [1j], weights=heavy)[0]
    assert abs(t2[0, 0]) < abs(t1[0, 0])
    r1 = task_response(stage, PointDrive("cog"), FREQ, through_actuators=True)
    r2 = task_response(stage, PointDrive("cog"), FREQ, through_actuators=True, weights=heavy)
    assert np.max(np.abs(r1.response - r2.response)) < 1e-10 * np.max(np.abs(r1.response))


@pytest.mark.parametrize("drive", [HybridPointDrive(), HybridPointDrive(form="c"),
                                   HybridPointDrive(order=4, cutoff_hz=(10.0, 20.0, 40.0)),
                                   HybridPointDrive(order=3, form="c", high="combined"),
                                   ExactPointDrive(), PointDrive("combined")])
def test_realization_matches_the_distribution(drive: object) -> None:
    stage = random_stage(np.random.default_rng(9))
    sys = distribution_system(stage, drive)  # type: ignore[arg-type]
    got = np.moveaxis(sys.frequency_response(FREQ), -1, 0)
    want = distribution(stage, drive, 2j * np.pi * FREQ)  # type: ignore[arg-type]
    assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))
    assert sys.inputs == ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")
    assert sys.outputs == tuple(a.name for a in stage.actuators)


def test_form_d_needs_three_filters_for_any_number_of_actuators() -> None:
    stage = random_stage(np.random.default_rng(3), n_act=12)
    for order in (1, 2, 3, 4):
        assert distribution_system(stage, HybridPointDrive(order=order)).n_states == 3 * order
    assert distribution_system(stage, ExactPointDrive()).n_states == 6
    assert distribution_system(stage, PointDrive("cog")).n_states == 0


def test_combined_point_is_the_high_frequency_limit_of_the_exact_drive() -> None:
    stage = example_stage()
    far = ExactPointDrive().blend(stage).points([2j * np.pi * 1e10])[0]
    np.testing.assert_allclose(far, stage.combined_cog(), rtol=1e-8)
    near = ExactPointDrive().blend(stage).points([2j * np.pi * 1e-4])[0]
    assert np.max(np.abs(near)) < 1e-9


def test_point_matrix_is_a_wrench_at_a_point() -> None:
    r = np.array([0.01, -0.02, 0.03])
    wrench = np.array([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    q = point_matrix(r).real @ wrench
    np.testing.assert_allclose(q[:3], wrench[:3])
    np.testing.assert_allclose(q[3:], np.cross(r, wrench[:3]) + wrench[3:])


def test_rank_deficient_actuators_are_refused() -> None:
    b = np.hstack([np.eye(6)[:, :5], np.eye(6)[:, :1]])
    with pytest.raises(InputError, match="tau_z is out of reach"):
        right_inverse(b)
    with pytest.raises(InputError, match="one positive number per actuator"):
        right_inverse(np.eye(6), np.ones(5))


@pytest.mark.parametrize(("form", "label"), [
    ({"kind": "point", "point_m": [0.0, 0.0, -0.051]}, "point (0.0, 0.0, -51.0) mm"),
    ({"kind": "point", "point_m": "combined"}, "combined CoG"),
    ({"kind": "cog"}, "CoG"),
    ({"kind": "hybrid", "low": "cor", "high": [0.0, 0.0, -0.05], "cutoff_hz": 16,
      "order": 2, "form": "c"}, "hybrid (CoR, point (0.0, 0.0, -50.0) mm, 16.0 Hz)"),
    ({"kind": "exact"}, "exact"),
])
def test_drive_forms_round_trip(form: dict[str, object], label: str) -> None:
    drive = point_drive_from_dict(form)
    assert drive.label == label
    assert point_drive_from_dict(drive.to_dict()) == drive


@pytest.mark.parametrize(("form", "message"), [
    ({"kind": "middle"}, "kind must be one of"),
    ({"kind": "point"}, "missing key 'point_m'"),
    ({"kind": "point", "point_m": [0.0, 1.0]}, "point_m must be cor, cog, combined"),
    ({"kind": "hybrid", "cutoff_hz": [1.0, 2.0]}, "cutoff must be one positive"),
    ({"kind": "hybrid", "order": 5}, "order must be an integer 1 to 4"),
    ({"kind": "hybrid", "speed": 5}, "unknown key 'speed'"),
])
def test_bad_drive_forms(form: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        point_drive_from_dict(form, "six.toml [drive]")


def test_parse_point() -> None:
    assert parse_point(" CoG ") == "cog"
    assert parse_point("0.01,0,-0.05") == (0.01, 0.0, -0.05)
    with pytest.raises(InputError, match="--low must be cor, cog, combined or X,Y,Z"):
        parse_point("1,2", "--low")


def test_task_response_json_form() -> None:
    r = task_response(example_stage(), HybridPointDrive(), [1.0, 20.0])
    d = r.to_dict()
    assert d["outputs"] == ["x", "y", "z", "theta_x", "theta_y", "theta_z"]
    assert d["inputs"] == ["f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z"]
    assert len([k for k in d if "/" in k]) == 36
    np.testing.assert_allclose(d["theta_y/f_x"]["magnitude"], np.abs(r.entry("theta_y/f_x")))
    with pytest.raises(InputError, match="unknown entry 'theta_q/f_x'"):
        r.entry("theta_q/f_x")


def test_coupling_map_is_dimensionless_and_vanishes_under_the_exact_drive() -> None:
    stage = example_stage()
    r = task_response(stage, HybridPointDrive(), FREQ)
    c = r.coupling()
    g = np.abs(r.response)
    np.testing.assert_allclose(np.einsum("iif->if", c), 1.0, rtol=1e-14)
    np.testing.assert_allclose(c[4, 0], g[4, 0] / np.sqrt(g[4, 4] * g[0, 0]), rtol=1e-14)
    exact = task_response(stage, ExactPointDrive(), FREQ).coupling()
    assert np.max(exact[3:, :3]) < 1e-12 < np.min(c[3:5, :2])
