"""What the command line's fast start rests on; no times asserted.

The version is the package's own string (no :mod:`importlib.metadata`), and the
values of ``--nominal-model`` are written in the command line (the options import
no loop design): checked here against what they stand in for.
benchmarks/bench_startup.py measures the times.
"""

from __future__ import annotations

import importlib.metadata
import tomllib
from pathlib import Path
from typing import get_args

import stagedecouple
from stagedecouple.cli.common import NominalModelName
from stagedecouple.io.manifest import tool_version
from stagedecouple.loop.design import NOMINAL_MODELS, NominalModel

PYPROJECT = Path(__file__).resolve().parents[1] / "pyproject.toml"

def test_the_version_is_the_one_of_pyproject_and_of_the_installed_distribution() -> None:
    project = tomllib.loads(PYPROJECT.read_text(encoding="utf-8"))["project"]
    assert stagedecouple.__version__ == project["version"]
    assert importlib.metadata.version("stagedecouple") == stagedecouple.__version__
    assert tool_version() == stagedecouple.__version__


def test_the_nominal_model_option_takes_the_models_of_the_loop_design() -> None:
    assert get_args(NominalModelName) == NOMINAL_MODELS == get_args(NominalModel)
