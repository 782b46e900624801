"""The README's "Beyond the paper" and "The CoG moves, the drive follows", number by number.

Every number those sections state is computed again here from what the tool computes
(the report's data functions, the scenario of ``adapt``, the estimator) or read from the
setting or the test bound it names. The strategies' table is the report's
(``reproduce``'s ``adaptive_comparison.md`` for Table I: 32 Monte Carlo stages, 10 moves,
no worst-case search), which takes seconds; the README says so.
"""

from __future__ import annotations

import inspect
import re
from functools import cache
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import Hybrid
from stagedecouple.drive.implemented import implemented
from stagedecouple.figures.adaptive import (
    DEMO_PAYLOAD,
    DEMO_PLANT,
    adaptive_scenario,
    adaptive_table,
)
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.model.parameters import StageParameters, load_stage
from stagedecouple.report import beyond
from stagedecouple.report.adaptive import ADAPTIVE_SAMPLES, ADAPTIVE_TABLE_MOVES, table_finding
from stagedecouple.studies import adaptation
from stagedecouple.studies.adaptive_scenario import (
    AdaptiveRun,
    ScenarioSettings,
    _converged,
    move_inputs,
)
from stagedecouple.studies.batched_moves import (
    controller_blocks,
    measured_signals,
    run_move,
    sampled_plants,
)
from stagedecouple.studies.cog_estimator import CoGEstimator, EstimatorSettings
from stagedecouple.studies.robust_design import DriveComparison
from stagedecouple.studies.scan import DEFAULT_EXPOSURE_WINDOW_S, ScanProfile
from stagedecouple.studies.uncertainty import default_uncertainty
from test_cog_estimator import NOMINAL, TRUE, _estimate, _relative

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
P = StageParameters()


def _section(title: str) -> str:
    start = README.index(f"\n## {title}")
    return README[start:README.index("\n## ", start + 1)]


BEYOND = _section("Beyond the paper")
ADAPTIVE = _section("The CoG moves, the drive follows")


def _prose(text: str) -> str:
    return " ".join(text.split()).replace("−", "-")


def _says(text: str, *fragments: str) -> None:
    prose = _prose(text)
    for f in fragments:
        assert _prose(f) in prose, f"the README should say: {f}"


def _table(text: str, header_start: str) -> list[list[str]]:
    """The Markdown table whose header row starts with ``header_start``, its body rows."""
    lines = text.splitlines()
    i = next(k for k, line in enumerate(lines) if line.startswith(header_start))
    rows = []
    for line in lines[i + 2:]:
        if not line.startswith("|"):
            break
        rows.append([c.strip() for c in re.split(r"(?<!\\)\|", line.strip())[1:-1]])
    return rows


# --------------------------------------------------------------------------- beyond the paper


def _urad(v: float) -> str:
    return f"{v:.1f}" if v >= 0.05 else f"{v:.2g}"


def test_beyond_cost_table_is_the_reports() -> None:
    study = beyond.decoupling_study(P)
    table = beyond.cost_table(study)
    rows = _table(BEYOND, "| drive | peak θ_y error")
    assert len(rows) == len(table.rows)
    col = {c: table.columns.index(c) for c in table.columns}
    for said, row in zip(rows, table.rows, strict=True):
        assert said[0].startswith(str(row[0]).split(" (")[0]), (said, row[0])
        v = {k: float(row[j]) for k, j in col.items() if k != "drive"}  # type: ignore[arg-type]
        assert said[1] == _urad(v["peak_theta_error_urad"])
        assert said[2] == f"{v['peak_f_x1_n']:.1f} / {v['peak_f_x2_n']:.1f}"
        g, rel = v["peak_g21_urad_per_n"], v["peak_g21_relative_to_cor"]
        if rel < 1e-12:
            assert said[3] == "< 1e-12 (round-off)"
        else:
            assert said[3] == f"{g:.1f} ({rel:.2f})"
    points = beyond.G21_BAND.band_points
    lo, hi = beyond.G21_BAND.band_hz
    _says(BEYOND, f"on {points} log-spaced frequencies from {lo:g} to {hi:g} Hz")


def test_beyond_filter_overshoot_and_exact_force() -> None:
    said = re.search(r"overshoot at the crossover \(max\(\|L\|, \|H\|\) = ([\d., ]+)\)",
                     _prose(BEYOND))
    assert said, "the README's sentence on the overshoot"
    assert beyond._filter_overshoot().startswith(f"1.00, {said.group(1)} for orders")
    table = beyond.cost_table(beyond.decoupling_study(P))

    def force(name: str) -> float:
        row = next(r for r in table.rows if r[0] == name)
        return max(float(row[2]), float(row[3]))  # type: ignore[arg-type]
    assert force("exact") <= force("hybrid, order 1")  # "costs no extra motor force"
    _says(BEYOND, "the order-2 high-pass still rises only as s")
    from stagedecouple.drive.filters import ComplementaryFilter
    assert ComplementaryFilter(1.0, 2).split_power == 1


@cache
def _comparison() -> DriveComparison:
    return beyond.robust_comparison(P)


def test_beyond_robust_table_is_the_reports() -> None:
    c = _comparison()
    sig = inspect.signature(default_uncertainty).parameters
    tol, shift = sig["tolerance"].default, sig["cog_shift"].default
    _says(BEYOND, f"±{100 * tol:g} % on every stage parameter and a payload moving the CoG by "
                  f"±{100 * shift:g} %, {c.n_samples} Monte Carlo stages (seed {c.seed})")
    rows = _table(BEYOND, "| drive | nominal [µrad]")
    assert len(rows) == len(c.rows)
    for said, name, r in zip(rows, c.names, c.rows, strict=True):
        assert said[0].startswith(name) and (r.label in said[0] or name in ("CoR", "CoG"))
        assert said[1:] == [_urad(r.nominal_peak_urad), _urad(r.theta.mean),
                            _urad(r.theta.p95), _urad(r.theta.max),
                            _urad(r.worst.peak_theta_error_urad)], name


def test_beyond_scan_numbers() -> None:
    results = beyond.scan_results(P)
    ma = [r.metrics.ma_theta_urad for r in results]
    said = re.search(r"moving average of the pitch error of (\d+) µrad \(CoR\), (\d+) \(CoG\), "
                     r"(\d+) \(hybrid\) and ([\d.]+) \(exact\)", _prose(BEYOND))
    assert said, "the README's scan sentence"
    assert [said.group(k) for k in (1, 2, 3)] == [f"{v:.0f}" for v in ma[:3]]
    assert said.group(4) == f"{ma[3]:.1g}"
    profile = ScanProfile()
    _says(BEYOND, f"{1e3 * profile.distance_m:g} mm at {1e3 * profile.velocity_m_s:g} mm/s",
          f"{1e3 * DEFAULT_EXPOSURE_WINDOW_S:g} ms exposure window")


# --------------------------------------------------------------------------- adaptive


def test_adaptive_settings_said() -> None:
    _says(ADAPTIVE, f"through a {EstimatorSettings().filter_hz:g} Hz state-variable filter")
    tol = adaptation.SUPERVISOR_TOLERANCE
    _says(ADAPTIVE, f"by more than {100 * tol:g} % is dropped")
    threshold = EstimatorSettings().effect_threshold
    assert adaptation.AdaptationSettings().fit_threshold == threshold
    _says(ADAPTIVE, f"Above {threshold:g} the estimator", f"(ratio at most {threshold:g})")


@cache
def _strategies() -> tuple[object, ...]:
    rows, table, _, _ = adaptive_table(nominal=P,
                                       scenario=ScenarioSettings(moves=ADAPTIVE_TABLE_MOVES),
                                       n_samples=ADAPTIVE_SAMPLES, retune_samples=0,
                                       worst_search=False)
    return rows, table


def test_adaptive_table_is_the_reports_for_table_1() -> None:
    rows, table = _strategies()
    assert table.to_markdown() in ADAPTIVE  # type: ignore[attr-defined]
    _says(ADAPTIVE, table_finding(rows, ADAPTIVE_TABLE_MOVES))  # type: ignore[arg-type]
    sig = inspect.signature(default_uncertainty).parameters
    _says(ADAPTIVE, f"(±{100 * sig['tolerance'].default:g} % on every parameter, "
                    f"±{100 * sig['cog_shift'].default:g} % CoG)",
          f"{ADAPTIVE_SAMPLES} Monte Carlo stages (seed 0), each adaptive stage after "
          f"{ADAPTIVE_TABLE_MOVES} moves", f"the largest of the {ADAPTIVE_SAMPLES} draws")


def test_the_estimator_numbers() -> None:
    exact = _relative(_estimate(10e3).estimate(), "L_g2")
    linear = _relative(_estimate(10e3, intersample="linear").estimate(), "L_g2")
    _says(ADAPTIVE, f"gives L_g2 to {exact:.1e} relative (taken linear between samples: "
                    f"{linear:.1e})")
    cfg = ScenarioSettings(moves=4, pattern=("step",))
    n, seed = 8, 7
    k = controller_blocks(implemented(Hybrid(), NOMINAL).split(NOMINAL),
                          design_axis_controllers(NOMINAL, pole_hz=20.0))
    k = type(k)(*(np.repeat(m[None], n, 0) for m in (k.A, k.B, k.C, k.D)), dt=k.dt)
    plants = sampled_plants([TRUE] * n, cfg.dt)
    est = CoGEstimator.start(NOMINAL, batch=(n,))
    rng = np.random.default_rng(seed)
    for m in range(cfg.moves):
        w = move_inputs(cfg, NOMINAL, m, rng, n)
        est = est.update(*measured_signals(run_move(plants, k, w).signals, w), cfg.dt)
    e = est.estimate()
    rel = e.L_g2 / TRUE.L_g2 - 1.0
    spread = float(rel.std(ddof=1))
    reported = float(np.median(e.std_L_g2)) / abs(TRUE.L_g2) / spread
    _says(ADAPTIVE, f"over {n} noise draws after {cfg.moves} step moves a spread of "
                    f"{spread:.1e} (bias {rel.mean():.0e}), and the standard error the "
                    f"estimator reports is {reported:.1f}× that spread")


@cache
def _demo() -> AdaptiveRun:
    true = load_stage(ROOT / "examples" / "true.toml")
    assert true == P.replace(**DEMO_PLANT)  # the demonstration's stage is adapt's example
    run, _ = adaptive_scenario(nominal=P, plant=true,
                               retune=False)  # re-tuning changes no other strategy
    assert run.settings.payloads == (DEMO_PAYLOAD,) and run.settings.moves == 20
    return run


def _span(values: np.ndarray) -> str:
    lo, hi = f"{float(np.min(values)):.1f}", f"{float(np.max(values)):.1f}"
    return lo if lo == hi else f"{lo}–{hi}"


def test_the_demonstration_per_move() -> None:
    run = _demo()
    a, rule = run.peak_theta_error_urad["adaptive"], run.peak_theta_error_urad["paper rule"]
    pay = DEMO_PAYLOAD.move
    c = DEMO_PAYLOAD
    _says(ADAPTIVE, f"{c.mass_kg:g} kg put on {1e3 * c.height_m:g} mm above the CoR before move "
                    f"{c.move} of {run.settings.moves}")
    assert np.array_equal(a[:2], rule[:2]) and a[2] < rule[2]  # stale for the first two
    steps, scans = np.arange(0, pay, 2), np.arange(1, pay, 2)
    _says(ADAPTIVE, f"then its steps are {a[2]:.1f} µrad and from move 4 {_span(a[4:pay:2])} "
                    f"against the rule's {_span(rule[steps])}, its scans {_span(a[3:pay:2])} "
                    f"against {_span(rule[scans])}")
    after_steps, after_scans = np.arange(pay + 4, 20, 2), np.arange(pay + 1, 20, 2)
    _says(ADAPTIVE, f"after the payload its scans are {_span(a[after_scans])} against the "
                    f"rule's {_span(rule[after_scans])}, and its steps from move {pay + 4} "
                    f"{', '.join(f'{v:.1f}' for v in a[after_steps])} against "
                    f"{_span(rule[pay::2])}")
    factor = inspect.signature(_converged).parameters["factor"].default
    _says(ADAPTIVE, f"(`converged_after_moves {run.converged_after_moves}`: from the third move "
                    f"after the payload within {factor:g}× of the hybrid tuned on the true stage")
    assert run.converged_after_moves == 3  # "the third", in words
    d = {k: (v - getattr(P, k)) * 1e3 for k, v in DEMO_PLANT.items() if k.startswith("L_")}
    _says(ADAPTIVE, f"Table I with the CoG {-d['L_g2']:.0f} mm lower, L_g2 = "
                    f"{1e3 * DEMO_PLANT['L_g2']:.0f} mm, motor 1 {d['L_fx1']:.0f} mm higher and "
                    f"M_x2 = {DEMO_PLANT['M_x2']:g} kg")
    first, second = a[pay] / rule[pay], a[pay + 2] / rule[pay + 2]
    _says(ADAPTIVE, f"in the demonstration {first:.1f}× the rule's step; the move after it is "
                    f"the rule's own, {second:.1f}×")
    rel = np.abs(run.L_g2_estimate_m / run.true_L_g2_m - 1.0)
    _says(ADAPTIVE, f"the estimate is {rel[pay]:.0e} from the truth after the first move, "
                    f"{rel[pay + 1]:.0e} after the second")


def test_the_validity_bounds_are_the_tests() -> None:
    """The sentences on the model's validity state the bounds tests/test_adaptive_validity.py
    asserts (it runs the stages; here its source is read for the bounds)."""
    source = (ROOT / "tests" / "test_adaptive_validity.py").read_text(encoding="utf-8")
    assert "np.nanmax(r.fit_ratio) < 2.0" in source and "noise_scale=noise" in source
    _says(ADAPTIVE, "below 2 at noise ×1 and ×100")
    assert "np.max(ratios[4::2]) < 0.3 and np.max(ratios[5::2]) < 0.6" in source
    assert "cable_stiffness_n_per_m=2000.0, cable_height_m=0.05" in source
    _says(ADAPTIVE, "On the 2 kN/m cable at +50 mm the adaptive steps run below 0.3× the stale "
                    "design's and its scans below 0.6× from the fifth move")
    assert "np.max(_ratios(r)[4:]) < 0.9" in source
    for effect in ("actuator_lag_hz=100.0", "actuator_lag_hz=300.0", "sensor_delay_samples=1",
                   "sensor_delay_samples=2"):
        assert effect in source
    assert "cable_stiffness_n_per_m=3000.0, cable_height_m=0.05" in source
    assert "cable_stiffness_n_per_m=5000.0, cable_height_m=-0.05" in source
    _says(ADAPTIVE, "on a 3 kN/m cable at +50 mm or 5 kN/m at -50 mm, a lag at 100–300 Hz or a "
                    "delay of 1–2 samples every move from the fifth runs below 0.9×")
    assert "ratios[_guarded(r)] <= 1.05" in source and "(moves >= 3)" in source
    assert "rng.uniform(-0.1, 0.1)" in source and "rng.uniform(-0.2, 0.2)" in source
    assert "rng.integers(1, 4)" in source and "[1.0, 100.0]" in source
    _says(ADAPTIVE, "±10 % parameters, ±20 % CoG, 1–3 effects", "noise ×1 and ×100",
          "no move after the third is worse than the stale design by more than 5 %")


@pytest.mark.parametrize("text", [BEYOND, ADAPTIVE])
def test_no_goal_or_unchecked_ratio_left(text: str) -> None:
    prose = _prose(text)
    for gone in ("0.98×", "**14.9**", "0.13×", "goal ≤"):
        assert gone not in prose, gone
