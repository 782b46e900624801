"""Stage parameters: Table I defaults, validation, stage files, payloads."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from stagedecouple.errors import InputError
from stagedecouple.model.parameters import (
    STANDARD_GRAVITY,
    StageParameters,
    load_stage,
    parameter_names,
    save_stage,
    with_payload,
)

# --------------------------------------------------------------------------- Table I


def test_defaults_are_table_i(table1: StageParameters) -> None:
    expected = {
        "M_x1": 0.077,
        "C_x1": 430.0,
        "K_x1": 11000.0,
        "M_x2": 5.3,
        "J_y": 0.10,
        "C_y": 1.6,
        "K_y": 1200.0,
        "L_m": -0.028,
        "L_g2": -0.051,
        "L_fx1": 0.021,
        "L_fx2": -0.078,
        "g": 9.80665,
    }
    assert table1.to_dict() == expected
    assert STANDARD_GRAVITY == 9.80665
    assert parameter_names() == tuple(expected)


def test_values_are_stored_as_floats() -> None:
    p = StageParameters(C_x1=430, K_x1=11000)
    assert type(p.C_x1) is float and type(p.K_x1) is float
    assert p == StageParameters()


def test_derived_quantities(stage: StageParameters) -> None:
    assert stage.total_mass == pytest.approx(stage.M_x1 + stage.M_x2, rel=1e-15)
    # gravity acts on the fine stage's CoG at L_g2: a CoG below the CoR (L_g2 < 0) stiffens
    expected = stage.K_y - stage.M_x2 * 9.80665 * stage.L_g2
    assert stage.pitch_stiffness == pytest.approx(expected, rel=1e-15)
    assert stage.pitch_stiffness > stage.K_y  # both stages have the CoG below the CoR
    assert stage.replace(g=0.0).pitch_stiffness == stage.K_y


def test_parameters_are_immutable(table1: StageParameters) -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        table1.M_x2 = 6.0  # type: ignore[misc]
    assert table1.M_x2 == 5.3


def test_replace_validates_and_refuses_unknown_names(table1: StageParameters) -> None:
    assert table1.replace(M_x2=6.0).M_x2 == 6.0
    assert table1.M_x2 == 5.3
    with pytest.raises(InputError, match="M_x2"):
        table1.replace(M_x2=-6.0)
    with pytest.raises(InputError, match="Mx2"):
        table1.replace(Mx2=6.0)


# --------------------------------------------------------------------------- validation

_POSITIVE = ["M_x1", "K_x1", "M_x2", "J_y", "K_y"]
_DAMPING = ["C_x1", "C_y"]


@pytest.mark.parametrize("name", parameter_names())
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf], ids=["nan", "inf", "-inf"])
def test_non_finite_value_is_refused(name: str, value: float) -> None:
    with pytest.raises(InputError, match=rf"^{name} must be a finite number"):
        StageParameters(**{name: value})


@pytest.mark.parametrize("name", ["M_x2", "C_y", "L_g2", "g"])
@pytest.mark.parametrize("value", [True, "5.3", None, [5.3]], ids=["bool", "str", "none", "list"])
def test_non_number_is_refused(name: str, value: object) -> None:
    with pytest.raises(InputError, match=rf"^{name} must be a number"):
        StageParameters(**{name: value})  # type: ignore[arg-type]


@pytest.mark.parametrize("name", _POSITIVE)
@pytest.mark.parametrize("value", [0.0, -1e-9, -5.0])
def test_mass_inertia_stiffness_must_be_positive(name: str, value: float) -> None:
    with pytest.raises(InputError, match=rf"^{name} must be positive"):
        StageParameters(**{name: value})


@pytest.mark.parametrize("name", _DAMPING)
def test_damping_must_not_be_negative(name: str) -> None:
    with pytest.raises(InputError, match=rf"^{name} must not be negative"):
        StageParameters(**{name: -1e-6})
    assert getattr(StageParameters(**{name: 0.0}), name) == 0.0  # undamped is allowed


def test_gravity_must_not_be_negative() -> None:
    with pytest.raises(InputError, match=r"^g must not be negative"):
        StageParameters(g=-9.81)
    assert StageParameters(g=0.0).g == 0.0


def test_two_motors_at_one_height_are_refused() -> None:
    with pytest.raises(InputError, match="L_fx1 and L_fx2 must differ"):
        StageParameters(L_fx1=-0.03, L_fx2=-0.03)
    # swapping the two motors is fine
    assert StageParameters(L_fx1=-0.078, L_fx2=0.021).L_fx1 == -0.078


def test_statically_unstable_pitch_is_refused() -> None:
    # a CoG 5.1 cm *above* the CoR with a weak pitch spring: gravity wins
    with pytest.raises(InputError, match="statically unstable") as info:
        StageParameters(L_g2=0.051, K_y=2.0)
    msg = str(info.value)
    assert "K_y - M_x2*g*L_g2" in msg
    assert "L_g2 = 0.051" in msg and "K_y = 2.0" in msg


def test_stability_boundary_is_exact() -> None:
    m, g, lg = 5.3, 9.80665, 0.051
    critical = m * g * lg  # K_y at which the net pitch stiffness is exactly zero
    with pytest.raises(InputError, match="statically unstable"):
        StageParameters(L_g2=lg, K_y=critical)
    with pytest.raises(InputError, match="statically unstable"):
        StageParameters(L_g2=lg, K_y=critical * (1.0 - 1e-9))
    p = StageParameters(L_g2=lg, K_y=critical * (1.0 + 1e-6))
    assert 0.0 < p.pitch_stiffness < 1e-5
    # the CoG high above the CoR is fine with a stiff enough spring
    assert StageParameters(L_g2=0.5).pitch_stiffness == pytest.approx(1200 - 5.3 * g * 0.5)


# --------------------------------------------------------------------------- stage files


def _stage_text(params: StageParameters, *, drop: str | None = None, g: bool = False) -> str:
    lines = ["[stage]"]
    for key, value in params.to_dict().items():
        if key == drop or (key == "g" and not g):
            continue
        lines.append(f"{key} = {value!r}")
    return "\n".join(lines) + "\n"


def _write(tmp_path: Path, text: str, name: str = "stage.toml") -> Path:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_stage_file_round_trip(stage: StageParameters, tmp_path: Path) -> None:
    path = tmp_path / "stage.toml"
    save_stage(stage, path)
    assert path.read_text(encoding="utf-8").splitlines()[0] == "[stage]"
    loaded = load_stage(path)
    assert loaded == stage  # bit-exact: floats are written with repr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["stage.toml"]  # no temp file left


def test_save_stage_overwrites(tmp_path: Path, second_stage: StageParameters) -> None:
    path = tmp_path / "stage.toml"
    save_stage(StageParameters(), path)
    save_stage(second_stage, str(path))
    assert load_stage(str(path)) == second_stage


def test_hand_written_file_with_integers_and_without_g(tmp_path: Path) -> None:
    text = _stage_text(StageParameters()).replace("430.0", "430").replace("11000.0", "11000")
    loaded = load_stage(_write(tmp_path, text))
    assert loaded == StageParameters()
    assert loaded.g == STANDARD_GRAVITY


def test_g_may_be_given(tmp_path: Path) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()) + "g = 9.81\n")
    assert load_stage(path).g == 9.81


@pytest.mark.parametrize("key", [k for k in parameter_names() if k != "g"])
def test_missing_key_names_file_and_key(tmp_path: Path, key: str) -> None:
    path = _write(tmp_path, _stage_text(StageParameters(), drop=key))
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert f"missing key {key!r}" in msg


@pytest.mark.parametrize(
    ("typo", "suggestion"),
    [("M_X2", "M_x2"), ("Ky", "K_y"), ("Cx1", "C_x1"), ("Lg2", "L_g2"), ("L_fx_1", "L_fx1")],
)
def test_unknown_key_suggests_the_right_one(tmp_path: Path, typo: str, suggestion: str) -> None:
    text = _stage_text(StageParameters(), drop=suggestion) + f"{typo} = 1.0\n"
    path = _write(tmp_path, text)
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert f"unknown key {typo!r}" in msg
    assert f"did you mean {suggestion!r}" in msg


def test_unknown_key_without_close_match(tmp_path: Path) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()) + "colour = 1.0\n")
    with pytest.raises(InputError, match="unknown key 'colour'") as info:
        load_stage(path)
    assert "did you mean" not in str(info.value)


@pytest.mark.parametrize("value", ['"430"', "true", "[430.0]", "{ a = 1 }"])
def test_non_number_value_names_file_and_key(tmp_path: Path, value: str) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()).replace("430.0", value))
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert "C_x1 must be a number" in msg


def test_invalid_value_in_file_names_file_and_key(tmp_path: Path) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()).replace("M_x2 = 5.3", "M_x2 = -5.3"))
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert "M_x2 must be positive" in msg


def test_nan_in_file_is_refused(tmp_path: Path) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()).replace("J_y = 0.1", "J_y = nan"))
    with pytest.raises(InputError, match="J_y must be a finite number") as info:
        load_stage(path)
    assert str(path) in str(info.value)


def test_malformed_toml_names_file_and_line(tmp_path: Path) -> None:
    path = _write(tmp_path, "[stage\nM_x1 = 0.077\n")
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert "malformed TOML" in msg and "line 1" in msg


def test_missing_file_is_named(tmp_path: Path) -> None:
    path = tmp_path / "nowhere" / "stage.toml"
    with pytest.raises(InputError, match="stage file not found") as info:
        load_stage(path)
    assert str(info.value).startswith(str(path))


def test_missing_stage_table(tmp_path: Path) -> None:
    path = _write(tmp_path, "")
    with pytest.raises(InputError, match=r"missing table \[stage\]") as info:
        load_stage(path)
    assert str(info.value).startswith(str(path))


def test_stage_must_be_a_table(tmp_path: Path) -> None:
    path = _write(tmp_path, "stage = 3\n")
    with pytest.raises(InputError, match=r"'stage' must be a table") as info:
        load_stage(path)
    assert str(info.value).startswith(str(path))


def test_keys_outside_the_stage_table_are_refused(tmp_path: Path) -> None:
    body = _stage_text(StageParameters()).removeprefix("[stage]\n")
    path = _write(tmp_path, body)  # the keys, but no [stage] header
    allowed = r"unknown table or key '\w+'; allowed: \[stage\], \[drive\], \[loop\]"
    with pytest.raises(InputError, match=allowed) as info:
        load_stage(path)
    assert str(info.value).startswith(str(path))


@pytest.mark.parametrize("extra", ["[payload]\nmass = 1.0\n", "[stage.extra]\nx = 1.0\n"])
def test_extra_table_is_refused(tmp_path: Path, extra: str) -> None:
    path = _write(tmp_path, _stage_text(StageParameters()) + extra)
    with pytest.raises(InputError) as info:
        load_stage(path)
    msg = str(info.value)
    assert msg.startswith(str(path))
    assert ("'payload'" in msg) or ("'extra'" in msg)


# --------------------------------------------------------------------------- payloads


def _point_masses(mass: float, height: float, inertia: float) -> list[tuple[float, float]]:
    """A rigid body in the x–z plane as two equal point masses on a vertical line.

    Two masses ``mass/2`` at ``height ± d`` with ``d = sqrt(inertia/mass)`` have the
    mass, the CoG height and the pitch inertia about the CoG of the body.
    """
    if mass == 0.0:
        return []
    d = math.sqrt(inertia / mass)
    return [(mass / 2.0, height - d), (mass / 2.0, height + d)]


@pytest.mark.parametrize(
    ("mass", "height", "inertia"),
    [(1.0, 0.02, 0.0), (2.5, -0.12, 0.004), (0.3, 0.15, 0.01), (10.0, -0.051, 0.05)],
)
def test_payload_by_point_mass_decomposition(
    stage: StageParameters, mass: float, height: float, inertia: float
) -> None:
    points = _point_masses(stage.M_x2, stage.L_g2, stage.J_y) + _point_masses(mass, height, inertia)
    m = sum(mk for mk, _ in points)
    z = sum(mk * zk for mk, zk in points) / m
    j = sum(mk * (zk - z) ** 2 for mk, zk in points)

    loaded = with_payload(stage, mass=mass, height=height, inertia=inertia)
    assert loaded.M_x2 == pytest.approx(m, rel=1e-13)
    assert loaded.L_g2 == pytest.approx(z, rel=1e-12, abs=1e-15)
    assert loaded.J_y == pytest.approx(j, rel=1e-12)
    # the total mass moved in x grows by the payload
    assert loaded.total_mass == pytest.approx(stage.total_mass + mass, rel=1e-13)
    # nothing else changes
    for name in ("M_x1", "C_x1", "K_x1", "C_y", "K_y", "L_m", "L_fx1", "L_fx2", "g"):
        assert getattr(loaded, name) == getattr(stage, name)


def test_payload_worked_example(table1: StageParameters) -> None:
    # 1 kg at +2 cm on Table I: CoG (5.3*-0.051 + 1*0.02)/6.3 = -0.039730...
    p = with_payload(table1, mass=1.0, height=0.02)
    assert p.M_x2 == pytest.approx(6.3)
    assert p.L_g2 == pytest.approx(-0.2503 / 6.3, rel=1e-12)
    d_stage, d_load = -0.051 - p.L_g2, 0.02 - p.L_g2
    assert p.J_y == pytest.approx(0.10 + 5.3 * d_stage**2 + 1.0 * d_load**2, rel=1e-12)
    assert p.J_y > table1.J_y


@pytest.mark.parametrize("height", [-1.0, -0.051, 0.0, 0.3])
def test_zero_payload_is_identity(stage: StageParameters, height: float) -> None:
    assert with_payload(stage, mass=0.0, height=height) == stage


def test_payload_at_the_cog_keeps_cog_and_adds_only_its_own_inertia(
    stage: StageParameters,
) -> None:
    p = with_payload(stage, mass=2.0, height=stage.L_g2, inertia=0.01)
    assert p.L_g2 == pytest.approx(stage.L_g2, rel=1e-14)
    assert p.J_y == pytest.approx(stage.J_y + 0.01, rel=1e-14)


@pytest.mark.parametrize("mass", [0.1, 1.0, 5.0])
def test_cog_moves_toward_the_payload(stage: StageParameters, mass: float) -> None:
    above = with_payload(stage, mass=mass, height=stage.L_g2 + 0.05)
    below = with_payload(stage, mass=mass, height=stage.L_g2 - 0.05)
    assert stage.L_g2 < above.L_g2 < stage.L_g2 + 0.05
    assert stage.L_g2 - 0.05 < below.L_g2 < stage.L_g2
    heavier = with_payload(stage, mass=2 * mass, height=stage.L_g2 + 0.05)
    assert heavier.L_g2 > above.L_g2  # a heavier payload pulls the CoG further
    # gravity: the net pitch stiffness drops by g * mass * height (moment of the payload)
    for h, p in ((stage.L_g2 + 0.05, above), (stage.L_g2 - 0.05, below)):
        expected = stage.pitch_stiffness - stage.g * mass * h
        assert p.pitch_stiffness == pytest.approx(expected, rel=1e-12)
    assert above.pitch_stiffness < below.pitch_stiffness


def test_payload_that_tips_the_stage_over_is_refused(table1: StageParameters) -> None:
    with pytest.raises(InputError, match="statically unstable"):
        with_payload(table1, mass=100.0, height=3.0)


@pytest.mark.parametrize(
    ("kwargs", "fragment"),
    [
        ({"mass": -1.0, "height": 0.0}, "payload mass"),
        ({"mass": math.nan, "height": 0.0}, "payload mass"),
        ({"mass": math.inf, "height": 0.0}, "payload mass"),
        ({"mass": 1.0, "height": math.inf}, "payload height"),
        ({"mass": 1.0, "height": math.nan}, "payload height"),
        ({"mass": 1.0, "height": 0.0, "inertia": -0.1}, "payload inertia"),
        ({"mass": 1.0, "height": 0.0, "inertia": math.nan}, "payload inertia"),
    ],
)
def test_bad_payload_is_refused(
    table1: StageParameters, kwargs: dict[str, float], fragment: str
) -> None:
    with pytest.raises(InputError, match=fragment):
        with_payload(table1, **kwargs)


def test_payload_result_is_a_valid_stage(stage: StageParameters, tmp_path: Path) -> None:
    loaded = with_payload(stage, mass=0.7, height=0.04, inertia=0.002)
    save_stage(loaded, tmp_path / "loaded.toml")
    assert load_stage(tmp_path / "loaded.toml") == loaded
    assert np.isfinite(list(loaded.to_dict().values())).all()
