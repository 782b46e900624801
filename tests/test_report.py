"""Tests of ``reproduce`` (stagedecouple.report.reproduce): the results folder, end to end.

One real run of ``stagedecouple reproduce --out DIR`` (a module-scoped
fixture, two worker processes; it takes several seconds) is inspected file by
file. Refusing and replacing an existing folder goes through the command line
too; interrupted runs call :func:`stagedecouple.report.reproduce.reproduce`
directly on a few quick sections, one of them made to fail. The browser test
opens report.html in headless Chromium at 1400 px: no horizontal scroll, no
``<pre>`` tables, every image loads and every link resolves.
"""

from __future__ import annotations

import base64
import csv
import html
import json
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from matplotlib.figure import Figure

from stagedecouple.cli import app as cli
from stagedecouple.figures.base import FigureData
from stagedecouple.io.manifest import Manifest, read_manifest, tool_version, write_manifest
from stagedecouple.model.parameters import StageParameters, load_stage, save_stage
from stagedecouple.report import reproduce as report
from stagedecouple.report.paper import assumptions_section, table2_section
from stagedecouple.report.sections import Section, SectionOutput, figure_file

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
STAGE = StageParameters(M_x2=6.0)
"""Table I with a heavier fine stage, so that stage.toml shows the stage really used."""
EXPECTED_FILES = {
    "fig6.png",
    "fig6.csv",
    "fig8.png",
    "fig8.csv",
    "fig8_measured.png",
    "fig8_measured.csv",
    "fig10.png",
    "fig10.csv",
    "loop_sensitivity.png",
    "loop_interaction.png",
    "loop_margins.csv",
    "loop_margins.md",
    "table2.csv",
    "table2.md",
    "table2_rigid.csv",
    "table2_rigid.md",
    "beyond_decoupling.png",
    "beyond_costs.csv",
    "beyond_costs.md",
    "scan.png",
    "scan_metrics.png",
    "scan_table.csv",
    "robustness.png",
    "robust_comparison.csv",
    "robust_comparison.md",
    "adaptive_estimate.png",
    "adaptive_peaks.png",
    "adaptive_comparison.png",
    "adaptive_comparison.csv",
    "adaptive_comparison.md",
    "six_dof_coupling.png",
    "six_dof_coupling.csv",
    "six_dof_crossover.csv",
    "six_dof_crossover.md",
    "six_dof_stage.toml",
    "stage.toml",
    "report.html",
}
EXPERIMENT = ["177", "195", "195", "199", "", "161"]


@dataclass(frozen=True)
class Run:
    folder: Path
    returncode: int
    stdout: str
    stderr: str


def snapshot(folder: Path) -> dict[str, tuple[bytes, int]]:
    """Every file below ``folder``: its bytes and its mtime (ns)."""
    return {
        str(p.relative_to(folder)): (p.read_bytes(), p.stat().st_mtime_ns)
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def leftovers(parent: Path) -> list[str]:
    """Hidden build folders (``.NAME.partial-*``, ``.NAME.old-*``) or temporary files."""
    return sorted(
        p.name
        for p in parent.iterdir()
        if ".partial-" in p.name or ".old-" in p.name or p.name.endswith(".tmp")
    )


def call(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    try:
        cli.main(list(argv))
    except SystemExit as exc:
        code = 0 if exc.code is None else exc.code
    else:
        code = 0
    out, err = capsys.readouterr()
    assert isinstance(code, int)
    return code, out, err


@pytest.fixture(scope="module")
def results(tmp_path_factory: pytest.TempPathFactory) -> Run:
    """``stagedecouple reproduce --stage STAGE --out DIR``, run once as a real program."""
    base = tmp_path_factory.mktemp("reproduce")
    stage_file = base / "input-stage.toml"
    save_stage(STAGE, stage_file)
    folder = base / "results"
    env = dict(os.environ)
    env.setdefault("MPLBACKEND", "Agg")
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "stagedecouple",
            "reproduce",
            "--stage",
            str(stage_file),
            "--out",
            str(folder),
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        check=False,
    )
    return Run(folder, r.returncode, r.stdout, r.stderr)


def table2_rows_of(path: Path) -> tuple[list[str], list[dict[str, str]]]:
    with path.open(newline="", encoding="utf-8") as handle:
        reader = csv.DictReader(handle)
        rows = list(reader)
        return list(reader.fieldnames or []), rows


def table2_rows(folder: Path) -> tuple[list[str], list[dict[str, str]]]:
    return table2_rows_of(folder / "table2.csv")


# --------------------------------------------------------------------------- the run


def test_the_run_succeeds_and_writes_every_file(results: Run) -> None:
    assert results.returncode == 0, results.stderr
    assert "Traceback" not in results.stderr
    assert {p.name for p in results.folder.iterdir()} >= EXPECTED_FILES
    for name in EXPECTED_FILES:
        assert (results.folder / name).stat().st_size > 0, name
    for name in ("fig6.png", "fig8.png", "fig10.png"):
        assert (results.folder / name).read_bytes().startswith(PNG_MAGIC), name
    assert leftovers(results.folder.parent) == []
    assert leftovers(results.folder) == []


def test_progress_lines_on_stderr(results: Run) -> None:
    lines = results.stderr.splitlines()
    progress = [m for m in (re.match(r"\[(\d+)/(\d+)\] (.+)", line) for line in lines) if m]
    assert len(progress) >= 5, results.stderr
    steps = [int(m.group(1)) for m in progress]
    totals = {int(m.group(2)) for m in progress}
    assert steps == list(range(1, len(progress) + 1))
    assert totals == {len(progress)}
    assert "report.html" in progress[-1].group(3)
    assert any("Table II" in m.group(3) for m in progress)
    n_files = len(list(results.folder.iterdir()))
    assert lines[-1] == f"wrote {n_files} files into {results.folder}"


def test_stdout_is_the_markdown_table(results: Run) -> None:
    assert results.stdout == (results.folder / "table2.md").read_text(encoding="utf-8")


def test_table2_csv(results: Run) -> None:
    header_line = (results.folder / "table2.csv").read_text(encoding="utf-8").splitlines()[0]
    assert header_line == "drive,simulated_urad,experiment_urad"
    header, rows = table2_rows(results.folder)
    assert header == ["drive", "simulated_urad", "experiment_urad"]
    assert len(rows) == 6
    assert [r["experiment_urad"] for r in rows] == EXPERIMENT
    assert [r["drive"] for r in rows[:4]] == [
        "L_fx = 0.0 mm",
        "L_fx = -15.0 mm",
        "L_fx = -33.0 mm",
        "L_fx = -51.0 mm",
    ]
    assert rows[4]["drive"].startswith("hybrid") and "Hz" in rows[4]["drive"]
    assert rows[5]["drive"].startswith("hybrid") and "16.00 Hz" in rows[5]["drive"]
    simulated = [float(r["simulated_urad"]) for r in rows]
    assert all(0.0 < v < 1000.0 for v in simulated)


def test_the_hybrid_beats_every_fixed_height(results: Run) -> None:
    _, rows = table2_rows(results.folder)
    fixed = [float(r["simulated_urad"]) for r in rows if not r["drive"].startswith("hybrid")]
    hybrid = [float(r["simulated_urad"]) for r in rows if r["drive"].startswith("hybrid")]
    assert len(fixed) == 4 and len(hybrid) == 2
    assert max(hybrid) < min(fixed)


def test_table2_md_matches_the_csv(results: Run) -> None:
    _, rows = table2_rows(results.folder)
    lines = (results.folder / "table2.md").read_text(encoding="utf-8").splitlines()
    assert lines[0].startswith("| drive |")
    body = [[c.strip() for c in line.strip("|").split("|")] for line in lines[2:]]
    assert len(body) == 6
    for row, cells in zip(rows, body, strict=True):
        assert cells[0] == row["drive"]
        assert float(cells[1]) == pytest.approx(float(row["simulated_urad"]), abs=0.051)
        assert cells[2] == (row["experiment_urad"] or "–")


def test_stage_toml_is_the_stage_used(results: Run) -> None:
    assert load_stage(results.folder / "stage.toml") == STAGE
    assert STAGE != StageParameters()


def html_tables(text: str) -> list[list[list[str]]]:
    """Every <table> of a page as rows of cell texts (header row first)."""
    tables = []
    for body in re.findall(r"<table>(.*?)</table>", text, re.S):
        rows = []
        for row in re.findall(r"<tr>(.*?)</tr>", body, re.S):
            cells = re.findall(r"<t[hd][^>]*>(.*?)</t[hd]>", row, re.S)
            rows.append([html.unescape(re.sub(r"<[^>]+>", "", c)).strip() for c in cells])
        tables.append(rows)
    return tables


def test_report_html_is_self_contained_and_links_its_files(results: Run) -> None:
    text = (results.folder / "report.html").read_text(encoding="utf-8")
    assert text.startswith("<!DOCTYPE html>")
    assert text.rstrip().endswith("</html>")
    images = re.findall(r'<img src="data:image/png;base64,([A-Za-z0-9+/=]+)"', text)
    assert len(images) == text.count("<img") >= 10
    embedded = [base64.b64decode(data) for data in images]
    pngs = {p.name: p.read_bytes() for p in results.folder.glob("*.png")}
    assert sorted(embedded) == sorted(pngs.values())  # every figure, once
    hrefs = set(re.findall(r'href="([^"]*)"', text))
    ids = set(re.findall(r'id="([^"]*)"', text))
    files = {p.name for p in results.folder.iterdir()}
    for link in hrefs:
        if link.startswith("#"):
            assert link[1:] in ids, link
        else:
            assert link in files, link  # relative, beside report.html
    # a link to every CSV and figure
    wanted = {n for n in files if n.endswith((".csv", ".png"))}
    assert wanted <= hrefs
    assert "<pre" not in text


def test_report_states_version_command_and_contents(results: Run) -> None:
    text = (results.folder / "report.html").read_text(encoding="utf-8")
    visible = " ".join(html.unescape(re.sub(r"<[^>]+>", " ", text)).split())
    assert f"stagedecouple {tool_version()}" in visible
    assert f"stagedecouple reproduce --out {results.folder} --stage " in visible
    toc = text[text.index('<nav>'):text.index("</nav>")]
    for s in report.SECTIONS:
        assert f'<a href="#{s.key}">' in toc and f'<section id="{s.key}">' in text


def test_report_table2_is_the_csv(results: Run) -> None:
    text = (results.folder / "report.html").read_text(encoding="utf-8")
    section = text[text.index('<section id="table2">'):]
    table = html_tables(section)[0]
    _, rows = table2_rows(results.folder)
    _, rigid = table2_rows_of(results.folder / "table2_rigid.csv")
    assert len(table) == 1 + 6
    for cells, row, row_rigid in zip(table[1:], rows, rigid, strict=True):
        assert cells[0] == row["drive"]
        assert float(cells[1]) == pytest.approx(float(row["simulated_urad"]), abs=0.051)
        assert float(cells[2]) == pytest.approx(float(row_rigid["simulated_urad"]), abs=0.051)
        assert cells[3] == row["experiment_urad"]  # as the paper prints it: 177, not 177.0
    assert f"{STAGE.M_x2:g}" in text  # the stage used, not Table I


def test_report_tables_are_compact(results: Run) -> None:
    """The loop table states its constant columns once; no table repeats one value down a column."""
    text = (results.folder / "report.html").read_text(encoding="utf-8")
    loop = text[text.index('<section id="loop">'):text.index('<section id="costs">')]
    assert "Same for every row: θ_y: PM [deg] = " in html.unescape(loop)
    (table,) = html_tables(loop)
    assert len(table[0]) <= 13
    assert all("inf" not in c for row in table for c in row)  # sampled loop: finite GM


def test_report_wording_is_computed(results: Run) -> None:
    text = html.unescape((results.folder / "report.html").read_text(encoding="utf-8"))
    assert "motor heights L_fx1, L_fx2 are not in the paper" not in text
    _, rows = table2_rows(results.folder)
    hybrid = min(float(r["simulated_urad"]) for r in rows if r["drive"].startswith("hybrid"))
    fixed = min(float(r["simulated_urad"]) for r in rows if r["drive"].startswith("L_fx"))
    verdict = "the hybrid has the smallest" if hybrid < fixed else "does not have the smallest"
    assert verdict in text
    order = [r["drive"] for r in sorted(rows[:4], key=lambda r: float(r["simulated_urad"]))]
    assert ", ".join(order) in text


def test_report_goes_beyond_the_paper(results: Run) -> None:
    """The section embeds its figures and states the comparison's numbers as written to CSV."""
    text = (results.folder / "report.html").read_text(encoding="utf-8")
    section = text[text.index('<section id="costs">'):text.index('<section id="assumptions">')]
    for name in ("beyond_decoupling", "scan", "scan_metrics", "robustness"):
        assert f'alt="{name}"' in section, name
    with (results.folder / "robust_comparison.csv").open(newline="", encoding="utf-8") as f:
        rows = {r["drive"]: r for r in csv.DictReader(f)}
    assert list(rows) == ["CoR", "CoG", "hybrid (paper rule)", "hybrid (robust)", "exact"]
    robust, rule = (float(rows[k]["worst_case_peak_theta_urad"])
                    for k in ("hybrid (robust)", "hybrid (paper rule)"))
    assert robust <= rule
    assert f"hybrid (robust) {robust:.1f}" in html.unescape(section)
    with (results.folder / "beyond_costs.csv").open(newline="", encoding="utf-8") as f:
        costs = {r["drive"]: r for r in csv.DictReader(f)}
    assert float(costs["exact"]["peak_theta_error_urad"]) < 0.1
    # the robustness comparison is a real table, |g21| as written, with the README's sample
    robust_html = section[section.index('<section id="robust">'):
                          section.index('<section id="adaptive">')]
    (table,) = html_tables(robust_html)
    assert [r[0] for r in table[1:]] == list(rows)
    assert any("|g21|" in h for h in table[0]) and "\\|" not in robust_html
    assert "200 Monte Carlo stages (seed 0" in " ".join(html.unescape(robust_html).split())


def test_report_adaptive_section_states_what_the_csv_holds(results: Run) -> None:
    """The adaptive hybrid's section: its figures, its table from the CSV, computed goals."""
    text = html.unescape((results.folder / "report.html").read_text(encoding="utf-8"))
    section = text[text.index('<section id="adaptive">'):text.index('<section id="six_dof">')]
    for name in ("adaptive_estimate", "adaptive_peaks", "adaptive_comparison"):
        assert f'alt="{name}"' in section, name
    with (results.folder / "adaptive_comparison.csv").open(newline="", encoding="utf-8") as f:
        rows = {r["strategy"]: r for r in csv.DictReader(f)}
    assert {"CoR", "paper rule", "exact", "adaptive"} <= set(rows)
    ratio = float(rows["adaptive"]["mc_max_urad"]) / float(rows["CoR"]["nominal_urad"])
    assert ratio < 0.2  # the goal, on the report's Monte Carlo set
    prose = " ".join(section.split())
    assert f"{ratio:.2f}× the CoR drive's nominal error" in prose
    assert "goal" not in prose  # the goals are no statement for a reader
    # no search ran: the column says it is the largest of the draws, the text says how many
    (table,) = html_tables(section)
    assert "MC max [µrad]" in table[0] and not any("worst case" in h for h in table[0])
    n = rows["adaptive"]["n_samples"]
    assert f"largest peak θ_y error over the {float(n):.0f} stages" in prose
    moves = table[0].index("moves adapted")
    assert [r[moves] for r in table[1:] if r[0] == "adaptive"] == [
        f"{float(rows['adaptive']['moves_adapted']):.0f}"]  # a count: 10, not 10.00
    assert all(r[moves] == "" for r in table[1:] if r[0] != "adaptive")
    # the true stage of the scenario is described from its parameters, not written in
    assert "L_g2 -58 mm (model" in section


# --------------------------------------------------------------------------- existing folders


def test_second_run_into_an_edited_folder_without_force_is_refused(
    results: Run, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    folder = tmp_path / "results"
    shutil.copytree(results.folder, folder)  # sizes and mtimes kept: still the tool's own
    with (folder / "table2.md").open("a", encoding="utf-8") as handle:
        handle.write("my note\n")
    before = snapshot(folder)
    code, out, err = call(capsys, "reproduce", "--out", str(folder))
    assert code == 2
    assert out == ""
    assert len(err.splitlines()) == 1, err
    assert err.startswith("stagedecouple: error: ")
    assert "--force" in err and "table2.md" in err and "changed" in err
    assert snapshot(folder) == before  # bytes and mtimes
    assert leftovers(tmp_path) == []


def test_force_replaces_the_results(
    results: Run, capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    folder = tmp_path / "results"
    shutil.copytree(results.folder, folder)
    (folder / "table2.csv").write_text("stale\n", encoding="utf-8")
    (folder / "unrelated.txt").write_text("old run\n", encoding="utf-8")
    manifest = read_manifest(folder)  # a file an earlier run wrote, listed in its manifest
    assert manifest is not None
    write_manifest(folder, Manifest(files=(*manifest.files, "unrelated.txt")))
    for p in folder.iterdir():
        os.utime(p, ns=(10**18, 10**18))  # 2001
    code, out, err = call(capsys, "reproduce", "--out", str(folder), "--force", "--jobs", "1")
    assert code == 0, err
    # the folder is replaced whole: the stray file of the old run is gone
    assert {p.name for p in folder.iterdir()} == {p.name for p in results.folder.iterdir()}
    _, rows = table2_rows(folder)
    assert len(rows) == 6
    assert all(p.stat().st_mtime_ns > 10**18 for p in folder.iterdir())
    assert load_stage(folder / "stage.toml") == StageParameters()  # no --stage this time
    assert out == (folder / "table2.md").read_text(encoding="utf-8")
    assert leftovers(tmp_path) == []


def test_an_empty_existing_folder_is_used(tmp_path: Path) -> None:
    folder = tmp_path / "empty"
    folder.mkdir()
    r = report.reproduce(STAGE, folder, sections=_quick_sections())
    assert {"fig6.png", "table2.csv", "stage.toml", "report.html"} <= set(r.files)
    assert set(r.files) == {p.name for p in folder.iterdir()}
    assert r.folder == folder
    assert leftovers(tmp_path) == []


# --------------------------------------------------------------------------- interrupted runs


def _tiny_fig6(params: StageParameters) -> SectionOutput:
    fig = Figure(figsize=(1, 1))
    fig.add_subplot().plot([0, 1], [0, 1])
    return SectionOutput(figures=(figure_file(
        "fig6", (fig, FigureData.from_columns({"frequency_hz": np.array([1.0, 2.0])}))),))


def _quick_sections(failing: BaseException | None = None) -> tuple[Section, ...]:
    """A tiny figure, Table II (the real one) and the assumptions; ``failing`` is raised by a
    section that runs after the figure was written."""
    sections = [Section("fig6", "Fig. 6", _tiny_fig6, "Fig. 6"),
                Section("table2", "Table II", table2_section, "Table II"),
                Section("assumptions", "Assumptions", assumptions_section, "assumptions")]
    if isinstance(failing, RuntimeError):  # a module-level function: it can go to a worker
        sections.append(Section("stage", "Stage", _disk_on_fire, "stage"))
    elif failing is not None:
        sections.append(Section("stage", "Stage", _raise(failing), "stage"))  # type: ignore[arg-type]
    return tuple(sections)


def _disk_on_fire(params: StageParameters) -> SectionOutput:
    raise RuntimeError("disk on fire")


def _raise(error: BaseException) -> object:
    def fail(*args: object, **kwargs: object) -> None:
        raise error

    return fail


@pytest.mark.parametrize(
    "error",
    [KeyboardInterrupt(), RuntimeError("disk on fire")],
    ids=["KeyboardInterrupt", "RuntimeError"],
)
def test_interrupted_run_leaves_no_folder(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, error: BaseException
) -> None:
    written: list[Path] = []
    real = report.write_atomic

    def recording(path: Path, write: object) -> Path:
        written.append(Path(path))
        return real(path, write)  # type: ignore[arg-type]

    monkeypatch.setattr(report, "write_atomic", recording)
    target = tmp_path / "results"
    with pytest.raises(type(error)):
        report.reproduce(STAGE, target, sections=_quick_sections(error))
    assert any(p.name == "fig6.png" for p in written), "the figure was written before"
    assert all(not p.exists() for p in written)  # the staging folder is gone
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


def test_interrupted_forced_run_keeps_the_previous_results(
    results: Run, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    folder = tmp_path / "results"
    shutil.copytree(results.folder, folder)
    before = snapshot(folder)
    monkeypatch.setattr(report, "render_report", _raise(KeyboardInterrupt()))  # the last step
    with pytest.raises(KeyboardInterrupt):
        report.reproduce(StageParameters(), folder, force=True, sections=_quick_sections())
    assert snapshot(folder) == before
    assert [p.name for p in tmp_path.iterdir()] == ["results"]


def test_interrupted_worker_run_ends_the_workers(tmp_path: Path) -> None:
    """A failing section in a worker process: the error reaches the caller, nothing is left."""
    target = tmp_path / "results"
    with pytest.raises(RuntimeError, match="disk on fire"):
        report.reproduce(STAGE, target, jobs=2,
                         sections=_quick_sections(RuntimeError("disk on fire")))
    assert list(tmp_path.iterdir()) == []


def test_interrupt_through_the_cli(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    monkeypatch.setattr(report, "_computed", _raise(KeyboardInterrupt()))
    target = tmp_path / "results"
    code, out, err = call(capsys, "reproduce", "--out", str(target))
    assert code == 130
    assert "Traceback" not in err
    assert err.splitlines()[-1] == "stagedecouple: error: interrupted"
    assert out == ""
    assert not target.exists()
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------- browser

BROWSERS = ("chromium", "chromium-browser", "google-chrome", "google-chrome-stable")

HEAD_SCRIPT = """<script>
window.__sdErrors = [];
window.addEventListener("error", function (e) {
  var t = e.target;
  if (t && t !== window && t.tagName) {
    window.__sdErrors.push("failed to load <" + t.tagName.toLowerCase() + ">");
  } else {
    window.__sdErrors.push(String(e.message || e));
  }
}, true);
</script>"""

CHECK_SCRIPT = """<script>
window.addEventListener("load", function () {
  var imgs = Array.prototype.slice.call(document.images);
  var shown = imgs.filter(function (i) {
    return i.complete && i.naturalWidth > 0 && i.naturalHeight > 0
      && i.getBoundingClientRect().width > 0;
  });
  var boxes = Array.prototype.slice.call(document.querySelectorAll("div.table"));
  var links = Array.prototype.slice.call(document.querySelectorAll("a[href]"));
  var pre = document.createElement("pre");
  pre.id = "sd-check";
  pre.textContent = JSON.stringify({
    title: document.title, images: imgs.length, shown: shown.length,
    widths: imgs.map(function (i) { return i.naturalWidth; }),
    tables: document.querySelectorAll("table").length, errors: window.__sdErrors,
    viewport: window.innerWidth, page_width: document.documentElement.scrollWidth,
    scrolling_tables: boxes.filter(function (b) { return b.scrollWidth > b.clientWidth + 1; })
      .length,
    pre: document.querySelectorAll("pre").length,
    links: links.map(function (a) { return a.getAttribute("href"); }),
    anchors: links.filter(function (a) {
      var h = a.getAttribute("href");
      return h.charAt(0) === "#" && !document.getElementById(h.slice(1));
    }).length
  });
  document.body.appendChild(pre);
});
</script>"""


def _browser() -> str:
    for name in BROWSERS:
        path = shutil.which(name)
        if path:
            return path
    pytest.skip(f"no headless browser on PATH (looked for {', '.join(BROWSERS)})")


def _chromium(binary: str, profile: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [
            binary,
            "--headless=new",
            "--no-sandbox",
            "--disable-gpu",
            "--disable-dev-shm-usage",
            "--disable-quic",
            "--no-first-run",
            "--disable-background-networking",
            "--disable-component-update",
            "--disable-sync",
            "--disable-extensions",
            f"--user-data-dir={profile}",
            "--virtual-time-budget=5000",
            *args,
        ],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )


def _check_page(binary: str, page: Path, tmp_path: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    assert text.count("<head>") == 1 and text.count("</body>") == 1
    text = text.replace("<head>", "<head>" + HEAD_SCRIPT)
    text = text.replace("</body>", CHECK_SCRIPT + "</body>")
    checked = tmp_path / f"check-{page.stem}.html"
    checked.write_text(text, encoding="utf-8")
    r = _chromium(binary, tmp_path / f"profile-{page.stem}", "--window-size=1400,1000",
                  "--dump-dom", checked.as_uri())
    assert r.returncode == 0, r.stderr[-2000:]
    found = re.search(r'<pre id="sd-check">(.*?)</pre>', r.stdout, re.S)
    assert found, f"the check did not run; DOM starts {r.stdout[:300]!r}"
    result: dict = json.loads(html.unescape(found.group(1)))
    return result


@pytest.mark.browser
def test_report_in_a_browser(results: Run, tmp_path: Path) -> None:
    binary = _browser()
    assert results.returncode == 0, results.stderr
    page = results.folder / "report.html"

    n_images = page.read_text(encoding="utf-8").count("<img")
    assert n_images >= 3

    result = _check_page(binary, page, tmp_path)
    assert result["errors"] == []
    assert result["title"] == "stagedecouple report"
    assert result["images"] == n_images
    assert result["shown"] == n_images, result
    assert all(w > 100 for w in result["widths"]), result
    assert result["tables"] == len(html_tables(page.read_text(encoding="utf-8"))) >= 6
    # no horizontal scroll at 1400 px, neither of the page nor of any table
    assert result["viewport"] == 1400, result["viewport"]
    assert result["page_width"] <= 1400, result["page_width"]
    assert result["scrolling_tables"] == 0
    assert result["pre"] == 0  # no <pre> tables (the check's own <pre> is added after)
    # every link resolves: anchors to ids, files beside report.html
    assert result["anchors"] == 0
    files = {p.name for p in results.folder.iterdir()}
    assert all(link.startswith("#") or link in files for link in result["links"]), result

    # the check itself sees a broken image
    broken = tmp_path / "broken.html"
    prefix = "data:image/png;base64,"
    broken.write_text(
        page.read_text(encoding="utf-8").replace(prefix, prefix + "AAAA", 1), encoding="utf-8"
    )
    bad = _check_page(binary, broken, tmp_path)
    assert bad["images"] == n_images and bad["shown"] == n_images - 1, bad

    shot = tmp_path / "report.png"
    r = _chromium(
        binary,
        tmp_path / "profile-shot",
        "--window-size=1400,2000",
        "--hide-scrollbars",
        f"--screenshot={shot}",
        page.as_uri(),
    )
    assert r.returncode == 0, r.stderr[-2000:]
    data = shot.read_bytes()
    assert data.startswith(PNG_MAGIC)
    assert len(data) > 50_000  # a blank page is a few kB
    from matplotlib.image import imread

    pixels = imread(shot)
    assert pixels.shape[:2] == (2000, 1400)
    assert float(np.std(pixels[..., :3])) > 0.05  # text, tables and plots, not one colour
