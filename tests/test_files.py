"""Reading a command's files with one clear line, and rewriting a document's generated block."""

import pytest

from aac_jax.errors import BadInput
from aac_jax.files import read_json, replace_between


def test_a_block_between_markers_is_replaced_and_the_rest_kept(tmp_path):
    doc = tmp_path / "doc.md"
    doc.write_text("intro\n<!-- x:begin -->\nold\n<!-- x:end -->\noutro\n")
    assert replace_between(str(doc), "<!-- x:begin -->", "<!-- x:end -->", "new | table")
    assert doc.read_text() == "intro\n<!-- x:begin -->\nnew | table\n<!-- x:end -->\noutro\n"
    assert not (tmp_path / "doc.md.partial").exists()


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
