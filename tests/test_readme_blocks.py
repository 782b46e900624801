"""The README runs from top to bottom: every ``sh`` block, in order, in one fresh folder.

As a new user would: a copy of the project's ``examples/`` beside them (the stage files the
README names), the installed ``stagedecouple`` on the PATH (the README's set-up line puts it
in ``.venv/bin``), each block in ``bash -e`` in the same folder, so a later block reads what
an earlier one wrote. Left out, and why:

- installing (``python3 -m venv``, ``pip install``): the test runs in the installed project;
  the rest of such a line runs (``… && .venv/bin/stagedecouple reproduce --out results`` is
  ``stagedecouple reproduce --out results``);
- running the test suite and building the API reference (``pytest``, ``sphinx``): CI does
  both, this test is one of those tests;
- ``stagedecouple explore``, a server that runs until stopped (tests/test_explore*.py serve
  it).

The set-up line runs twice: a re-run replaces the folder it wrote itself without ``--force``.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
LEFT_OUT = (
    (re.compile(r"^(python3 -m venv|(\.venv/bin/)?pip install)"), "installs"),
    (re.compile(r"-m (pytest|sphinx)\b"), "CI runs it"),
    (re.compile(r"^stagedecouple explore\b"), "a server"),
)


def sh_blocks() -> list[tuple[int, str]]:
    """``(line, text)`` of every ``sh`` block of the README, in order."""
    text = README.read_text(encoding="utf-8")
    blocks = []
    for match in re.finditer(r"^```sh\n(.*?)^```", text, re.S | re.M):
        blocks.append((text[: match.start()].count("\n") + 1, match.group(1)))
    return blocks


def runnable(block: str) -> str:
    """The block's commands without what this test leaves out (see the module docstring)."""
    lines = []
    for line in block.replace("\\\n", " ").splitlines():
        command = line.split("  #", 1)[0].strip()
        if not command or command.startswith("#"):
            continue
        kept = [part.strip() for part in command.split("&&")]
        kept = [part.replace(".venv/bin/stagedecouple", "stagedecouple") for part in kept
                if not any(rule.search(part) for rule, _ in LEFT_OUT)]
        if kept:
            lines.append(" && ".join(kept))
    return "\n".join(lines)


def test_every_block_is_run_or_left_out_for_a_stated_reason() -> None:
    blocks = sh_blocks()
    assert len(blocks) >= 8
    left = [line for _, block in blocks for line in block.splitlines()
            if line.strip() and not runnable(line)]
    # only installs, the suite, the reference build and the explorer are left out
    assert all(any(rule.search(line.split("&&")[0].strip()) for rule, _ in LEFT_OUT)
               for line in left), left
    text = README.read_text(encoding="utf-8")
    assert "```sh\nstagedecouple --version\n" not in text  # the synopsis is text, not commands


@pytest.mark.slow
def test_the_readme_runs_from_top_to_bottom(tmp_path: Path) -> None:
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ['PATH']}",
               MPLBACKEND="Agg")
    first = True
    for line, block in sh_blocks():
        script = runnable(block)
        if not script:
            continue
        for _ in range(2 if first else 1):
            done = subprocess.run(["bash", "-e", "-o", "pipefail", "-c", script], cwd=tmp_path,
                                  env=env, capture_output=True, text=True, timeout=600,
                                  check=False)
            assert done.returncode == 0, (f"README.md:{line}", script, done.stderr[-2000:])
            assert "Traceback" not in done.stderr, (f"README.md:{line}", done.stderr)
        first = False
    for made in ("results/report.html", "adapt", "mystage_tuned.toml", "sweep.parquet",
                 "controller/stagedecouple_controller.c", "stagedecouple_controller.o",
                 "log.csv", "tuned.toml", "sized_frf.csv"):
        assert (tmp_path / made).exists(), made
