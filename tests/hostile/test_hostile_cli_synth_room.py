"""Hostile arguments to ``semstruct synth room``: refused before rendering, one line naming the argument, no partial scene."""

import pytest
from repo_tools import run_tool
from hostile import assert_refused, run_cli, tree, unwritable  # noqa: F401  (unwritable is a fixture)

SMALL = ("--frames", "2", "--width", "32", "--height", "24")


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--seed", "-1"], ["--seed", "'-1'", "non-negative"]),
        (["--seed", "x"], ["--seed", "'x'"]),
        (["--frames", "two"], ["--frames", "'two'", "positive integer"]),
        (["--frames", "0"], ["--frames", "'0'"]),
        (["--width", "-5"], ["--width", "'-5'"]),
        (["--height", "1.5"], ["--height", "'1.5'"]),
    ],
)
def test_bad_values_name_the_argument(tmp_path, args, names):
    result = run_cli(tmp_path, "synth", "room", "--out", "scene", *SMALL, *args)
    assert_refused(result, *names)
    assert "_positive" not in result.stderr and tree(tmp_path) == []


@pytest.mark.parametrize("target", ["file", "full_folder", "under_a_file", "unwritable"])
def test_bad_out_paths_are_refused_before_rendering(tmp_path, unwritable, target):
    (tmp_path / "file.txt").write_text("keep")
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "mine.txt").write_text("keep")
    out = {"file": "file.txt", "full_folder": "full", "under_a_file": "file.txt/scene", "unwritable": f"{unwritable}/scene"}[target]
    before = tree(tmp_path)
    result = run_cli(tmp_path, "synth", "room", "--out", out, *SMALL)
    assert_refused(result, "--out", out)
    assert "render" not in result.stderr  # refused before any frame was rendered
    assert tree(tmp_path) == before


def test_a_failure_while_writing_leaves_no_partial_scene(tmp_path, monkeypatch):
    import semstruct.data.formats.plane_ply

    def broken(*args, **kwargs):
        raise OSError("No space left on device")

    monkeypatch.setattr("semstruct.data.synth.room_export.write_plane_mesh_ply", broken)
    result = run_cli(tmp_path, "synth", "room", "--out", "deep/scene", *SMALL)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert result.stderr.strip().splitlines()[-1] == "semstruct synth room: No space left on device"
    assert tree(tmp_path) == [] and semstruct.data.formats.plane_ply.write_plane_mesh_ply is not broken


def test_an_empty_folder_is_filled(tmp_path):
    (tmp_path / "scene").mkdir()
    result = run_tool("semstruct", "synth", "room", "--out", "scene", *SMALL, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert {"color", "depth", "pose", "intrinsic", "gt_mesh.ply"} <= set(tree(tmp_path / "scene"))
    assert tree(tmp_path) == [p for p in tree(tmp_path) if p.startswith("scene")]
