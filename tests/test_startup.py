"""What the command line's fast start rests on, and that it changes no output; no times asserted.

The start is fast because (i) the version is the package's own string, (ii) the
values of ``--nominal-model`` are written in the command line (the options import
no loop design), (iii) a run of one command builds that command alone (``--version``
none), (iv) typer's conversions (pydantic) are built only for values given. Each is
checked here against what it stands in for: the versions agree, the names agree, a command's
help, output and messages are those of the whole app with typer's conversions
built up front. benchmarks/bench_startup.py measures the times.
"""

from __future__ import annotations

import importlib.metadata
import json
import subprocess
import sys
import tomllib
from pathlib import Path
from typing import get_args

import pytest
import typer

import stagedecouple
from stagedecouple.cli import app as cli_app
from stagedecouple.cli.common import NominalModelName, app
from stagedecouple.io.manifest import tool_version
from stagedecouple.loop.design import NOMINAL_MODELS, NominalModel
from test_cli import COMMANDS, run, stage_toml

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"

NOT_AT_START = ("scipy", "matplotlib", "control", "sympy", "pyarrow", "dask", "pydantic",
                "importlib.metadata")
"""What ``params``, ``--help`` and ``--version`` must not import (the heavy libraries;
pydantic, which typer uses to convert option values; the distribution metadata)."""

PROBE = (
    "import json, sys\n"
    "from stagedecouple.cli import main\n"
    "try:\n"
    "    main({argv!r})\n"
    "except SystemExit:\n"
    "    pass\n"
    "print(json.dumps(sorted(m for m in {names!r} if m in sys.modules)))\n"
)


def test_the_version_is_the_one_of_pyproject_and_of_the_installed_distribution() -> None:
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]
    assert stagedecouple.__version__ == project["version"]
    assert importlib.metadata.version("stagedecouple") == stagedecouple.__version__
    assert tool_version() == stagedecouple.__version__


def test_the_nominal_model_option_takes_the_models_of_the_loop_design() -> None:
    assert get_args(NominalModelName) == NOMINAL_MODELS == get_args(NominalModel)


@pytest.mark.parametrize("argv", [["params"], ["--help"], ["--version"]])
def test_the_start_imports_no_heavy_library_nor_pydantic(argv: list[str]) -> None:
    probe = PROBE.format(argv=argv, names=NOT_AT_START)
    result = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True,
                            check=True)
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def _both(capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch,
          *argv: str) -> tuple[tuple[int, str, str], tuple[int, str, str]]:
    """``run(argv)`` as the command line runs, then as typer alone would."""
    fast = run(capsys, *argv)
    with monkeypatch.context() as patch:
        patch.setattr(cli_app, "_app_for", lambda args: app)
        patch.setattr(cli_app, "defer_coercion", lambda command: None)
        plain = run(capsys, *argv)
    return fast, plain


@pytest.mark.parametrize("command", COMMANDS)
def test_a_command_built_alone_helps_as_in_the_whole_app(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, command: str
) -> None:
    fast, plain = _both(capsys, monkeypatch, command, "--help")
    assert fast == plain
    assert fast[0] == 0 and f"Usage: stagedecouple {command} [OPTIONS]" in fast[1]


@pytest.mark.parametrize("argv", [
    ["step", "--duration", "abc"],           # typer's conversion refuses it
    ["frf", "--drive", "cor", "--points", "2.5"],
    ["step", "--nominal-model", "stiff"],    # not one of the Literal's values
    ["params", "--stage", "/nonexistent/stage.toml"],
    ["params", "--bogus"],                   # click's own messages
    ["parms"],                               # no such command: did you mean
    ["--version"],
    ["--version", "params"],                 # --version exits before a command is looked up
    ["--version", "--help"],
    ["--version", "--bogus"],
    ["--help", "--version"],
    ["frf", "--drive", "cor", "--freq", "1", "10", "--json"],
    ["step", "--drive", "hybrid", "--duration", "0.05", "--nominal-model", "rigid", "--json"],
])
def test_the_fast_start_answers_as_typer_alone(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, argv: list[str]
) -> None:
    fast, plain = _both(capsys, monkeypatch, *argv)
    assert fast == plain


def test_a_stage_file_given_is_read_as_without_the_fast_start(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    stage = stage_toml(tmp_path / "stage.toml", M_x2=6.0)
    fast, plain = _both(capsys, monkeypatch, "params", "--stage", str(stage), "--json")
    assert fast == plain
    assert fast[0] == 0 and json.loads(fast[1])["M_x2"] == 6.0


def test_the_app_itself_is_never_changed(monkeypatch: pytest.MonkeyPatch) -> None:
    before = list(app.registered_commands)
    single = cli_app._app_for(["params"])
    assert [info.callback.__name__ for info in single.registered_commands] == ["params"]
    assert app.registered_commands == before and single is not app
    assert cli_app._app_for(["--help"]) is app and cli_app._app_for(["no-such"]) is app
    assert cli_app._app_for(["--version"]).registered_commands == []
    command = typer.main.get_command(cli_app._app_for(["params"]))
    assert list(getattr(command, "commands", {})) == ["params"]
    monkeypatch.setenv("_STAGEDECOUPLE_COMPLETE", "complete_bash")  # completion sees them all
    assert cli_app._app_for(["params"]) is app
