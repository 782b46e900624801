"""The independent target-log generator (tests/realistic_target.py), and today's pipeline on it.

The generator's stage is checked against the paper's eqs. (3)-(7), transcribed here from
/work/shared/paper.txt, and against the package's own closed forms and sampled model (the
oracle that the two implementations agree on the nominal case); its loop against its own
stability check; its options against what they promise. Then a clean and a noisy log of an
unseen stage go through ``stagedecouple estimate`` and ``identify`` in-process. The logs
with imperfections (delay, decimation, clipping, ...) are run by tests/realistic_table.py;
no test here pins what the pipeline does with them today.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pytest
from scipy import signal

from realistic_target import (
    TABLE_I,
    UNSEEN_STAGE,
    Excitation,
    FlexibleMode,
    HybridSplit,
    Target,
    known_stage_file,
    plant_frf,
    plant_state_space,
    ratio_for_height,
    read_excitation,
    rigid_equivalent,
    simulate,
    spectral_radius,
    true_stage_file,
    write_log,
    zoh,
    zoh_frf,
)
from stagedecouple.drive.drives import FixedHeight
from stagedecouple.experiment.estimate import estimate_frf
from stagedecouple.experiment.frf import read_frf
from stagedecouple.experiment.logs import read_log
from stagedecouple.experiment.measurement import sampled_model_frf
from stagedecouple.model.parameters import StageParameters
from stagedecouple.model.plant import closed_form
from test_cli_identify import run

BAND = ("--f-max", "200", "--resolution", "2", "--periods", "2")
"""5000 samples a period at 10 kHz, 100 lines, one transient period and two averaged."""
STAGES = {"table1": TABLE_I, "unseen": UNSEEN_STAGE}
HEIGHTS = (0.0, -0.033, 0.021)
FREQS = np.array([0.3, 7.0, 13.4, 50.0, 400.0, 3000.0])
FITTED = ("M_x1", "C_x1", "K_x1", "J_y", "C_y", "K_y", "L_m", "L_g2")


def paper_frf(v: Mapping[str, float], L_fx: float, f: np.ndarray) -> np.ndarray:
    """Eqs. (3)-(7) as printed (eq. (4) is θ_y/f_x and eq. (5) x_m/τ_y, both over D(s))."""
    m1, m2, c1, k1 = v["M_x1"], v["M_x2"], v["C_x1"], v["K_x1"]
    j, cy, ky, lm, lg, g = v["J_y"], v["C_y"], v["K_y"], v["L_m"], v["L_g2"], v["g"]
    s = 2j * np.pi * f
    d = (((m1 + m2) * j + m1 * m2 * lg**2) * s**4
         + ((m1 + m2) * cy + (j + m2 * lg**2) * c1) * s**3
         + ((j + m2 * lg**2) * k1 + (m1 + m2) * (ky - m2 * lg * g) + cy * c1) * s**2
         + (cy * k1 + c1 * (ky - lg * m2 * g)) * s
         + k1 * (ky - lg * m2 * g))
    g11 = ((j + L_fx * lm * m1 - (L_fx - lg) * (lg - lm) * m2) * s**2
           + (cy + L_fx * lm * c1) * s + ky + L_fx * lm * k1 - lg * m2 * g) / d
    g21 = ((L_fx * m1 + (L_fx - lg) * m2) * s**2 + L_fx * c1 * s + L_fx * k1) / d
    g12 = ((lm * m1 + (lm - lg) * m2) * s**2 + lm * c1 * s + lm * k1) / d
    g22 = ((m1 + m2) * s**2 + c1 * s + k1) / d
    return np.array([[g11, g12], [g21, g22]])


def rel(got: np.ndarray, want: np.ndarray) -> float:
    return float(np.max(np.abs(got - want) / np.abs(want)))


@pytest.mark.parametrize("name", STAGES)
@pytest.mark.parametrize("height", HEIGHTS)
def test_the_model_is_the_papers(name: str, height: float) -> None:
    stage = STAGES[name]
    got = plant_frf(stage, height, FREQS)
    assert rel(got, paper_frf(stage, height, FREQS)) < 1e-10
    package = closed_form(StageParameters(**stage), height).response(FREQS)
    assert rel(got, package) < 1e-10


@pytest.mark.parametrize("name", STAGES)
def test_the_state_space_puts_each_motor_at_its_height(name: str) -> None:
    stage = STAGES[name]
    a, b, c = plant_state_space(stage)
    s = 2j * np.pi * FREQS
    h = np.array([c @ np.linalg.solve(si * np.eye(a.shape[0]) - a, b) for si in s])
    h = np.moveaxis(h, 0, -1)  # [output, (f_x1, f_x2, tau_y), f]
    assert rel(h[:, 0], plant_frf(stage, stage["L_fx1"], FREQS)[:, 0]) < 1e-9
    assert rel(h[:, 1], plant_frf(stage, stage["L_fx2"], FREQS)[:, 0]) < 1e-9
    assert rel(h[:, 2], plant_frf(stage, 0.0, FREQS)[:, 1]) < 1e-9


@pytest.mark.parametrize("name", STAGES)
def test_the_zoh_plant_is_the_packages_sampled_model(name: str) -> None:
    stage = STAGES[name]
    f = np.array([1.0, 13.0, 200.0, 1000.0, 4000.0])
    got = zoh_frf(stage, -0.033, f, 10e3)
    want = sampled_model_frf(StageParameters(**stage), FixedHeight(-0.033), f, 10e3)
    assert rel(got, want) < 1e-9
    assert rel(got[:, :, :1], plant_frf(stage, -0.033, f[:1])) < 1e-3  # the hold: T/2 at 1 Hz


def test_zoh_is_exact_on_a_double_integrator() -> None:
    ad, bd = zoh(np.array([[0.0, 1.0], [0.0, 0.0]]), np.array([[0.0], [1.0]]), 0.1)
    assert np.allclose(ad, [[1.0, 0.1], [0.0, 1.0]]) and np.allclose(bd, [[0.005], [0.1]])


def test_a_flexible_payload_is_the_rigid_equivalent_below_its_mode() -> None:
    mode = FlexibleMode()
    rigid = rigid_equivalent(UNSEEN_STAGE, mode)
    assert rigid["M_x2"] == UNSEEN_STAGE["M_x2"] + mode.mass_kg
    a, b, c = plant_state_space(UNSEEN_STAGE, mode)
    ratio = ratio_for_height(UNSEEN_STAGE, -0.033)
    f = np.array([0.5, 2.0, 330.0, 360.0, 400.0, 450.0])
    h = np.moveaxis(np.array([c @ np.linalg.solve(2j * np.pi * fi * np.eye(a.shape[0]) - a, b)
                              for fi in f]), 0, -1)
    g_flex = np.stack([ratio * h[:, 0] + (1 - ratio) * h[:, 1], h[:, 2]], axis=1)
    g_rigid = plant_frf(rigid, -0.033, f)
    assert rel(g_flex[:, :, :2], g_rigid[:, :, :2]) < 1e-3
    assert rel(g_flex[:, :, 2:], g_rigid[:, :, 2:]) > 0.1  # the mode shows near 350 Hz


@pytest.mark.parametrize("target", [
    Target(), Target(stage=TABLE_I), Target(delay_samples=1), Target(delay_samples=2),
    Target(flexible=FlexibleMode()), Target(L_fx=0.0),
    Target(hybrid=HybridSplit(ratio_for_height(UNSEEN_STAGE, 0.0),
                              ratio_for_height(UNSEEN_STAGE, -0.04), 15.0)),
], ids=["clean", "table1", "delay1", "delay2", "flexible", "cor", "hybrid"])
def test_the_targets_controllers_stabilize(target: Target) -> None:
    assert spectral_radius(target) < 1.0


def test_an_unstable_loop_is_refused() -> None:
    wild = Target(bandwidth_hz=1500.0, delay_samples=2)
    assert spectral_radius(wild) > 1.0
    r = np.cos(2 * np.pi * np.arange(100) / 100)
    with pytest.raises(ValueError, match="unstable"):
        simulate(wild, Excitation(10e3, 100, ((r, 0 * r), (0 * r, r))), periods=1)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """The excitation, the true and known stage files, a clean and a noisy log, their FRFs."""
    folder = tmp_path_factory.mktemp("realistic")
    code, _, err = run("excitation", *BAND, "--out", str(folder / "exc"))
    assert code == 0, err
    target = Target()
    paths = {"folder": folder, "exc": folder / "exc" / "excitation.csv",
             "true": true_stage_file(target, folder / "true.toml"),
             "known": known_stage_file(target, folder / "known.toml")}
    noisy = target.with_(noise_x_m=1e-9, noise_theta_rad=0.1e-6)
    for name, t, suffix in (("clean", target, ".csv"), ("mat", target, ".mat"),
                            ("noisy", noisy, ".csv")):
        paths[name] = write_log(t, folder / f"{name}{suffix}", paths["exc"], seed=0)
        paths[f"{name}-frf"] = folder / f"{name}-frf.csv"
        code, _, err = run("estimate", "--log", str(paths[name]), "--out",
                           str(paths[f"{name}-frf"]))
        assert code == 0, err
    return paths


def identified(files: dict[str, Path], log: str, stage: str) -> dict:
    code, out, err = run("identify", "--frf", str(files[f"{log}-frf"]), "--stage",
                         str(files[stage]), "--json")
    assert code == 0, err
    result: dict = json.loads(out)
    assert result["converged"] and tuple(result["fitted"]) == FITTED
    return result


def relative_errors(result: dict) -> dict[str, float]:
    truth = Target().rigid_stage()
    return {k: abs(result["parameters"][k] - truth[k]) / abs(truth[k]) for k in FITTED}


def test_a_clean_log_estimates_the_sampled_plant(files: dict[str, Path]) -> None:
    frf = read_frf(files["clean-frf"])
    assert frf.L_fx == -0.033 and frf.sample_rate_hz == 10e3
    # what the integrators (slowest closed-loop pole near 2.5 Hz) leave after one skipped period
    assert rel(frf.response, zoh_frf(UNSEEN_STAGE, -0.033, frf.frequency_hz, 10e3)) < 1e-4


def test_the_mat_log_is_the_csv_log(files: dict[str, Path]) -> None:
    csv, mat = read_log(files["clean"]), read_log(files["mat"])
    assert mat.L_fx == csv.L_fx and mat.period_samples == csv.period_samples == 5000
    assert all(np.array_equal(a, b) for a, b in zip(csv.records, mat.records, strict=True))


@pytest.mark.parametrize("stage", ["true", "known"])
def test_a_clean_log_identifies_the_unseen_stage(files: dict[str, Path], stage: str) -> None:
    """From the truth, and from Table I with only M_x2, g and the motor heights known."""
    worst = max(relative_errors(identified(files, "clean", stage)).values())
    assert worst < 1e-3


def test_a_noisy_log_identifies_within_its_standard_errors(files: dict[str, Path]) -> None:
    result = identified(files, "noisy", "known")
    truth = Target().rigid_stage()
    for k in FITTED:
        off = abs(result["parameters"][k] - truth[k])
        assert off < 6.0 * result["standard_errors"][k], k
    assert max(relative_errors(result).values()) < 1e-2
    coherence = read_frf(files["noisy-frf"]).coherence
    assert coherence is not None and float(coherence.min()) < 0.999


# --------------------------------------------------------------------------- the options


LINES_HZ = np.array([20.0, 60.0, 140.0, 300.0])
"""The lines of :func:`short`, Hz."""
SKIP = 20


@pytest.fixture(scope="module")
def short() -> Excitation:
    """A 4-line multisine, 500 samples a period at 10 kHz (20 Hz lines), 22 periods.

    The first 20 are skipped (:data:`SKIP`): 1 s, 15 time constants of the slowest pole of
    the target's loop (its integrators, near 2.5 Hz).
    """
    n = np.arange(500)
    rng = np.random.default_rng(1)
    phases = rng.uniform(0, 2 * np.pi, (2, 4))
    lines = np.array([1, 3, 7, 15])
    r = [np.tile(np.cos(2 * np.pi * np.outer(lines, n) / 500 + p[:, None]).sum(axis=0), 22)
         for p in phases]
    return Excitation(10e3, 500, ((r[0], 0 * r[0]), (0 * r[1], r[1])))


def log_of(target: Target, exc: Excitation, path: Path) -> np.ndarray:
    """The FRF of the target's log by the package's estimator (a measuring tool here)."""
    log = read_log(write_log(target, path, exc))
    return estimate_frf(log, skip_periods=SKIP).response


def motor_columns(stage: Mapping[str, float], f: np.ndarray) -> np.ndarray:
    """The ZOH plant at 10 kHz per motor: ``[output, (f_x1, f_x2, tau_y), f]``."""
    a, b, c = plant_state_space(stage)
    ad, bd = zoh(a, b, 1e-4)
    z = np.exp(2j * np.pi * f * 1e-4)
    return np.moveaxis(np.array([c @ np.linalg.solve(zi * np.eye(4) - ad, bd) for zi in z]),
                       0, -1)




def test_a_delay_appears_as_z_to_the_minus_n(short: Excitation, tmp_path: Path) -> None:
    got = log_of(Target(delay_samples=2), short, tmp_path / "d.csv")
    z = np.exp(2j * np.pi * LINES_HZ * 1e-4)
    assert rel(got, zoh_frf(UNSEEN_STAGE, -0.033, LINES_HZ, 10e3) * z**-2) < 1e-6


def test_the_hybrid_splits_by_its_filter(short: Excitation, tmp_path: Path) -> None:
    hybrid = HybridSplit(0.75, 0.4, 30.0)
    got = log_of(Target(hybrid=hybrid), short, tmp_path / "h.csv")
    b, a = signal.bilinear([1.0, 0.0], [1.0, 2 * np.pi * 30.0], fs=10e3)
    _, high = signal.freqz(b, a, worN=LINES_HZ, fs=10e3)
    ratio = hybrid.a_low + (hybrid.a_high - hybrid.a_low) * high
    p = motor_columns(UNSEEN_STAGE, LINES_HZ)
    assert rel(got[:, 0], ratio * p[:, 0] + (1 - ratio) * p[:, 1]) < 1e-6
    assert rel(got[:, 1], p[:, 2]) < 1e-6


def test_motor_gains_scale_the_applied_forces_not_the_log(short: Excitation,
                                                          tmp_path: Path) -> None:
    got = log_of(Target(motor_gains=(1.1, 0.9, 1.05)), short, tmp_path / "g.csv")
    a = ratio_for_height(UNSEEN_STAGE, -0.033)
    p = motor_columns(UNSEEN_STAGE, LINES_HZ)
    assert rel(got[:, 0], 1.1 * a * p[:, 0] + 0.9 * (1 - a) * p[:, 1]) < 1e-6
    assert rel(got[:, 1], 1.05 * p[:, 2]) < 1e-6


def test_the_log_holds_the_unclipped_commands(short: Excitation) -> None:
    free = simulate(Target(), short)
    limits = tuple(0.6 * float(np.max(np.abs(free[0][k]))) for k in ("f_x1", "f_x2"))
    clipped = simulate(Target(clip=(*limits, math.inf)), short)
    assert float(np.max(np.abs(clipped[0]["f_x1"]))) > limits[0]
    assert not np.allclose(clipped[0]["x_m"], free[0]["x_m"])


def test_readings_are_quantized_to_the_step(short: Excitation) -> None:
    out = simulate(Target(quantum_x_m=1e-9, quantum_theta_rad=0.05e-6), short)[1]
    for name, q in (("x_m", 1e-9), ("theta_y", 0.05e-6)):
        steps = out[name] / q
        assert np.allclose(steps, np.round(steps), atol=1e-6) and np.unique(steps).size > 10


def test_decimation_logs_every_kth_sample_at_the_logs_rate(short: Excitation,
                                                           tmp_path: Path) -> None:
    path = write_log(Target(decimation=2, loop_rate_line=True), tmp_path / "dec.csv", short)
    assert path.read_text().splitlines()[3] == "# loop_rate_hz = 10000.0"
    log = read_log(path)
    assert log.sample_rate_hz == 5e3 and log.period_samples == 250 and log.periods(1) == 22
    full = simulate(Target(), short)
    assert np.array_equal(log.signal(2, "theta_y"), full[1]["theta_y"][::2])


def test_logging_faults(short: Excitation, tmp_path: Path) -> None:
    plain = write_log(Target(), tmp_path / "plain.csv", short).read_text().splitlines()
    faulty = write_log(Target(x_m_unit="um", time_since_boot_s=3600.0, text_column="mode",
                              header_L_fx=0.0, partial_samples=(7, 11)),
                       tmp_path / "faulty.csv", short).read_text().splitlines()
    assert plain[2] == "# L_fx = -0.033" and faulty[2] == "# L_fx = 0.0"
    names = faulty[4].split(",")
    assert names[-1] == "mode" and plain[4] == ",".join(names[:-1])
    rows = [line.split(",") for line in faulty[5:]]
    assert len(rows) == 2 * (22 * 500 + 7 + 11) and {row[-1] for row in rows} == {"ok"}
    t = np.array([float(row[0]) for row in rows])
    assert np.array_equal(t, t.astype(np.float32)) and t[0] == 3600.0
    assert np.unique(np.diff(t[:100])).size > 1  # float32 at 3600 s: steps of 2.4e-4 or 0
    first = [float(row[2]) for row in rows[:8]]
    assert first[:7] == [0.0] * 7 and first[7] != 0.0  # at rest before the excitation
    plain_x = np.array([float(line.split(",")[7]) for line in plain[5:505]])
    faulty_x = np.array([float(row[7]) for row in rows[7:507]])
    assert np.allclose(faulty_x, 1e6 * plain_x, rtol=1e-12, atol=0.0)


def test_the_excitation_files_read_alike(files: dict[str, Path]) -> None:
    csv = read_excitation(files["exc"])
    mat = read_excitation(files["exc"].with_suffix(".mat"))
    assert csv.sample_rate_hz == mat.sample_rate_hz == 10e3 and csv.periods() == 3
    assert all(np.array_equal(a, b) for pa, pb in zip(csv.signals, mat.signals, strict=True)
               for a, b in zip(pa, pb, strict=True))
