"""Planes of a real scene (the code behind ``semstruct planes`` and the real-scene sections): a few real frames at low resolution."""

import numpy as np
import pytest
from realdata import REDKITCHEN, needs_redkitchen

from semstruct.chapters.real_scene_outputs import trajectory_errors
from semstruct.chapters.real_scenes import (
    PlaneMesh, RealSceneSettings, depth_agreement, fused_depth_points, learned_weights, load_scene, parse_frames, plane_table, run_method,
)

SMALL = RealSceneSettings(width=64, ransac_min_inliers=30)


@pytest.mark.parametrize(
    ("text", "expected"),
    [(None, range(0, 150)), (":", range(0, 150)), ("0:150:50", range(0, 150, 50)), ("10:", range(10, 150)), ("::7", range(0, 150, 7)), ("149:150", range(149, 150))],
)
def test_frame_slices(text, expected):
    assert parse_frames(text, 150) == expected


@pytest.mark.parametrize(
    ("text", "message"),
    [("0:151", "out of range, the scene has 150 frames"), ("150:", "out of range"), ("5:5", "out of range"), ("-1:3", "out of range"),
     ("0:10:0", "STEP must be a positive"), ("a:b", "must be integers"), ("1:2:3:4", "expected START:STOP:STEP")],
)
def test_bad_frame_slices_name_the_value(text, message):
    with pytest.raises(ValueError, match=message):
        parse_frames(text, 150)


def test_plane_table_of_a_known_square():
    # A 2 m x 1 m rectangle in the plane z = 0.5 (two triangles) plus one unlabelled triangle.
    vertices = np.array([[0, 0, 0.5], [2, 0, 0.5], [2, 1, 0.5], [0, 1, 0.5], [5, 5, 5], [6, 5, 5], [5, 6, 7.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    mesh = PlaneMesh("tsdf-ransac", vertices, faces, np.array([1, 1, 1, 1, 0, 0, 0]), 1.0)
    (row,) = plane_table(mesh)
    assert row["id"] == 1 and row["vertices"] == 4 and row["area"] == pytest.approx(2.0)
    assert abs(row["n"][2]) == pytest.approx(1.0) and row["d"] == pytest.approx(0.5 * np.sign(row["n"][2]))


def test_missing_weights_name_the_file_and_the_stage(tmp_path):
    with pytest.raises(FileNotFoundError, match=r"reports/ch2_uniplane/models/uniplane\.pt; make it with `dvc repro ch2_uniplane`"):
        learned_weights("uniplane", tmp_path)


@pytest.fixture(scope="module")
def kitchen():
    if not REDKITCHEN.is_dir():
        pytest.skip(f"real 7-Scenes sample not found at {REDKITCHEN}")
    return load_scene(REDKITCHEN, frames="0:150:50", settings=SMALL)


@needs_redkitchen
def test_depth_agreement_of_the_reference_itself_is_perfect(kitchen):
    points = fused_depth_points(kitchen.views)
    assert kitchen.frame_ids == [0, 50, 100] and kitchen.format == "7scenes"
    mesh = PlaneMesh("peac", points, np.zeros((0, 3), np.int64), np.zeros(len(points), np.int64), 3.0)
    scores = depth_agreement(mesh, kitchen, SMALL)
    assert scores["fscore"] == 1.0 and scores["acc"] == 0.0 and scores["planar_share"] == 0.0
    assert scores["seconds_per_frame"] == 1.0 and scores["frames"] == 3


@needs_redkitchen
def test_tsdf_ransac_on_real_frames_finds_the_kitchen_planes(kitchen):
    mesh = run_method("tsdf-ransac", kitchen, SMALL)
    scores = depth_agreement(mesh, kitchen, SMALL)
    # The fused mesh lies on the measured depth; RANSAC puts walls, floor, table and counters on planes.
    assert scores["fscore"] > 0.9 and scores["acc"] < 0.03
    assert scores["planes"] >= 5 and 0.4 < scores["planar_share"] < 1.0
    assert scores["plane_prec"] > 0.9
    table = plane_table(mesh)
    assert len(table) == scores["planes"]
    for row in table:
        assert np.linalg.norm(row["n"]) == pytest.approx(1.0)
        on_plane = mesh.vertices[mesh.labels == row["id"]]
        assert np.median(np.abs(on_plane @ row["n"] - row["d"])) < SMALL.ransac_threshold


@needs_redkitchen
def test_peac_merges_frame_planes_onto_the_fused_mesh(kitchen):
    mesh = run_method("peac", kitchen, SMALL)
    scores = depth_agreement(mesh, kitchen, SMALL)
    assert scores["planes"] >= 3 and scores["planar_share"] > 0.3 and scores["plane_prec"] > 0.8


@needs_redkitchen
def test_ate_of_the_given_poses_is_zero_and_only_planarnerf_tracks(kitchen):
    mesh = PlaneMesh("planarnerf-ss", np.zeros((0, 3)), np.zeros((0, 3), np.int64), np.zeros(0, np.int64), 1.0, kitchen.views.poses.copy())
    errors = trajectory_errors(mesh, kitchen)
    assert errors["ate_rmse_m"] == 0.0 and errors["ate_rmse_aligned_m"] == pytest.approx(0.0, abs=1e-9)
    shifted = kitchen.views.poses.copy()
    shifted[:, :3, 3] += [0.3, 0.0, 0.4]
    errors = trajectory_errors(PlaneMesh("planarnerf-ss", mesh.vertices, mesh.faces, mesh.labels, 1.0, shifted), kitchen)
    assert errors["ate_rmse_m"] == pytest.approx(0.5) and errors["ate_rmse_aligned_m"] == pytest.approx(0.0, abs=1e-9)
    assert trajectory_errors(PlaneMesh("peac", mesh.vertices, mesh.faces, mesh.labels, 1.0), kitchen) == {}
    with pytest.raises(ValueError, match="only planarnerf-ss tracks"):
        run_method("peac", kitchen, SMALL, track=True)


@pytest.mark.parametrize("schema", ["Ch2UniplaneParams", "Ch3PlanarnerfParams", "Ch7OminiplaneParams"])
def test_real_scenes_parameter_is_checked_at_the_boundary(tmp_path, schema):
    import pydantic
    from rgbd_folders import write_seven_scenes, write_tum

    import semstruct.chapters as chapters

    model = getattr(chapters, schema)
    assert model().real_scenes == []
    good = write_seven_scenes(tmp_path / "kitchen")
    assert model(real_scenes=[str(good)]).real_scenes == [str(good)]
    (tmp_path / "empty").mkdir()
    (tmp_path / "file.txt").write_text("x")
    broken = write_tum(tmp_path / "tum")
    (broken / "rgb.txt").write_text("1.0\n")
    for value, message in [
        (tmp_path / "missing", "folder not found"),
        (tmp_path / "file.txt", "folder not found"),
        (tmp_path / "empty", "not a readable RGB-D scene folder: .*not an RGB-D scene folder of a known layout"),
        (broken, r"not a readable RGB-D scene folder: .*rgb\.txt: line 1"),
        (write_tum(tmp_path / "nogt", gt=False), "has no camera poses"),
    ]:
        with pytest.raises(pydantic.ValidationError, match=r"real_scenes\.1\n(.|\n)*" + message):
            model(real_scenes=[str(good), str(value)])
    with pytest.raises(pydantic.ValidationError, match="real_frames"):
        model(real_frames="a:b")


@needs_redkitchen
def test_a_chapter_section_runs_the_methods_and_draws_the_panels():
    from semstruct.chapters.real_scene_outputs import scene_panels
    from semstruct.chapters.real_scenes import run_real_scene

    scene, meshes, rows = run_real_scene(REDKITCHEN, ["tsdf-ransac"], frames="0:150:75", settings=SMALL)
    assert scene.frame_ids == [0, 75] and [r["method"] for r in rows] == ["tsdf-ransac"]
    assert rows[0]["scene"] == "7scenes_redkitchen" and rows[0]["planes"] == len(plane_table(meshes[0]))
    (title, panels), = scene_panels(scene, meshes)
    assert title == "tsdf-ransac, frame 75" and [name for name, _ in panels][:3] == ["input colour", "input depth", "mesh by plane"]
    h, w = scene.views.frames[1].depth.shape
    assert all(image.shape == (h, w, 3) and image.dtype == np.uint8 for _, image in panels)
    # The fused mesh lies on the input depth: most depth pixels are drawn green (distance well under 5 cm).
    error = panels[3][1].reshape(-1, 3).astype(int)
    drawn = (scene.views.frames[1].depth > 0).ravel()
    assert np.mean(error[drawn, 1] > error[drawn, 0]) > 0.8


@needs_redkitchen
@pytest.mark.parametrize("method", ["uniplane", "planarrecon"])
def test_chapter2_networks_run_on_real_frames_and_say_they_were_trained_on_synthetic_rooms(tmp_path, kitchen, method, one_torch_thread):
    import json

    import torch

    from semstruct.methods.uniplane import UniPlaneConfig, UniPlaneNet

    torch.manual_seed(0)
    cfg = UniPlaneConfig(alpha=0.25, feature_channels=8, width=8, trunk_layers=1, embed_dim=8, n_queries=4, decoder_layers=1, heads=2,
                         use_queries=method == "uniplane")
    models = tmp_path / "reports/ch2_uniplane/models"
    models.mkdir(parents=True)
    torch.save({"config": cfg.__dict__, "state_dict": UniPlaneNet(cfg).state_dict()}, models / f"{method}.pt")
    params = {"width": 32, "voxel_size": 0.16, "occupancy_threshold": 0.5, "class_threshold": 0.5, "mask_threshold": 0.5, "plane_params": "query"}
    (models.parent / "run.json").write_text(json.dumps({"params": params}))
    mesh = run_method(method, kitchen, SMALL, root=tmp_path)
    assert "trained by Chapter 2 on synthetic procedural rooms" in mesh.note
    assert len(mesh.vertices) > 0 and mesh.labels.min() >= 0 and len(mesh.labels) == len(mesh.vertices)
    with pytest.raises(FileNotFoundError, match="make it with `dvc repro ch2_uniplane`"):
        run_method(method, kitchen, SMALL, root=tmp_path / "elsewhere")
