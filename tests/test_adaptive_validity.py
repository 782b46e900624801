"""The adaptive hybrid knows when its model is wrong (issue 21, item 8): the estimator's
model-validity test, the supervisor's fallback, on unseen stages with the [plant] effects."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import tomli_w

from stagedecouple.drive.drives import Hybrid
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.effects import PlantEffects, parse_plant_table
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.adaptation import Supervisor
from stagedecouple.studies.adaptive_scenario import (
    AdaptiveRun,
    PayloadChange,
    ScenarioSettings,
    run_scenario,
)
from test_cli import run as run_cli

P = StageParameters()


def _unseen(seed: int) -> tuple[StageParameters, PlantEffects]:
    """A stage the model does not know: ±10 % parameters, ±20 % CoG, and [plant] effects
    drawn from the field test's ranges (as a stage file's table would give them)."""
    rng = np.random.default_rng(seed)
    stage = P.replace(**{k: getattr(P, k) * (1.0 + rng.uniform(-0.1, 0.1))
                         for k in ("M_x2", "J_y", "K_x1", "C_x1", "K_y", "C_y")},
                      L_g2=P.L_g2 * (1.0 + rng.uniform(-0.2, 0.2)))
    table = {"cable_stiffness_n_per_m": float(rng.uniform(1000.0, 5000.0)),
             "cable_height_m": float(rng.uniform(-0.06, 0.06)),
             "actuator_lag_hz": float(rng.uniform(100.0, 300.0)),
             "sensor_delay_samples": int(rng.integers(0, 3)),
             "motor_gain": [float(g) for g in rng.uniform(0.9, 1.1, 2)]}
    keep = rng.choice(list(table), size=int(rng.integers(1, 4)), replace=False)
    return stage, parse_plant_table({k: table[k] for k in keep}, "unseen.toml")


def _ratios(r: AdaptiveRun) -> np.ndarray:
    p = r.peak_theta_error_urad
    return np.asarray(p["adaptive"] / p["paper rule"])


def _guarded(r: AdaptiveRun) -> np.ndarray:
    """The moves the supervisor answers for: after the third, and not the first move after
    a payload change (it ran before anything could see the change)."""
    moves = np.arange(r.settings.moves)
    return (moves >= 3) & ~np.isin(moves, [c.move for c in r.settings.payloads])


@pytest.mark.parametrize("noise", [1.0, 100.0])
def test_model_valid_where_the_model_holds(noise: float) -> None:
    r = run_scenario(P, P.replace(L_g2=-0.058, K_y=P.K_y * 1.05),
                     settings=ScenarioSettings(moves=10, noise_scale=noise,
                                      payloads=(PayloadChange(6, 1.0, 0.05),)), retune=False)
    assert r.model_valid.all()
    assert not any("does not fit" in w for w in r.warnings)
    assert np.nanmax(r.fit_ratio) < 2.0
    assert np.all(_ratios(r)[_guarded(r)] <= 1.05)
    assert np.min(_ratios(r)[:6]) < 0.9              # and it still adapts before the payload


@pytest.mark.parametrize(("effects", "found"), [
    (PlantEffects(cable_stiffness_n_per_m=3000.0, cable_height_m=0.05), "a cable"),
    (PlantEffects(cable_stiffness_n_per_m=5000.0, cable_height_m=-0.05), "a cable"),
    (PlantEffects(actuator_lag_hz=100.0), "an actuator lag at 100 Hz"),
    (PlantEffects(actuator_lag_hz=300.0), "an actuator lag at 300 Hz"),
    (PlantEffects(actuator_lag_hz=200.0, sensor_delay_samples=2),
     "an actuator lag at 200 Hz, a delay of 2 samples"),
    (PlantEffects(sensor_delay_samples=1), "a delay of 1 sample"),
])
def test_effects_the_model_lacks_are_estimated(effects: PlantEffects, found: str) -> None:
    """A cable, a lag, a delay: the model alone does not fit the first move, the estimator
    finds the effect, the model with it fits, and the adaptation improves on the stale design."""
    r = run_scenario(P, P.replace(L_g2=-0.058), settings=ScenarioSettings(moves=6), retune=False,
                     effects=effects)
    assert r.model_valid.all() and np.nanmax(r.fit_ratio) < 2.0
    assert len(r.warnings) == 1 and r.warnings[0].startswith("move 0: ")
    said = re.search(r"estimated (.*), the adaptation", r.warnings[0])
    assert said is not None
    lag = re.search(r"lag at ([0-9.]+) Hz", found)
    if lag is None:
        assert said[1] == found
    else:                                                    # the lag to 2 %, with noise
        estimated = re.search(r"lag at ([0-9.]+) Hz", said[1])
        assert estimated is not None
        assert float(estimated[1]) == pytest.approx(float(lag[1]), rel=0.02)
        assert re.sub(r"[0-9.]+ Hz", "", said[1]) == re.sub(r"[0-9.]+ Hz", "", found)
    assert np.all(_ratios(r)[3:] <= 1.05)
    assert np.max(_ratios(r)[4:]) < 0.9                      # it adapts, steps and scans


def test_the_cable_that_adaptation_used_to_win_on_is_won_back() -> None:
    """2 kN/m at +50 mm: the old code ran 0.49–0.54x the stale design, the freeze 1.0x; tuned
    on the estimated stage with its cable the steps and the scans are both better than that."""
    r = run_scenario(P, P.replace(L_g2=-0.058), settings=ScenarioSettings(moves=8), retune=False,
                     effects=PlantEffects(cable_stiffness_n_per_m=2000.0, cable_height_m=0.05))
    ratios = _ratios(r)
    assert np.max(ratios[4::2]) < 0.3 and np.max(ratios[5::2]) < 0.6     # steps, scans


def test_motor_gains_are_not_estimated_and_freeze() -> None:
    """Motor gains scale the x row's forces like a mass scales its acceleration: with M_x1
    the one mass given, they are not separable; the model stays invalid and frozen."""
    r = run_scenario(P, P.replace(L_g2=-0.058), settings=ScenarioSettings(moves=6), retune=False,
                     effects=PlantEffects(motor_gain=(0.9, 1.1)))
    assert not r.model_valid.all()
    first = int(np.flatnonzero(~r.model_valid)[0])
    assert first <= 3
    assert "motor gains" in r.warnings[0] and "frozen" in r.warnings[0]
    assert r.frozen[first:].all()
    assert np.all(_ratios(r)[3:] <= 1.05)


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("noise", [1.0, 100.0])
def test_unseen_stages_never_worse_than_stale(seed: int, noise: float) -> None:
    """The goal: on unseen stages with the effects, noise, a computation delay and a payload
    change, no guarded move is worse than the stale design by more than 5 %."""
    stage, effects = _unseen(seed)
    cfg = ScenarioSettings(moves=12, noise_scale=noise, seed=seed,
                           loop=LoopSettings(delay_samples=seed % 2),
                           payloads=(PayloadChange(6, 1.0, 0.05),))
    r = run_scenario(P, stage, settings=cfg, retune=False, effects=effects)
    ratios = _ratios(r)
    assert np.all(np.isfinite(ratios))
    assert np.all(ratios[_guarded(r)] <= 1.05), (effects, np.round(ratios, 3))


def test_supervisor_falls_back_to_the_last_design_that_did_better() -> None:
    stale = Hybrid().resolved(P)
    good = Hybrid(high=-0.056).resolved(P)
    bad = Hybrid(high=-0.07).resolved(P)
    s = Supervisor(stale, P, ("step", "scan"))
    s, _, _ = s.observe(stale, "step", 15.0, False)
    assert not s.ready
    s, _, _ = s.observe(stale, "scan", 40.0, False)
    assert s.ready
    s, back, _ = s.observe(good, "step", 12.0, False, (0.79, 0.25, 13.0))
    s, back2, _ = s.observe(good, "scan", 40.5, False, (0.79, 0.25, 13.0))
    assert back is None and back2 is None
    s, back, note = s.observe(bad, "step", 15.6, False, (0.79, 0.1, 13.0))
    assert back == good and note is not None and "worse" in note
    assert s.blocked((0.79, 0.1, 13.0)) and not s.blocked((0.79, 0.25, 13.0))
    s, back, _ = s.observe(good, "step", 30.0, True)           # a change: stale again
    assert back == stale and not s.ready and s.blocked((0.79, 0.1, 13.0))


def test_adapt_cli_says_the_model_is_wrong(capsys: pytest.CaptureFixture[str],
                                           tmp_path: Path) -> None:
    plant = tmp_path / "true.toml"
    plant.write_text(tomli_w.dumps({"stage": P.replace(L_g2=-0.058).to_dict(),
                                    "plant": {"motor_gain": [0.9, 1.1]}}))
    argv = ["adapt", "--plant", str(plant), "--moves", "4", "--no-retune", "--no-robust"]
    code, out, err = run_cli(capsys, *argv, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["model_valid"][-1] is False
    assert len(data["warnings"]) == 1 and "motor gains" in data["warnings"][0]
    assert data["plant_effects"]["motor_gain"] == [0.9, 1.1]
    code, out, err = run_cli(capsys, *argv)
    assert code == 0
    assert [line for line in err.splitlines() if line.startswith("warning: ")] == [
        f"warning: {data['warnings'][0]}"]
