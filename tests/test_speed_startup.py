"""The command line starts without the heavy libraries (lazy imports); no times asserted."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

HEAVY = ("scipy", "matplotlib", "pyarrow", "control", "sympy", "dask")

PROBE = (
    "import json, sys\n"
    "from stagedecouple.cli.app import main\n"
    "try:\n"
    "    main({argv!r})\n"
    "except SystemExit:\n"
    "    pass\n"
    "print(json.dumps(sorted(m for m in {heavy!r} if m in sys.modules)))\n"
)


@pytest.mark.parametrize("argv", [["--help"], ["params"]])
def test_the_command_line_starts_without_heavy_imports(argv: list[str]) -> None:
    out = subprocess.run([sys.executable, "-c", PROBE.format(argv=argv, heavy=HEAVY)],
                         capture_output=True, text=True, check=True).stdout
    assert json.loads(out.strip().splitlines()[-1]) == []
