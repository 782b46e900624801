"""What makes ``reproduce`` fast must not change what it shows (issue 11, goal 5).

* :func:`~stagedecouple.report.sections.render_png` gives the pixels of ``savefig``;
* the parent process of a run with workers imports neither matplotlib nor scipy
  (the sections are :class:`~stagedecouple.report.sections.Deferred`, their contexts
  plain values), and the sections go longest first;
* the robustness shortcuts give the numbers of the plain paths:
  :meth:`UncertaintySet.stage_arrays` those of :meth:`UncertaintySet.stage`, the
  batched peak |g21| the per-stage frequency responses, the cached controller the one
  built anew.

No time is asserted (``benchmarks/bench_reproduce.py`` measures them).
"""

from __future__ import annotations

import io
import json
import pickle
import subprocess
import sys
from pathlib import Path

import numpy as np
import PIL.Image
import pytest
from matplotlib.figure import Figure

from stagedecouple.drive.drives import ExactDecoupling, FixedHeight, Hybrid
from stagedecouple.drive.implemented import implemented
from stagedecouple.loop.frequency import drive_frequency_response
from stagedecouple.loop.step_tester import StepTester
from stagedecouple.model.lti import StateSpace
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report import reproduce as report
from stagedecouple.report.sections import (
    Deferred,
    OutputFile,
    Parts,
    PrintedTable,
    SectionOutput,
    merged,
    render_png,
)
from stagedecouple.studies import robust, uncertainty

P = StageParameters()


def _figure() -> Figure:
    fig = Figure(figsize=(3, 2), layout="constrained")
    ax = fig.subplots()
    x = np.linspace(1.0, 1000.0, 2000)
    ax.semilogx(x, np.sin(np.log(x) * 3), label=r"$L_{fx}$ = −15.0 mm")
    ax.set_xlabel("frequency [Hz]")
    ax.set_title("an axes title")
    ax.legend()
    fig.suptitle("a title")
    return fig


def test_render_png_gives_the_pixels_of_savefig() -> None:
    buffer = io.BytesIO()
    _figure().savefig(buffer, format="png", dpi=report_dpi())
    expected = np.asarray(PIL.Image.open(io.BytesIO(buffer.getvalue())).convert("RGB"))
    image = PIL.Image.open(io.BytesIO(render_png(_figure())))
    assert image.mode == "RGB"  # opaque: no alpha channel to store
    assert image.info["dpi"] == pytest.approx((report_dpi(), report_dpi()), abs=0.1)  # pHYs: px/m
    assert "Matplotlib" in image.info["Software"]
    np.testing.assert_array_equal(np.asarray(image), expected)


def test_render_png_keeps_transparency() -> None:
    fig = _figure()
    fig.patch.set_alpha(0.0)
    image = PIL.Image.open(io.BytesIO(render_png(fig)))
    assert image.mode == "RGBA"
    assert np.asarray(image)[..., 3].min() == 0


def report_dpi() -> int:
    from stagedecouple.figures.style import DPI

    return DPI


def test_deferred_pickles_as_names_and_runs_the_function() -> None:
    build = Deferred("stagedecouple.report.paper", "assumptions_section")
    again = pickle.loads(pickle.dumps(build))
    assert again == build
    from stagedecouple.report.paper import assumptions_section

    assert again(P).context == assumptions_section(P).context


def test_every_section_is_deferred_and_has_a_cost() -> None:
    keys = set()
    for s in report.SECTIONS:
        builds = s.build.parts if isinstance(s.build, Parts) else (s.build,)
        for j, build in enumerate(builds):
            assert isinstance(build, Deferred), s.key
            assert callable(build.resolve())
            keys.add(f"{s.key}/{j}" if isinstance(s.build, Parts) else s.key)
    assert set(report.SECTION_COST_S) <= keys
    costs = [report.SECTION_COST_S.get(
        f"{report.SECTIONS[i].key}/{j}" if isinstance(report.SECTIONS[i].build, Parts)
        else report.SECTIONS[i].key, 0.0) for i, j, _ in report._tasks(report.SECTIONS)]
    assert costs == sorted(costs, reverse=True)  # longest first
    assert len(report._tasks(report.SECTIONS)) == len(report.SECTIONS) + 1  # adaptive: 2 parts


def test_parts_merge_in_order_and_refuse_a_shared_key() -> None:
    a = SectionOutput(context={"a": 1}, files=(OutputFile("a.csv", b"a"),))
    b = SectionOutput(context={"b": 2}, files=(OutputFile("b.csv", b"b"),))
    both = merged([a, b])
    assert both.context == {"a": 1, "b": 2}
    assert [f.name for f in both.all_files()] == ["a.csv", "b.csv"]
    with pytest.raises(ValueError, match="'a'"):
        merged([a, a])


@pytest.mark.slow
def test_the_adaptive_parts_are_the_adaptive_section() -> None:
    from stagedecouple.report.adaptive import adaptive_report_section

    whole = adaptive_report_section(P)
    section = next(s for s in report.SECTIONS if s.key == "adaptive")
    assert isinstance(section.build, Parts)
    parts = section.build(P)
    assert [f.name for f in parts.all_files()] == [f.name for f in whole.all_files()]
    assert [f.data for f in parts.files] == [f.data for f in whole.files]
    assert [f.csv for f in parts.figures] == [f.csv for f in whole.figures]
    assert {k: v for k, v in parts.context.items() if k != "table"} == {
        k: v for k, v in whole.context.items() if k != "table"}


_PARENT = """
import json, sys
from pathlib import Path
from stagedecouple.model.parameters import StageParameters
from stagedecouple.report.reproduce import SECTIONS, reproduce
keep = [s for s in SECTIONS if s.key in ("stage", "table2", "assumptions")]
r = reproduce(StageParameters(), Path(sys.argv[1]), jobs=2, sections=keep)
print(json.dumps({"loaded": sorted(m for m in ("matplotlib", "scipy", "stagedecouple.studies.paper")
                                   if m in sys.modules),
                  "markdown": r.table2.to_markdown(), "table2": r.table2.to_dict()}))
"""


@pytest.mark.slow
def test_the_parent_of_the_workers_imports_no_section(tmp_path: Path) -> None:
    out = subprocess.run([sys.executable, "-c", _PARENT, str(tmp_path / "results")],
                         capture_output=True, text=True, check=True, timeout=300)
    result = json.loads(out.stdout)
    assert result["loaded"] == []
    written = (tmp_path / "results" / "table2.md").read_text(encoding="utf-8")
    assert result["markdown"] == written  # the printed table is the file's
    assert "L_fx = 0.0 mm" in {r["drive"] for r in result["table2"]["rows"]}


def test_printed_table_is_the_table_s_own_forms() -> None:
    from stagedecouple.studies.paper import table2

    t = table2(P)
    printed = PrintedTable(t.to_markdown(), t.to_dict())
    assert printed.to_markdown() == t.to_markdown()
    assert printed.to_dict() == t.to_dict()
    assert pickle.loads(pickle.dumps(printed)) == printed


def test_stage_arrays_are_the_stages_point_by_point() -> None:
    u = uncertainty.default_uncertainty(P)
    rng = np.random.default_rng(3)
    z = u.sample(rng, 300)
    z[:5, -1] = 0.0  # no payload
    z[5:10] = rng.choice([-1.0, 1.0], size=(5, u.dimension))  # corners, some rejected
    z[10, :] = 0.0
    stages, _ = uncertainty.stages_at(P, u, z)
    arrays, ok = u.stage_arrays(P, z)
    assert ok.tolist() == [s is not None for s in stages]
    for i, s in enumerate(stages):
        if s is not None:
            assert {k: float(v[i]) for k, v in arrays.items()} == s.to_dict()


def test_stage_arrays_reject_a_stage_the_class_rejects_before_the_payload() -> None:
    # K_y down to where the bare perturbed stage is statically unstable
    u = uncertainty.UncertaintySet({"K_y": 0.999}, payload=uncertainty.PayloadRange.cog_shift(P,
                                                                                      fraction=0.2))
    z = np.array([[-1.0, -1.0], [-1.0, 1.0], [0.0, -1.0]])
    stages, _ = uncertainty.stages_at(P, u, z)
    _, ok = u.stage_arrays(P, z)
    assert ok.tolist() == [s is not None for s in stages]


def test_stage_arrays_refuse_points_of_the_wrong_size() -> None:
    from stagedecouple.errors import InputError

    with pytest.raises(InputError, match="coordinates"):
        uncertainty.default_uncertainty(P).stage_arrays(P, np.zeros((2, 3)))


@pytest.mark.parametrize("drive", [FixedHeight("cor"), Hybrid(filter_order=3), ExactDecoupling()],
                         ids=["cor", "hybrid3", "exact"])
def test_batched_g21_peaks_are_the_frequency_responses(drive: object) -> None:
    impl = implemented(drive, P)  # type: ignore[arg-type]
    stages = uncertainty.draw_stages(P, uncertainty.default_uncertainty(P), 40, seed=2).stages
    band = robust.EvaluationSettings().band()
    plain = [float(np.max(np.abs(drive_frequency_response(s, [impl], band).entry("g21"))))
             for s in stages]
    np.testing.assert_allclose(robust._g21_peaks(impl, stages, band), plain, rtol=1e-12, atol=0)


def test_the_cached_controller_is_the_one_built_anew() -> None:
    tester = StepTester(P)
    drive = implemented(Hybrid(), P)
    first = tester.controller(drive)
    assert tester.controller(drive) is first
    fresh = StepTester(P)._controller_of(drive)
    for name in ("A", "B", "C", "D"):
        np.testing.assert_array_equal(getattr(first, name), getattr(fresh, name))
    stages = [P, P.replace(L_g2=-0.06)]
    a, b = tester.run(drive, stages), StepTester(P).run(drive, stages)
    np.testing.assert_array_equal(a.theta_urad, b.theta_urad)


class _StagesOnly(StepTester):
    """A tester of its own kind, as the adaptive one: it must be given the stages."""

    def run(self, drive, stages, forces=False):  # type: ignore[no-untyped-def]
        assert not isinstance(stages, StateSpace), "a subclass gets the stages"
        return super().run(drive, stages, forces)


def test_worst_case_on_arrays_is_the_search_on_stages() -> None:
    u = uncertainty.UncertaintySet({"L_g2": 0.1, "K_y": 0.1, "M_x2": 0.1},
                              payload=uncertainty.PayloadRange.cog_shift(P, fraction=0.2))
    settings = robust.WorstCaseSettings(corner_parameters=3, starts=1, maxiter=3)
    plain = robust.worst_case(Hybrid(), P, u, settings=settings, tester=StepTester(P))
    staged = robust.worst_case(Hybrid(), P, u, settings=settings, tester=_StagesOnly(P))
    assert plain.peak_theta_error_urad == staged.peak_theta_error_urad
    assert plain.point == staged.point and plain.n_evaluations == staged.n_evaluations
