import numpy as np
import pytest

from semstruct.chapters.ch7_omniplane import Ch7OminiplaneParams, plane_eval_settings
from semstruct.data.synth.geometric_prior import DepthErrorModel
from semstruct.data.synth.plane_views import render_room_views, setup_cloud, setup_frames
from semstruct.data.synth.rooms import random_room
from semstruct.methods.ominiplane.evaluation import evaluate_planes, project_to_planes
from semstruct.viz.plane_recording import plane_palette, plane_polygons

#: The chapter's thresholds (IoU 0.5, 10°, 0.1 m, F-score at 0.05 m), which these tests were sized with.
EVAL = plane_eval_settings(Ch7OminiplaneParams())


@pytest.fixture(scope="module")
def views():
    rng = np.random.default_rng(0)
    return render_room_views(random_room(rng), rng, 30, 64, 48)


def test_setup_frames_follow_the_setups(views):
    rng = np.random.default_rng(1)
    k = views.keyframes
    assert len(setup_frames(k, "single", rng)) == 1
    sparse = setup_frames(k, "sparse", rng, n_views=3)
    assert len(sparse) == 3 and np.all(np.diff(sparse) > 0) and set(sparse) <= set(k)
    video = setup_frames(k, "video", rng, video_keyframes=4)
    positions = np.searchsorted(k, video)
    assert np.array_equal(positions, np.arange(positions[0], positions[0] + min(4, len(k))))
    with pytest.raises(ValueError, match="setup must be"):
        setup_frames(k, "stereo", rng)


def test_perfect_depth_cloud_lies_on_its_gt_planes_and_scores_perfectly(views):
    rng = np.random.default_rng(2)
    frames = setup_frames(views.keyframes, "sparse", rng, n_views=2)
    truth = setup_cloud(views, frames, DepthErrorModel(strength=0.0), rng, stride=2, max_points=1500)
    planar = truth.plane_ids > 0
    plane = views.scene.planes[truth.plane_ids[planar] - 1]
    assert np.abs(np.sum(truth.points[planar] * plane[:, :3], axis=1) - plane[:, 3]).max() < 1e-4
    scores = evaluate_planes(truth, views.scene.planes, truth.plane_ids, views.scene.planes, truth, EVAL)
    assert scores["voi"] == pytest.approx(0.0, abs=1e-9) and scores["ri"] == pytest.approx(1.0)
    assert scores["precision"] == 1.0 and scores["recall"] == 1.0 and scores["mask_iou"] == pytest.approx(1.0)
    assert scores["chamfer"] == pytest.approx(0.0, abs=1e-6) and scores["fscore"] == 1.0


def test_project_to_planes_and_polygons():
    planes = np.array([[0.0, 0.0, 1.0, 1.0]])
    points = np.array([[0.0, 0, 1.2], [1, 0, 0.9], [0, 1, 1.0], [1, 1, 1.1], [5, 5, 5]])
    labels = np.array([1, 1, 1, 1, 0])
    projected = project_to_planes(points, labels, planes)
    assert projected.shape == (4, 3) and np.allclose(projected[:, 2], 1.0)
    vertices, triangles, ids = plane_polygons(points, labels, planes)
    assert len(vertices) == 4 and len(triangles) == 2 and set(ids) == {1}
    assert plane_palette(3).shape == (4, 3) and tuple(plane_palette(3)[0]) == (128, 128, 128)


def test_random_room_views_redraws_rooms_that_cannot_be_walked(monkeypatch):
    import semstruct.data.synth.plane_views as pv

    calls = {"n": 0}
    real = pv.render_room_views

    def flaky(scene, rng, *args, **kwargs):
        calls["n"] += 1
        if calls["n"] < 3:
            raise ValueError("could not find a free walkthrough path; the room is too cluttered")
        return real(scene, rng, *args, **kwargs)

    monkeypatch.setattr(pv, "render_room_views", flaky)
    views = pv.random_room_views(np.random.default_rng(5), 10, 32, 24)
    assert calls["n"] == 3 and len(views.frames) == 10
    monkeypatch.setattr(pv, "render_room_views", lambda *a, **k: (_ for _ in ()).throw(ValueError("too cluttered")))
    with pytest.raises(ValueError, match="no walkable room in 2 attempts"):
        pv.random_room_views(np.random.default_rng(5), 10, 32, 24, attempts=2)


def test_observe_setups_and_evaluate_items_with_a_perfect_predictor(views):
    from semstruct.data.synth.plane_views import observe_setups
    from semstruct.methods.ominiplane.evaluation import evaluate_items

    setups = [("single view", "single", 1), ("sparse view (2)", "sparse", 2)]
    items = observe_setups([views], setups, DepthErrorModel(strength=0.0), np.random.default_rng(3), stride=2, max_points=800, video_keyframes=5)
    assert [it["setup"] for it in items] == ["single view", "sparse view (2)"] and len(items[1]["frames"]) == 2
    seen = []

    def perfect(cloud, rng):
        seen.append(rng.integers(1 << 30))
        return views.scene.planes, cloud.plane_ids

    table, predictions = evaluate_items(items, [views.scene.planes], perfect, seed=7, settings=EVAL)
    assert list(table["setup"]) == ["single view", "sparse view (2)"] and len(predictions) == 2
    assert np.allclose(table["ri"], 1.0) and np.allclose(table["voi"], 0.0, atol=1e-9)
    # item i always gets the generator seeded (seed, i)
    evaluate_items(items, [views.scene.planes], perfect, seed=7, settings=EVAL)
    assert seen[:2] == seen[2:] and seen[0] != seen[1]
