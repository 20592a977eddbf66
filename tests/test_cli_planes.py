"""``semstruct planes``: the outputs on a few real frames, and bad input refused with exit 2 and nothing written."""

import json
import re

import numpy as np
import pytest
from realdata import REDKITCHEN, needs_redkitchen
from rgbd_folders import write_tum

from semstruct.cli import main
from semstruct.data.formats.plane_ply import read_plane_mesh_ply
from semstruct.viz.recording import entity_paths


@needs_redkitchen
def test_planes_writes_mesh_table_metrics_and_recording(tmp_path, capsys):
    out = tmp_path / "kitchen"
    code = main(["planes", str(REDKITCHEN), "--method", "tsdf-ransac", "--frames", "0:150:50", "--width", "64", "--out", str(out)])
    stdout = capsys.readouterr().out
    assert code == 0 and "planes, depth F-score" in stdout
    assert sorted(p.name for p in out.iterdir()) == ["metrics.json", "planes.json", "planes.ply", "planes.rrd"]
    vertices, faces, ids = read_plane_mesh_ply(out / "planes.ply")
    table = json.loads((out / "planes.json").read_text())
    metrics = json.loads((out / "metrics.json").read_text())
    assert table["format"] == "7scenes" and table["frames"] == [0, 50, 100] and table["method"] == "tsdf-ransac"
    assert len(table["planes"]) == metrics["planes"] == len(np.unique(ids[ids > 0]))
    assert {row["id"]: row["vertices"] for row in table["planes"]} == {k: int(np.sum(ids == k)) for k in np.unique(ids[ids > 0])}
    assert metrics["planar_share"] == pytest.approx(np.mean(ids > 0))
    assert 0.9 < metrics["fscore"] <= 1.0 and "ate_rmse_m" not in metrics
    paths = entity_paths(out / "planes.rrd")
    assert {"/planes/camera", "/planes/camera/image", "/planes/input_depth", "/planes/tsdf_ransac/mesh", "/planes/gt_path"} <= set(paths)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--frames", "0:500"], "--frames '0:500': out of range, the scene has 150 frames"),
        (["--method", "uniplane"], r"reports/ch2_uniplane/models/uniplane\.pt; make it with `dvc repro ch2_uniplane`"),
        (["--method", "ominiplane"], r"reports/ch7_omniplane/models/ominiplane\.pt; make it with `dvc repro ch7_omniplane`"),
        (["--method", "peac", "--track"], "--track peac: only planarnerf-ss tracks camera poses"),
    ],
)
@needs_redkitchen
def test_bad_requests_exit_2_naming_the_value_and_write_nothing(tmp_path, capsys, extra, message):
    out = tmp_path / "out"
    code = main(["planes", str(REDKITCHEN), "--root", str(tmp_path), "--out", str(out), *extra])
    assert code == 2
    assert re.search(message, capsys.readouterr().err)
    assert not out.exists()


def test_a_scene_that_does_not_parse_exits_2_naming_file_and_line(tmp_path, capsys):
    folder = write_tum(tmp_path / "seq")
    lines = (folder / "groundtruth.txt").read_text().splitlines()
    lines[3] = "100.02 1 2 3 0 0 zero 1"
    (folder / "groundtruth.txt").write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    assert main(["planes", str(folder), "--out", str(out)]) == 2
    assert "groundtruth.txt: line 4: expected 8 numbers" in capsys.readouterr().err
    assert not out.exists()
    assert main(["planes", str(tmp_path / "missing"), "--out", str(out)]) == 2
    assert "SCENE" in capsys.readouterr().err and not out.exists()
    assert main(["planes", str(folder), "--format", "7scenes", "--out", str(out)]) == 2
    assert "no frame-XXXXXX" in capsys.readouterr().err and not out.exists()


def test_unknown_method_and_format_are_argument_errors(tmp_path, capsys):
    for extra in (["--method", "magic"], ["--format", "kinect"]):
        with pytest.raises(SystemExit) as exit_info:
            main(["planes", str(tmp_path), *extra])
        assert exit_info.value.code == 2
    assert "invalid choice: 'kinect'" in capsys.readouterr().err


def test_scene_without_poses_is_refused(tmp_path, capsys):
    folder = write_tum(tmp_path / "seq", gt=False)
    assert main(["planes", str(folder), "--out", str(tmp_path / "out")]) == 2
    assert "has no camera poses" in capsys.readouterr().err


@needs_redkitchen
def test_learned_method_with_a_broken_weights_file_names_it(tmp_path, capsys):
    weights = tmp_path / "reports/ch2_uniplane/models/uniplane.pt"
    weights.parent.mkdir(parents=True)
    weights.write_bytes(b"not a checkpoint")
    (weights.parent.parent / "run.json").write_text('{"params": {}}')
    out = tmp_path / "out"
    assert main(["planes", str(REDKITCHEN), "--method", "uniplane", "--frames", "0:1", "--root", str(tmp_path), "--out", str(out)]) == 2
    assert "uniplane.pt" in capsys.readouterr().err and not out.exists()
