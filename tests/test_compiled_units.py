"""``stagedecouple --version`` names the compiled units in use, or the numpy fallback of each.

Each unit is checked against :func:`importlib.util.find_spec` (whether the extension file is
there), the step-test kernel's SIMD target against the kernel itself, and a unit hidden from
the import system (``sys.modules[name] = None``, as where it was never built) is reported as
the numpy fallback while its caller computes the same numbers with numpy.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

import stagedecouple
from stagedecouple import _compiled
from stagedecouple.studies.band_filter import lag
from test_cli import run

UNITS = ("loop._stepkernel", "model._simkernel", "studies._lag", "loop._freqkernel")


def _version_lines(capsys: pytest.CaptureFixture[str]) -> dict[str, str]:
    code, out, err = run(capsys, "--version")
    assert code == 0 and err == ""
    first, *rest = out.splitlines()
    assert first == f"stagedecouple {stagedecouple.__version__}"
    return dict(line.split(": ", 1) for line in rest)


def test_the_version_names_each_unit_as_built_or_numpy_fallback(
    capsys: pytest.CaptureFixture[str],
) -> None:
    lines = _version_lines(capsys)
    assert list(lines) == list(UNITS)
    for name, state in lines.items():
        found = importlib.util.find_spec(f"stagedecouple.{name}") is not None
        assert state.startswith("compiled") == found, (name, state)
        assert (state == "numpy fallback") == (not found), (name, state)


def test_the_step_kernel_line_names_the_simd_target_it_runs(
    capsys: pytest.CaptureFixture[str],
) -> None:
    state = _version_lines(capsys)["loop._stepkernel"]
    if importlib.util.find_spec("stagedecouple.loop._stepkernel") is None:
        assert state == "numpy fallback"
        return
    kernel = importlib.import_module("stagedecouple.loop._stepkernel")
    assert state == f"compiled, SIMD target {kernel.target()}"
    assert kernel.target() in kernel.targets()


@pytest.mark.parametrize("hidden", UNITS)
def test_a_unit_that_is_not_built_is_named_as_the_numpy_fallback(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, hidden: str
) -> None:
    before = _version_lines(capsys)
    monkeypatch.delitem(sys.modules, f"stagedecouple.{hidden}", raising=False)
    monkeypatch.setitem(sys.modules, f"stagedecouple.{hidden}", None)  # as if never built
    assert _compiled.extension(hidden) is None and not _compiled.built(hidden)
    after = _version_lines(capsys)
    assert after[hidden] == "numpy fallback"
    assert {k: v for k, v in after.items() if k != hidden} == {
        k: v for k, v in before.items() if k != hidden}


def test_the_lag_without_its_unit_gives_the_numbers_of_the_compiled_one(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    v = np.random.default_rng(22).standard_normal((3, 257))
    compiled = lag(v, 0.9)
    monkeypatch.setitem(sys.modules, "stagedecouple.studies._lag", None)
    fallback = lag(v, 0.9)
    np.testing.assert_allclose(fallback, compiled, rtol=1e-12, atol=1e-15)
    assert fallback[0, 1] == v[0, 0] and fallback[0, 2] == pytest.approx(0.9 * v[0, 0] + v[0, 1])


def test_the_version_imports_no_numpy_nor_a_heavy_library() -> None:
    probe = (
        "import json, sys\n"
        "from stagedecouple.cli import main\n"
        "try:\n"
        "    main(['--version'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = ('numpy', 'scipy', 'matplotlib', 'pydantic', 'importlib.metadata')\n"
        "print(json.dumps(sorted(m for m in heavy if m in sys.modules)))\n"
    )
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True)
    lines = result.stdout.strip().splitlines()
    assert lines[0].startswith("stagedecouple ") and len(lines) == 1 + len(UNITS) + 1
    assert json.loads(lines[-1]) == []


def test_the_report_header_names_the_units_as_the_version_does(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
) -> None:
    from stagedecouple.model.parameters import StageParameters
    from stagedecouple.report.html import Page
    from stagedecouple.report.reproduce import SECTIONS, render_report

    page = Page(version=stagedecouple.__version__, command="stagedecouple reproduce --out r",
                generated="2026-01-01 00:00:00 UTC", stage="Table I", files=())
    stage = next(s for s in SECTIONS if s.key == "stage")
    monkeypatch.setitem(sys.modules, "stagedecouple.model._simkernel", None)  # one not built
    html = render_report(page, [(stage, stage.build(StageParameters()))])
    header = next(line for line in html.splitlines() if f"stagedecouple {page.version} (" in line)
    lines = _version_lines(capsys)
    assert lines["model._simkernel"] == "numpy fallback"
    assert "; ".join(f"{k}: {v}" for k, v in lines.items()) in header
