"""``reproduce``: every figure and table of the paper into one folder, with a report.html.

The report is a list of :class:`~stagedecouple.report.sections.Section`
(:data:`SECTIONS`), each a data function and a template block. The data
functions compute and render their figures to bytes; with ``jobs`` > 1 they
run in worker processes side by side (rendering the figures is most of the
work: about two thirds of a run on one core), and the results come back as
bytes. Only this process writes: the folder is built beside its target and
moved into place whole (:func:`stagedecouple.io.atomic.building_folder`), so an
interrupted run leaves nothing half-written; a folder that holds something
already is refused unless ``force``, and even then unless its manifest lists
everything in it (the toolkit wrote it). The report embeds its figures, so the
one HTML file can be mailed, and links every CSV and figure beside it.
"""

from __future__ import annotations

import gc
import os
import time
from collections.abc import Callable, Sequence
from contextlib import closing
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import IO, TYPE_CHECKING

from stagedecouple._forked import pooled
from stagedecouple.io.atomic import building_folder, check_output_folder, write_atomic
from stagedecouple.io.manifest import MANIFEST_NAME, tool_version
from stagedecouple.model.parameters import StageParameters, save_stage
from stagedecouple.report.sections import (
    Build,
    Deferred,
    Parts,
    PrintedTable,
    Section,
    SectionOutput,
    merged,
)

if TYPE_CHECKING:
    from stagedecouple.report.html import Page

Progress = Callable[[int, int, str], None]
"""``progress(step, total, what)``, called as each step is done (the last, report.html,
before it is written)."""

def _in(module: str, name: str) -> Deferred:
    """The data function ``name`` of ``stagedecouple.report.<module>``, imported when run."""
    return Deferred(f"stagedecouple.report.{module}", name)


SECTIONS: tuple[Section, ...] = (
    Section("stage", "Stage parameters", _in("paper", "stage_section"), "stage parameters"),
    Section("fig6", "Fig. 6: g21 over the actuation height", _in("paper", "fig6_section"),
            "Fig. 6 (g21 over the actuation height)"),
    Section("fig8", "Fig. 8 (model): all four transfer functions",
            _in("paper", "fig8_section"), "Fig. 8 (model, all g_ij)"),
    Section("fig8_measured", "Fig. 8 measured: the virtual experiment",
            _in("paper", "fig8_measured_section"),
            "Fig. 8 measured (virtual experiment, five drives)"),
    Section("table2", "Fig. 10 and Table II: the 100 µm step test",
            _in("paper", "table2_section"), "Table II and Fig. 10 (step tests)"),
    Section("loop", "Loop analysis: margins of the sampled loop, S, T, interaction",
            _in("loop", "loop_section"), "loop analysis (sampled margins, S, T, interaction)"),
    Section("costs", "Beyond the paper: exact decoupling and higher-order filters",
            _in("beyond", "costs_section"),
            "beyond: exact drive and filter orders 1-4 (g21, step tests)"),
    Section("scan", "Beyond the paper: the scan test", _in("beyond", "scan_section"),
            "beyond: scan test (CoR, CoG, hybrid, exact)"),
    Section("robust", "Beyond the paper: robustness to model error",
            _in("beyond", "robust_section"),
            "beyond: robust design and comparison (Monte Carlo, worst case)"),
    Section("adaptive", "Beyond the paper: the CoG moves, the drive follows (adaptive hybrid)",
            Parts((_in("adaptive", "adaptive_scenario_part"),
                   _in("adaptive", "adaptive_table_part"))),
            "beyond: adaptive hybrid (online CoG estimate)"),
    Section("six_dof", "The whole stage (6-DOF)", _in("six_dof", "six_dof_section"),
            "the whole stage (6-DOF coupling map, example stage)"),
    Section("assumptions", "Assumptions", _in("paper", "assumptions_section"), "assumptions"),
)
"""The report's sections, in the order shown. Adding one: a data function returning a
:class:`~stagedecouple.report.sections.SectionOutput`, a template
``templates/sections/<key>.html.j2``, and an entry here (and its cost in
:data:`SECTION_COST_S`)."""

SECTION_COST_S: dict[str, float] = {
    "adaptive/1": 4.1, "robust": 4.0, "fig8_measured": 2.1, "loop": 2.1, "adaptive/0": 1.4,
    "scan": 1.4, "fig8": 1.2, "six_dof": 1.0, "costs": 0.66, "fig6": 0.51, "table2": 0.43,
}
"""CPU seconds of each section on one core, ``key/j`` for part ``j`` of a :class:`Parts`
section (``benchmarks/bench_reproduce.py`` measures them; a section not listed counts as
free). The workers take the tasks longest first (LPT), so that two workers finish within
about the shortest task of each other."""


@dataclass(frozen=True)
class ReproduceResult:
    """What ``reproduce`` wrote: the folder, its files, and the simulated Table II.

    Parameters
    ----------
    folder : pathlib.Path
        The results folder written.
    files : tuple of str
        The files written into it, relative to it.
    table2 : PrintedTable
        The simulated Table II (suspended nominal model) as Markdown and JSON, the
        forms of ``table2.md`` and of ``--json``
        (:meth:`stagedecouple.studies.paper.Table2.to_markdown`, ``to_dict``).
    """

    folder: Path
    files: tuple[str, ...]
    table2: PrintedTable


def _silent(step: int, total: int, what: str) -> None:
    del step, total, what


GC_THRESHOLD = 50_000
"""Allocations between two young-generation collections in a worker (Python's default
700): a section makes millions of short-lived objects (matplotlib's artists, numpy's
views) that reference counting frees, and each collection walked the survivors."""


def _worker_start() -> None:
    """In a worker, after the pool's own set-up (it dies with its parent, Ctrl-C is the
    parent's: :func:`~stagedecouple._forked.pooled`): what it was forked with is
    permanent (see :func:`_run`), and the young generation is collected less often."""
    gc.freeze()
    gc.set_threshold(GC_THRESHOLD, 50, 50)


def _run(build: Build, params: StageParameters) -> SectionOutput:
    """In a worker: import the section's modules, then run it with them out of the collector.

    matplotlib and scipy are hundreds of thousands of objects that live as long as the
    worker; every full collection walked them all again (about 5 % of a run). After the
    imports a collection clears what earlier sections left, and ``gc.freeze`` moves the
    rest, the modules, out of the collector's reach (nothing that is garbage is frozen).
    """
    build = build.resolve() if isinstance(build, Deferred) else build
    gc.collect()
    gc.freeze()
    return build(params)


def _cost(section: Section) -> float:
    """A section's CPU seconds: its own entry, else the sum of its parts' (``key/j``)."""
    if section.key in SECTION_COST_S or not isinstance(section.build, Parts):
        return SECTION_COST_S.get(section.key, 0.0)
    return sum(SECTION_COST_S.get(f"{section.key}/{j}", 0.0)
               for j in range(len(section.build.parts)))


def _order(sections: Sequence[Section]) -> list[int]:
    """The sections' indices longest first (:data:`SECTION_COST_S`; ties in report order)."""
    return sorted(range(len(sections)), key=lambda i: -_cost(sections[i]))


def _tasks(sections: Sequence[Section]) -> list[tuple[int, int, Build]]:
    """What the workers run, longest first: ``(section, part, build)``, a :class:`Parts`
    section's parts one task each (part ``j`` costs ``SECTION_COST_S["key/j"]``)."""
    tasks: list[tuple[float, int, int, Build]] = []
    for i, section in enumerate(sections):
        if isinstance(section.build, Parts):
            tasks += [(SECTION_COST_S.get(f"{section.key}/{j}", 0.0), i, j, part)
                      for j, part in enumerate(section.build.parts)]
        else:
            tasks.append((_cost(section), i, 0, section.build))
    return [(i, j, build) for _, i, j, build in sorted(tasks, key=lambda t: -t[0])]


def _computed(
    params: StageParameters, sections: Sequence[Section], jobs: int,
    done: Callable[[int, SectionOutput], None],
) -> None:
    """Run every section's data function, calling ``done(index, output)`` as each ends.

    With ``jobs`` > 1 the tasks run on the toolkit's pool
    (:func:`~stagedecouple._forked.pooled`: forked workers that die with this process; a
    killed one is :class:`~stagedecouple._forked.WorkerDied`), longest first."""
    order = _order(sections)
    if jobs <= 1 or len(sections) <= 1:
        for i in order:
            done(i, sections[i].build(params))
        return
    tasks = _tasks(sections)
    parts: dict[int, dict[int, SectionOutput]] = {}
    results = pooled(partial(_run, params=params), [build for _, _, build in tasks], jobs,
                     setup=_worker_start)
    with closing(results):
        for k, out in results:
            i, j, _ = tasks[k]
            build = sections[i].build
            if not isinstance(build, Parts):
                done(i, out)
                continue
            parts.setdefault(i, {})[j] = out
            if len(parts[i]) == len(build.parts):  # the section whole: merged in order
                done(i, merged([parts[i][m] for m in range(len(build.parts))]))


def reproduce(
    params: StageParameters,
    out_dir: str | Path,
    *,
    force: bool = False,
    progress: Progress = _silent,
    command: str | None = None,
    stage_source: str | None = None,
    jobs: int = 1,
    sections: Sequence[Section] = SECTIONS,
) -> ReproduceResult:
    """Write every figure and table of the paper, and report.html, into ``out_dir``.

    Files: for each figure ``name.png`` and ``name.csv`` (``fig6``, ``fig8``,
    ``fig8_measured``, ``fig10``, ``loop_sensitivity``, ``loop_interaction``,
    ``beyond_decoupling``, ``scan``, ``scan_metrics``, ``robustness``,
    ``six_dof_coupling``); for each table ``name.csv`` and ``name.md`` (``table2``:
    ``drive, simulated_urad, experiment_urad``; ``table2_rigid``, controllers designed on
    rigid-body axis models; ``loop_margins``, the sampled loop's margins and the
    interaction of the Table II drives; ``beyond_costs``, ``scan_table``,
    ``robust_comparison``, ``six_dof_crossover``); ``stage.toml`` (the parameters used),
    ``six_dof_stage.toml`` (the example 6-DOF stage of the 6-DOF section) and
    ``report.html``, which embeds every figure and links every file.

    Parameters
    ----------
    params : StageParameters
        The stage, SI units.
    out_dir : str or pathlib.Path
        The results folder (created; replaced whole only with ``force``).
    force : bool, optional
        Whether a non-empty folder the toolkit wrote may be replaced (default no).
    progress : callable, optional
        ``progress(step, total, what)``, called as each step is done; silent by default.
    command : str, optional
        The command line to print in the report (default: the equivalent
        ``stagedecouple reproduce --out …``).
    stage_source : str, optional
        Where the stage came from, for the report (default "Table I" or "given").
    jobs : int, optional
        Worker processes for the sections (default 1: all in this process).
    sections : sequence of Section, optional
        The sections (default :data:`SECTIONS`); ``table2`` must be among them.

    Raises
    ------
    InputError
        ``out_dir`` is a file, or a non-empty folder and ``force`` is False, or a
        folder holding a file its manifest does not list (with or without ``force``).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> with tempfile.TemporaryDirectory() as d:
    ...     r = reproduce(StageParameters(), pathlib.Path(d) / "results")
    ...     "report.html" in r.files, "loop_margins.csv" in r.files
    (True, True)
    """
    target = check_output_folder(out_dir, force)  # refused now, not after the work
    total = len(sections) + 1
    outputs: dict[int, SectionOutput] = {}
    steps = [0]
    with building_folder(target, force=force) as folder:

        def done(i: int, out: SectionOutput) -> None:
            for f in out.all_files():
                write_atomic(folder / f.name, _writer(f.data))
            outputs[i] = out
            steps[0] += 1
            progress(steps[0], total, sections[i].progress)

        _computed(params, sections, max(1, int(jobs)), done)
        from stagedecouple.report.html import Page  # jinja2: not before the fork

        save_stage(params, folder / "stage.toml")
        progress(total, total, "report.html")
        names = sorted([*(p.name for p in folder.iterdir()), "report.html"])
        page = Page(
            version=tool_version(),
            command=command or f"stagedecouple reproduce --out {target}",
            generated=time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime()),
            stage=stage_source or ("Table I" if params == StageParameters() else "given"),
            files=tuple(names),
        )
        html = render_report(page, [(s, outputs[i]) for i, s in enumerate(sections)])
        write_atomic(folder / "report.html", _writer(html.encode("utf-8")))
        files = tuple(sorted([*(p.name for p in folder.iterdir()), MANIFEST_NAME]))
    t2 = next(outputs[i].context["table2"] for i, s in enumerate(sections) if s.key == "table2")
    return ReproduceResult(target, files, t2)


def render_report(page: Page, sections: Sequence[tuple[Section, SectionOutput]]) -> str:
    """:func:`stagedecouple.report.html.render_report`, jinja2 imported when it is called.

    ``reproduce`` calls it after the workers: the parent imports no template engine
    before it forks them.

    Parameters
    ----------
    page : Page
        What the page states about the run.
    sections : sequence of (Section, SectionOutput)
        The sections in the order shown, each with its data.

    Examples
    --------
    >>> from stagedecouple.report.html import Page
    >>> page = Page(version="0", command="stagedecouple reproduce --out r",
    ...             generated="2026-01-01 00:00:00 UTC", stage="Table I", files=())
    >>> stage = next(s for s in SECTIONS if s.key == "stage")
    >>> "<html" in render_report(page, [(stage, stage.build(StageParameters()))])
    True
    """
    from stagedecouple.report.html import render_report as render

    return render(page, sections)


def _writer(data: bytes) -> Callable[[IO[bytes]], object]:
    return lambda handle: handle.write(data)


def default_jobs() -> int:
    """Worker processes for ``reproduce`` by default: two, or one on a one-core machine.

    Examples
    --------
    >>> default_jobs() in (1, 2)
    True
    """
    return 2 if (os.cpu_count() or 1) >= 2 else 1
