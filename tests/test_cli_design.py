"""The design options declared once (issue 22.4): one group of stage, drive, loop and plant
options shared by every command that takes a design, resolved to one value before any work;
one table formatter; the command line on public hooks of typer and click only."""

from __future__ import annotations

import ast
from pathlib import Path
from typing import Any

import pytest
import typer

from stagedecouple.cli.app import app
from stagedecouple.cli.common import Column, key_value_lines, table_lines
from stagedecouple.cli.deferred import NO_BREAK_HYPHEN
from stagedecouple.cli.design import DesignOptions, resolve
from stagedecouple.drive.drives import Hybrid
from stagedecouple.errors import InputError
from stagedecouple.loop.design_file import save_design
from stagedecouple.loop.settings import LoopSettings
from stagedecouple.model.parameters import StageParameters
from test_cli import COMMANDS, run

CLI = Path(__file__).resolve().parents[1] / "src" / "stagedecouple" / "cli"
GROUP = ("--stage", "--force-units", "--drive", "--lfx", "--cutoff", "--low", "--high", "--form",
         "--filter-order", "--pole-hz", "--sample-rate", "--continuous", "--nominal-model",
         "--delay-samples", "--plant")
OWN = {"bode": {"--drive", "--lfx"},
       "tune": {"--pole-hz", "--sample-rate", "--delay-samples", "--lfx"},
       "identify": {"--delay-samples", "--lfx"}, "estimate": {"--lfx", "--delay-samples"}}
"""Options of the group's names that mean something else in a command: bode compares lists
of drives, tune's loop is for a stage it fits, and the height and delay of identify, tune
and estimate are the measurement's."""


def _options(command: str) -> dict[str, Any]:
    sub = typer.main.get_command(app).commands[command]  # type: ignore[attr-defined]
    return {p.opts[0]: p for p in sub.params if hasattr(p, "opts")}


def _said(param: Any) -> tuple[Any, ...]:
    return param.help, param.metavar, param.default, getattr(param, "is_flag", False)


def test_every_design_option_is_declared_once() -> None:
    """Each option of the group says the same (help, metavar, default) wherever it is."""
    seen: dict[str, dict[tuple[Any, ...], list[str]]] = {}
    for command in COMMANDS:
        for option, param in _options(command).items():
            if option in GROUP and option not in OWN.get(command, set()):
                seen.setdefault(option, {}).setdefault(_said(param), []).append(command)
    assert set(seen) == set(GROUP)
    differing = {option: list(ways.values()) for option, ways in seen.items() if len(ways) > 1}
    assert differing == {}


def test_every_command_reading_a_stage_file_takes_force_units() -> None:
    for command in COMMANDS:
        options = _options(command)
        if "--stage" in options or "--plant" in options:
            assert "--force-units" in options, command


def test_the_options_override_the_stage_files_design(tmp_path: Path) -> None:
    path = tmp_path / "design.toml"
    save_design(StageParameters(M_x2=6.0), path, drive=Hybrid(cutoff_hz=12.0),
                loop=LoopSettings(pole_hz=25.0, sample_rate_hz=5e3, delay_samples=1))
    from_file = resolve(DesignOptions(stage=path), drive="required", loop=True)
    assert from_file.stage.M_x2 == 6.0 and from_file.drive == Hybrid(cutoff_hz=12.0)
    assert from_file.loop == LoopSettings(pole_hz=25.0, sample_rate_hz=5e3, delay_samples=1)
    given = resolve(DesignOptions(stage=path, drive="cor", pole_hz=30.0, continuous=True),
                    drive="required", loop=True)
    assert given.drive is not None and given.drive.label == "CoR"
    assert given.loop == LoopSettings(pole_hz=30.0, sample_rate_hz=None, delay_samples=0)
    with pytest.raises(InputError, match="--cutoff needs --drive hybrid"):
        resolve(DesignOptions(stage=path, cutoff=10.0), drive="required")
    fitted = resolve(DesignOptions(stage=path), loop="fitted")
    assert fitted.loop == LoopSettings()  # a fitted stage's loop: no [loop] under the options


def test_a_design_without_drive_is_refused_only_where_one_is_needed() -> None:
    assert resolve(DesignOptions(cutoff=10.0), drive="optional").drive is None
    with pytest.raises(InputError, match="give --drive"):
        resolve(DesignOptions(), drive="required")
    design = resolve(DesignOptions(cutoff=10.0), drive="optional", loop=True)
    assert design.drive_with(name="hybrid") == Hybrid(cutoff_hz=10.0)


def test_the_table_formatter_aligns_every_column() -> None:
    columns = (Column(8), Column(10, ">", ".3g", " "), Column(6, ">", before="  "))
    lines = table_lines(columns, [("name", "value", "unit"), ("pole", 20.123, "Hz"),
                                  ("missing", None, "")])
    assert {len(line) for line in lines} == {8 + 1 + 10 + 2 + 6}
    cells = [(line[:8], line[9:19], line[21:]) for line in lines]
    assert cells[1] == ("pole    ", "      20.1", "    Hz")
    assert cells[2] == ("missing ", "         –", "      ")
    pairs = key_value_lines([("a", 1.23456), ("longer", {"x": 2.0})], 7)
    assert [line[8:] for line in pairs] == ["1.235", "x 2"]


def _imports(path: Path) -> list[tuple[str, list[str]]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    found: list[tuple[str, list[str]]] = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            found.append((node.module, [alias.name for alias in node.names]))
        elif isinstance(node, ast.Import):
            found += [(alias.name, []) for alias in node.names]
    return found


@pytest.mark.parametrize("path", sorted(CLI.glob("*.py")), ids=lambda p: p.name)
def test_no_private_name_crosses_a_module(path: Path) -> None:
    """Neither typer's or click's private modules, nor a private name of another module."""
    for module, names in _imports(path):
        parts = module.split(".")
        assert not (parts[0] in ("typer", "click") and any(p.startswith("_") for p in parts)), \
            module
        assert not any(p.startswith("_") for p in parts[1:]) or parts[0] != "stagedecouple" \
            or parts[-1] in ("_checks", "_compiled", "_forked", "_threads"), module
        if parts[:2] == ["stagedecouple", "cli"]:
            assert [n for n in names if n.startswith("_")] == [], (module, names)


@pytest.mark.parametrize("command", ["step", "sweep", "measure"])
def test_the_help_keeps_its_hyphens(command: str, capsys: pytest.CaptureFixture[str],
                                    monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("COLUMNS", "60")
    code, out, err = run(capsys, command, "--help")
    assert code == 0, err
    assert NO_BREAK_HYPHEN not in out and "--sample-rate" in out and "--filter-order" in out
