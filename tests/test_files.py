"""Reading a command's files with one clear line, and rewriting a document's generated block."""

import pytest

from aac_jax.errors import BadInput
from aac_jax.files import read_json, replace_between


def test_a_block_between_markers_is_replaced_and_the_rest_kept(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- x:begin -->\nold\n<!-- x:end -->\noutro\n")
    assert replace_between(str(doc), "<!-- x:begin -->", "<!-- x:end -->", "new | table")
    assert doc.read_text() == "intro\n<!-- x:begin -->\nnew | table\n<!-- x:end -->\noutro\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["doc.md"]  # no partial file left beside it


def test_splice_replaces_only_the_first_block_and_needs_both_markers_in_order():
    from aac_jax.files import splice

    doc = "a <B>\nold\n<E> b <B>\nkept\n<E>"
    assert splice(doc, "<B>", "<E>", "new") == "a <B>\nnew\n<E> b <B>\nkept\n<E>"
    assert splice("<E> then <B>", "<B>", "<E>", "x") is None  # the end marker must follow the begin
    assert splice("only <B>", "<B>", "<E>", "x") is None


def test_result_files_are_written_atomically_as_given(tmp_path):
    import json

    from aac_jax.files import write_json, write_text

    path = write_json(str(tmp_path / "r.json"), {"nan": float("nan"), "v": [1, 2]}, indent=1)
    assert json.loads(open(path).read().replace("NaN", "null")) == {"nan": None, "v": [1, 2]}  # no signature
    with pytest.raises(ValueError):
        write_json(str(tmp_path / "r.json"), {"nan": float("nan")}, allow_nan=False)
    assert "NaN" in open(path).read()  # the failed write left the old file
    write_text(str(tmp_path / "t.md"), "text\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["r.json", "t.md"]


def test_a_document_without_its_markers_is_left_alone(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("no markers\n")
    assert not replace_between(str(doc), "<!-- x:begin -->", "<!-- x:end -->", "new")
    assert doc.read_text() == "no markers\n"
    assert not replace_between(str(tmp_path / "missing.md"), "a", "b", "new")


def test_a_truncated_json_file_is_one_line_naming_it(tmp_path):
    path = tmp_path / "config.json"
    path.write_text('{"a": [1, 2')
    with pytest.raises(BadInput, match="config.json: this run config is damaged"):
        read_json(str(path), "run config")


def test_a_single_file_output_never_replaces_a_file_aac_jax_did_not_write(tmp_path, monkeypatch):
    import pytest

    from aac_jax import files
    from aac_jax.errors import BadInput

    mine = tmp_path / "n.json"
    mine.write_text("mine\n")
    with pytest.raises(BadInput, match="was not written by aac-jax; pass --overwrite"):
        files.file_target(str(mine), False, "--json")
    assert files.file_target(str(mine), True, "--json") == str(mine)  # --overwrite: the user asked
    ours = files.write_json_file(str(tmp_path / "ours.json"), {"rows": [1]}, "test")
    assert files.is_our_file(ours) and files.file_target(ours, False, "--json") == ours  # a rerun replaces ours
    with pytest.raises(BadInput, match="its folder .* does not exist"):
        files.file_target(str(tmp_path / "missing" / "x.json"), False, "--json")
    with pytest.raises(BadInput, match="is a folder"):
        files.file_target(str(tmp_path), True, "--json")
    monkeypatch.setenv("HOME", str(tmp_path))
    assert files.file_target("~/new.json", False, "--json") == str(tmp_path / "new.json")  # ~ expanded


def test_a_failed_write_leaves_the_old_file_and_no_partial(tmp_path):
    import pytest

    from aac_jax import files

    target = tmp_path / "x.json"
    files.write_json_file(str(target), {"v": 1}, "test")
    before = target.read_bytes()

    def broken(tmp):
        open(tmp, "w").write("half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError):
        files.write_file(str(target), broken)
    assert target.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["x.json"]


def test_every_single_file_output_refuses_a_users_file_before_any_work(tmp_path, cli_in_process):
    """The audit's case and its siblings: eval/stability/tune --json, tune and render --out,
    sim-vehicle --log, each pointed at a user's file: one line, exit 2, the file untouched."""
    mine = tmp_path / "mine"
    mine.mkdir()
    cases = [
        ("n.json", ["eval", "--run", str(tmp_path / "no-run"), "--eval-adviser", "1.3,0.1,0.1", "--json"]),
        ("s.json", ["stability", "--run", str(tmp_path / "no-run"), "--json"]),
        ("t.json", ["tune", "--run", str(mine), "--kp", "1:2:1", "--ki", "0:0.1:0.1", "--json"]),
        ("t.png", ["tune", "--run", str(mine), "--kp", "1:2:1", "--ki", "0:0.1:0.1", "--out"]),
        ("r.gif", ["render", "--env", "mass_spring_damper", "--out"]),
        ("v.log", ["sim-vehicle", "--duration", "1", "--log"]),
    ]
    for name, argv in cases:
        path = mine / name
        path.write_text("a user's work\n")
        done = cli_in_process(*argv, str(path))
        lines = [line for line in done.stderr.splitlines() if line.strip()]
        assert done.returncode == 2 and len(lines) == 1 and "not written by aac-jax" in lines[0], (argv, done.stderr)
        assert path.read_text() == "a user's work\n"
    assert sorted(p.name for p in mine.iterdir()) == sorted(n for n, _ in cases)  # no partial left behind
    missing = cli_in_process(
        "eval", "--run", str(tmp_path), "--eval-adviser", "1,0,0", "--json", str(tmp_path / "no" / "x.json")
    )
    assert missing.returncode == 2 and "does not exist" in missing.stderr and "Traceback" not in missing.stderr
