"""What today's pipeline makes of realistic target logs: one row per imperfection.

Run as ``python tests/realistic_table.py`` (``--quick``: a 2-200 Hz excitation at 2 Hz
instead of the default 1-1000 Hz at 1 Hz; ``--out DIR`` keeps the files; ``--start known``
starts the fit from Table I with only M_x2, g and the motor heights of the truth). For every
row of :data:`ROWS` the independent generator (tests/realistic_target.py) plays the
excitation of ``stagedecouple excitation`` on the unseen stage and writes a log; then, in
process, ``stagedecouple estimate --log``, ``identify --frf --stage true.toml --json``,
``tune --frf --out tuned.toml`` and ``step --stage tuned.toml --plant true.toml --json``. The
table says what identify said (converged, its note and warnings), the worst relative error of
the fitted parameters against the truth, the error of L_g2, identify's residual (the
typical weighted log error of the fit), and the peak θ_y error of the
tuned design on the true plant next to that of the hybrid tuned on the truth
(``tune(StageParameters)``'s cutoff, ``step --stage true.toml --drive hybrid``).

To try a new option of the pipeline on a row, add its arguments to the row's ``args``
(per command: ``estimate``, ``identify``, ``tune``, ``step``), e.g.
``"delay 1 sample": {"tune": ("--delay-samples", "1")}`` in :data:`EXTRA_ARGS`.

Not a test (no ``test_`` name): it prints what happens, it asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import math
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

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

COMMANDS = ("estimate", "identify", "tune", "step")


@dataclass(frozen=True)
class Row:
    """One imperfection: the target's options and the extra arguments of each command."""

    name: str
    target: dict[str, Any] = field(default_factory=dict)
    clip_share: float | None = None
    """Clip every amplifier at this share of the clean log's peak command."""


_HYBRID = HybridSplit(ratio_for_height(UNSEEN_STAGE, 0.0),
                      ratio_for_height(UNSEEN_STAGE, UNSEEN_STAGE["L_g2"]), 15.0)

ROWS = (
    Row("clean"),
    Row("noise 1x (1 nm, 0.1 urad)", {"noise_x_m": 1e-9, "noise_theta_rad": 0.1e-6}),
    Row("noise 10x", {"noise_x_m": 1e-8, "noise_theta_rad": 1e-6}),
    Row("delay 1 sample", {"delay_samples": 1}),
    Row("delay 1 sample, --delay-samples 1", {"delay_samples": 1}),
    Row("delay 1 sample, --fit ...,delay", {"delay_samples": 1}),
    Row("loop 10 kHz logged at 5 kHz", {"decimation": 2, "loop_rate_line": True}),
    Row("5 kHz log, no # loop_rate_hz", {"decimation": 2}),
    Row("quantized 1 nm / 0.05 urad", {"quantum_x_m": 1e-9, "quantum_theta_rad": 0.05e-6}),
    Row("amplifiers clip at 60 %", clip_share=0.6),
    Row("# L_fx = 0 (truth -0.033)", {"header_L_fx": 0.0}),
    Row("hybrid running (CoR-CoG, 15 Hz)", {"hybrid": _HYBRID}),
    Row("extra text column", {"text_column": "status"}),
    Row("time_s float32 since boot", {"time_since_boot_s": 3600.0}),
    Row("flexible mode 350 Hz", {"flexible": FlexibleMode()}),
)
"""The rows: a name and what differs from the clean target (tests/realistic_target.Target)."""

_FIT_DELAY = ("--fit", "M_x1,C_x1,K_x1,J_y,C_y,K_y,L_m,L_g2,delay")
EXTRA_ARGS: dict[str, dict[str, tuple[str, ...]]] = {
    # tune writes the delay into [loop], so step runs the tuned design with it (against the
    # reference tuned on the truth without one)
    "delay 1 sample, --delay-samples 1": {"identify": ("--delay-samples", "1"),
                                          "tune": ("--delay-samples", "1")},
    "delay 1 sample, --fit ...,delay": {"identify": _FIT_DELAY, "tune": _FIT_DELAY},
}
"""Per row name, per command, extra command-line arguments (e.g. new options of the pipeline)."""

COMMON_ARGS: dict[str, tuple[str, ...]] = {command: () for command in COMMANDS}
"""Extra arguments of every row's commands."""

FITTED = ("M_x1", "C_x1", "K_x1", "J_y", "C_y", "K_y", "L_m", "L_g2")


def run(*argv: str) -> tuple[int, str, str]:
    """``stagedecouple ARGV`` in process: (exit code, stdout, stderr)."""
    from stagedecouple.cli import app as cli

    out, err = io.StringIO(), io.StringIO()
    code: object = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            cli.main(list(argv))
        except SystemExit as exc:
            code = 0 if exc.code is None else exc.code
    return int(code) if isinstance(code, int) else 1, out.getvalue(), err.getvalue()


def args(row: Row, command: str) -> tuple[str, ...]:
    return (*COMMON_ARGS.get(command, ()), *EXTRA_ARGS.get(row.name, {}).get(command, ()))


def warnings(stderr: str) -> list[str]:
    """What a command said on stderr besides its progress and 'wrote' lines."""
    return [line for line in stderr.splitlines()
            if line.strip() and not line.startswith(("fit:", "wrote "))]


def first_line(text: str) -> str:
    line = text.strip().splitlines()[0] if text.strip() else ""
    return line.removeprefix("stagedecouple: error: ")


def run_row(row: Row, folder: Path, excitation: Path, truth_file: Path, start_file: Path,
            clean_peaks: tuple[float, float, float]) -> dict[str, Any]:
    changes = dict(row.target)
    if row.clip_share is not None:
        changes["clip"] = tuple(row.clip_share * p for p in clean_peaks)
    target = Target(**changes)
    truth = target.rigid_stage()
    folder.mkdir(parents=True, exist_ok=True)
    log = write_log(target, folder / "log.csv", excitation, seed=0)
    result: dict[str, Any] = {"row": row.name}
    code, _, err = run("estimate", "--log", str(log), "--out", str(folder / "frf.csv"),
                       "--force", *args(row, "estimate"))
    if code != 0:
        result["stopped"] = f"estimate: {first_line(err.replace(str(folder.parent) + '/', ''))}"
        return result
    code, out, err = run("identify", "--frf", str(folder / "frf.csv"), "--stage",
                         str(start_file), "--json", *args(row, "identify"))
    try:
        fit = json.loads(out)
    except json.JSONDecodeError:
        result["stopped"] = f"identify (exit {code}): {first_line(err)}"
        return result
    said = [w for w in (fit.get("note"), *warnings(err)) if w]
    result["converged"] = bool(fit.get("converged"))
    result["residual"] = float(fit.get("residual", math.nan))
    result["said"] = said
    errors = {k: (v - truth[k]) / abs(truth[k]) for k, v in fit["parameters"].items()
              if k in fit.get("fitted", FITTED)}
    worst = max(errors, key=lambda k: abs(errors[k]))
    result["worst"] = (worst, errors[worst])
    result["L_g2"] = errors.get("L_g2", math.nan)
    code, out, err = run("tune", "--frf", str(folder / "frf.csv"), "--stage", str(start_file),
                         "--out", str(folder / "tuned.toml"), "--force", "--json",
                         *args(row, "tune"))
    if code != 0 or not (folder / "tuned.toml").exists():
        result["stopped"] = f"tune (exit {code}): {first_line(err)}"
        return result
    code, out, err = run("step", "--stage", str(folder / "tuned.toml"), "--plant",
                         str(truth_file), "--json", *args(row, "step"))
    try:
        step = json.loads(out)
    except json.JSONDecodeError:
        result["stopped"] = f"step (exit {code}): {first_line(err)}"
        return result
    result["peak_urad"] = step["peak_theta_error_urad"] if step.get("stable") else math.inf
    return result


def reference_peak(truth_file: Path) -> float:
    """The peak θ_y error of the hybrid tuned on the truth, on the truth, µrad."""
    from stagedecouple.experiment.identify import tune
    from stagedecouple.model.parameters import load_stage

    cutoff = tune(load_stage(truth_file)).cutoff_hz
    code, out, err = run("step", "--stage", str(truth_file), "--drive", "hybrid", "--cutoff",
                         repr(cutoff), "--json", *COMMON_ARGS.get("step", ()))
    if code != 0:
        raise SystemExit(f"step on the truth failed: {first_line(err)}")
    return float(json.loads(out)["peak_theta_error_urad"])


def table(results: list[dict[str, Any]], reference: float) -> str:
    head = (f"{'log':32} {'identify':14} {'residual':>9} {'worst rel. error':>17} "
            f"{'L_g2 err':>9} {'peak theta err (urad)':>21}")
    lines = [head, "-" * len(head)]
    notes: list[str] = []
    for r in results:
        said = r.get("said", [])
        verdict = ("converged" if r.get("converged") else "NOT converged") if "converged" in r \
            else "-"
        if said:
            verdict += f" [{len(notes) + 1}]"
            notes.extend(said)
        worst = f"{r['worst'][0]} {r['worst'][1]:+.1e}" if "worst" in r else "-"
        lg = f"{r['L_g2']:+.1e}" if "L_g2" in r and math.isfinite(r["L_g2"]) else "-"
        residual = f"{r['residual']:.1e}" if "residual" in r else "-"
        peak = r.get("peak_urad")
        shown = "-" if peak is None else ("unstable" if not math.isfinite(peak)
                                          else f"{peak:.3f} vs {reference:.3f}")
        lines.append(f"{r['row'][:32]:32} {verdict:14} {residual:>9} {worst:>17} {lg:>9} "
                     f"{shown:>21}")
        if "stopped" in r:
            lines.append(f"{'':4}stopped at {r['stopped']}")
    lines.extend(f"[{k}] {first_line(text)}" for k, text in enumerate(notes, start=1))
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true",
                        help="2-200 Hz at 2 Hz, 4 periods (a few seconds a row)")
    parser.add_argument("--out", type=Path, help="keep the files in this folder")
    parser.add_argument("--start", choices=("true", "known"), default="true",
                        help="the stage file identify and tune get: the truth, or Table I "
                             "with the true M_x2, g, L_fx1, L_fx2")
    parser.add_argument("--rows", help="only the rows whose name contains this text")
    options = parser.parse_args(argv)
    with tempfile.TemporaryDirectory() as scratch:
        folder = options.out or Path(scratch)
        folder.mkdir(parents=True, exist_ok=True)
        clean = Target()
        truth_file = true_stage_file(clean, folder / "true.toml")
        start_file = (known_stage_file(clean, folder / "known.toml")
                      if options.start == "known" else truth_file)
        band = ("--f-max", "200", "--resolution", "2", "--periods", "4") if options.quick \
            else ()
        code, _, err = run("excitation", "--out", str(folder / "excitation"), "--stage",
                           str(truth_file), "--force", *band)
        if code != 0:
            raise SystemExit(f"excitation failed: {first_line(err)}")
        excitation = folder / "excitation" / "excitation.csv"
        records = simulate(clean, read_excitation(excitation))
        f1, f2, tau = (max(float(abs(rec[name]).max()) for rec in records)
                       for name in ("f_x1", "f_x2", "tau_y"))
        peaks = (f1, f2, tau)
        reference = reference_peak(truth_file)
        print(f"excitation: {'2-200 Hz at 2 Hz' if options.quick else 'the default'}; "
              f"identify/tune --stage {start_file.name}; clean peak commands f_x1 "
              f"{peaks[0]:.3g} N, f_x2 {peaks[1]:.3g} N, tau_y {peaks[2]:.3g} N m", flush=True)
        results = []
        for k, row in enumerate(ROWS):
            if options.rows and options.rows not in row.name:
                continue
            began = time.perf_counter()
            results.append(run_row(row, folder / f"row{k:02d}", excitation, truth_file,
                                   start_file, peaks))
            print(f"  {row.name}: {time.perf_counter() - began:.1f} s", file=sys.stderr,
                  flush=True)
        print(table(results, reference))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
