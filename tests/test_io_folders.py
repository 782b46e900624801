"""Output folders: a manifest in each, and --force never deletes what the tool did not write.

Class 1 of the I/O contract (stagedecouple.io.atomic, stagedecouple.io.manifest):
``reproduce``, ``bode``, ``step``, ``scan`` and ``optimize`` build their
``--out`` folder beside it and move it in whole, with a manifest; a non-empty
folder is replaced only if its manifest lists everything in it (the refusal is
one line naming the first foreign file, whatever --force), and without
``--force`` only if no listed file changed since (a re-run into its own folder).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import pytest

from stagedecouple.io.atomic import building_folder, check_output_folder
from stagedecouple.io.manifest import MANIFEST_NAME, first_foreign, read_manifest
from test_cli import assert_one_line_error, run


def tree(folder: Path) -> dict[str, bytes | None]:
    """Every entry below ``folder``: a file's bytes, ``None`` for a folder."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def step_out(capsys: pytest.CaptureFixture[str], out: Path | str, *more: str) -> tuple[
        int, str, str]:
    return run(capsys, "step", "--drive", "cor", "--duration", "0.05", "--out", str(out), *more)


def test_reproduce_force_in_the_current_folder_keeps_the_users_file(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    project = tmp_path / "p"
    project.mkdir()
    (project / "thesis.tex").write_text("work\n")
    monkeypatch.chdir(project)
    code, out, err = run(capsys, "reproduce", "--out", ".", "--force")
    assert_one_line_error(code, out, err, "--out", "thesis.tex", "did not write")
    assert tree(project) == {"thesis.tex": b"work\n"}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p"]  # no staging left beside


def test_reproduce_force_keeps_a_project_with_notes_and_src(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    project = tmp_path / "project"
    (project / "src").mkdir(parents=True)
    (project / "src" / "main.c").write_text("int main;\n")
    (project / "notes.txt").write_text("notes\n")
    before = tree(project)
    code, out, err = run(capsys, "reproduce", "--out", str(project), "--force")
    assert_one_line_error(code, out, err, "--out", "notes.txt")
    assert tree(project) == before


@pytest.mark.parametrize("command", [["reproduce"], ["bode"], ["step", "--drive", "cor"],
                                     ["scan", "--drive", "cor"], ["optimize", "--samples", "1"]])
def test_root_and_foreign_folders_are_refused_with_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, command: list[str]
) -> None:
    code, out, err = run(capsys, *command, "--out", "/", "--force")
    assert_one_line_error(code, out, err, "--out /", "root")
    (tmp_path / "mine.txt").write_text("mine")
    for extra in ((), ("--force",)):
        code, out, err = run(capsys, *command, "--out", str(tmp_path), *extra)
        assert_one_line_error(code, out, err, "--out", "mine.txt", "did not write", "--force")
    assert tree(tmp_path) == {"mine.txt": b"mine"}


def test_a_folder_gets_a_manifest_of_what_was_written(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "r"
    code, _, err = step_out(capsys, out)
    assert code == 0, err
    manifest = json.loads((out / MANIFEST_NAME).read_text())
    assert manifest["tool"] == "stagedecouple" and manifest["version"]
    assert manifest["files"] == ["step.csv", "step.png"]
    assert first_foreign(out) is None
    assert "wrote " + str(out / "step.png") in err  # the final path, not the staging folder


def test_force_replaces_an_edited_own_folder_whole(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "r"
    assert run(capsys, "scan", "--drive", "cor", "--distance-mm", "0.5", "--out", str(out))[0] == 0
    scan_files = set(os.listdir(out))
    edited = out / "scan.csv"
    assert edited.exists()
    with edited.open("a") as handle:  # the user's note in a file the tool wrote
        handle.write("# checked\n")
    before = tree(out)
    code, out_text, err = step_out(capsys, out)  # changed since: refused without --force
    assert_one_line_error(code, out_text, err, "scan.csv", "changed", "--force")
    assert set(os.listdir(out)) == scan_files and tree(out) == before
    code, _, err = step_out(capsys, out, "--force")
    assert code == 0, err
    assert sorted(os.listdir(out)) == [MANIFEST_NAME, "step.csv", "step.png"]  # no stale scan
    assert [p.name for p in tmp_path.iterdir()] == ["r"]  # nothing left beside


def test_force_refuses_an_own_folder_with_a_foreign_file_and_touches_nothing(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "r"
    assert step_out(capsys, out)[0] == 0
    (out / "zz-my-analysis.ipynb").write_text("{}")
    (out / "sub").mkdir()
    before = tree(out)
    code, text, err = step_out(capsys, out, "--force")
    assert_one_line_error(code, text, err, "--out", "sub", "did not write")  # the first, sorted
    assert tree(out) == before


@pytest.mark.parametrize("spoil", ["symlink", "bad manifest", "listed file is a folder"])
def test_what_the_manifest_does_not_vouch_for_is_foreign(tmp_path: Path, spoil: str) -> None:
    out = tmp_path / "r"
    with building_folder(out) as folder:
        (folder / "a.csv").write_text("1")
    if spoil == "symlink":
        (out / "a.csv").unlink()
        (out / "a.csv").symlink_to(tmp_path)
        assert first_foreign(out) == "a.csv"
    elif spoil == "bad manifest":
        (out / MANIFEST_NAME).write_text("{not json")
        assert read_manifest(out) is None
        assert first_foreign(out) is not None
    else:
        (out / "a.csv").unlink()
        (out / "a.csv").mkdir()
        assert first_foreign(out) == "a.csv"
    with pytest.raises(ValueError, match="did not write"):
        check_output_folder(out, force=True)


def test_a_leftover_temporary_of_a_listed_file_is_the_tools(tmp_path: Path) -> None:
    out = tmp_path / "r"
    with building_folder(out) as folder:
        (folder / "a.csv").write_text("1")
    (out / ".a.csv.ab12_x9z.tmp").write_text("half")  # a killed write
    assert first_foreign(out) is None
    (out / ".notes.txt.ab12_x9z.tmp").write_text("not ours")
    assert first_foreign(out) == ".notes.txt.ab12_x9z.tmp"


def test_out_dot_replaces_the_current_folder_in_place(
    capsys: pytest.CaptureFixture[str], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    here = tmp_path / "here"
    here.mkdir()
    inode = here.stat().st_ino
    monkeypatch.chdir(here)
    assert step_out(capsys, ".")[0] == 0  # an empty current folder is used
    code, _, err = step_out(capsys, ".", "--force")  # a folder of our own: replaced
    assert code == 0, err
    assert here.stat().st_ino == inode  # the same folder: a shell standing in it keeps it
    assert Path.cwd().samefile(here)
    assert sorted(os.listdir(here)) == [MANIFEST_NAME, "step.csv", "step.png"]
    assert [p.name for p in tmp_path.iterdir()] == ["here"]


def test_an_existing_empty_folder_needs_no_force(
    capsys: pytest.CaptureFixture[str], tmp_path: Path
) -> None:
    out = tmp_path / "empty"
    out.mkdir()
    code, _, err = run(capsys, "bode", "--out", str(out))
    assert code == 0, err
    assert sorted(os.listdir(out)) == [MANIFEST_NAME, "fig6.csv", "fig6.png", "fig8.csv",
                                       "fig8.png"]


def test_a_failed_build_leaves_the_previous_folder(tmp_path: Path) -> None:
    out = tmp_path / "r"
    with building_folder(out) as folder:
        (folder / "a.csv").write_text("old")
    before = tree(out)
    with pytest.raises(KeyboardInterrupt), building_folder(out, force=True) as folder:
        (folder / "a.csv").write_text("new")
        raise KeyboardInterrupt
    assert tree(out) == before
    assert [p.name for p in tmp_path.iterdir()] == ["r"]
