"""6-DOF stage files: the example stage round trip and errors that name the file and key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.errors import InputError
from stagedecouple.model.rigid_body import RigidStage
from stagedecouple.model.rigid_file import (
    example_stage,
    example_stage_text,
    is_six_dof,
    load_rigid_stage,
    rigid_stage_text,
)

CONTRACT = """
g = 9.80665
[body]
mass_kg = 5.3
cog_m = [0.0, 0.0, -0.051]
inertia_kg_m2 = [0.10, 0.12, 0.15]
[carrier]
mass_kg = [0.077, 0.077, 0.077]
stiffness_n_per_m = [11000.0, 11000.0, 2.0e5]
damping_n_s_per_m = [430.0, 430.0, 2000.0]
[rotation]
stiffness_nm_per_rad = [1200.0, 1200.0, 900.0]
damping_nm_s_per_rad = [1.6, 1.6, 1.2]
[control]
point_m = [0.0, 0.0, -0.028]
"""


def same(a: RigidStage, b: RigidStage) -> bool:
    keys = ("cog_m", "inertia_kg_m2", "carrier_mass_kg", "carrier_stiffness_n_per_m",
            "carrier_damping_n_s_per_m", "rotation_stiffness_nm_per_rad",
            "rotation_damping_nm_s_per_rad", "control_point_m")
    return (a.mass_kg == b.mass_kg and a.g == b.g
            and all(np.array_equal(getattr(a, k), getattr(b, k)) for k in keys)
            and [repr(x) for x in a.actuators] == [repr(x) for x in b.actuators]
            and [repr(x) for x in a.sensors] == [repr(x) for x in b.sensors])


def test_example_stage_file_round_trips(tmp_path: Path) -> None:
    path = tmp_path / "six.toml"
    path.write_text(example_stage_text())
    stage = load_rigid_stage(path)
    assert same(stage, example_stage())
    assert is_six_dof(tomllib.loads(path.read_text()))
    kinds = [a.name[0] for a in stage.actuators]
    assert kinds.count("x") == 2 and kinds.count("y") == 2 and kinds.count("z") == 4
    heights = {a.name: a.position_m[2] for a in stage.actuators}
    assert heights["x1"] != heights["x2"] and heights["y1"] != heights["y2"]
    assert len(stage.sensors) == 6
    stage.pose_map()  # the six sensors see every degree of freedom
    assert same(load_rigid_stage(_write(tmp_path, rigid_stage_text(stage))), stage)


def test_the_contract_example_reads(tmp_path: Path) -> None:
    text = CONTRACT + "".join(
        f'[[actuator]]\nname = "{a.name}"\nposition_m = {a.position_m.tolist()}\n'
        f"direction = {a.direction.tolist()}\n" for a in example_stage().actuators)
    text += ('[[sensor]]\nname = "x_a"\nposition_m = [0.0, 0.05, -0.028]\n'
             'direction = [1.0, 0.0, 0.0]\nkind = "translation"\n')
    more = "".join(
        f'[[sensor]]\nname = "e_{x.name}"\nposition_m = {x.position_m.tolist()}\n'
        f'direction = {x.direction.tolist()}\nkind = "{x.kind}"\n'
        for x in example_stage().sensors)
    stage = load_rigid_stage(_write(tmp_path, text + more))
    assert stage.inertia_kg_m2[1, 1] == 0.12 and stage.control_point_m[2] == -0.028
    assert stage.sensors[0].name == "x_a" and len(stage.sensors) == 7
    # one sensor sees one direction: the file is refused where it is read, naming it
    with pytest.raises(InputError, match=r"stage.toml: \[\[sensor\]\] the sensors \(x_a\) see "
                                         r"only 1 of the 6 degrees of freedom"):
        load_rigid_stage(_write(tmp_path, text))


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "stage.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(("old", "new", "message"), [
    ("mass_kg = 5.3", "mass_kg = -1.0", r"stage.toml: \[body\] mass_kg must be positive"),
    ("mass_kg = 5.3", "mas_kg = 5.3", r"\[body\] unknown key 'mas_kg' \(did you mean 'mass_kg'"),
    ("mass_kg = 5.3", "", r"\[body\] missing key 'mass_kg'"),
    ("[rotation]", "[rotations]", r"unknown key 'rotations' \(did you mean 'rotation'"),
    ("stiffness_n_per_m = [11000.0, 11000.0, 200000.0]",
     "stiffness_n_per_m = [11000.0, 0.0, 200000.0]",
     r"\[carrier\] stiffness_n_per_m must be positive, got 0.0"),
    ("cog_m = [0.003, -0.002, -0.051]", 'cog_m = "below"',
     r"\[body\] cog_m must be a number or a list of numbers"),
    ('name = "z1"\nposition_m = [0.08, 0.08, 0.0]\ndirection = [0.0, 0.0, 1.0]',
     'name = "z1"\nposition_m = [0.08, 0.08, 0.0]\ndirection = [0.0, 0.0, 0.0]',
     r"\[\[actuator\]\] 5 \(z1\): direction must not be zero"),
    ('kind = "translation"', 'kind = "angle"', r"\[\[sensor\]\] 1 \(x_a\): kind must be"),
    ('name = "x2"', 'name = "x1"', "two actuators are named 'x1'"),
])
def test_errors_name_the_file_and_key(tmp_path: Path, old: str, new: str, message: str) -> None:
    text = example_stage_text()
    assert old in text
    with pytest.raises(InputError, match=message):
        load_rigid_stage(_write(tmp_path, text.replace(old, new, 1)))


def test_file_level_errors(tmp_path: Path) -> None:
    with pytest.raises(InputError, match="stage file not found"):
        load_rigid_stage(tmp_path / "none.toml")
    with pytest.raises(InputError, match="malformed TOML"):
        load_rigid_stage(_write(tmp_path, "[body\n"))
    with pytest.raises(InputError, match=r"malformed TOML: nested too deeply$"):
        load_rigid_stage(_write(tmp_path, "x = " + "[" * 5000 + "]" * 5000 + "\n"))
    with pytest.raises(InputError, match="malformed TOML: a number is too long"):
        load_rigid_stage(_write(tmp_path, "x = 1" + "0" * 5000 + "\n"))
    with pytest.raises(InputError, match=r"missing table \[carrier\]"):
        load_rigid_stage(_write(tmp_path, "[body]\nmass_kg = 1.0\n"))
