"""The 6-DOF rigid-body stage (issue 23): its 2-DOF special case, the sympy derivation,
the pendulum term's convention, sensors and actuators, and the StageModel protocol."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import expm

from conftest import SECOND_STAGE
from stagedecouple.drive.drives import ExactDecoupling, Hybrid
from stagedecouple.drive.virtual_point import (
    ExactPointDrive,
    HybridPointDrive,
    PointDrive,
    actuator_response,
    task_response,
)
from stagedecouple.errors import InputError
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form
from stagedecouple.model.protocol import StageModel, signal_names
from stagedecouple.model.rigid_body import (
    Actuator,
    RigidStage,
    Sensor,
    actuator_matrix,
    box_actuators,
    box_sensors,
    control_point_map,
    gravity_stiffness,
    mass_matrix,
    sensor_matrix,
    skew,
)
from stagedecouple.model.rigid_derivation import numeric_rigid_matrices
from stagedecouple.model.rigid_file import example_stage, symmetric_stage

FREQ = np.logspace(-1, 3.5, 60)
PAIRS = {"g11": "x/f_x", "g12": "x/tau_y", "g21": "theta_y/f_x", "g22": "theta_y/tau_y"}


def random_stage(rng: np.random.Generator, n_act: int = 8) -> RigidStage:
    """A stage with lateral CoG offsets, a full inertia tensor and actuators anywhere."""
    a = rng.normal(size=(3, 3))
    inertia = 0.05 * np.eye(3) + 0.02 * (a @ a.T)
    k = rng.normal(size=(3, 3))
    kt = 1000.0 * np.eye(3) + 50.0 * (k + k.T)
    c = rng.normal(size=(3, 3))
    ct = 1.5 * np.eye(3) + 0.1 * (c @ c.T)
    acts = []
    for i in range(n_act):
        d = rng.normal(size=3)
        if i < 6:  # the first six along the axes, so that B has rank 6 whatever the rest
            d = np.eye(3)[i % 3] + 0.2 * d
        acts.append(Actuator(f"a{i}", 0.08 * rng.normal(size=3), d))
    sensors = [Sensor(f"s{j}", 0.06 * rng.normal(size=3), np.eye(3)[j % 3] + 0.3 *
                      rng.normal(size=3)) for j in range(6)]
    sensors.append(Sensor("pitch", np.zeros(3), rng.normal(size=3), "rotation"))
    return RigidStage(
        mass_kg=rng.uniform(3.0, 8.0),
        cog_m=np.array([0.01, -0.01, -0.05]) + 0.01 * rng.normal(size=3),
        inertia_kg_m2=inertia,
        carrier_mass_kg=rng.uniform(0.05, 0.3, size=3),
        carrier_stiffness_n_per_m=rng.uniform(5e3, 2e5, size=3),
        carrier_damping_n_s_per_m=rng.uniform(100.0, 2000.0, size=3),
        rotation_stiffness_nm_per_rad=kt, rotation_damping_nm_s_per_rad=ct,
        actuators=acts, sensors=sensors, control_point_m=0.03 * rng.normal(size=3))


# --- the 2-DOF model is the exact special case -------------------------------------------

def two_dof(params: StageParameters, height: np.ndarray | float, f: np.ndarray
            ) -> dict[str, np.ndarray]:
    """g11 … g22 of eqs. (3)–(7) for a virtual height, constant or one per frequency.

    The closed forms are linear in L_fx, so a frequency-dependent height is
    ``G(0) + L_fx(s) (G(1) − G(0))`` of two closed forms.
    """
    g0, g1 = closed_form(params, 0.0).response(f), closed_form(params, 1.0).response(f)
    g = g0 + np.asarray(height) * (g1 - g0)
    return {"g11": g[0, 0], "g12": g[0, 1], "g21": g[1, 0], "g22": g[1, 1]}


def worst(six: dict[str, np.ndarray], two: dict[str, np.ndarray]) -> float:
    return max(float(np.max(np.abs(six[k] - two[k]) / np.abs(two[k]))) for k in two)


@pytest.mark.parametrize("params", [StageParameters(), SECOND_STAGE], ids=["table1", "second"])
def test_symmetric_stage_reduces_to_the_2dof_model(params: StageParameters) -> None:
    stage = symmetric_stage(params)
    s = 2j * np.pi * FREQ
    cases = [
        (PointDrive("cor"), 0.0),
        (PointDrive("cog"), params.L_g2),
        (PointDrive((0.0, 0.0, -0.033)), -0.033),
        (PointDrive((0.0, 0.0, 0.05)), 0.05),
        (HybridPointDrive(), Hybrid().virtual_height(params, s)),
        (HybridPointDrive(form="c"), Hybrid(form="c").virtual_height(params, s)),
        (HybridPointDrive(cutoff_hz=16.0, order=3), Hybrid(cutoff_hz=16.0, filter_order=3)
         .virtual_height(params, s)),
    ]
    for drive, height in cases:
        r = task_response(stage, drive, FREQ)
        six = {k: r.entry(v) for k, v in PAIRS.items()}
        assert worst(six, two_dof(params, height, FREQ)) < 1e-12, drive


def test_hybrid_towards_the_combined_cog_reduces_to_the_2dof_model() -> None:
    """High point at the combined CoG: g21's s² terms cancel at high frequency, so the
    two models are compared on one height function (checked against the 2-DOF drive's)."""
    params = SECOND_STAGE
    stage = symmetric_stage(params)
    s = 2j * np.pi * FREQ
    drive = HybridPointDrive(low=(0.0, 0.0, -0.015), high="combined", cutoff_hz=(20.0, 5.0, 5.0))
    height = drive.blend(stage).points(s)[:, 0, 2]  # the x force's point, its z
    two_dof_height = Hybrid(low=-0.015, high=params.M_x2 * params.L_g2 / params.total_mass,
                            cutoff_hz=20.0).virtual_height(params, s)
    assert np.max(np.abs(height - two_dof_height)) < 1e-15
    r = task_response(stage, drive, FREQ)
    assert worst({k: r.entry(v) for k, v in PAIRS.items()}, two_dof(params, height, FREQ)) \
        < 1e-12


@pytest.mark.parametrize("params", [StageParameters(), SECOND_STAGE], ids=["table1", "second"])
def test_exact_drive_reduces_to_the_2dof_exact_drive(params: StageParameters) -> None:
    stage = symmetric_stage(params)
    r = task_response(stage, ExactPointDrive(), FREQ)
    height = ExactDecoupling().virtual_height(params, 2j * np.pi * FREQ)
    two = two_dof(params, height, FREQ)
    six = {k: r.entry(v) for k, v in PAIRS.items()}
    assert max(float(np.max(np.abs(six[k] - two[k]) / np.abs(two[k])))
               for k in ("g11", "g12", "g22")) < 1e-12
    # g21 vanishes in both: compare against the CoR drive's coupling
    scale = np.abs(two_dof(params, 0.0, FREQ)["g21"])
    assert np.max(np.abs(six["g21"]) / scale) < 1e-12


def test_symmetric_stage_slice_has_no_other_coupling() -> None:
    r = task_response(symmetric_stage(StageParameters()), PointDrive("cog"), FREQ)
    diag = np.abs(r.entry("x/f_x"))
    for name in ("y/f_x", "z/f_x", "theta_x/f_x", "theta_z/f_x", "x/tau_x", "x/tau_z"):
        assert np.max(np.abs(r.entry(name)) / diag) < 1e-13, name


def test_gravity_term_has_the_2dof_sign() -> None:
    p = StageParameters()
    stage = symmetric_stage(p)
    assert stage.stiffness()[4, 4] == pytest.approx(p.pitch_stiffness, rel=1e-15)
    assert stage.stiffness()[3, 3] == pytest.approx(p.pitch_stiffness, rel=1e-15)
    assert stage.stiffness()[5, 5] == 900.0  # no pendulum about the vertical


def test_gravity_term_is_the_hessian_for_the_rotation_vector() -> None:
    """K_grav against finite differences of m₂ g e_z·exp([θ]×) r_g (the stated convention)."""
    m2, g, r = 5.3, 9.80665, np.array([0.012, -0.007, -0.051])

    def potential(theta: np.ndarray) -> float:
        return float(m2 * g * (expm(skew(theta)) @ r)[2])

    h = 1e-4
    hess = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            ei, ej = h * np.eye(3)[i], h * np.eye(3)[j]
            hess[i, j] = (potential(ei + ej) - potential(ei - ej) - potential(ej - ei)
                          + potential(-ei - ej)) / (4 * h * h)
    k = gravity_stiffness(m2, r, g)
    assert np.max(np.abs(hess - k)) < 1e-6 * np.max(np.abs(k))
    assert k[0, 2] != 0.0  # the lateral offset couples roll and yaw


# --- random stages against the independent sympy derivation -------------------------------

@pytest.mark.parametrize("seed", [1, 2, 3])
def test_random_stage_matches_the_sympy_derivation(seed: int) -> None:
    stage = random_stage(np.random.default_rng(seed))
    m, c, k, b, cs, tc = numeric_rigid_matrices(stage)
    for mine, derived in ((stage.mass(), m), (stage.damping(), c), (stage.stiffness(), k),
                          (stage.input_matrix(), b), (stage.output_matrix(), cs),
                          (stage.control_map(), tc)):
        assert mine.shape == derived.shape
        assert np.max(np.abs(mine - derived)) <= 1e-12 * np.max(np.abs(derived))
    # and the plant it implies: the sympy matrices' response against plant()
    s = 2j * np.pi * FREQ[::6]
    direct = cs @ np.linalg.solve(m * s[:, None, None]**2 + c * s[:, None, None] + k,
                                  np.broadcast_to(b.astype(complex), (s.size, *b.shape)))
    via_plant = np.moveaxis(stage.plant().frequency_response(FREQ[::6]), -1, 0)
    assert np.max(np.abs(via_plant - direct) / np.abs(direct).max(axis=(1, 2))[:, None, None]) \
        < 1e-10


def test_random_stage_task_plant_through_the_chain_is_the_control_point_compliance() -> None:
    stage = random_stage(np.random.default_rng(7))
    s = 2j * np.pi * FREQ
    r = task_response(stage, PointDrive("cog"), FREQ)
    z = stage.dynamic_stiffness(s)
    p = np.eye(6, dtype=complex)
    p[3:, :3] = skew(stage.cog_m)
    direct = stage.control_map() @ np.linalg.solve(z, np.broadcast_to(p, z.shape))
    got = np.moveaxis(r.response, -1, 0)
    assert np.max(np.abs(got - direct)) < 1e-11 * np.max(np.abs(direct))


# --- sensors, actuators, protocol ---------------------------------------------------------

def test_stage_model_protocol() -> None:
    stage = example_stage()
    assert isinstance(stage, StageModel)
    plant = stage.plant()
    assert plant.inputs == signal_names(stage.actuators)
    assert plant.outputs == signal_names(stage.sensors)
    assert signal_names(stage.axes) == ("x", "y", "z", "theta_x", "theta_y", "theta_z")
    assert signal_names(stage.wrench) == ("f_x", "f_y", "f_z", "tau_x", "tau_y", "tau_z")
    assert stage.pose_map().shape == (6, len(stage.sensors))
    np.testing.assert_allclose(stage.pose_map() @ stage.output_matrix(), stage.control_map(),
                               atol=1e-13)
    assert {a.unit for a in stage.actuators} == {"N"}
    g = actuator_response(stage, [3.0]).response[..., 0]
    np.testing.assert_allclose(g, plant.frequency_response([3.0])[..., 0], rtol=1e-10)


def test_unobservable_direction_is_named() -> None:
    sensors = [s for s in box_sensors() if s.name != "x_b"]  # one x sensor: no yaw
    stage = RigidStage(**{**_kwargs(example_stage()), "sensors": sensors})
    with pytest.raises(InputError, match=r"5 of the 6 degrees of freedom: .*theta_z"):
        stage.pose_map()


def test_a_missing_wrench_is_named() -> None:
    acts = [a for a in box_actuators() if not a.name.startswith("z")]
    with pytest.raises(InputError, match=r"span only 4 of the 6 wrench directions: "
                       r"f_z and .*tau_x.* cannot be produced"):
        RigidStage(**{**_kwargs(example_stage()), "actuators": acts})


@pytest.mark.parametrize(("change", "message"), [
    ({"mass_kg": -1.0}, "mass_kg must be positive"),
    ({"inertia_kg_m2": [[0.1, 0.0, 0.0], [0.01, 0.1, 0.0], [0.0, 0.0, 0.1]]}, "symmetric"),
    ({"inertia_kg_m2": [0.1, -0.1, 0.1]}, "positive definite"),
    ({"carrier_damping_n_s_per_m": [1.0, -1.0, 1.0]}, "must be not negative"),
    ({"rotation_stiffness_nm_per_rad": 3 * [1.0], "cog_m": [0.0, 0.0, 0.05]},
     "statically unstable"),
    ({"cog_m": [0.0, 0.0]}, "3 numbers"),
])
def test_bad_stage_values(change: dict[str, object], message: str) -> None:
    with pytest.raises(InputError, match=message):
        RigidStage(**{**_kwargs(example_stage()), **change})


def test_parameter_objects_are_read_only() -> None:
    stage = example_stage()
    with pytest.raises(ValueError, match="read-only"):
        stage.cog_m[0] = 1.0
    with pytest.raises(AttributeError):
        stage.mass_kg = 1.0  # type: ignore[misc]
    with pytest.raises(ValueError, match="read-only"):
        stage.actuators[0].position_m[0] = 1.0


def _kwargs(stage: RigidStage) -> dict[str, object]:
    return {name: getattr(stage, name) for name in (
        "mass_kg", "cog_m", "inertia_kg_m2", "carrier_mass_kg", "carrier_stiffness_n_per_m",
        "carrier_damping_n_s_per_m", "rotation_stiffness_nm_per_rad",
        "rotation_damping_nm_s_per_rad", "actuators", "sensors", "control_point_m", "g")}


def test_matrix_functions_are_batched() -> None:
    stages = [random_stage(np.random.default_rng(seed)) for seed in (21, 22, 23)]
    m = mass_matrix(np.stack([s.carrier_mass_kg for s in stages]),
                    np.array([s.mass_kg for s in stages]),
                    np.stack([s.cog_m for s in stages]),
                    np.stack([s.inertia_kg_m2 for s in stages]))
    k = gravity_stiffness(np.array([s.mass_kg for s in stages]),
                          np.stack([s.cog_m for s in stages]))
    b = actuator_matrix(np.stack([[a.position_m for a in s.actuators] for s in stages]),
                        np.stack([[a.direction for a in s.actuators] for s in stages]))
    rows = sensor_matrix(np.stack([[x.position_m for x in s.sensors] for s in stages]),
                         np.stack([[x.direction for x in s.sensors] for s in stages]),
                         [x.kind == "rotation" for x in stages[0].sensors])
    t = control_point_map(np.stack([s.control_point_m for s in stages]))
    for i, s in enumerate(stages):
        np.testing.assert_array_equal(m[i], s.mass())
        np.testing.assert_array_equal(k[i], s.gravity_stiffness())
        np.testing.assert_array_equal(b[i], s.input_matrix())
        np.testing.assert_array_equal(rows[i], s.output_matrix())
        np.testing.assert_array_equal(t[i], s.control_map())


@pytest.mark.parametrize("nominal", ["suspended", "rigid"])
@pytest.mark.parametrize("params", [StageParameters(), SECOND_STAGE], ids=["table1", "second"])
def test_nominal_axes_are_the_2dof_ones(params: StageParameters, nominal: str) -> None:
    from stagedecouple.loop.design import nominal_axis_coefficients

    x, pitch = nominal_axis_coefficients(params.to_dict(), nominal)  # type: ignore[arg-type]
    axes = symmetric_stage(params).nominal_axes(nominal)  # type: ignore[arg-type]
    for row, want in ((0, x), (1, x), (3, pitch), (4, pitch)):
        np.testing.assert_allclose(axes[row], [float(v) for v in want], rtol=1e-14)
