"""Tests of studies.robust and studies.robust_design (and figures.robust).

The batched step test is checked against the one-at-a-time path
(loop.closed_loop + timeresp.loop_step_responses) on true stages that differ from
the nominal model; the uncertainty set, the Monte Carlo and the worst-case
search against what they must be by their definitions; the robust design
against the paper's rule on the same set, computed separately.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from stagedecouple.drive.drives import Drive, ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.implemented import implemented
from stagedecouple.errors import InputError
from stagedecouple.figures.robust import comparison_figure, robustness_figure
from stagedecouple.loop.closed import closed_loop
from stagedecouple.loop.design import design_axis_controllers
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.loop.timeresp import loop_step_responses
from stagedecouple.model.parameters import StageParameters, parameter_names
from stagedecouple.studies.robust import (
    EvaluationSettings,
    Statistics,
    WorstCaseSettings,
    evaluate_drive,
    worst_case,
)
from stagedecouple.studies.robust_design import (
    DRIVE_NAMES,
    DesignSettings,
    compare_drives,
    paper_rule,
    robust_design,
)
from stagedecouple.studies.uncertainty import (
    PayloadRange,
    UncertaintySet,
    default_uncertainty,
    draw_stages,
)

SMALL_WORST = WorstCaseSettings(corner_parameters=3, starts=1, maxiter=4)
SMALL_DESIGN = DesignSettings(orders=(1, 2), cutoff_factors=(0.5, 1.0, 2.0), refine_starts=1,
                              refine_evaluations=20, rounds=2, corner_parameters=3)
DRIVES: tuple[Drive, ...] = (FixedHeight("cor"), Hybrid(filter_order=2), ExactDecoupling())


def reference_step(nominal: StageParameters, true: StageParameters, drive: Drive) -> tuple:
    """Peak θ_y error (µrad) and motor forces (N) by closed_loop + loop_step_responses."""
    loop = closed_loop(true, implemented(drive, nominal),
                       controllers=design_axis_controllers(nominal))
    m = loop_step_responses([loop])[0].metrics
    assert m.stable and m.peak_theta_error_urad is not None and m.peak_force_n is not None
    return m.peak_theta_error_urad, (m.peak_force_n["f_x1"], m.peak_force_n["f_x2"])


def test_batched_step_test_equals_closed_loop_on_a_different_true_stage(
    stage: StageParameters,
) -> None:
    u = default_uncertainty(stage)
    points = np.random.default_rng(7).uniform(-1.0, 1.0, size=(2, u.dimension))
    trues = [u.stage(stage, z) for z in points]
    assert all(t != stage for t in trues)
    tester = StepTester(stage)
    for drive in DRIVES:
        peaks = tester.run(drive, trues, forces=True)
        assert peaks.stable.all()
        for i, true in enumerate(trues):
            theta, forces = reference_step(stage, true, drive)
            assert peaks.theta_urad[i] == pytest.approx(theta, rel=1e-9)
            assert peaks.force_n[i] == pytest.approx(forces, rel=1e-9)


def test_implemented_drive_splits_on_the_model_not_the_true_stage(table1: StageParameters) -> None:
    true = table1.replace(L_fx1=0.025, L_g2=-0.06)
    drive = implemented(FixedHeight("cog"), table1)
    # the ratio of the nominal model, applied to the true stage's motors
    a = (table1.L_g2 - table1.L_fx2) / (table1.L_fx1 - table1.L_fx2)
    want = true.L_fx2 + a * (true.L_fx1 - true.L_fx2)
    assert drive.virtual_height(true, np.array([1j])).real[0] == pytest.approx(want, rel=1e-12)
    assert want != pytest.approx(true.L_g2)


def test_nominal_point_gives_the_nominal_result(stage: StageParameters) -> None:
    u = default_uncertainty(stage)
    assert u.stage(stage, np.zeros(u.dimension)) == stage
    peaks = StepTester(stage).run(Hybrid(), [stage], forces=True)
    # the drive resolved on the stage itself, the default controllers: the plain step test
    m = loop_step_responses([closed_loop(stage, Hybrid())])[0].metrics
    assert peaks.theta_urad[0] == pytest.approx(m.peak_theta_error_urad, rel=1e-9)
    assert peaks.force_n[0, 1] == pytest.approx(m.peak_force_n["f_x2"], rel=1e-9)


def test_zero_tolerance_worst_case_is_the_nominal(table1: StageParameters) -> None:
    u = UncertaintySet.uniform(0.0)
    r = evaluate_drive(Hybrid(), table1, u, n_samples=5, worst=SMALL_WORST)
    assert r.worst.peak_theta_error_urad == pytest.approx(r.nominal_peak_urad, rel=1e-12)
    assert r.theta.max == pytest.approx(r.nominal_peak_urad, rel=1e-12)
    assert r.worst.params == table1


def test_payload_moves_the_cog_by_the_requested_fraction(stage: StageParameters) -> None:
    r = PayloadRange.cog_shift(stage, fraction=0.2)
    lifted, sunk = r.apply(stage, 1.0).L_g2, r.apply(stage, -1.0).L_g2
    assert lifted == pytest.approx(stage.L_g2 + 0.2 * abs(stage.L_g2), rel=1e-12)
    assert sunk == pytest.approx(stage.L_g2 - 0.2 * abs(stage.L_g2), rel=1e-12)
    assert r.apply(stage, 1.0).M_x2 > stage.M_x2
    assert r.apply(stage, 0.0) == stage


def test_uncertain_parameter_scales_by_its_tolerance(table1: StageParameters) -> None:
    u = UncertaintySet({"K_y": 0.1, "L_m": 0.2})
    s = u.stage(table1, [-1.0, 0.5])
    assert s.K_y == pytest.approx(0.9 * table1.K_y)
    assert s.L_m == pytest.approx(1.1 * table1.L_m)
    assert s.replace(K_y=table1.K_y, L_m=table1.L_m) == table1


def test_seeded_monte_carlo_is_reproducible(table1: StageParameters) -> None:
    u = default_uncertainty(table1)
    a = evaluate_drive(Hybrid(), table1, u, n_samples=12, seed=3, worst=SMALL_WORST)
    b = evaluate_drive(Hybrid(), table1, u, n_samples=12, seed=3, worst=SMALL_WORST)
    c = draw_stages(table1, u, 12, seed=4)
    np.testing.assert_array_equal(a.theta_samples_urad, b.theta_samples_urad)
    np.testing.assert_array_equal(a.g21_samples, b.g21_samples)
    assert a.worst.peak_theta_error_urad == b.worst.peak_theta_error_urad
    assert not np.array_equal(draw_stages(table1, u, 12, seed=3).points, c.points)


def test_worst_case_is_not_below_the_monte_carlo_maximum(table1: StageParameters) -> None:
    u = default_uncertainty(table1)
    for drive in (FixedHeight("cog"), Hybrid()):
        r = evaluate_drive(drive, table1, u, n_samples=20, worst=SMALL_WORST)
        assert r.worst.peak_theta_error_urad >= r.theta.max
        assert r.worst.peak_theta_error_urad > r.nominal_peak_urad
        # the worst point really gives the worst value
        again = StepTester(table1).run(drive, [r.worst.params]).theta_urad[0]
        assert again == pytest.approx(r.worst.peak_theta_error_urad, rel=1e-9)


def test_worst_case_of_one_coordinate_is_at_an_end(table1: StageParameters) -> None:
    """With one uncertain coordinate the search tries both ends; the peak error there is
    no smaller than on a fine grid inside."""
    u = UncertaintySet({"L_g2": 0.1})
    wc = worst_case(FixedHeight("cor"), table1, u, settings=SMALL_WORST)
    grid = [u.stage(table1, [z]) for z in np.linspace(-1.0, 1.0, 21)]
    values = StepTester(table1).run(FixedHeight("cor"), grid).theta_urad
    assert wc.peak_theta_error_urad >= values.max() * (1 - 1e-12)


def test_g21_peak_of_the_exact_drive_vanishes_only_on_the_nominal(table1: StageParameters) -> None:
    u = UncertaintySet({"M_x2": 0.1})
    r = evaluate_drive(ExactDecoupling(), table1, u, n_samples=6, worst=SMALL_WORST)
    band = EvaluationSettings().band()
    cor = np.abs(drive_frequency_response(table1, [FixedHeight("cor")], band).entry("g21")).max()
    assert r.nominal_g21_peak < 1e-6 * cor
    assert r.g21.max > 1e-3 * cor


def test_statistics_match_numpy() -> None:
    v = np.random.default_rng(1).normal(size=37)
    s = Statistics.of(v)
    assert s.p95 == pytest.approx(np.percentile(v, 95))
    assert s.mean == pytest.approx(v.mean()) and s.max == v.max()
    assert math.isinf(Statistics.of([1.0, math.inf]).max)


@pytest.mark.parametrize(
    ("relative", "words"),
    [
        ({"L_g2": 1.2}, ("L_g2", "[0, 1)")),
        ({"K_y": -0.1}, ("K_y",)),
        ({"J_y": math.nan}, ("J_y", "finite")),
        ({"M_x3": 0.1}, ("M_x3", "M_x2")),
        ({"C_x1": "0.1"}, ("C_x1",)),
    ],
)
def test_bad_tolerances_are_refused_naming_the_parameter(
    relative: dict, words: tuple[str, ...]
) -> None:
    with pytest.raises(InputError) as err:
        UncertaintySet(relative)
    for w in words:
        assert w in str(err.value)


def test_bad_payload_shift_is_refused(table1: StageParameters) -> None:
    with pytest.raises(InputError, match="CoG shift"):
        PayloadRange.cog_shift(table1, fraction=1.0)
    with pytest.raises(InputError, match="payload"):
        PayloadRange.cog_shift(table1, fraction=0.2).apply(table1, 1.5)


def test_rejected_stages_are_skipped_and_counted(table1: StageParameters) -> None:
    # L_g2 up to +90 % at low K_y: some draws are statically unstable in pitch
    u = UncertaintySet({"L_g2": 0.9, "K_y": 0.95})
    s = draw_stages(table1.replace(L_g2=2.0), u, 50, seed=0)
    assert s.n_rejected > 0 and len(s) + s.n_rejected == 50
    assert s.points.shape == (len(s), 2)


# --------------------------------------------------------------------------- design


@pytest.fixture(scope="module")
def design_case() -> tuple:
    p = StageParameters()
    u = UncertaintySet({"L_g2": 0.1, "J_y": 0.1, "K_y": 0.1},
                       payload=PayloadRange.cog_shift(p, fraction=0.2))
    sample = draw_stages(p, u, 12, seed=0)
    design = robust_design(p, u, sample=sample, settings=SMALL_DESIGN, worst=SMALL_WORST)
    return p, u, sample, design


def test_robust_design_is_no_worse_than_the_paper_rule(design_case: tuple) -> None:
    p, u, sample, design = design_case
    # the paper's rule, evaluated separately (a fresh tester) on the same set and sample
    paper = evaluate_drive(Hybrid(), p, u, sample=sample, worst=SMALL_WORST)
    assert design.worst.peak_theta_error_urad <= paper.worst.peak_theta_error_urad * (1 + 1e-9)
    assert design.paper_rule_worst.peak_theta_error_urad == pytest.approx(
        paper.worst.peak_theta_error_urad, rel=1e-9)
    # and the design's own worst case, recomputed separately, is what it reports
    again = evaluate_drive(design.drive, p, u, sample=sample, worst=SMALL_WORST)
    assert again.worst.peak_theta_error_urad == pytest.approx(
        design.worst.peak_theta_error_urad, rel=1e-9)
    assert design.improvement_urad >= 0.0
    assert any(c.stage == "refined" for c in design.candidates)


def test_robust_design_respects_the_force_limit(design_case: tuple) -> None:
    p, u, sample, _ = design_case
    paper_force = max(reference_step(p, p, paper_rule(p))[1])
    limit = paper_force + 0.05
    d = robust_design(p, u, sample=sample, force_limit_n=limit, settings=SMALL_DESIGN,
                      worst=SMALL_WORST)
    _, forces = reference_step(p, p, d.drive)
    assert max(forces) <= limit
    assert max(d.nominal_force_n) == pytest.approx(max(forces), rel=1e-9)
    assert all(c.feasible == (c.peak_force_n <= limit and math.isfinite(c.scenario_worst_urad))
               for c in d.candidates)
    assert any(not c.feasible for c in d.candidates)  # the limit binds
    with pytest.raises(InputError, match="force limit"):
        robust_design(p, u, sample=sample, force_limit_n=0.5 * paper_force,
                      settings=DesignSettings(orders=(1,), cutoff_factors=(1.0,),
                                              refine_starts=0), worst=SMALL_WORST)


def test_design_settings_are_checked() -> None:
    with pytest.raises(InputError, match="filter orders"):
        DesignSettings(orders=(5,))
    with pytest.raises(InputError, match="cutoff factor"):
        DesignSettings(cutoff_factors=(0.0,))
    with pytest.raises(InputError, match="force limit"):
        robust_design(StageParameters(), UncertaintySet(), n_samples=1, force_limit_n=-1.0)


def test_comparison_table_and_figure(table1: StageParameters) -> None:
    u = UncertaintySet({"L_g2": 0.1, "M_x2": 0.1})
    cfg = DesignSettings(orders=(1,), cutoff_factors=(0.7, 1.0, 1.4), refine_starts=0,
                         corner_parameters=2)
    c = compare_drives(table1, u, n_samples=6, settings=cfg, worst=SMALL_WORST)
    assert c.names == DRIVE_NAMES
    assert c.row("exact").nominal_peak_urad < 0.1
    assert c.row("hybrid (robust)").worst.peak_theta_error_urad <= \
        c.row("hybrid (paper rule)").worst.peak_theta_error_urad
    lines = c.to_csv().splitlines()
    assert len(lines) == 6 and lines[0].startswith("drive,label,nominal_peak_theta_urad")
    assert lines[4].startswith("hybrid (robust),")
    md = c.to_markdown()
    assert all(f"| {n} |" in md for n in DRIVE_NAMES)
    d = c.to_dict()
    assert [r["name"] for r in d["drives"]] == list(DRIVE_NAMES)
    assert d["robust_design"]["drive"]["filter_order"] == 1
    fig, data = comparison_figure(c)
    assert len(fig.axes) == 2 and data.n_rows == 6
    np.testing.assert_allclose(data.column("peak_theta_error_CoR_mc_rad"),
                               c.row("CoR").theta_samples_urad * 1e-6)
    with pytest.raises(InputError):
        robustness_figure([])


def test_every_stage_parameter_is_uncertain_by_default(table1: StageParameters) -> None:
    u = default_uncertainty(table1)
    assert u.coordinates == (*(n for n in parameter_names() if n != "g"), "payload")
    assert UncertaintySet.uniform(0.1, names=["g"]).relative == {"g": 0.1}  # on request
    assert set(u.relative.values()) == {0.1}


_DESIGN_IN_PROCESSES = """
import json, sys
from stagedecouple.model.parameters import StageParameters
from stagedecouple.studies.robust import WorstCaseSettings
from stagedecouple.studies.uncertainty import UncertaintySet, draw_stages
from stagedecouple.studies.robust_design import DesignSettings, compare_drives, robust_design
p = StageParameters()
u = UncertaintySet({"L_g2": 0.1, "K_y": 0.1})
settings = DesignSettings(orders=(1, 2), cutoff_factors=(0.5, 1.0, 2.0), refine_starts=3,
                          refine_evaluations=12, rounds=2, corner_parameters=2)
worst = WorstCaseSettings(corner_parameters=2, starts=1, maxiter=3)
designs = [robust_design(p, u, sample=draw_stages(p, u, 8, seed=0), settings=settings,
                         worst=worst, jobs=jobs).to_dict(candidates=True) for jobs in (1, 2, 3)]
tables = [compare_drives(p, u, n_samples=8, settings=settings, worst=worst,
                         jobs=jobs).to_dict() for jobs in (1, 2)]
print(json.dumps({"designs": designs, "tables": tables}))
"""


@pytest.mark.slow
def test_the_design_is_the_same_whatever_the_processes_refining() -> None:
    import json
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", _DESIGN_IN_PROCESSES], capture_output=True,
                         text=True, check=True, timeout=600)
    result = json.loads(out.stdout)
    one, two, three = result["designs"]
    assert len(one["candidates"]) > 30 and one["n_step_tests"] > 0
    assert two == one and three == one  # the candidates in order, the step-test count
    table, table_in_two = result["tables"]
    assert len(table["drives"]) == 5 and table_in_two == table
