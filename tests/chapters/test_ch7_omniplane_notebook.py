"""The §7.1 notebook in the smoke profile, run through `dvc repro`: what it leaves in reports/."""

import json

import pandas as pd
import pytest
from ledger import check_ledger

from semstruct.data.formats.plane_ply import read_plane_mesh_ply
from semstruct.data.formats.scannet import read_scannet_scene
from semstruct.viz.blueprint import recorded_views, views_without_data
from semstruct.viz.recording import entity_paths

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def out(smoke_repo):
    return smoke_repo / "reports" / "ch7_omniplane"


def test_claims_cover_every_setup_and_are_decided_by_code(out):
    claims = check_ledger(json.loads((out / "claims.json").read_text()))
    assert set(claims) == {"single_view_iou", "sparse_2_views_pr", "sparse_5_views_pr", "video_chamfer", "video_precision_recall", "all_setups"}
    # a verdict never goes against the sign of the measured difference of means
    iou = claims["single_view_iou"]["measured"]
    if claims["single_view_iou"]["verdict"] == "reproduced":
        assert iou["OminiPlane"] > iou["sequential RANSAC"]
    chamfer = claims["video_chamfer"]["measured"]
    if claims["video_chamfer"]["verdict"] == "reproduced":
        assert chamfer["OminiPlane"] < chamfer["sequential RANSAC"]
    assert all("unavailable" in c["note"] for c in claims.values())
    # Table 7.1's differences are carried so the ledger says whether the test rooms could detect them
    assert claims["video_chamfer"]["sizing"][""]["paper_effect"] == pytest.approx(-0.13)
    assert claims["single_view_iou"]["sizing"][""]["units"] == json.loads((out / "run.json").read_text())["params"]["n_test_scenes"]


def test_tables_figures_metrics(out):
    table = pd.read_csv(out / "tables" / "setups_all_metrics.csv", index_col=[0, 1])
    assert {"voi", "ri", "sc", "mask_iou", "precision", "recall", "chamfer", "fscore"} <= set(table.columns)
    assert set(table.index.get_level_values(1)) == {"OminiPlane", "sequential RANSAC"}
    ablations = pd.read_csv(out / "tables" / "ablations.csv", index_col=0)
    assert {"without detection queries (sequential RANSAC)", "without normals", "prior error ×0"} <= set(ablations.index)
    figures = {p.name for p in (out / "figures").glob("*.png")}
    assert {"fig7_3_single_view.png", "fig7_4_sparse_view.png", "fig7_5_video.png", "training_loss.png", "scene_example.png"} <= figures
    metrics = json.loads((out / "metrics.json").read_text())
    assert "ominiplane_single_view" in metrics and "sequential_ransac_monocular_video" in metrics
    assert pd.read_csv(out / "plots" / "training_loss.csv").shape[1] == 2


def test_scannet_export_and_gt_mesh_read_back(out):
    scene = read_scannet_scene(out / "scannet" / "scene0000_00")
    assert len(scene) > 10 and scene.poses.shape[1:] == (4, 4)
    vertices, faces, ids = read_plane_mesh_ply(out / "scannet" / "scene0000_00" / "gt_mesh.ply")
    assert ids.max() > 5


def test_recording_has_meshes_clouds_polygons_and_cameras(out):
    paths = set(entity_paths(out / "ch7_omniplane.rrd"))
    assert recorded_views(out / "ch7_omniplane.rrd") and views_without_data(out / "ch7_omniplane.rrd") == []  # the blueprint names only views with data
    assert "/ominiplane/room0/gt/mesh" in paths
    assert "/ominiplane/room0/single_view/ominiplane/points" in paths
    assert "/ominiplane/room0/monocular_video/camera/image" in paths
    assert any(p.startswith("/ominiplane/room0/sparse_view_2/camera_") for p in paths)
    assert "/training/loss" in paths


def test_main_network_is_saved_and_loads_weights_only(out):
    from semstruct.methods.ominiplane.artifacts import load_query_net

    saved = load_query_net(out / "models" / "ominiplane.pt")
    record = json.loads((out / "run.json").read_text())
    run = record["params"]
    assert "synthetic procedural rooms" in saved.trained_on and f"profile {record['profile']}" in saved.trained_on
    assert (saved.pixel_stride, saved.max_points, saved.ransac.threshold) == (run["pixel_stride"], run["max_points"], run["ransac_threshold"])
    assert saved.net.queries.shape == (run["n_queries"], run["query_width"])
