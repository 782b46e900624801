"""The true plant's effects beyond the model (model/effects.py, issue 21 item 8.1): the
[plant] table of a --plant file, and the plants it builds, against independent closed forms."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.closed import closed_loop
from stagedecouple.model.effects import (
    NO_EFFECTS,
    PlantEffects,
    effects_plant,
    load_plant,
    sampled_effects_plant,
)
from stagedecouple.model.lti import zoh
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import plant_system
from stagedecouple.studies.batched_moves import sampled_plants
from test_cli import assert_one_line_error, run

P = StageParameters()


def _dc(effects: PlantEffects, stage: StageParameters = P) -> np.ndarray:
    s = effects_plant(stage.to_dict(), effects)
    return -s.C @ np.linalg.solve(s.A, s.B)       # [2, 3], x_m and θ under unit inputs


def test_cable_static_deflection_is_the_closed_form() -> None:
    """A spring k at height h: K + k b bᵀ, b = (1, h). Independently, by hand: the static
    balance of a force f at height L on x_g1 and θ with the spring's force k (x_g1 + h θ)
    at h, solved by Cramer's rule."""
    k, h = 3000.0, 0.04
    dc = _dc(PlantEffects(cable_stiffness_n_per_m=k, cable_height_m=h))
    kx, kn = P.K_x1, P.K_y - P.M_x2 * P.g * P.L_g2
    det = (kx + k) * (kn + k * h * h) - (k * h) ** 2
    for col, lever in ((0, P.L_fx1), (1, P.L_fx2)):
        x_g1 = ((kn + k * h * h) - k * h * lever) / det
        theta = ((kx + k) * lever - k * h) / det
        assert dc[0, col] == pytest.approx(x_g1 + P.L_m * theta, rel=1e-12)
        assert dc[1, col] == pytest.approx(theta, rel=1e-12)
    # a torque: x_g1 = −k h / det, θ = (K_x1 + k) / det
    assert dc[1, 2] == pytest.approx((kx + k) / det, rel=1e-12)
    assert dc[0, 2] == pytest.approx(-k * h / det + P.L_m * (kx + k) / det, rel=1e-12)


def test_cable_at_the_cor_only_stiffens_x() -> None:
    """h = 0: the spring adds to K_x1 alone (the same plant as a stage with K_x1 + k)."""
    a = effects_plant(P.to_dict(), PlantEffects(cable_stiffness_n_per_m=500.0,
                                                cable_damping_n_s_per_m=20.0))
    b = plant_system(P.replace(K_x1=P.K_x1 + 500.0, C_x1=P.C_x1 + 20.0).to_dict())
    assert np.allclose(a.A, b.A, rtol=1e-13, atol=1e-10) and np.allclose(a.B, b.B)


def test_motor_gains_scale_their_columns() -> None:
    dc0, dc = _dc(NO_EFFECTS), _dc(PlantEffects(motor_gain=(0.8, 1.25)))
    assert np.allclose(dc, dc0 * np.array([0.8, 1.25, 1.0]), rtol=1e-12)


@pytest.mark.parametrize("lag_hz", [100.0, 300.0])
def test_actuator_lag_is_a_first_order_on_every_input(lag_hz: float) -> None:
    f = np.array([3.0, 30.0, 300.0])
    g0 = plant_system(P.to_dict()).frequency_response(f)
    g = effects_plant(P.to_dict(), PlantEffects(actuator_lag_hz=lag_hz)).frequency_response(f)
    lag = 1.0 / (1.0 + 1j * f / lag_hz)
    assert np.allclose(g, g0 * lag, rtol=1e-10)


def test_sensor_delay_is_whole_samples_on_both_outputs() -> None:
    dt, f = 1e-4, np.array([5.0, 50.0, 500.0])
    g0 = zoh(plant_system(P.to_dict()), dt).frequency_response(f)
    g = sampled_effects_plant(P.to_dict(), PlantEffects(sensor_delay_samples=3), dt
                              ).frequency_response(f)
    assert np.allclose(g, g0 * np.exp(-2j * np.pi * f * dt * 3), rtol=1e-10)


def test_no_effects_is_the_model_bit_for_bit() -> None:
    """Without a [plant] table nothing changes: the same arrays, not just close."""
    stages = [P, P.replace(L_g2=-0.06)]
    assert np.array_equal(sampled_plants(stages, 1e-4, NO_EFFECTS).A,
                          sampled_plants(stages, 1e-4).A)
    a = closed_loop(P, Hybrid(), effects=NO_EFFECTS).system
    b = closed_loop(P, Hybrid()).system
    assert np.array_equal(a.A, b.A) and np.array_equal(a.B, b.B)


def test_a_lag_costs_phase_margin() -> None:
    from stagedecouple.loop.margins import loop_margins

    plain = loop_margins(closed_loop(P, Hybrid()))
    lagged = loop_margins(closed_loop(P, Hybrid(),
                                      effects=PlantEffects(actuator_lag_hz=100.0)))
    for key in ("margins", "margins_sampled"):
        fc = plain[key]["x"]["gain_crossover_hz"]
        lost = plain[key]["x"]["phase_margin_deg"] - lagged[key]["x"]["phase_margin_deg"]
        assert lost == pytest.approx(math.degrees(math.atan(fc / 100.0)), rel=0.05)


def _plant_file(folder: Path, plant: dict[str, object] | None, name: str = "true.toml",
                stage: StageParameters = P) -> Path:
    path = folder / name
    data: dict[str, object] = {"stage": stage.to_dict()}
    if plant is not None:
        data["plant"] = plant
    path.write_text(tomli_w.dumps(data))
    return path


def test_load_plant_reads_every_key(tmp_path: Path) -> None:
    table = {"cable_stiffness_n_per_m": 1000, "cable_damping_n_s_per_m": 5.0,
             "cable_height_m": 0.03, "actuator_lag_hz": 200.0, "sensor_delay_samples": 2,
             "motor_gain": [0.9, 1.1]}
    stage, effects = load_plant(_plant_file(tmp_path, table))
    assert stage == P
    assert effects.to_dict() == {**table, "cable_stiffness_n_per_m": 1000.0,
                                 "motor_gain": [0.9, 1.1]}
    assert load_plant(_plant_file(tmp_path, None, "plain.toml"))[1] is NO_EFFECTS


@pytest.mark.parametrize(("table", "words"), [
    ({"cable_stifness_n_per_m": 1.0}, ["[plant]", "cable_stifness_n_per_m",
                                       "did you mean 'cable_stiffness_n_per_m'"]),
    ({"actuator_lag_hz": -5.0}, ["[plant]", "actuator_lag_hz"]),
    ({"actuator_lag_hz": "fast"}, ["[plant]", "actuator_lag_hz", "number"]),
    ({"cable_stiffness_n_per_m": -1.0}, ["[plant]", "cable_stiffness_n_per_m"]),
    ({"cable_height_m": math.inf}, ["[plant]", "cable_height_m"]),
    ({"sensor_delay_samples": 1.5}, ["[plant]", "sensor_delay_samples"]),
    ({"sensor_delay_samples": 1000}, ["[plant]", "sensor_delay_samples"]),
    ({"motor_gain": [1.0]}, ["[plant]", "motor_gain"]),
    ({"motor_gain": [1.0, 0.0]}, ["[plant]", "motor_gain"]),
    ({"motor_gain": [1.0, True]}, ["[plant]", "motor_gain"]),
])
def test_bad_plant_tables_name_file_table_and_key(
        capsys: pytest.CaptureFixture[str], tmp_path: Path, table: dict[str, object],
        words: list[str]) -> None:
    path = _plant_file(tmp_path, table)
    code, out, err = run(capsys, "step", "--drive", "hybrid", "--plant", str(path), "--json")
    assert_one_line_error(code, out, err, str(path), *words)


def test_plant_table_is_refused_on_stage(capsys: pytest.CaptureFixture[str],
                                         tmp_path: Path) -> None:
    """The designer does not know the effects: --stage takes no [plant]."""
    path = _plant_file(tmp_path, {"actuator_lag_hz": 200.0})
    code, out, err = run(capsys, "step", "--drive", "hybrid", "--stage", str(path), "--json")
    assert_one_line_error(code, out, err, str(path), "plant")


def test_step_scan_measure_run_on_the_effects(capsys: pytest.CaptureFixture[str],
                                              tmp_path: Path) -> None:
    plain = _plant_file(tmp_path, None, "plain.toml")
    empty = _plant_file(tmp_path, {}, "empty.toml")
    lag = _plant_file(tmp_path, {"actuator_lag_hz": 150.0, "sensor_delay_samples": 1,
                                 "motor_gain": [0.9, 1.05]}, "lag.toml")

    def out(*argv: str) -> dict[str, object]:
        code, stdout, err = run(capsys, *argv, "--json")
        assert code == 0, err
        data: dict[str, object] = json.loads(stdout)
        data.pop("plant", None)
        return data

    for command in (["step", "--drive", "hybrid"], ["scan", "--drive", "hybrid"]):
        a = out(*command, "--plant", str(plain))
        assert out(*command, "--plant", str(empty)) == a             # bit for bit
        assert out(*command, "--plant", str(lag)) != a
    step = out("step", "--drive", "hybrid", "--plant", str(lag))
    base = out("step", "--drive", "hybrid", "--plant", str(plain))
    assert step["margins_sampled"]["x"]["phase_margin_deg"] < (  # type: ignore[index]
        base["margins_sampled"]["x"]["phase_margin_deg"])  # type: ignore[index]
    csv = tmp_path / "frf.csv"
    code, _, err = run(capsys, "measure", "--lfx", "-0.033", "--plant", str(lag), "--f-max", "100",
                       "--resolution", "2", "--periods", "2", "--out", str(csv))
    assert code == 0, err
    code, stdout, err = run(capsys, "step", "--drive", "hybrid", "--continuous",
                            "--plant", str(lag), "--json")
    assert_one_line_error(code, stdout, err, str(lag), "sensor_delay_samples")
