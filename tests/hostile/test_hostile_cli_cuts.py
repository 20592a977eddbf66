"""Hostile arguments to ``semstruct cuts``: checked before the video is scored, one line naming the argument, nothing written.

Most cases call :func:`semstruct.cli.main` in this process (a fresh interpreter per case
costs seconds of imports); the installed command is run where its exit matters.
"""

import json
import os

import numpy as np
import pytest
import torch
from repo_tools import run_tool
from hostile import TouchPayload, assert_refused, run_cli, tree, unwritable  # noqa: F401  (unwritable is a fixture)

from semstruct.data.formats.video import write_mp4
from semstruct.data.synth.footage import generate_footage
from semstruct.methods.cuts.scoring import CutModels, save_cut_models
from semstruct.methods.cuts.training import CutModel


@pytest.fixture(scope="module")
def inputs(tmp_path_factory):
    """A 2-second mp4 and a tiny untrained cut model, outside the folders the commands run in."""
    root = tmp_path_factory.mktemp("cuts_inputs")
    footage = generate_footage(np.random.default_rng(0), n_frames=48, width=32, height=32, fps=24.0)
    write_mp4(root / "take.mp4", footage.frames, 24.0)
    torch.manual_seed(0)
    channels = ("rgb",)
    nets = [CutModel(channels, width=0.125) for _ in range(2)]
    save_cut_models(root / "model.pt", CutModels(start=nets[0], end=nets[1], channels=channels, width=0.125, size=32, fps=16.0))
    return root


def _cuts(inputs, cwd, *args):
    return run_cli(cwd, "cuts", str(inputs / "take.mp4"), "--model", str(inputs / "model.pt"), *args)


def test_the_installed_command_refuses_in_one_line(inputs, tmp_path):
    result = run_tool("semstruct", "cuts", str(inputs / "take.mp4"), "--model", str(inputs / "model.pt"), "--min-gap", "inf", cwd=tmp_path)
    assert_refused(result, "--min-gap", "'inf'")
    assert tree(tmp_path) == []


@pytest.mark.parametrize(
    ("args", "names"),
    [
        (["--min-gap", "inf"], ["--min-gap", "'inf'", "finite"]),
        (["--min-gap", "nan"], ["--min-gap", "'nan'"]),
        (["--min-gap", "-1"], ["--min-gap", "'-1'"]),
        (["--min-gap", "soon"], ["--min-gap", "'soon'"]),
        (["--threshold", "inf"], ["--threshold", "'inf'"]),
        (["--threshold", "abc"], ["--threshold", "'abc'"]),
        (["--snap", "-1,3"], ["--snap", "'-1,3'"]),
        (["--snap", "1,inf"], ["--snap", "'1,inf'"]),
        (["--snap", "3,1"], ["--snap", "'3,1'"]),
        (["--plot", "curves.gif"], ["--plot", "curves.gif"]),
    ],
)
def test_bad_values_are_named_before_any_work(inputs, tmp_path, args, names):
    result = _cuts(inputs, tmp_path, "--out", "ok.json", *args)
    assert_refused(result, *names)
    assert tree(tmp_path) == []


def test_unwritable_plot_leaves_no_json(inputs, tmp_path, unwritable):
    work = tmp_path / "work"
    work.mkdir()
    result = _cuts(inputs, work, "--out", "ok.json", "--plot", f"{unwritable}/curves.png")
    assert_refused(result, "--plot", f"{unwritable}/curves.png", "cannot write")
    assert tree(work) == []


@pytest.mark.parametrize("target", ["folder", "unwritable", "under_a_file"])
def test_bad_out_paths(inputs, tmp_path, unwritable, target):
    work = tmp_path / "work"
    (work / "folder").mkdir(parents=True)
    (work / "file.txt").write_text("keep")
    out = {"folder": "folder", "unwritable": f"{unwritable}/x.json", "under_a_file": "file.txt/x.json"}[target]
    before = tree(work)
    result = _cuts(inputs, work, "--out", out)
    assert_refused(result, "--out", out)
    assert tree(work) == before and (work / "file.txt").read_text() == "keep"


def test_existing_outputs_need_force(inputs, tmp_path):
    (tmp_path / "old.json").write_text("old")
    result = _cuts(inputs, tmp_path, "--out", "old.json", "--threshold", "0")
    assert_refused(result, "--out", "old.json", "--force")
    assert (tmp_path / "old.json").read_text() == "old"
    result = _cuts(inputs, tmp_path, "--out", "old.json", "--plot", "fig.png", "--threshold", "0", "--force")
    assert result.returncode == 0, result.stderr
    assert json.loads((tmp_path / "old.json").read_text())["n_frames"] == 48
    assert tree(tmp_path) == ["fig.png", "old.json"]  # no temporary left beside them


def test_an_output_may_not_overwrite_an_input(inputs, tmp_path):
    result = _cuts(inputs, tmp_path, "--out", str(inputs / "model.pt"), "--force")
    assert_refused(result, "--out", "same file as --model")
    result = _cuts(inputs, tmp_path, "--out", "same.png", "--plot", "same.png")
    assert_refused(result, "--plot", "same file as --out")
    assert tree(tmp_path) == []


@pytest.mark.parametrize("kind", ["missing", "folder", "payload", "garbage"])
def test_bad_model_files(inputs, tmp_path, kind):
    marker = tmp_path / "ran"
    model = tmp_path / "model.pt"
    if kind == "folder":
        model.mkdir()
    elif kind == "payload":
        torch.save({"format": "x", "state": TouchPayload(marker)}, model)
    elif kind == "garbage":
        model.write_bytes(b"\x00garbage" * 64)
    work = tmp_path / "work"
    work.mkdir()
    result = run_cli(work, "cuts", str(inputs / "take.mp4"), "--model", str(model))
    assert_refused(result, "model.pt")
    assert "weights_only" not in result.stderr
    assert tree(work) == [] and not marker.exists()


@pytest.mark.parametrize("kind", ["missing", "folder", "garbage"])
def test_bad_videos(inputs, tmp_path, kind):
    video = tmp_path / "clip.mp4"
    if kind == "folder":
        video.mkdir()
    elif kind == "garbage":
        video.write_bytes(b"garbage" * 50)
    work = tmp_path / "work"
    work.mkdir()
    result = run_cli(work, "cuts", str(video), "--model", str(inputs / "model.pt"))
    assert_refused(result, "clip.mp4")
    assert tree(work) == []


def test_debug_shows_the_traceback(inputs, tmp_path):
    result = run_tool("semstruct", "--debug", "cuts", str(tmp_path / "none.mp4"), "--model", str(inputs / "model.pt"), cwd=tmp_path)
    assert result.returncode != 0 and "Traceback" in result.stderr and "none.mp4" in result.stderr


def test_runs_the_worktree_code():
    """The installed command imports the package these tests import (PYTHONPATH wins over the editable install)."""
    import semstruct

    result = run_tool("python", "-c", "import semstruct; print(semstruct.__file__)", cwd=os.getcwd())
    assert result.stdout.strip() == semstruct.__file__
