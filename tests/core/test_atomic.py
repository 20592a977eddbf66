"""Tests for semstruct.core.atomic: outputs appear whole or not at all."""

import pytest
from hostile import tree

from semstruct.core.atomic import atomic_outputs


def test_outputs_appear_together_with_their_suffix(tmp_path):
    with atomic_outputs(tmp_path / "a.json", tmp_path / "sub" / "b.png") as (a, b):
        assert a.parent == tmp_path and a.suffix == ".json" and b.suffix == ".png"
        a.write_text("a")
        b.write_text("b")
        assert not (tmp_path / "a.json").exists()
    assert tree(tmp_path) == ["a.json", "sub", "sub/b.png"]


def test_a_failing_second_output_leaves_neither(tmp_path):
    with pytest.raises(RuntimeError, match="plot failed"):
        with atomic_outputs(tmp_path / "a.json", tmp_path / "new" / "deeper" / "b.png") as (a, b):
            a.write_text("a")
            b.write_text("half")
            raise RuntimeError("plot failed")
    assert tree(tmp_path) == []


def test_a_folder_output_replaces_an_empty_folder_and_keeps_an_existing_file_on_failure(tmp_path):
    (tmp_path / "scene").mkdir()
    with atomic_outputs(tmp_path / "scene") as (scene,):
        (scene / "color").mkdir(parents=True)
    assert tree(tmp_path) == ["scene", "scene/color"]
    (tmp_path / "keep.json").write_text("old")
    with pytest.raises(ValueError):
        with atomic_outputs(tmp_path / "keep.json") as (keep,):
            keep.write_text("new, half")
            raise ValueError
    assert (tmp_path / "keep.json").read_text() == "old" and tree(tmp_path) == ["keep.json", "scene", "scene/color"]
