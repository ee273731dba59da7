"""aac_jax.run.outputs: --overwrite replaces only our own outputs, on real folders."""

from __future__ import annotations

import os

import pytest

from aac_jax.errors import BadInput
from aac_jax.run import outputs


def _user_folder(path):
    path.mkdir(parents=True)
    (path / "notes.txt").write_text("a user's own notes")
    return path


def _finish(out, marker_first=True):
    partial = outputs.begin(str(out), overwrite=True)
    if marker_first:
        # the marker and this process's claim are all there is before the command writes
        assert sorted(os.listdir(partial)) == sorted([outputs.MARKER, outputs.LIVE])
    with open(os.path.join(partial, "result.txt"), "w") as f:
        f.write("new")
    return outputs.publish(partial, str(out))


def test_overwrite_replaces_our_own_run_and_an_empty_folder(tmp_path):
    run = tmp_path / "run"
    _finish(run)
    assert (run / outputs.MARKER).is_file() and outputs.is_ours(str(run))
    _finish(run)  # (a file of ours edited meanwhile would be refused: test_a_file_of_ours_edited_since...)
    assert (run / "result.txt").read_text() == "new"
    empty = tmp_path / "empty"
    empty.mkdir()
    _finish(empty)
    assert (empty / "result.txt").read_text() == "new"


def test_overwrite_never_deletes_a_users_folder(tmp_path):
    notes = _user_folder(tmp_path / "notes")
    with pytest.raises(BadInput, match="not written by aac-jax"):
        outputs.begin(str(notes), overwrite=True)
    assert (notes / "notes.txt").read_text() == "a user's own notes"
    assert not os.path.exists(outputs.partial_dir(str(notes)))  # nothing touched


def test_a_marked_folder_filled_while_we_worked_is_still_checked(tmp_path):
    run = tmp_path / "run"
    _finish(run)
    partial = outputs.begin(str(run), overwrite=True)
    (run / outputs.MARKER).unlink()  # someone replaced our run with their own files meanwhile
    (run / "theirs.txt").write_text("theirs")
    with pytest.raises(BadInput):
        outputs.publish(partial, str(run))
    assert (run / "theirs.txt").is_file()


@pytest.mark.parametrize("which", ["cwd", "parent", "home", "repository"])
def test_protected_folders_are_refused_even_with_the_marker(tmp_path, monkeypatch, which):
    work = tmp_path / "home" / "repo" / "work"
    work.mkdir(parents=True)
    (tmp_path / "home" / "repo" / ".git").mkdir()
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.chdir(work)
    target = {
        "cwd": work,
        "parent": tmp_path / "home" / "repo" / "work" / "..",
        "home": tmp_path / "home",
        "repository": tmp_path / "home" / "repo",
    }[which]
    outputs.mark(str(target))
    (work / "mine.txt").write_text("mine")
    with pytest.raises(BadInput, match="refusing"):
        outputs.begin(str(target) if which != "cwd" else ".", overwrite=True)
    assert (work / "mine.txt").is_file()


def test_a_partial_folder_that_is_not_ours_is_not_removed(tmp_path):
    out = tmp_path / "run"
    partial = _user_folder(tmp_path / ".run.partial")
    with pytest.raises(BadInput, match="partial output folder"):
        outputs.begin(str(out), overwrite=True)
    outputs.discard(str(partial))
    assert (partial / "notes.txt").is_file()


def test_train_overwrite_refuses_a_users_folder_and_the_working_directory(cli, tiny_args, tmp_path):
    """The real command: `--out . --overwrite` in a folder of one's own notes (it emptied it before)."""
    notes = _user_folder(tmp_path / "notes")
    proc = cli("train", "--out", ".", "--overwrite", *tiny_args, cwd=str(notes))
    assert proc.returncode == 2 and "working directory" in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1
    assert sorted(os.listdir(notes)) == ["notes.txt"]
    assert sorted(os.listdir(tmp_path)) == ["notes"]  # no partial folder left beside it
    with pytest.raises(BadInput, match="not written by aac-jax"):  # and by its path, from elsewhere
        outputs.check_target(str(notes), overwrite=True)


def test_overwrite_refuses_our_run_when_a_user_added_a_file_and_names_it(tmp_path):
    """The audit's case: cp -r runs/msd r; echo work > r/my_analysis.ipynb; train --out r --overwrite."""
    import json
    import shutil

    from aac_jax import files

    run = tmp_path / "run"
    _finish(run)
    assert list(outputs.manifest(str(run))) == ["result.txt"]
    copy = tmp_path / "r"
    shutil.copytree(run, copy)
    (copy / "my_analysis.ipynb").write_text(json.dumps({"cells": []}))
    with pytest.raises(
        BadInput, match=r"holds files aac-jax did not write, or wrote and were edited since \(my_analysis.ipynb\)"
    ):
        outputs.begin(str(copy), overwrite=True)
    assert (copy / "my_analysis.ipynb").is_file() and not os.path.exists(outputs.partial_dir(str(copy)))
    # what aac-jax adds to a run later is its own: a signed file, a recorded one, a marked sub-folder
    files.write_json_file(str(run / "stability.json"), {"model": {}}, "test")
    (run / "actors.msgpack").write_bytes(b"\x00")
    outputs.add_to_manifest(str(run / "actors.msgpack"))
    outputs.mark(str(run / "flights" / "now"))
    (run / "flights" / "now" / "flight.csv").write_text("t\n")
    assert outputs.foreign_files(str(run)) == []
    _finish(run)
    assert sorted(os.listdir(run)) == sorted([outputs.MARKER, "result.txt"])


def test_a_file_of_ours_edited_since_counts_as_the_users(tmp_path):
    """Notes appended to a run's summary.txt survive --overwrite: the manifest holds each file's
    SHA-256, and the folder is refused, naming the edited file."""
    run = tmp_path / "run"
    _finish(run)
    assert outputs.foreign_files(str(run)) == []
    with open(run / "result.txt", "a") as f:
        f.write("my notes\n")
    with pytest.raises(BadInput, match=r"were edited since \(result.txt \(edited\)\)"):
        outputs.begin(str(run), overwrite=True)
    assert (run / "result.txt").read_text().endswith("my notes\n")


@pytest.mark.parametrize("stop", [KeyboardInterrupt, SystemExit])
def test_a_stop_while_the_first_files_are_written_leaves_no_folder(tmp_path, stop):
    """Ctrl-C or SIGTERM just after the partial folder is made (CI caught it there) must not leave a
    folder that is neither resumable nor removed."""
    out = tmp_path / "run"

    def first_files(partial):
        assert os.path.exists(os.path.join(partial, outputs.LIVE))  # claimed before anything else is written
        with open(os.path.join(partial, "identity.json"), "w") as f:
            f.write("{")
        raise stop

    with pytest.raises(stop):
        outputs.begin(str(out), first_files=first_files)
    assert not os.path.exists(outputs.partial_dir(str(out))) and not out.exists()


def test_a_failed_first_write_is_one_line_and_leaves_no_folder(tmp_path):
    out = tmp_path / "run"

    def first_files(partial):
        raise PermissionError(13, "Permission denied")

    with pytest.raises(BadInput, match="cannot write output directory .*Permission denied"):
        outputs.begin(str(out), first_files=first_files)
    assert not os.path.exists(outputs.partial_dir(str(out)))
    partial = outputs.begin(str(out), first_files=lambda p: None)  # and the next start is clean
    assert sorted(os.listdir(partial)) == sorted([outputs.MARKER, outputs.LIVE])
