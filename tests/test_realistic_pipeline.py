"""Logs of a stage the project never saw, from a target it did not write: right or say why.

The independent generator (realistic_target.py: its own model, controller, hold and
imperfections) plays the excitation of ``stagedecouple excitation`` on an unseen stage,
one imperfection at a time, and the pipeline ``estimate → identify → tune`` must end
either with every fitted parameter within 5 % (L_g2 within 1 %) and a tuned hybrid within
10 % of the one tuned on the truth, or with a warning or an error that names the cause.
The fit starts from Table I with only the true M_x2, g and motor heights (a scale and a
drawing), not from the truth.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from realistic_target import (
    UNSEEN_STAGE,
    FlexibleMode,
    HybridSplit,
    Target,
    known_stage_file,
    ratio_for_height,
    read_excitation,
    simulate,
    true_stage_file,
    write_log,
)
from test_cli_identify import run

FITTED = ("M_x1", "C_x1", "K_x1", "J_y", "C_y", "K_y", "L_m", "L_g2")


@pytest.fixture(scope="module")
def bench(tmp_path_factory: pytest.TempPathFactory) -> Iterator[dict[str, Path]]:
    """The truth, the start (Table I + weighed mass + motor heights), a 2-200 Hz excitation."""
    folder = tmp_path_factory.mktemp("realistic")
    truth = true_stage_file(Target(), folder / "true.toml")
    start = known_stage_file(Target(), folder / "known.toml")
    code, _, err = run("excitation", "--out", str(folder / "excitation"), "--stage", str(truth),
                       "--f-max", "200", "--resolution", "2", "--periods", "4")
    assert code == 0, err
    yield {"folder": folder, "truth": truth, "start": start,
           "excitation": folder / "excitation" / "excitation.csv"}


def _frf(bench: dict[str, Path], name: str, target: Target, *estimate: str
         ) -> tuple[Path, str]:
    folder = bench["folder"] / name
    folder.mkdir()
    log = write_log(target, folder / "log.csv", bench["excitation"], seed=1)
    frf = folder / "frf.csv"
    code, _, err = run("estimate", "--log", str(log), "--out", str(frf), *estimate)
    assert code == 0, err
    return frf, err


def _identify(bench: dict[str, Path], frf: Path, *options: str) -> tuple[int, dict[str, Any],
                                                                           str]:
    code, out, err = run("identify", "--frf", str(frf), "--stage", str(bench["start"]),
                         "--json", *options)
    return code, json.loads(out), err


def _errors(fit: dict[str, Any]) -> dict[str, float]:
    return {name: fit["parameters"][name] / UNSEEN_STAGE[name] - 1.0 for name in FITTED}


def _accurate(fit: dict[str, Any]) -> None:
    errors = _errors(fit)
    assert abs(errors["L_g2"]) < 0.01, errors
    assert max(abs(e) for e in errors.values()) < 0.05, errors
    assert fit["fit"]["consistent"] is True, fit["fit"]


def _peak(*argv: str) -> float:
    code, out, err = run("step", *argv, "--json")
    assert code == 0, err
    return float(json.loads(out)["peak_theta_error_urad"])


def test_a_noisy_log_is_right_and_consistent(bench: dict[str, Path]) -> None:
    frf, _ = _frf(bench, "noisy", Target(noise_x_m=1e-9, noise_theta_rad=1e-7))
    code, fit, err = _identify(bench, frf)
    assert code == 0, err
    _accurate(fit)
    assert fit["warnings"] == []
    # F(2, 6)-distributed terms have a long right tail: the mean of 400 of them lies mostly
    # below its expectation
    assert 0.5 < fit["fit"]["cost_per_line"] / fit["fit"]["expected_cost_per_line"] < 1.5


def test_a_delay_is_named_then_identified_known_or_fitted(bench: dict[str, Path]) -> None:
    target = Target(noise_x_m=1e-9, noise_theta_rad=1e-7, delay_samples=1)
    frf, _ = _frf(bench, "delay", target)
    code, fit, err = _identify(bench, frf)
    assert code == 1  # a fit its noise does not explain
    assert fit["fit"]["consistent"] is False
    assert any("1.00 samples" in w and "more delay" in w for w in fit["warnings"]), err
    assert "warning: the phase misfit grows with frequency" in err
    code, known, err = _identify(bench, frf, "--delay-samples", "1")
    assert code == 0, err
    _accurate(known)
    code, fitted, err = _identify(bench, frf, "--fit", ",".join((*FITTED, "delay")))
    assert code == 0, err
    _accurate(fitted)
    delay, error = fitted["delay_samples"], fitted["standard_errors"]["delay"]
    assert abs(delay - 1.0) < max(4.0 * error, 1e-3), (delay, error)
    # tuned with that delay, the hybrid is within 10 % of the one tuned on the truth
    tuned = bench["folder"] / "delay" / "tuned.toml"
    code, _out, err = run("tune", "--frf", str(frf), "--stage", str(bench["start"]),
                         "--delay-samples", "1", "--out", str(tuned))
    assert code == 0, err
    ours = _peak("--stage", str(tuned), "--plant", str(bench["truth"]))
    best = _peak("--stage", str(bench["truth"]), "--drive", "hybrid", "--delay-samples", "1")
    assert abs(ours / best - 1.0) < 0.10, (ours, best)


def test_a_decimated_log_is_right_with_its_loop_rate_and_named_without(
        bench: dict[str, Path]) -> None:
    target = Target(noise_x_m=1e-9, noise_theta_rad=1e-7, decimation=2, loop_rate_line=True)
    frf, _ = _frf(bench, "decimated", target)
    code, fit, err = _identify(bench, frf)
    assert code == 0, err
    _accurate(fit)
    blind, _ = _frf(bench, "decimated-blind",
                    Target(noise_x_m=1e-9, noise_theta_rad=1e-7, decimation=2))
    code, fit, err = _identify(bench, blind)
    assert code == 1 and fit["fit"]["consistent"] is False
    assert any("loop_rate_hz" in w for w in fit["warnings"]), fit["warnings"]
    code, fit, err = _identify(bench, blind, "--accept-inconsistent-fit")
    assert code == 0, err  # the user may overrule the verdict, and is told
    code, _, err = run("estimate", "--log", str(blind.parent / "log.csv"), "--out",
                       str(blind.parent / "again.csv"), "--loop-rate", "10000")
    assert code == 0, err
    code, fit, err = _identify(bench, blind.parent / "again.csv")
    assert code == 0, err
    _accurate(fit)


def test_a_quantized_sensor_without_noise_is_named_with_its_step(bench: dict[str, Path]) -> None:
    frf, err = _frf(bench, "quantized", Target(quantum_x_m=1e-9, quantum_theta_rad=0.05e-6))
    assert "warning:" in err and "quantized in steps of 1e-09 m" in err, err
    code, fit, err = _identify(bench, frf)
    errors = _errors(fit)
    good = abs(errors["L_g2"]) < 0.01 and max(abs(e) for e in errors.values()) < 0.05
    assert good or code == 1
    assert any("quantized in steps of" in w for w in fit["warnings"]), fit["warnings"]


def test_a_clipping_amplifier_is_named_and_not_tuned(bench: dict[str, Path]) -> None:
    records = simulate(Target(), read_excitation(bench["excitation"]))
    peaks = tuple(0.6 * max(float(abs(r[name]).max()) for r in records)
                  for name in ("f_x1", "f_x2", "tau_y"))
    frf, err = _frf(bench, "clipped", Target(clip=peaks))  # type: ignore[arg-type]
    assert "nonlinear distortion" in err and "clipping" in err, err
    code, fit, err = _identify(bench, frf)
    assert code == 1 and fit["fit"]["consistent"] is False
    code, _out, err = run("tune", "--frf", str(frf), "--stage", str(bench["start"]))
    assert code == 1 and "--accept-inconsistent-fit" in err, err


def test_a_wrong_height_header_is_refused_naming_both_heights(bench: dict[str, Path]) -> None:
    frf, _ = _frf(bench, "header", Target(header_L_fx=0.0))
    code, out, err = run("identify", "--frf", str(frf), "--stage", str(bench["start"]))
    assert code == 2 and out == ""
    assert "L_fx = -33.0 mm" in err and "told L_fx = 0.0 mm" in err, err


def test_a_hybrid_left_running_is_refused(bench: dict[str, Path]) -> None:
    hybrid = HybridSplit(ratio_for_height(UNSEEN_STAGE, 0.0),
                         ratio_for_height(UNSEEN_STAGE, UNSEEN_STAGE["L_g2"]), 15.0)
    frf, err = _frf(bench, "hybrid", Target(hybrid=hybrid))
    assert "a hybrid or exact drive was running" in err, err
    code, _out, err = run("tune", "--frf", str(frf), "--stage", str(bench["start"]))
    assert code == 2 and "hybrid" in err, err


def test_an_unmodelled_resonance_is_not_trusted(bench: dict[str, Path]) -> None:
    frf, _ = _frf(bench, "flexible", Target(noise_x_m=1e-9, noise_theta_rad=1e-7,
                                            flexible=FlexibleMode()))
    code, fit, _err = _identify(bench, frf)
    assert code == 1 and fit["fit"]["consistent"] is False, fit["fit"]
    assert any("times what the FRF's noise explains" in w for w in fit["warnings"])
