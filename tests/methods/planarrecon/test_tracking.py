"""Tests of semstruct.methods.planarrecon.tracking (PlanarRecon's tracking and fusion)."""

import numpy as np
import pytest

from semstruct.methods.planarrecon.tracking import heuristic_track
from semstruct.types.plane_set import PlaneSet

VS = 0.1


def _patch(normal, d, u_range, v_range):
    """Voxel centres of a plane patch n·x = d on a VS grid, parametrised in-plane."""
    n = np.asarray(normal, float) / np.linalg.norm(normal)
    a = np.cross(n, [0.0, 0.0, 1.0] if abs(n[2]) < 0.9 else [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(n, a)
    uu, vv = np.meshgrid(np.arange(*u_range) * VS, np.arange(*v_range) * VS, indexing="ij")
    return d * n + uu.reshape(-1, 1) * a + vv.reshape(-1, 1) * b + 0.5 * VS


def _set(*patches):
    planes, points, labels = [], [], []
    for k, (plane, pts) in enumerate(patches, start=1):
        planes.append(plane)
        points.append(pts)
        labels.append(np.full(len(pts), k))
    return PlaneSet(np.array(planes, float), np.vstack(points), np.concatenate(labels).astype(np.int64), VS)


def test_shared_plane_merges_with_count_weights():
    floor = [0.0, 0.0, 1.0]
    pts_a = _patch(floor, 0.0, (0, 20), (0, 10))  # 200 voxels
    pts_b = _patch(floor, 0.0, (10, 30), (0, 5))  # 100 voxels, 50 shared
    pa = np.array([0.0, 0.0, 1.0, 0.00])
    tilt = np.array([0.0, 0.1, 1.0]) / np.linalg.norm([0.0, 0.1, 1.0])
    pb = np.r_[-tilt, -0.03]  # same plane, opposite sign convention, 3 cm off
    out = heuristic_track([_set((pa, pts_a)), _set((pb, pts_b))])
    assert len(out.planes) == 1
    assert len(out.points) == 250  # union of the voxels
    expected = (200 * pa + 100 * np.r_[tilt, 0.03]) / 300
    expected /= np.linalg.norm(expected[:3])
    assert np.allclose(np.abs(out.planes[0]), np.abs(expected), atol=1e-9)


def test_different_normal_is_not_merged():
    pts = _patch([0.0, 0.0, 1.0], 0.0, (0, 20), (0, 10))
    pa = np.array([0.0, 0.0, 1.0, 0.0])
    tilted = np.array([0.0, np.sin(np.radians(40)), np.cos(np.radians(40))])
    out = heuristic_track([_set((pa, pts)), _set((np.r_[tilted, 0.0], pts + [0.0, 0.0, 0.0]))])
    # The second fragment's voxels are all claimed by the first plane, so the unmatched
    # plane gets an id but no voxel, and is dropped.
    assert len(out.planes) == 1
    shifted = pts + [0.0, 0.0, 0.05]  # same voxels for the IoU test, new ones are none
    out = heuristic_track([_set((pa, pts)), _set((np.r_[tilted, 0.0], np.vstack([shifted, pts + [2.5, 0.0, 0.0]])))])
    assert len(out.planes) == 2


def test_offset_gate_and_small_planes_dropped():
    pts = _patch([0.0, 0.0, 1.0], 0.0, (0, 20), (0, 10))
    far = _patch([0.0, 0.0, 1.0], 0.0, (20, 40), (0, 10))
    pa = np.array([0.0, 0.0, 1.0, 0.0])
    overlap = np.vstack([pts[:100], far])
    pb = np.array([0.0, 0.0, 1.0, 0.3])
    merged = heuristic_track([_set((pa, pts)), _set((pb, overlap))])
    assert len(merged.planes) == 1  # released code: no offset gate
    gated = heuristic_track([_set((pa, pts)), _set((pb, overlap))], offset_max=0.1)
    assert len(gated.planes) == 2
    tiny = _patch([1.0, 0.0, 0.0], 3.0, (0, 2), (0, 5))  # 10 voxels: dropped (<= 10)
    out = heuristic_track([_set((pa, pts), (np.array([1.0, 0.0, 0.0, 3.0]), tiny))])
    assert len(out.planes) == 1 and out.labels.max() == 1
    assert len(heuristic_track([], voxel_size=VS).planes) == 0
    with pytest.raises(ValueError):
        heuristic_track([])
