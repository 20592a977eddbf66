"""Tests of the edge IoU of §7.2.3 (semstruct.metrics.wireframe_iou): the prism model,
the mesh method against hand values and the S23DR-2025 reference, and the fast methods
against the mesh."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh

from semstruct.metrics.wireframe_iou import _inside, _prisms, edge_iou

CASES = [
    c
    for c in json.loads((Path(__file__).parent / "data" / "s23dr_reference_cases.json").read_text())["cases"]
    if "mesh_iou" in c
]

SEG = np.array([[0, 0, 0], [2, 1, 0.5]], dtype=float)
E1 = np.array([[0, 1]])


def _reference_primitive(p1, p2, radius):
    """The primitive exactly as the S23DR-2025 helper builds it (from its description)."""
    length = np.linalg.norm(p2 - p1)
    d = (p2 - p1) / length
    t = np.eye(4)
    t[:3, 2] = d
    t[:3, 3] = (p1 + p2) / 2
    b0, b1 = t[:3, 0].copy(), t[:3, 1].copy()
    if abs(b0 @ d) < abs(b1 @ d):
        t[:3, 1] = -np.cross(b0, d)
    else:
        t[:3, 0] = np.cross(b1, d)
    return trimesh.primitives.Cylinder(radius=radius, height=length, transform=t, sections=6)


@pytest.mark.parametrize("direction", [[2, 1, 0.5], [0.2, 1, -0.3], [0, 0, 1], [1, 0, 0], [-1, -2, 3]])
def test_prism_model_matches_trimesh_primitive(direction):
    p1 = np.array([0.3, -0.2, 1.0])
    p2 = p1 + 3.0 * np.asarray(direction, float) / np.linalg.norm(direction)
    r = 0.4
    ref = _reference_primitive(p1, p2, r)
    prism = _prisms(np.stack([p1, p2]), E1, r)
    mesh_volume = trimesh.Trimesh(ref.vertices, ref.faces).volume
    assert prism.volume[0] == pytest.approx(mesh_volume, rel=1e-9)
    # the primitive's vertices are on the boundary of our prism; shrunk inwards they
    # are inside, pushed outwards they are outside
    local = (np.asarray(ref.vertices) - prism.centres[0]) @ prism.inverse[0].T
    centre_local = np.zeros(3)
    assert _inside(centre_local + 0.999 * local, prism.half[0], r).all()
    assert not _inside(1.001 * local, prism.half[0], r).any()
    np.testing.assert_allclose(prism.bounds[0], ref.bounds, atol=1e-12)


def test_mesh_iou_single_edges():
    v = SEG
    assert edge_iou(v, E1, v, E1, 0.3, "mesh") == pytest.approx(1.0, abs=1e-9)
    assert edge_iou(v, E1, v + [0, 0, 5.0], E1, 0.3, "mesh") == 0.0
    # disjoint but with overlapping bounding boxes of the unions
    far = np.array([[0, 0, 0], [2, 0, 0], [0, 3, 0], [2, 3, 0], [0, 1.5, 0], [2, 1.5, 0]], dtype=float)
    assert edge_iou(far, [[0, 1], [2, 3]], far, [[4, 5]], 0.2, "mesh") == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("method", ["mesh", "voxel", "points"])
def test_iou_of_collinear_edges_shifted_by_half(method):
    length = 2.0
    d = np.array([1.0, 0.4, 0.2]) / np.linalg.norm([1.0, 0.4, 0.2])
    a = np.stack([np.zeros(3), length * d])
    b = a + 0.5 * length * d
    tol = 1e-7 if method == "mesh" else 0.01
    assert edge_iou(a, E1, b, E1, 0.25, method) == pytest.approx(1 / 3, abs=tol)


@pytest.mark.parametrize("method", ["mesh", "voxel", "points"])
def test_iou_empty_and_degenerate(method):
    assert edge_iou(np.zeros((0, 3)), np.zeros((0, 2), int), SEG, E1, 0.3, method) == 0.0
    assert edge_iou(SEG, np.zeros((0, 2), int), SEG, E1, 0.3, method) == 0.0
    # zero-length edges produce no primitive
    assert edge_iou(np.zeros((2, 3)), E1, SEG, E1, 0.3, method) == 0.0
    with pytest.raises(ValueError, match="radius"):
        edge_iou(SEG, E1, SEG, E1, 0.0, method)


def test_iou_method_is_validated():
    with pytest.raises(ValueError, match="method"):
        edge_iou(SEG, E1, SEG, E1, 0.3, "exact")


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_iou_against_s23dr_reference(case):
    args = (case["pred_vertices"], case["pred_edges"], case["gt_vertices"], case["gt_edges"])
    for radius, ref in case["mesh_iou"].items():
        r = float(radius)
        assert edge_iou(*args, r, "mesh") == pytest.approx(ref, abs=1e-3)
        # the fast methods integrate the same solids: within 0.01 of the reference
        assert edge_iou(*args, r, "points") == pytest.approx(ref, abs=0.01)
        assert edge_iou(*args, r, "voxel") == pytest.approx(ref, abs=0.01)


def test_fast_methods_on_a_hip_house_against_mesh():
    v = np.array(
        [[0, 0, 0], [9, 0, 0], [9, 7, 0], [0, 7, 0], [0, 0, 4], [9, 0, 4], [9, 7, 4], [0, 7, 4], [3, 3.5, 6.5], [6, 3.5, 6.5]],
        dtype=float,
    )
    e = np.array(
        [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7),
         (4, 8), (7, 8), (5, 9), (6, 9), (8, 9)]
    )
    pred = v + np.random.default_rng(11).normal(0, 0.08, v.shape)
    for r in (0.5, 0.1):
        mesh = edge_iou(pred, e, v, e, r, "mesh")
        assert 0.05 < mesh < 0.95
        for method in ("voxel", "points"):
            assert edge_iou(pred, e, v, e, r, method) == pytest.approx(mesh, abs=0.01), (r, method)


def test_edge_prism_meshes_are_the_solids_of_the_mesh_iou():
    from semstruct.metrics.wireframe import edge_prism_meshes

    vertices = np.array([[0.0, 0.0, 0.0], [4.0, 0.0, 0.0], [4.0, 3.0, 0.0]])
    meshes = edge_prism_meshes(vertices, [[0, 1], [1, 2], [1, 0]], 0.5)
    assert len(meshes) == 2  # the reversed duplicate is one solid
    assert all(m.is_volume for m in meshes)
    # a 6-sided prism of circumradius r and length L: (3√3/2) r² L (axis-aligned edges keep M orthonormal)
    # measured on the triangle mesh (a primitive's own .volume is the analytic round cylinder's)
    volumes = sorted(trimesh.Trimesh(m.vertices, m.faces).volume for m in meshes)
    assert volumes == pytest.approx(sorted(1.5 * np.sqrt(3) * 0.25 * np.array([4.0, 3.0])))
    assert edge_prism_meshes(vertices, np.zeros((0, 2), int), 0.5) == []
