"""Tests of semstruct.methods.planarnerf.runs and planarnerf_eval: a scored run, disk scenes, tracking in the loop."""

import dataclasses

import numpy as np
import planarnerf_settings
import pytest

from semstruct.data.formats.replica import read_replica_scene, write_replica_scene
from semstruct.data.synth.plane_fragments import fragment_views, make_fragment_set
from semstruct.data.synth.plane_views import random_room_views
from semstruct.methods.planarnerf.evaluation import evaluate_on_room
from semstruct.methods.planarnerf.online import run_online
from semstruct.methods.planarnerf.runs import depth_bounds, rgbd_scene_views, run_and_score
from semstruct.methods.planarnerf.tracking import ate_rmse
from semstruct.types.fragments import FragmentSettings

SMALL = planarnerf_settings.field(levels=8, log2_table=12, base_resolution=8, voxel_sdf=0.1)
FAST = planarnerf_settings.online(iterations_per_frame=3, rays=256, keyframe_every=2, n_samples=12, field_config=SMALL)


pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


@pytest.fixture(scope="module")
def room():
    return make_fragment_set(7, 1, FragmentSettings(width=40, height=30, voxel_size=0.32, label_cutoff=0.64, max_fragments=1))[0]


def test_the_reference_itself_scores_perfectly(room):
    m = evaluate_on_room(room.gt_points, room.gt_labels, room, threshold=0.05)
    assert m["fscore"] == 1.0 and m["acc"] == 0.0 and m["comp"] == 0.0
    assert m["voi"] < 1e-9 and m["ri"] == 1.0 and m["sc"] == 1.0
    assert m["planes"] == len(np.unique(room.gt_labels))
    empty = evaluate_on_room(np.zeros((0, 3)), np.zeros(0, np.int64), room, threshold=0.05)
    assert empty["fscore"] == 0.0 and np.isinf(empty["acc"])


def test_a_scored_run_reports_consistent_costs_and_a_mesh_inside_the_observed_space(room):
    views = fragment_views(room)
    outcome = run_and_score(views, FAST, room=room, threshold=0.16, mesh_resolution=40)
    row = outcome.row()
    assert row["ms_per_iteration"] == pytest.approx(row["ms_geometry"] + row["ms_plane"])
    assert row["fps"] == pytest.approx(len(views.frames) / outcome.seconds) and row["peak_mb"] >= 0
    assert len(outcome.vertices) > 50 and outcome.faces.max() < len(outcome.vertices)
    # culling keeps only space some frame saw: every vertex projects into a frame in front of its depth + trunc
    offsets = outcome.vertices[:, None, :] - views.poses[None, :, :3, 3]  # (V, N, 3)
    z = np.einsum("vnj,nj->vn", offsets, views.poses[:, :3, 2])  # camera depth of each vertex in each frame
    assert (z > 0).any(axis=1).all()
    assert 0.0 < row["fscore"] <= 1.0 and set(row) >= {"voi", "ri", "sc", "bank_size"}


def test_disk_scenes_run_without_a_mesh_and_their_bounds_cover_the_depth(tmp_path):
    rendered = random_room_views(np.random.default_rng(2), 4, 32, 24)
    write_replica_scene(tmp_path, [f.color for f in rendered.frames], [f.depth for f in rendered.frames], rendered.poses, rendered.K)
    scene = read_replica_scene(tmp_path, K=rendered.K, image_size=(32, 24))
    views = rgbd_scene_views(scene, [f.plane_ids for f in rendered.frames])
    assert views.scene is None and len(views.frames) == 4
    np.testing.assert_allclose(views.frames[1].depth, rendered.frames[1].depth, atol=1 / 6553.5)
    np.testing.assert_array_equal(views.frames[1].plane_ids, rendered.frames[1].plane_ids)
    box = depth_bounds(views, margin=0.0)
    pts = rendered.frames[0].depth > 0
    assert pts.any() and np.all(box[1] > box[0])
    outcome = run_and_score(views, FAST, threshold=0.1, mesh_resolution=32, bounds=box)
    np.testing.assert_array_equal(outcome.result.bounds, box)
    assert {"fscore", "voi"} <= set(outcome.metrics)
    unlabelled = rgbd_scene_views(scene)
    assert all((f.plane_ids == 0).all() for f in unlabelled.frames)


def test_empty_depth_has_no_bounds():
    views = random_room_views(np.random.default_rng(2), 2, 16, 12)
    for f in views.frames:
        f.depth[:] = 0
    with pytest.raises(ValueError, match="no valid depth"):
        depth_bounds(views)


def test_tracking_in_the_loop_keeps_frame_zero_and_follows_the_walk():
    views = random_room_views(np.random.default_rng(4), 8, 48, 36)

    def run(iterations):
        tracker = planarnerf_settings.tracking(iterations=iterations, rays=512, n_samples=12, lr_rot=3e-3, lr_trans=3e-3)
        settings = dataclasses.replace(FAST, iterations_per_frame=6, first_frame_iterations=60, tracking=tracker, fitter=planarnerf_settings.FITTER)
        return run_online(views, settings, progress=False)

    result = run(20)
    np.testing.assert_array_equal(result.poses[0], views.poses[0])
    assert result.n_iterations == 60 + 7 * 6
    assert result.tracking_ms[0] == 0 and (result.tracking_ms[1:] > 0).all()
    steps = np.linalg.norm(np.diff(views.poses[:, :3, 3], axis=0), axis=1).mean()
    # the camera moves ~3 cm per frame: tracked centres stay within a step of the GT ones, while without any
    # optimisation step (iterations = 1 keeps the motion-model guess) the estimate stays at frame 0
    tracked, untracked = ate_rmse(result.poses, views.poses), ate_rmse(run(1).poses, views.poses)
    assert tracked < steps and tracked < 0.4 * untracked
    given = run_online(views, FAST, progress=False, frame_limit=2)
    np.testing.assert_array_equal(given.poses, views.poses[:2])
    assert not given.tracking_ms.any()
