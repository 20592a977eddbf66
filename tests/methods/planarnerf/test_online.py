"""Tests of semstruct.methods.planarnerf.online (PlanarNeRF online loop, §3.3.2–3.3.5)."""

import dataclasses

import numpy as np
import planarnerf_settings
import pytest
import torch
from torch import nn

from semstruct.data.synth.plane_views import random_room_views
from semstruct.geometry.camera import backproject
from semstruct.methods.planarnerf.evaluation import evaluate_mesh
from semstruct.methods.planarnerf.memory_bank import PlaneMemoryBank
from semstruct.methods.planarnerf.mesh import extract_mesh
from semstruct.methods.planarnerf.online import (
    PlaneClassMap,
    frame_rays,
    run_online,
)
from semstruct.types.room_views import RoomViews

SMALL = planarnerf_settings.field(levels=8, log2_table=12, base_resolution=8, voxel_sdf=0.1)
FAST = planarnerf_settings.online(iterations_per_frame=4, rays=256, keyframe_every=2, n_samples=16, field_config=SMALL)


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


@pytest.fixture(scope="module")
def views() -> RoomViews:
    return random_room_views(np.random.default_rng(0), 6, 64, 48)


@pytest.fixture(scope="module")
def supervised(views):
    calls = []
    result = run_online(
        views, dataclasses.replace(FAST, labels="supervised"), progress=False, on_frame=lambda i, f, p, c: calls.append((i, p, c))
    )
    return result, calls


def test_history_has_positive_time_parts_and_one_row_per_iteration(supervised):
    result, calls = supervised
    h = result.history
    assert result.n_frames == 6 and result.n_iterations == 24 == len(h)
    assert [c[0] for c in calls] == list(range(6))
    for col in ("time_geometry_ms", "time_plane_ms", "time_labels_ms", "time_plane_mlp_ms"):
        assert (h[col] > 0).all(), col
    np.testing.assert_allclose(h["time_plane_ms"], h["time_labels_ms"] + h["time_plane_mlp_ms"])
    assert {"rgb", "depth", "sdf", "fs", "plane", "total"} <= set(h.columns)


def test_on_frame_gets_the_frame_rays_points_and_their_classes(supervised, views):
    result, calls = supervised
    cmap = result.class_map
    for i, points, classes in calls:
        assert points.shape == (4 * 256, 3) and classes.shape == (4 * 256,)
        # S labels are the class map of the GT ids at the sampled points: a point on a
        # labelled plane lies on that plane of the scene
        for cls in np.unique(classes[classes >= 0])[:3]:
            pid = next(p for p, c in cmap.classes.items() if c == cls)
            n, d = views.scene.planes[pid - 1, :3], views.scene.planes[pid - 1, 3]
            assert np.abs(points[classes == cls] @ n - d).max() < 1e-3


def test_loss_decreases_over_the_run(supervised):
    total = supervised[0].history["total"].to_numpy()
    assert total[-4:].mean() < 0.8 * total[:4].mean()


def test_plane_timer_hooks_are_removed_after_the_run(supervised):
    net = supervised[0].field.plane_net
    assert not net._forward_hooks and not net._forward_pre_hooks


def test_class_map_orders_by_first_appearance_and_is_consistent():
    cmap = PlaneClassMap(n_classes=3)
    cmap.observe(np.array([[0, 7, 7], [3, 3, 0]]))
    cmap.observe(np.array([[5, 3], [9, 7]]))
    np.testing.assert_array_equal(cmap(np.array([7, 3, 5, 9, 0, 42])), [0, 1, 2, -1, -1, -1])


def test_supervised_labels_are_consistent_across_frames(supervised, views):
    cmap = supervised[0].class_map
    for i in (0, len(views.frames) - 1):
        ids = views.frames[i].plane_ids.ravel()
        cls = cmap(ids)
        for pid in np.unique(ids[ids > 0]):
            assert len(np.unique(cls[ids == pid])) == 1
    # a plane seen by both frames keeps its class
    both = np.intersect1d(views.frames[0].plane_ids, views.frames[-1].plane_ids)
    both = both[both > 0]
    assert len(both) and all(cmap(np.array([p]))[0] == cmap.classes[int(p)] for p in both)


def test_self_supervised_bank_grows_then_stabilises_on_a_static_scene(views):
    n = 6
    static = RoomViews(views.scene, views.K, np.repeat(views.poses[:1], n, axis=0), [views.frames[0]] * n, np.arange(1))
    settings = dataclasses.replace(FAST, labels="self_supervised", iterations_per_frame=3)
    result = run_online(static, settings, progress=False)
    size = result.history["bank_size"].to_numpy()
    assert isinstance(result.bank, PlaneMemoryBank) and len(result.bank) == size[-1]
    assert np.all(np.diff(size) >= 0) and size[0] >= 1
    half = len(size) // 2
    assert size[-1] - size[half] <= 0.5 * size[half], "the second half must add far fewer planes than the first"
    assert (result.history["labelled_rays"] > 0.5 * settings.rays).all()


class AnalyticPlaneField(nn.Module):
    """SDF of the plane z = 0.3 (in units of tr = 0.1) with constant plane logits favouring class 2."""

    def __init__(self, n_planes=4, cls=2):
        super().__init__()
        self.n_planes, self.cls = n_planes, cls

    def sdf(self, x):
        return (x[..., 2] - 0.3) / 0.1

    def forward(self, x):
        logits = torch.zeros((*x.shape[:-1], self.n_planes))
        logits[..., self.cls] = 3.0
        return {"sdf": self.sdf(x), "plane_logits": logits}


def test_extract_mesh_of_an_analytic_plane_lies_on_it():
    verts, faces, labels = extract_mesh(AnalyticPlaneField(), [[0, 0, 0], [1, 1, 0.8]], resolution=21, chunk=500)
    assert len(verts) > 100 and faces.shape[1] == 3 and faces.max() < len(verts)
    np.testing.assert_allclose(verts[:, 2], 0.3, atol=1e-5)
    np.testing.assert_array_equal(labels, 3)
    # softmax max ≈ 0.87 with 4 classes: a stricter threshold marks every vertex as none
    _, _, unsure = extract_mesh(AnalyticPlaneField(), [[0, 0, 0], [1, 1, 0.8]], resolution=21, min_confidence=0.9)
    np.testing.assert_array_equal(unsure, 0)


def test_extract_mesh_without_surface_is_empty():
    verts, faces, labels = extract_mesh(AnalyticPlaneField(), [[0, 0, 0.5], [1, 1, 1]], resolution=8)
    assert verts.shape == (0, 3) and faces.shape == (0, 3) and labels.shape == (0,)


def test_evaluate_mesh_of_the_gt_points_is_perfect(views):
    pts, ids = [], []
    for i, frame in enumerate(views.frames):
        p, pix = backproject(frame.depth.astype(float), views.K, views.poses[i])
        pts.append(p)
        ids.append(frame.plane_ids.ravel()[pix])
    m = evaluate_mesh(np.concatenate(pts), np.concatenate(ids), views, down_sample=None)
    assert m["fscore"] == 1.0 and m["acc"] < 1e-9
    assert m["voi"] < 1e-9 and m["ri"] == 1.0 and m["sc"] == 1.0


def test_frame_rays_reproduce_the_backprojected_points(views):
    rays = frame_rays(views, 2)
    ok = rays.depth > 0
    np.testing.assert_allclose(rays.origin + rays.depth[ok, None] * rays.dirs[ok], rays.points[ok], atol=1e-9)


def test_same_seed_gives_the_same_history(views):
    settings = dataclasses.replace(FAST, iterations_per_frame=2, labels="self_supervised")
    a, b = (run_online(views, settings, progress=False, frame_limit=2).history for _ in range(2))
    cols = ["rgb", "depth", "sdf", "fs", "plane", "total", "labelled_rays", "bank_size"]
    assert a[cols].equals(b[cols])


@pytest.mark.parametrize("block", [True, False])
def test_block_plane_gradients_reaches_the_field(views, block):
    settings = dataclasses.replace(FAST, iterations_per_frame=1, labels="supervised", block_plane_gradients=block)
    result = run_online(views, settings, progress=False, frame_limit=1)
    assert result.field.block_plane_gradients is block and result.field.config.block_plane_gradients is block
    assert result.n_frames == 1


@pytest.mark.parametrize(
    "name, value",
    [
        ("iterations_per_frame", 0),
        ("rays", 2.5),
        ("keyframe_every", -1),
        ("current_frame_share", 0.0),
        ("n_samples", 0),
        ("n_planes", 0),
        ("lr", -1.0),
        ("labels", "weak"),
        ("similarity", "cosine"),
        ("tau_dist", 0.0),
        ("psi", 1.5),
        ("loss_weights", {"colour": 1.0}),
        ("fitter", {"n_min": 3}),
        ("near", -1.0),
        ("far", 0.01),
    ],
)
def test_settings_validation_names_the_field(name, value):
    with pytest.raises(ValueError, match=f"OnlineSettings.{name}"):
        dataclasses.replace(FAST, **{name: value})
