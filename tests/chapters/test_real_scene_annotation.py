"""Real-scene sections and ``semstruct planes`` on a tiny generated scene in PlanarRecon's GT layout:
VOI/RI/SC where the annotation exists (checked against sklearn/skimage and a brute-force label transfer),
none where it does not, and §7.1's saved network on the scene's frames."""

import json
import shutil

import numpy as np
import pytest
import torch
from scipy.spatial.distance import cdist
from skimage.metrics import variation_of_information
from sklearn.metrics import rand_score

from semstruct.chapters.real_scenes import (
    NO_ANNOTATION_NOTE, PlaneMesh, RealSceneSettings, annotation_metrics, find_planarrecon_annotation, load_scene, ominiplane_cloud,
    run_method, run_real_scene, segmentation_note,
)
from semstruct.cli import main
from semstruct.data.formats.planarrecon_gt import read_planarrecon_annotation, write_planarrecon_annotation
from semstruct.data.synth.plane_fragments import make_fragment_scene, write_fragment_scene
from semstruct.geometry.camera import backproject
from semstruct.methods.ominiplane.artifacts import save_query_net
from semstruct.methods.ominiplane.model import PlaneQueryNet, RansacSettings
from semstruct.types.fragments import FragmentSettings

SMALL = RealSceneSettings(width=64, ransac_min_inliers=30)


@pytest.fixture(scope="module")
def layout(tmp_path_factory):
    """``root/scene0000_00`` (ScanNet raw export, 9 frames at 64×48) and ``root/planes_9/scene0000_00`` (its GT)."""
    root = tmp_path_factory.mktemp("planarrecon")
    room = make_fragment_scene(0, np.random.default_rng(3), FragmentSettings(width=64, height=48, max_fragments=1))
    scene = write_fragment_scene(room, root, "scene0000_00")
    return scene, root / "planes_9" / "scene0000_00"


def _gt(gt_dir):
    ann = read_planarrecon_annotation(gt_dir)
    return np.concatenate(ann.points), np.repeat(np.arange(1, len(ann.points) + 1), [len(p) for p in ann.points])


def _independent(gt_dir, vertices, labels):
    """PlanarRecon's protocol by brute force: nearest predicted vertex per GT vertex, then sklearn/skimage."""
    points, gt = _gt(gt_dir)
    pred = np.asarray(labels)[cdist(points, vertices).argmin(axis=1)]
    return {"voi": float(np.sum(variation_of_information(gt, pred))), "ri": rand_score(gt, pred)}


def test_the_annotation_is_found_beside_the_scene_and_nowhere_else(layout, tmp_path):
    scene, gt_dir = layout
    assert find_planarrecon_annotation(scene) == gt_dir
    assert find_planarrecon_annotation(gt_dir) == gt_dir  # the GT folder itself
    alone = shutil.copytree(scene, tmp_path / "scene0000_00")
    assert find_planarrecon_annotation(alone) is None


def test_a_prediction_equal_to_the_annotation_scores_perfectly(tmp_path):
    # two planes, z = 1 and x = 2, with distinct points; the prediction's ids are permuted and its vertices denser
    floor = np.array([[x, y, 1.0] for x in (0.0, 0.5) for y in (0.0, 0.5)])
    wall = np.array([[2.0, y, z] for y in (0.0, 0.5) for z in (1.5, 2.0)])
    write_planarrecon_annotation(tmp_path, np.array([[0, 0, 1.0], [1.0, 0, 0]]), np.array([1.0, 2.0]), [floor, wall])
    vertices = np.concatenate([floor, wall, floor + [0.1, 0.1, 0], wall + [0, 0.1, 0.1]])
    labels = np.array([7] * 4 + [3] * 4 + [7] * 4 + [3] * 4)
    scores = annotation_metrics(PlaneMesh("x", vertices, np.zeros((0, 3), np.int64), labels, 0.0), tmp_path)
    assert scores == {"voi": pytest.approx(0.0, abs=1e-12), "ri": 1.0, "sc": pytest.approx(1.0), "gt_planes": 2.0, "gt_vertices": 8.0}
    # every GT vertex nearest to a wall-labelled vertex: one cluster against two
    merged = annotation_metrics(PlaneMesh("x", vertices, np.zeros((0, 3), np.int64), np.full(16, 3), 0.0), tmp_path)
    assert merged["voi"] == pytest.approx(1.0) and merged["ri"] == pytest.approx(rand_score([1] * 4 + [2] * 4, [3] * 8))


def test_segmentation_metrics_follow_planarrecon_protocol(layout):
    _, gt_dir = layout
    points, gt = _gt(gt_dir)
    # a coarse prediction: every 8th GT point, planes merged in pairs, some shifted by 3 cm, a few unlabelled
    rng = np.random.default_rng(0)
    keep = np.arange(0, len(points), 8)
    vertices = points[keep] + rng.normal(scale=0.03, size=(len(keep), 3))
    labels = np.where(rng.random(len(keep)) < 0.1, 0, (gt[keep] + 1) // 2)
    scores = annotation_metrics(PlaneMesh("x", vertices, np.zeros((0, 3), np.int64), labels, 0.0), gt_dir)
    expected = _independent(gt_dir, vertices, labels)
    assert scores["voi"] == pytest.approx(expected["voi"], abs=1e-9) and scores["ri"] == pytest.approx(expected["ri"], abs=1e-12)
    assert 0.3 < scores["voi"] and scores["sc"] < 1.0


def test_section_rows_carry_voi_ri_sc_only_with_an_annotation(layout, tmp_path):
    scene, gt_dir = layout
    _, (mesh,), (row,) = run_real_scene(scene, ["tsdf-ransac"], frames="::3", settings=SMALL)
    expected = _independent(gt_dir, mesh.vertices, mesh.labels)
    assert row["voi"] == pytest.approx(expected["voi"], abs=1e-9) and row["ri"] == pytest.approx(expected["ri"], abs=1e-12)
    note = segmentation_note([row])
    assert "scene0000_00" in note and "nearest predicted mesh vertex" in note
    alone = shutil.copytree(scene, tmp_path / "other")
    _, _, (bare,) = run_real_scene(alone, ["tsdf-ransac"], frames="::3", settings=SMALL)
    assert "voi" not in bare and segmentation_note([bare]) == NO_ANNOTATION_NOTE
    assert "other" in segmentation_note([row, bare]).split("get none")[0]


def _model(path, n_semantic=13):
    torch.manual_seed(0)
    net = PlaneQueryNet(7 + n_semantic, n_queries=8, width=16)
    ransac = RansacSettings(threshold=0.04, max_iterations=100, class_thresh=0.0, mask_thresh=0.3, min_points=20)
    return save_query_net(path, net, n_semantic=n_semantic, use_normals=True, pixel_stride=2, max_points=600, ransac=ransac, trained_on="a test net")


def test_ominiplane_cloud_is_the_measured_depth_of_the_chosen_frames(layout):
    scene = load_scene(layout[0], settings=SMALL)
    cloud = ominiplane_cloud(scene.views, 2, 500, np.random.default_rng(0))
    assert len(cloud) == 500 and not cloud.semantics.any() and not cloud.plane_ids.any()
    np.testing.assert_allclose(np.linalg.norm(cloud.normals, axis=1), 1.0, atol=1e-6)
    for i in np.unique(cloud.frame):
        own = cloud.frame == i
        depth = scene.views.frames[i].depth.astype(np.float64)
        mask = np.zeros_like(depth)
        mask.ravel()[cloud.pixel[own]] = 1.0
        points, _ = backproject(depth * mask, scene.views.K, scene.views.poses[i])
        np.testing.assert_allclose(np.sort(points, axis=0), np.sort(cloud.points[own], axis=0), atol=1e-9)
        rows, cols = np.divmod(cloud.pixel[own], depth.shape[1])
        assert not (rows % 2).any() and not (cols % 2).any()


def test_ominiplane_runs_the_saved_network_and_says_it_was_trained_on_synthetic_rooms(layout, tmp_path):
    scene = load_scene(layout[0], settings=SMALL)
    with pytest.raises(FileNotFoundError, match=r"ominiplane\.pt; make it with `dvc repro ch7_omniplane`"):
        run_method("ominiplane", scene, SMALL, root=tmp_path)
    model = _model(tmp_path / "reports" / "ch7_omniplane" / "models" / "ominiplane.pt")
    mesh = run_method("ominiplane", scene, SMALL, root=tmp_path)
    again = run_method("ominiplane", scene, SMALL, weights=model)
    assert "trained by §7.1 on synthetic procedural rooms" in mesh.note and "a test net" in mesh.note
    np.testing.assert_array_equal(mesh.labels, again.labels)
    assert len(mesh.labels) == len(mesh.vertices) > 0 and mesh.labels.min() >= 0


def test_cli_reports_voi_ri_sc_and_ominiplane(layout, tmp_path, capsys):
    scene, gt_dir = layout
    out = tmp_path / "out"
    assert main(["planes", str(scene), "--method", "tsdf-ransac", "--frames", "::3", "--width", "64", "--out", str(out)]) == 0
    stdout = capsys.readouterr().out
    metrics = json.loads((out / "metrics.json").read_text())
    assert {"voi", "ri", "sc", "gt_vertices"} <= set(metrics) and f"VOI {metrics['voi']:.3f}" in stdout and str(gt_dir) in stdout
    alone = shutil.copytree(scene, tmp_path / "alone")
    _model(tmp_path / "reports" / "ch7_omniplane" / "models" / "ominiplane.pt")
    assert main(["planes", str(alone), "--method", "ominiplane", "--frames", "::3", "--width", "64", "--root", str(tmp_path), "--out", str(tmp_path / "o2")]) == 0
    stdout = capsys.readouterr().out
    assert "no VOI/RI/SC" in stdout and "trained by §7.1 on synthetic procedural rooms" in stdout
    assert "voi" not in json.loads((tmp_path / "o2" / "metrics.json").read_text())


def test_cli_refuses_a_broken_model_or_annotation_writing_nothing(layout, tmp_path, capsys):
    scene, _ = layout
    model = tmp_path / "reports" / "ch7_omniplane" / "models" / "ominiplane.pt"
    model.parent.mkdir(parents=True)
    model.write_bytes(b"not a torch file")
    out = tmp_path / "out"
    assert main(["planes", str(scene), "--method", "ominiplane", "--root", str(tmp_path), "--out", str(out)]) == 2
    assert "ominiplane.pt is not a OminiPlane query network file" in capsys.readouterr().err and not out.exists()
    copy = tmp_path / "copy"
    shutil.copytree(scene.parent, copy)
    (copy / "planes_9" / "scene0000_00" / "annotation" / "plane_points.npy").write_bytes(b"junk")
    assert main(["planes", str(copy / "scene0000_00"), "--method", "tsdf-ransac", "--out", str(out)]) == 2
    assert "plane_points.npy" in capsys.readouterr().err and not out.exists()
