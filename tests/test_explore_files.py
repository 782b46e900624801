"""The explorer's stage-file box reads files of its stage folder, and nothing else.

A folder of stage files (a subfolder, a link inside it, a link out of it, a link
to the folder above) beside a ``secret.toml`` outside it, itself a valid stage
file: had it been read, it would load. Every name that leads out of the folder
(``..``, an absolute path elsewhere, ``~``, a link, a NUL) is refused with the
very message a missing file gets, and no descriptor of the secret is ever open
(every ``os.open`` and ``open`` of the process is watched, by inode).
"""

from __future__ import annotations

import builtins
import io
import os
from pathlib import Path
from typing import Any

import pytest

pytest.importorskip("bokeh", reason="the explorer needs the optional extra 'explore' (Bokeh)")

from stagedecouple import cli
from stagedecouple.drive.drives import FixedHeight, Hybrid
from stagedecouple.errors import InputError
from stagedecouple.explore.app import Explorer
from stagedecouple.explore.stagefiles import NOT_FOUND, load_stage_in, stage_folder
from stagedecouple.loop.design_file import save_design
from stagedecouple.model.parameters import StageParameters


@pytest.fixture
def folder(tmp_path: Path) -> Path:
    stages = tmp_path / "stages"
    (stages / "sub").mkdir(parents=True)
    save_design(StageParameters().replace(M_x2=6.0), stages / "tuned.toml",
                drive=Hybrid(cutoff_hz=11.0))
    save_design(StageParameters(), stages / "sub" / "deep.toml", drive=FixedHeight("cog"))
    (stages / "inlink.toml").symlink_to("tuned.toml")
    (stages / "outlink.toml").symlink_to(tmp_path / "secret.toml")
    (stages / "outdir").symlink_to(tmp_path)
    (stages / "bad.toml").write_text("[stage\nM_x2 = 1\n", "utf-8")
    save_design(StageParameters().replace(M_x2=9.0), tmp_path / "secret.toml",
                drive=FixedHeight(0.01))
    return stage_folder(stages)


class Watched:
    """The inodes of every file this process opened while watched."""

    def __init__(self, monkeypatch: pytest.MonkeyPatch) -> None:
        self.inodes: list[int] = []
        real_os_open, real_open = os.open, builtins.open

        def os_open(path: Any, flags: int, *args: Any, **kw: Any) -> int:
            fd = real_os_open(path, flags, *args, **kw)
            self.inodes.append(os.fstat(fd).st_ino)
            return fd

        def py_open(file: Any, *args: Any, **kw: Any) -> Any:
            handle = real_open(file, *args, **kw)
            self.inodes.append(os.fstat(handle.fileno()).st_ino)
            return handle

        monkeypatch.setattr(os, "open", os_open)
        monkeypatch.setattr(builtins, "open", py_open)
        monkeypatch.setattr(io, "open", py_open)


OUTSIDE = ["../secret.toml", "sub/../../secret.toml", "outlink.toml", "outdir/secret.toml",
           "~/secret.toml", "tuned.toml\x00", "/etc/shadow"]


@pytest.mark.parametrize("name", [*OUTSIDE, "ABSOLUTE", "missing.toml", "sub"])
def test_a_name_out_of_the_folder_reads_nothing_and_says_what_a_missing_file_says(
    folder: Path, name: str, monkeypatch: pytest.MonkeyPatch
) -> None:
    secret = folder.parent / "secret.toml"
    name = str(secret) if name == "ABSOLUTE" else name
    monkeypatch.setenv("HOME", str(folder.parent))  # ~ would be the secret's folder
    e = Explorer(stage_path="tuned.toml", stage_dir=folder)
    before = e.design
    watched = Watched(monkeypatch)
    with pytest.raises(InputError) as err:
        load_stage_in(folder, name)
    e.widget("stage").value = name
    monkeypatch.undo()
    said = str(err.value)
    if name != "sub":  # a folder inside is no stage file, and may say so
        shown = name if len(name) <= 80 else name[:77] + "..."  # a long name is cut short
        assert said == f"stage file {shown!r}: {NOT_FOUND}"
    assert said in e.widget("status").text.replace("&#x27;", "'")
    assert e.design == before  # the last good stage file stays
    assert os.stat(secret).st_ino not in watched.inodes


def test_a_link_swapped_in_after_the_check_is_not_followed(
    folder: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    secret = folder.parent / "secret.toml"
    # a check blind to links: as if the link had been put there just after it
    monkeypatch.setattr(os.path, "realpath", os.path.abspath)
    watched = Watched(monkeypatch)
    for name in ("outlink.toml", "outdir/secret.toml", "inlink.toml"):
        with pytest.raises(InputError, match=NOT_FOUND):
            load_stage_in(folder, name)
    assert os.stat(secret).st_ino not in watched.inodes


def test_the_folders_own_files_are_read(folder: Path) -> None:
    tuned = load_stage_in(folder, "tuned.toml")
    assert tuned.stage.M_x2 == 6.0 and tuned.drive == Hybrid(cutoff_hz=11.0)
    for name in ("./tuned.toml", "inlink.toml", str(folder / "tuned.toml"), "sub/../tuned.toml"):
        if ".." in name:  # no `..` at all, even one that stays inside
            with pytest.raises(InputError, match=NOT_FOUND):
                load_stage_in(folder, name)
        else:
            assert load_stage_in(folder, name) == tuned, name
    assert load_stage_in(folder, "sub/deep.toml").drive == FixedHeight("cog")
    assert load_stage_in(folder, "").stage == StageParameters()
    with pytest.raises(InputError) as err:  # a file inside: its own message, by its name
        load_stage_in(folder, "bad.toml")
    assert str(err.value).startswith("bad.toml: malformed TOML"), err.value
    with pytest.raises(InputError, match="'sub': not a regular file"):
        load_stage_in(folder, "sub")


def _fails(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    with pytest.raises(SystemExit) as exc:
        cli.main(list(argv))
    out, err = capsys.readouterr()
    assert exc.value.code == 2 and out == "", (exc.value.code, out, err)
    assert len(err.splitlines()) == 1, err
    return err


def test_the_command_names_the_folder_and_keeps_stage_inside_it(
    folder: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert "--stage-dir" in _fails(capsys, "explore", "--stage-dir", str(folder / "nowhere"))
    assert "not a folder" in _fails(capsys, "explore", "--stage-dir", str(folder / "tuned.toml"))
    err = _fails(capsys, "explore", "--stage-dir", str(folder), "--stage",
                 str(folder.parent / "secret.toml"))
    assert "--stage" in err and "not inside the stage folder" in err, err
