import inspect

import numpy as np
import pytest

from semstruct.geometry.planes import canonical_plane
from semstruct.geometry.ransac import ransac_plane, sequential_ransac

ROOM = (4.0, 5.0, 3.0)


def _box_room(rng, n, noise=0.005, outlier_frac=0.1):
    """Points on the six faces of an axis-aligned room (area-proportional) + outliers.

    Returns points (n, 3), GT labels (n,) (0 = outlier, k = face k) and GT planes (6, 4).
    """
    size = np.array(ROOM)
    faces = [(axis, side) for axis in range(3) for side in (0.0, size[axis])]
    areas = np.array([np.prod(np.delete(size, axis)) for axis, _ in faces])
    n_in = round(n * (1 - outlier_frac))
    counts = rng.multinomial(n_in, areas / areas.sum())
    pts, labels, planes = [], [], []
    for k, ((axis, side), c) in enumerate(zip(faces, counts), start=1):
        p = rng.uniform(0, 1, (c, 3)) * size
        p[:, axis] = side + rng.normal(0, noise, c)
        pts.append(p)
        labels.append(np.full(c, k))
        planes.append(canonical_plane(np.eye(3)[axis], side))
    pts.append(rng.uniform(0, 1, (n - n_in, 3)) * size)
    labels.append(np.zeros(n - n_in, int))
    return np.vstack(pts), np.concatenate(labels), np.array(planes)


def _angle_deg(n1, n2):
    return np.degrees(np.arccos(np.clip(abs(np.dot(n1, n2)), -1, 1)))


def _matches(found, truth, max_deg=2.0, max_offset=0.01):
    """For each true plane, whether some found plane is within the angle and offset."""
    return [
        any(_angle_deg(f[:3], t[:3]) < max_deg and abs(f[3] - t[3]) < max_offset for f in found)
        for t in truth
    ]


def test_ransac_plane_recovers_plane_with_half_outliers():
    rng = np.random.default_rng(0)
    truth = canonical_plane([0.2, -0.4, 0.9], 1.5)
    n = truth[:3]
    u = np.cross(n, [1, 0, 0]); u /= np.linalg.norm(u)
    v = np.cross(n, u)
    ab = rng.uniform(-2, 2, (500, 2))
    on = truth[3] * n + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(0, 0.005, (500, 1)) * n
    off = rng.uniform(-3, 3, (500, 3))
    pts = np.vstack([on, off])
    plane, mask = ransac_plane(pts, rng, threshold=0.02)
    assert _angle_deg(plane[:3], truth[:3]) < 2.0
    assert abs(plane[3] - truth[3]) < 0.01
    assert plane[3] >= 0 and np.isclose(np.linalg.norm(plane[:3]), 1.0)
    # Nearly all true inliers found (|noise| < 4σ), few outliers within ±2 cm.
    assert mask[:500].mean() > 0.99
    assert mask[500:].mean() < 0.02
    np.testing.assert_array_equal(mask, np.abs(pts @ plane[:3] - plane[3]) < 0.02)


def test_ransac_plane_normals_reject_crossing_plane_points():
    rng = np.random.default_rng(1)
    floor = np.c_[rng.uniform(-1, 1, (300, 2)), np.zeros(300)]
    # A wall standing on the floor: its bottom rows are within the threshold of the floor.
    wall = np.c_[rng.uniform(-1, 1, 200), np.zeros(200), rng.uniform(0, 1, 200)]
    pts = np.vstack([floor, wall])
    normals = np.vstack([np.tile([0, 0, 1.0], (300, 1)), np.tile([0, -1.0, 0], (200, 1))])
    _, plain = ransac_plane(pts, 0, threshold=0.05)
    plane, mask = ransac_plane(pts, 0, threshold=0.05, normals=normals, normal_threshold_deg=20)
    np.testing.assert_allclose(plane, [0, 0, 1, 0], atol=1e-9)
    assert plain[300:].any()
    assert mask[:300].all() and not mask[300:].any()


def test_ransac_plane_stops_early_on_clean_data():
    """All points inliers: the adaptive count log(1-0.99)/log(1-w³) is 1, so a single
    batch of candidates (256 triples for 400 points) is drawn of the 100k allowed."""
    pts = np.c_[np.random.default_rng(2).uniform(0, 1, (400, 2)), np.full(400, 0.5)]
    rng = np.random.default_rng(2)
    plane, mask = ransac_plane(pts, rng, threshold=0.01, max_iterations=100_000)
    assert mask.all()
    np.testing.assert_allclose(plane, [0, 0, 1, 0.5], atol=1e-12)
    replay = np.random.default_rng(2)
    replay.integers(0, 400, size=(256, 3))
    assert rng.random() == replay.random()


def test_sequential_ransac_finds_every_wall_of_a_box_room():
    rng = np.random.default_rng(3)
    pts, _, truth = _box_room(rng, 3000)
    planes, labels = sequential_ransac(pts, rng, threshold=0.02, min_inliers=50, max_iterations=1000)
    assert all(_matches(planes, truth))
    assert labels.shape == (len(pts),) and labels.max() == len(planes)
    for k, plane in enumerate(planes, start=1):
        assert (np.abs(pts[labels == k] @ plane[:3] - plane[3]) < 0.02).all()


def test_sequential_ransac_respects_max_planes_and_min_inliers():
    pts, _, _ = _box_room(np.random.default_rng(4), 1500)
    planes, labels = sequential_ransac(pts, 4, threshold=0.02, min_inliers=30, max_planes=2)
    assert len(planes) == 2 and set(np.unique(labels)) == {0, 1, 2}
    planes, labels = sequential_ransac(pts, 4, threshold=0.02, min_inliers=10_000)
    assert planes.shape == (0, 4) and not labels.any()


def test_sequential_ransac_is_deterministic_per_seed():
    pts, _, _ = _box_room(np.random.default_rng(5), 1500)
    a = sequential_ransac(pts, 7, threshold=0.02, min_inliers=30)
    b = sequential_ransac(pts, np.random.default_rng(7), threshold=0.02, min_inliers=30)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_sequential_ransac_defaults_are_planarrecon_baseline():
    params = inspect.signature(sequential_ransac).parameters
    assert params["threshold"].default == 0.25
    assert params["min_inliers"].default == 200
    assert params["max_iterations"].default == 1000


def test_ransac_validates_inputs():
    pts = np.random.default_rng(0).normal(size=(10, 3))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        ransac_plane(pts[:, :2], 0, threshold=0.1)
    with pytest.raises(ValueError, match="finite"):
        ransac_plane(np.vstack([pts, [np.inf, 0, 0]]), 0, threshold=0.1)
    with pytest.raises(ValueError, match="threshold"):
        ransac_plane(pts, 0, threshold=0.0)
    with pytest.raises(ValueError, match="at least 3"):
        ransac_plane(pts[:2], 0, threshold=0.1)
    with pytest.raises(ValueError, match="normals"):
        ransac_plane(pts, 0, threshold=0.1, normals=np.zeros((10, 3)))
    with pytest.raises(ValueError, match="confidence"):
        ransac_plane(pts, 0, threshold=0.1, confidence=1.0)
    with pytest.raises(ValueError, match="min_inliers"):
        sequential_ransac(pts, 0, min_inliers=2)
