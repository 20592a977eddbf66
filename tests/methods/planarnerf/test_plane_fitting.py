import dataclasses
import random
import time

import numpy as np
import pyransac3d
import pytest

from semstruct.geometry.planes import canonical_plane, planes_from_labels
from planarnerf_settings import FITTER

from semstruct.methods.planarnerf.plane_fitting import lightweight_plane_fit

ROOM = (4.0, 5.0, 3.0)


def _noisy_normals(rng, normals, deg):
    """Unit normals perturbed by about ``deg`` degrees, with random signs (unoriented)."""
    out = normals + rng.normal(0, np.radians(deg) / np.sqrt(2), normals.shape)
    out *= rng.choice([-1.0, 1.0], (len(out), 1))
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def _box_room(rng, n=768, noise=0.005, outlier_frac=0.1, normal_deg=5.0):
    """Six walls of an axis-aligned room (area-proportional points) + uniform outliers.

    Returns points (n, 3), normals (n, 3) (outliers: random directions), GT labels (n,)
    (0 = outlier) and GT planes (6, 4).
    """
    size = np.array(ROOM)
    faces = [(axis, side) for axis in range(3) for side in (0.0, size[axis])]
    areas = np.array([np.prod(np.delete(size, axis)) for axis, _ in faces])
    n_in = round(n * (1 - outlier_frac))
    counts = rng.multinomial(n_in, areas / areas.sum())
    pts, nrm, labels, planes = [], [], [], []
    for k, ((axis, side), c) in enumerate(zip(faces, counts), start=1):
        p = rng.uniform(0, 1, (c, 3)) * size
        p[:, axis] = side + rng.normal(0, noise, c)
        pts.append(p)
        nrm.append(_noisy_normals(rng, np.tile(np.eye(3)[axis], (c, 1)), normal_deg))
        labels.append(np.full(c, k))
        planes.append(canonical_plane(np.eye(3)[axis], side))
    m = n - n_in
    pts.append(rng.uniform(0, 1, (m, 3)) * size)
    nrm.append(_noisy_normals(rng, rng.normal(size=(m, 3)), 0.0))
    labels.append(np.zeros(m, int))
    return np.vstack(pts), np.vstack(nrm), np.concatenate(labels), np.array(planes)


def _patch(rng, center, normal, half_size, n, noise=0.003):
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [1, 0, 0] if abs(normal[0]) < 0.9 else [0, 1, 0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ab = rng.uniform(-half_size, half_size, (n, 2))
    pts = np.asarray(center) + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(0, noise, (n, 1)) * normal
    return pts, _noisy_normals(rng, np.tile(normal, (n, 1)), 3.0)


def _voi(a, b):
    """Variation of information H(A|B) + H(B|A) (nats) from the contingency table."""
    _, a = np.unique(a, return_inverse=True)
    _, b = np.unique(b, return_inverse=True)
    joint = np.zeros((a.max() + 1, b.max() + 1))
    np.add.at(joint, (a, b), 1.0)
    joint /= joint.sum()
    pa, pb = joint.sum(1, keepdims=True), joint.sum(0, keepdims=True)
    nz = joint > 0
    h_a_given_b = -(joint[nz] * np.log((joint / pb)[nz])).sum()
    h_b_given_a = -(joint[nz] * np.log((joint / pa)[nz])).sum()
    return max(h_a_given_b + h_b_given_a, 0.0)


def _angle_deg(n1, n2):
    return np.degrees(np.arccos(np.clip(abs(np.dot(n1, n2)), 0, 1)))


def _repeated_pyransac3d(points, thresh, max_iteration, min_points, seed):
    """How a pyransac3d user segments several planes: fit, remove inliers, repeat."""
    random.seed(seed)  # pyransac3d samples with the stdlib's global generator
    labels = np.zeros(len(points), dtype=int)
    remaining = np.arange(len(points))
    while len(remaining) >= min_points:
        inliers = np.asarray(pyransac3d.Plane().fit(points[remaining], thresh, max_iteration).inliers, int)
        if len(inliers) < min_points:
            break
        labels[remaining[inliers]] = labels.max() + 1
        remaining = np.delete(remaining, inliers)
    return labels


def test_chapter_params_are_planarnerf_values():
    p = FITTER
    assert (p.n_min, p.epsilon, p.epsilon_cluster, p.tau_n, p.p_hat) == (1, 0.02, 1.0, 0.7, 0.3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        p.epsilon = 0.1
    for bad in ({"n_min": 0}, {"epsilon": -1.0}, {"epsilon_cluster": 0.0}, {"tau_n": 1.5}, {"p_hat": 1.0}):
        with pytest.raises(ValueError, match=next(iter(bad))):
            dataclasses.replace(FITTER, **bad)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_recovers_every_wall_of_a_sparse_box_room(seed):
    rng = np.random.default_rng(seed)
    pts, nrm, gt, truth = _box_room(rng)
    planes, labels = lightweight_plane_fit(pts, nrm, rng, FITTER)
    for t in truth:
        assert any(_angle_deg(f[:3], t[:3]) < 2.0 and abs(f[3] - t[3]) < 0.01 for f in planes), t
    assert _voi(gt, labels) < 0.15


def test_labels_are_consistent_with_planes():
    params = FITTER
    pts, nrm, _, _ = _box_room(np.random.default_rng(3))
    planes, labels = lightweight_plane_fit(pts, nrm, 3, params)
    assert labels.dtype == np.int64 and labels.shape == (len(pts),)
    assert set(np.unique(labels)) == set(range(len(planes) + 1))
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0)
    assert (planes[:, 3] >= 0).all()
    # Each plane is the least-squares refit (Eq. (7.6)) of its own points ...
    np.testing.assert_allclose(planes_from_labels(pts, labels), planes, atol=1e-9)
    unit = nrm / np.linalg.norm(nrm, axis=1, keepdims=True)
    for k, plane in enumerate(planes, start=1):
        members = labels == k
        # ... and every member is within ε of it with its normal within τ_n.
        assert (np.abs(pts[members] @ plane[:3] - plane[3]) < params.epsilon).all()
        assert (np.abs(unit[members] @ plane[:3]) >= params.tau_n).all()


# 150 points per patch use the dense per-candidate connectivity, 1100 (2200 in all) the
# sparse graph built once for inputs above 2048 points.
@pytest.mark.parametrize("n", [150, 1100])
def test_connectivity_splits_separated_coplanar_patches(n):
    rng = np.random.default_rng(4)
    a, na = _patch(rng, [0.0, 0.0, 0.0], [0, 0, 1], 0.5, n)
    b, nb = _patch(rng, [3.0, 0.0, 0.0], [0, 0, 1], 0.5, n)
    pts, nrm = np.vstack([a, b]), np.vstack([na, nb])
    planes, labels = lightweight_plane_fit(pts, nrm, rng, dataclasses.replace(FITTER, epsilon_cluster=0.3))
    assert len(planes) == 2
    for plane in planes:
        assert _angle_deg(plane[:3], [0, 0, 1]) < 1.0 and abs(plane[3]) < 0.005
    assert len(np.unique(labels[:n])) == 1 and len(np.unique(labels[n:])) == 1
    assert labels[0] != labels[n] and labels.all()
    # With a connectivity radius larger than the gap both patches are one plane.
    planes, labels = lightweight_plane_fit(pts, nrm, rng, dataclasses.replace(FITTER, epsilon_cluster=3.0))
    assert len(planes) == 1 and (labels == 1).all()


def test_respects_n_min():
    rng = np.random.default_rng(5)
    floor, nf = _patch(rng, [0, 0, 0], [0, 0, 1], 1.0, 300)
    small, ns = _patch(rng, [0, 0, 1.5], [1, 1, 0], 0.2, 25)
    pts, nrm = np.vstack([floor, small]), np.vstack([nf, ns])
    planes, labels = lightweight_plane_fit(pts, nrm, rng, dataclasses.replace(FITTER, n_min=10))
    assert len(planes) == 2 and (np.bincount(labels)[1:] >= 10).all()
    planes, labels = lightweight_plane_fit(pts, nrm, rng, dataclasses.replace(FITTER, n_min=50))
    assert len(planes) == 1 and (labels[:300] == 1).all() and not labels[300:].any()
    planes, labels = lightweight_plane_fit(pts[:5], nrm[:5], rng, dataclasses.replace(FITTER, n_min=50))
    assert planes.shape == (0, 4) and not labels.any()


def test_is_deterministic_per_seed():
    pts, nrm, _, _ = _box_room(np.random.default_rng(6))
    a = lightweight_plane_fit(pts, nrm, 11, FITTER)
    b = lightweight_plane_fit(pts, nrm, np.random.default_rng(11), FITTER)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_segments_at_least_as_well_as_repeated_pyransac3d():
    ours, peer = [], []
    for seed in range(3):
        rng = np.random.default_rng(100 + seed)
        pts, nrm, gt, _ = _box_room(rng)
        ours.append(_voi(gt, lightweight_plane_fit(pts, nrm, rng, FITTER)[1]))
        peer.append(_voi(gt, _repeated_pyransac3d(pts, 0.02, 1000, min_points=20, seed=seed)))
    assert np.mean(ours) <= np.mean(peer)


def test_768_point_call_time(record_property):
    pts, nrm, _, _ = _box_room(np.random.default_rng(7))
    lightweight_plane_fit(pts, nrm, 0, FITTER)
    start = time.perf_counter()
    for seed in range(20):
        lightweight_plane_fit(pts, nrm, seed, FITTER)
    ms = (time.perf_counter() - start) / 20 * 1e3
    record_property("lightweight_plane_fit_ms_768", ms)
    # Speed targets live in benchmarks/bench_plane_fitting.py; this only guards against
    # a pathological slowdown (the benchmark measures a few ms per call).
    assert ms < 500


def test_validates_inputs():
    pts, nrm, _, _ = _box_room(np.random.default_rng(8), n=50)
    with pytest.raises(ValueError, match=r"points must have shape \(N, 3\)"):
        lightweight_plane_fit(pts[:, :2], nrm, 0, FITTER)
    with pytest.raises(ValueError, match="normals must have the shape"):
        lightweight_plane_fit(pts, nrm[:-1], 0, FITTER)
    with pytest.raises(ValueError, match="points must be finite"):
        lightweight_plane_fit(np.where(np.eye(50, 3, dtype=bool), np.nan, pts), nrm, 0, FITTER)
    with pytest.raises(ValueError, match="normals must be finite"):
        lightweight_plane_fit(pts, np.full_like(nrm, np.inf), 0, FITTER)
    with pytest.raises(ValueError, match="non-zero"):
        lightweight_plane_fit(pts, np.zeros_like(nrm), 0, FITTER)
    with pytest.raises(ValueError, match="FitterParams"):
        lightweight_plane_fit(pts, nrm, 0, {"epsilon": 0.02})
