"""What ``--help`` tells the person at the screen (issue 24).

typer prints a help text as it is (``rich_markup_mode=None``): rst or markdown markup
in a docstring or an option's help reaches the terminal as backticks and colons. The
loop options say their default, and the default they say is the one a command runs.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from stagedecouple.cli.common import DEFAULT_POLE_HZ, DEFAULT_SAMPLE_RATE_HZ
from stagedecouple.loop.design_file import LoopSettings
from test_cli import COMMANDS, run, run_json

MARKUP = ("`", ":func:", ":class:", ":mod:", ":data:", ":meth:", "**", "::", "|--")
"""rst and markdown a plain-text help would print literally (backticks, roles, bold,
literal blocks and directives, table rules)."""


def _help(capsys: pytest.CaptureFixture[str], *command: str) -> str:
    code, out, err = run(capsys, *command, "--help")
    assert code == 0, err
    return " ".join(out.split())


@pytest.mark.parametrize("command", [(), *((c,) for c in COMMANDS)],
                         ids=["top-level", *COMMANDS])
def test_no_help_prints_markup_literally(command: tuple[str, ...],
                                         capsys: pytest.CaptureFixture[str]) -> None:
    text = _help(capsys, *command)
    assert [m for m in MARKUP if m in text] == [], text


@pytest.mark.parametrize("columns", ["60", "80", "120"])
def test_no_help_splits_an_option_across_lines(columns: str, capsys: pytest.CaptureFixture[str],
                                               monkeypatch: pytest.MonkeyPatch) -> None:
    """click breaks at hyphens too: --sample-rate printed as "--sample-" and "rate"."""
    monkeypatch.setenv("COLUMNS", columns)
    for command in COMMANDS:
        code, out, err = run(capsys, command, "--help")
        assert code == 0, err
        broken = [line for line in out.splitlines() if re.search(r"\w-$", line)]
        assert broken == [], (command, broken)


def test_the_help_defaults_are_the_loop_settings_defaults() -> None:
    assert DEFAULT_POLE_HZ == LoopSettings().pole_hz
    assert DEFAULT_SAMPLE_RATE_HZ == LoopSettings().sample_rate_hz


def _said_defaults(text: str) -> tuple[float, float]:
    """The pole frequency (Hz) and sample rate (Hz) the --pole-hz and --sample-rate helps
    say a command runs when neither the option nor a stage file gives them."""
    said = r"default (?:[^.]*, else )?([\d.]+) "
    pole = re.search(r"--pole-hz HZ Closed-loop poles.*?" + said + r"Hz\.", text)
    rate = re.search(r"--sample-rate HZ Sampled loop rate.*?" + said + r"kHz\.", text)
    assert pole and rate, text
    return float(pole.group(1)), float(rate.group(1)) * 1e3


@pytest.mark.parametrize("command", ["step", "adapt", "scan", "measure", "excitation", "export",
                                     "sweep", "robust", "optimize", "tune"])
def test_every_loop_option_says_its_default(command: str,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    text = _help(capsys, command)
    assert _said_defaults(text) == (LoopSettings().pole_hz, LoopSettings().sample_rate_hz)
    from_file = "default the stage file's [loop] pole_hz, else"
    assert (from_file in text) == (command != "tune"), text  # tune's stage is fitted, not read


def test_step_runs_the_defaults_its_help_says(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    pole, rate = _said_defaults(_help(capsys, "step"))
    out, _ = run_json(capsys, "step", "--drive", "hybrid", "--duration", "0.05")
    assert (out["pole_hz"], out["sample_rate_hz"]) == (pole, rate)
    stage = tmp_path / "stage.toml"
    code, _, err = run(capsys, "params", "--out", str(stage))
    assert code == 0, err
    stage.write_text(stage.read_text() + "\n[loop]\npole_hz = 25.0\nsample_rate_hz = 5000.0\n")
    out, _ = run_json(capsys, "step", "--stage", str(stage), "--drive", "hybrid",
                      "--duration", "0.05")
    assert (out["pole_hz"], out["sample_rate_hz"]) == (25.0, 5000.0)
