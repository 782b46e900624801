"""The README's "On a real stage" runs as printed, on the virtual stage (issue 12).

Every command of the section's first ``sh`` block is run in a fresh folder, in order;
then what they wrote is checked: the excitation is what the log's r_fx, r_tau columns
hold, the estimate is ``measure``'s FRF, the fit found the stage, the tuned design runs, and
the exported controller, compiled with ``cc``, steps as the simulation does.
"""

from __future__ import annotations

import json
import re
import shlex
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.drive.drives import FixedHeight
from stagedecouple.experiment.frf import read_frf
from stagedecouple.experiment.logs import read_log
from stagedecouple.experiment.measurement import MeasurementSettings, frf_of_run
from stagedecouple.model.parameters import StageParameters, load_stage
from test_cli_identify import run
from test_export import CC, _c_step, _compile

README = Path(__file__).resolve().parents[1] / "README.md"


def section_commands() -> list[list[str]]:
    text = README.read_text(encoding="utf-8")
    section = text.split("\n## On a real stage\n", 1)[1].split("\n## ", 1)[0]
    block = re.search(r"```sh\n(.*?)```", section, re.S)
    assert block is not None, "no sh block in the section"
    commands = [shlex.split(line, comments=True) for line in block.group(1).splitlines()]
    return [c for c in commands if c]


def test_the_section_names_every_step() -> None:
    steps = [c[1] for c in section_commands()]
    assert steps == ["excitation", "measure", "estimate", "identify", "tune", "step", "export"]
    assert all(c[0] == "stagedecouple" for c in section_commands())


@pytest.mark.slow
def test_on_a_real_stage_runs_as_printed(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                         ) -> None:
    monkeypatch.chdir(tmp_path)
    outputs = []
    for command in section_commands():
        code, out, err = run(*command[1:])
        assert code == 0, (command, err)
        outputs.append(out)
    log = read_log("log.csv")
    table = np.loadtxt("excitation/excitation.csv", delimiter=",", comments="#", skiprows=5)
    for j in (1, 2):
        rows = table[:, 1] == j
        assert np.array_equal(table[rows, 2], log.signal(j, "r_fx"))
        assert np.array_equal(table[rows, 3], log.signal(j, "r_tau"))
    estimated = read_frf("frf.csv")
    measured = frf_of_run(log, FixedHeight(-0.033), settings=MeasurementSettings())
    assert np.array_equal(estimated.response, measured.response)
    fitted = load_stage(Path("fitted.toml"))
    assert fitted.L_g2 == pytest.approx(StageParameters().L_g2, rel=1e-3)
    step = json.loads(outputs[-2])
    assert step["stable"] and step["drive"]["kind"] == "hybrid"
    assert step["drive"]["high_m"] == pytest.approx(StageParameters().L_g2, rel=1e-3)
    # the exported controller, compiled, steps as the simulation of the tuned design does
    if CC is None:
        pytest.skip("no system C compiler (cc): the exported C is not compiled here")
    ref = {"theta": step["peak_theta_error_urad"], **step["peak_force_n"],
           "tau_y": step["peak_torque_nm"]}
    for real, tol in (("double", 1e-9), ("float", 1e-4)):
        c = _c_step(_compile(Path("controller"), real), load_stage(Path("tuned.toml")), 10e3, 0)
        assert all(abs(c[k] / ref[k] - 1.0) < tol for k in ref), (real, c, ref)
