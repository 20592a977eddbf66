"""Tests of the wireframe metrics of §7.2.3 (semstruct.metrics.wireframe)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from semstruct.metrics.wireframe import (
    HSSResult,
    MetricSpec,
    corner_f1,
    corner_prf,
    edge_chamfer,
    edge_iou,
    edge_prf,
    hausdorff_distance,
    hss,
    sample_edges,
    segment_hausdorff_matrix,
    spectral_distance,
    standard_metrics,
    structured_ap,
    wed,
)
from semstruct.types.wireframe import Wireframe

CASES = json.loads((Path(__file__).parent / "data" / "s23dr_reference_cases.json").read_text())["cases"]

CUBE_V = np.array([[x, y, z] for x in (0.0, 1.0) for y in (0.0, 1.0) for z in (0.0, 1.0)])
CUBE_E = np.array([(i, j) for i in range(8) for j in range(i + 1, 8) if np.abs(CUBE_V[i] - CUBE_V[j]).sum() == 1])

# gable house: 8 m x 10 m footprint, 5 m walls, ridge at 8 m
HOUSE_V = np.array(
    [[0, 0, 0], [8, 0, 0], [8, 10, 0], [0, 10, 0], [0, 0, 5], [8, 0, 5], [8, 10, 5], [0, 10, 5], [4, 0, 8], [4, 10, 8]],
    dtype=float,
)
HOUSE_E = np.array(
    [(0, 1), (1, 2), (2, 3), (3, 0), (4, 5), (5, 6), (6, 7), (7, 4), (0, 4), (1, 5), (2, 6), (3, 7),
     (4, 8), (5, 8), (7, 9), (6, 9), (8, 9)]
)
EMPTY_V = np.zeros((0, 3))
EMPTY_E = np.zeros((0, 2), dtype=np.int64)


def _moved_house(seed: int, sigma: float) -> np.ndarray:
    return HOUSE_V + np.random.default_rng(seed).normal(0.0, sigma, HOUSE_V.shape)


def _permuted(vertices, edges, seed):
    """Same wireframe with vertices renumbered, edges shuffled and some reversed."""
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(vertices))
    inverse = np.argsort(perm)
    new_e = inverse[edges][rng.permutation(len(edges))]
    flip = rng.random(len(new_e)) < 0.5
    new_e[flip] = new_e[flip, ::-1]
    return vertices[perm], new_e


def _sym_metrics():
    return {
        "chamfer_nn": lambda a, b, c, d: edge_chamfer(a, b, c, d, assignment="nn"),
        "chamfer_mutual": lambda a, b, c, d: edge_chamfer(a, b, c, d, assignment="mutual"),
        "chamfer_hungarian": lambda a, b, c, d: edge_chamfer(a, b, c, d, assignment="hungarian", spacing=0.5),
        "spectral": spectral_distance,
        "hausdorff": hausdorff_distance,
        "iou_mesh": lambda a, b, c, d: edge_iou(a, b, c, d, 0.5, "mesh"),
        "iou_points": lambda a, b, c, d: edge_iou(a, b, c, d, 0.5, "points"),
        "iou_voxel": lambda a, b, c, d: edge_iou(a, b, c, d, 0.5, "voxel"),
    }


# ----------------------------------------------------------------------- identity


def test_identical_wireframes_are_perfect():
    v, e = HOUSE_V, HOUSE_E
    assert wed(v, e, v, e) == pytest.approx(0.0, abs=1e-12)
    assert wed(v, e, v, e, preregister=False) == 0.0
    assert corner_f1(v, v, 0.5) == 1.0
    assert edge_prf(v, e, v, e, 0.5) == (1.0, 1.0, 1.0)
    for kind in ("nn", "mutual", "hungarian"):
        assert edge_chamfer(v, e, v, e, assignment=kind, spacing=0.5) == 0.0
    assert spectral_distance(v, e, v, e) == pytest.approx(0.0, abs=1e-9)
    assert hausdorff_distance(v, e, v, e) == 0.0
    assert structured_ap(v, e, v, e, thresh=0.1) == 1.0
    for method in ("mesh", "voxel", "points"):
        assert edge_iou(v, e, v, e, 0.5, method) == pytest.approx(1.0, abs=1e-7)  # mesh booleans: ~1e-8
    assert hss(v, e, v, e) == HSSResult(1.0, 1.0, 1.0)  # clipped to [0, 1]


# ----------------------------------------------------------------------------- WED


def test_wed_cube_with_moved_vertex_pays_translation_only():
    moved = CUBE_V.copy()
    moved[5] += [0.1, -0.05, 0.2]
    shift = np.linalg.norm([0.1, -0.05, 0.2])
    assert wed(moved, CUBE_E, CUBE_V, CUBE_E, preregister=False, normalized=False) == pytest.approx(shift, rel=1e-12)
    assert wed(moved, CUBE_E, CUBE_V, CUBE_E, preregister=False) == pytest.approx(shift / 12, rel=1e-12)


def test_wed_missing_and_extra_edges():
    missing = CUBE_E[1:]
    assert wed(CUBE_V, missing, CUBE_V, CUBE_E, preregister=False) == pytest.approx(1 / 12, rel=1e-12)
    # a wrong face diagonal costs its length in the prediction
    extra = np.concatenate([CUBE_E, [(0, 3)]])
    assert wed(CUBE_V, extra, CUBE_V, CUBE_E, preregister=False) == pytest.approx(np.sqrt(2) / 12, rel=1e-12)


def test_wed_vertex_costs_scale_with_gt_diameter():
    # drop vertex 7 and its 3 edges: insert a vertex (0.5 diam) and 3 unit edges
    keep = np.arange(7)
    edges = CUBE_E[(CUBE_E < 7).all(axis=1)]
    diam = np.sqrt(3.0)
    expected = 0.5 * diam + 3.0
    got = wed(CUBE_V[keep], edges, CUBE_V, CUBE_E, preregister=False, normalized=False)
    assert got == pytest.approx(expected, rel=1e-12)
    # positive costs are absolute
    got = wed(CUBE_V[keep], edges, CUBE_V, CUBE_E, preregister=False, normalized=False, cv_ins=2.0)
    assert got == pytest.approx(2.0 + 3.0, rel=1e-12)


def test_wed_preregistration_removes_similarity_offsets():
    pred = HOUSE_V * 1.7 + [3.0, -2.0, 1.0]
    assert wed(pred, HOUSE_E, HOUSE_V, HOUSE_E) == pytest.approx(0.0, abs=1e-12)
    assert wed(pred, HOUSE_E, HOUSE_V, HOUSE_E, preregister=False) > 0.5


def test_wed_empty_prediction_inserts_everything():
    diam = np.sqrt(3.0)
    expected = (8 * 0.5 * diam + 12.0) / 12.0
    assert wed(EMPTY_V, EMPTY_E, CUBE_V, CUBE_E) == pytest.approx(expected, rel=1e-12)
    # vertices but no edges: translation 0, all edges inserted
    assert wed(CUBE_V, EMPTY_E, CUBE_V, CUBE_E, preregister=False) == pytest.approx(1.0, rel=1e-12)


def test_wed_needs_gt_edges_when_normalized():
    with pytest.raises(ValueError, match="GT wireframe with edges"):
        wed(CUBE_V, CUBE_E, CUBE_V, EMPTY_E)
    assert wed(CUBE_V, CUBE_E, CUBE_V, EMPTY_E, preregister=False, normalized=False) == pytest.approx(12.0)


def test_wed_self_loops_and_duplicates_cost_nothing():
    edges = np.concatenate([CUBE_E, [(2, 2), (1, 0)]])
    assert wed(CUBE_V, edges, CUBE_V, CUBE_E, preregister=False) == 0.0


# ------------------------------------------------------------------ corners, edges


def test_corner_prf_known_counts():
    gt = np.array([[0, 0, 0], [5, 0, 0], [0, 5, 0], [0, 0, 5], [5, 5, 5]], dtype=float)
    pred = np.array([[0.1, 0, 0], [5, 0.2, 0], [0, 5, 0.3], [9, 9, 9]], dtype=float)
    p, r, f = corner_prf(pred, gt, 0.25)
    assert (p, r) == (2 / 4, 2 / 5)
    assert f == pytest.approx(2 * 0.5 * 0.4 / 0.9)
    assert corner_prf(pred, gt, 0.35)[:2] == (3 / 4, 3 / 5)
    assert corner_f1(pred, gt, 0.35) == pytest.approx(2 * 0.75 * 0.6 / 1.35)
    assert corner_prf(EMPTY_V, gt, 1.0) == (0.0, 0.0, 0.0)
    assert corner_f1(pred, EMPTY_V, 1.0) == 0.0


def test_segment_hausdorff_is_exact():
    h = 0.37
    a = np.array([[[0, 0, 0], [1, 0, 0]]], dtype=float)
    assert segment_hausdorff_matrix(a, a + [0, h, 0])[0, 0] == pytest.approx(h)
    # a sub-segment: directed distance 0 one way, 0.5 (the uncovered end) the other way
    b = np.array([[[0, 0, 0], [0.5, 0, 0]]], dtype=float)
    assert segment_hausdorff_matrix(a, b)[0, 0] == pytest.approx(0.5)
    # crossing segments: max over the four endpoint-to-segment distances
    c = np.array([[[0.5, -1, 0], [0.5, 1, 0]]], dtype=float)
    assert segment_hausdorff_matrix(a, c)[0, 0] == pytest.approx(1.0)
    # reversed direction does not matter
    assert segment_hausdorff_matrix(a, a[:, ::-1])[0, 0] == 0.0


def test_edge_prf_counts_hausdorff_matches():
    pred_v = HOUSE_V.copy()
    pred_v[9] += [0, 0, 2.0]  # moves 3 edges by up to 2 m
    p, r, f = edge_prf(pred_v, HOUSE_E[:-2], HOUSE_V, HOUSE_E, 0.5)  # drop (6,9), (8,9)
    # 15 predicted edges, of which (7, 9) is moved by 2 m: 14 TP
    assert (p, r) == (14 / 15, 14 / 17)
    assert edge_prf(EMPTY_V, EMPTY_E, HOUSE_V, HOUSE_E, 0.5) == (0.0, 0.0, 0.0)
    assert edge_prf(HOUSE_V, EMPTY_E, HOUSE_V, HOUSE_E, 0.5) == (0.0, 0.0, 0.0)


# ---------------------------------------------------------------- sampled metrics


def test_sample_edges_includes_endpoints():
    pts = sample_edges(np.array([[0, 0, 0], [1, 0, 0]], float), np.array([[0, 1]]), 0.3)
    assert len(pts) == 5  # ceil(1 / 0.3) + 1
    np.testing.assert_allclose(pts[:, 0], [0, 0.25, 0.5, 0.75, 1.0])
    assert sample_edges(CUBE_V, EMPTY_E, 0.1).shape == (0, 3)


@pytest.mark.parametrize("assignment", ["nn", "mutual", "hungarian"])
def test_edge_chamfer_parallel_offset(assignment):
    h = 0.3
    v = np.array([[0, 0, 0], [2, 0, 0]], dtype=float)
    e = np.array([[0, 1]])
    assert edge_chamfer(v, e, v + [0, 0, h], e, assignment=assignment) == pytest.approx(h, rel=1e-12)


def test_edge_chamfer_assignments_differ_as_expected():
    # a short edge against a long one: nn averages both directions, hungarian must
    # match every point of the short side to distinct points
    v1 = np.array([[0, 0, 0], [1, 0, 0]], dtype=float)
    v2 = np.array([[0, 0, 0], [3, 0, 0]], dtype=float)
    e = np.array([[0, 1]])
    nn = edge_chamfer(v1, e, v2, e, spacing=0.5)
    # pred 3 points all on GT (0); GT points 0..3 step .5 at distances 0,0,0,.5,1,1.5,2
    assert nn == pytest.approx(0.5 * (0.0 + 5.0 / 7.0))
    assert edge_chamfer(v1, e, v2, e, assignment="hungarian", spacing=0.5) == pytest.approx(0.0)
    assert edge_chamfer(v1, e, v2, e, assignment="mutual", spacing=0.5) == pytest.approx(0.0)


def test_edge_chamfer_and_hausdorff_empty():
    for fn in (edge_chamfer, hausdorff_distance):
        assert fn(EMPTY_V, EMPTY_E, HOUSE_V, HOUSE_E) == np.inf
        assert fn(HOUSE_V, EMPTY_E, HOUSE_V, HOUSE_E) == np.inf
        assert fn(EMPTY_V, EMPTY_E, EMPTY_V, EMPTY_E) == 0.0


def test_edge_chamfer_hungarian_refuses_huge_matrices():
    v = np.array([[0, 0, 0], [1000, 0, 0]], dtype=float)
    with pytest.raises(ValueError, match="larger spacing"):
        edge_chamfer(v, [[0, 1]], v, [[0, 1]], assignment="hungarian", spacing=0.1)
    with pytest.raises(ValueError, match="assignment"):
        edge_chamfer(v, [[0, 1]], v, [[0, 1]], assignment="emd")


def test_hausdorff_parallel_segments():
    h = 0.42
    v = np.array([[0, 0, 0], [3, 0, 0]], dtype=float)
    e = np.array([[0, 1]])
    assert hausdorff_distance(v, e, v + [0, h, 0], e) == pytest.approx(h, rel=1e-12)
    # a missing edge is found by the samples of the other side
    assert hausdorff_distance(CUBE_V, CUBE_E[1:], CUBE_V, CUBE_E, spacing=0.05) == pytest.approx(0.5, abs=1e-12)


# ------------------------------------------------------------------------ spectral


def test_spectral_single_edges():
    a, b = 1.5, 4.0
    v = lambda length: np.array([[0, 0, 0], [length, 0, 0]], dtype=float)  # noqa: E731
    e = np.array([[0, 1]])
    # spectra {0, 2a} and {0, 2b}
    assert spectral_distance(v(a), e, v(b), e) == pytest.approx(abs(2 * a - 2 * b) / np.sqrt(2), rel=1e-12)


def test_spectral_unequal_sizes_and_empty():
    v = np.array([[0, 0, 0], [1, 0, 0]], dtype=float)
    e = np.array([[0, 1]])
    # {0} (empty wireframe convention) vs {0, 2}: half the mass moves by 2 -> sqrt(2)
    assert spectral_distance(EMPTY_V, EMPTY_E, v, e) == pytest.approx(np.sqrt(2.0), rel=1e-12)
    assert spectral_distance(EMPTY_V, EMPTY_E, EMPTY_V, EMPTY_E) == 0.0
    # path 0-1-2 with unit edges: L eigenvalues {0, 1, 3}; vs single unit edge {0, 2}
    v3 = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], dtype=float)
    e3 = np.array([[0, 1], [1, 2]])
    # quantile grid 1/3, 1/2, 2/3, 1: pieces (0,0), (1,0), (1,2), (3,2)
    expected = np.sqrt(1 / 3 * 0 + 1 / 6 * 1 + 1 / 6 * 1 + 1 / 3 * 1)
    assert spectral_distance(v3, e3, v, e) == pytest.approx(expected, rel=1e-12)


# ----------------------------------------------------------------------------- sAP


def test_structured_ap_known_curve():
    gt_v = np.array([[0, 0, 0], [1, 0, 0], [0, 5, 0], [1, 5, 0]], dtype=float)
    gt_e = np.array([[0, 1], [2, 3]])
    pred_v = np.array([[0, 0, 0], [1, 0, 0], [0, 5, 0], [1, 5, 0], [9, 9, 9]], dtype=float)
    pred_e = np.array([[1, 0], [0, 4], [3, 2]])  # TP, FP, TP (reversed edges match)
    # precision 1, 1/2, 2/3 at recall 1/2, 1/2, 1: AP = 1/2 * 1 + 1/2 * 2/3
    assert structured_ap(pred_v, pred_e, gt_v, gt_e, thresh=0.1) == pytest.approx(0.5 + 1 / 3)
    # scoring the FP last gives a perfect curve
    assert structured_ap(pred_v, pred_e, gt_v, gt_e, thresh=0.1, scores=[0.9, 0.1, 0.8]) == pytest.approx(1.0)
    # a duplicate of a matched edge is a false positive
    dup = np.array([[0, 1], [0, 1], [2, 3]])
    assert structured_ap(pred_v, dup, gt_v, gt_e, thresh=0.1) == pytest.approx(0.5 + 1 / 3)
    # sum of squared endpoint distances: 0.3 and 0.4 -> 0.5
    moved = gt_v + [[0, 0.3, 0], [0, 0.4, 0], [0, 0, 0], [0, 0, 0]]
    # below: the first edge is a FP, the second a TP at precision 1/2, recall 1/2
    assert structured_ap(moved, gt_e, gt_v, gt_e, thresh=0.49) == pytest.approx(0.25)
    assert structured_ap(moved, gt_e, gt_v, gt_e, thresh=0.51) == pytest.approx(1.0)
    assert structured_ap(EMPTY_V, EMPTY_E, gt_v, gt_e, thresh=1.0) == 0.0
    with pytest.raises(ValueError, match="scores"):
        structured_ap(pred_v, pred_e, gt_v, gt_e, thresh=0.1, scores=[1.0])


# ---------------------------------------------------------------------- invariances


@pytest.mark.parametrize("name", list(_sym_metrics()))
def test_symmetric_metrics(name):
    fn = _sym_metrics()[name]
    pred_v, pred_e = _moved_house(3, 0.3), HOUSE_E[:-3]
    ab = fn(pred_v, pred_e, HOUSE_V, HOUSE_E)
    ba = fn(HOUSE_V, HOUSE_E, pred_v, pred_e)
    # manifold3d booleans carry ~1e-8 relative noise
    assert ab == pytest.approx(ba, rel=1e-6 if name == "iou_mesh" else 1e-9, abs=1e-12)
    assert 0.0 < ab < np.inf


def test_invariance_under_renumbering():
    pred_v, pred_e = _moved_house(4, 0.2), np.concatenate([HOUSE_E[1:], [(0, 6)]])
    perm_v, perm_e = _permuted(pred_v, pred_e, 0)
    gperm_v, gperm_e = _permuted(HOUSE_V, HOUSE_E, 1)
    fns = {
        "wed": wed,
        "wed_raw": lambda a, b, c, d: wed(a, b, c, d, preregister=False, normalized=False),
        "corner": lambda a, b, c, d: corner_f1(a, c, 0.3),
        "edge_prf": lambda a, b, c, d: edge_prf(a, b, c, d, 0.3),
        **_sym_metrics(),
        "hss_points": lambda a, b, c, d: hss(a, b, c, d, iou_method="points"),
    }
    for name, fn in fns.items():
        ref = np.asarray(fn(pred_v, pred_e, HOUSE_V, HOUSE_E), dtype=float)
        got = np.asarray(fn(perm_v, perm_e, gperm_v, gperm_e), dtype=float)
        rtol = 1e-6 if name == "iou_mesh" else 1e-9  # manifold3d booleans: ~1e-8 noise
        np.testing.assert_allclose(got, ref, rtol=rtol, atol=1e-12, err_msg=name)


def test_structured_ap_invariant_under_renumbering_with_scores():
    pred_v, pred_e = _moved_house(5, 0.2), HOUSE_E
    scores = np.random.default_rng(0).random(len(pred_e))
    ref = structured_ap(pred_v, pred_e, HOUSE_V, HOUSE_E, thresh=0.4, scores=scores)
    perm = np.random.default_rng(1).permutation(len(pred_v))
    inverse = np.argsort(perm)
    order = np.random.default_rng(2).permutation(len(pred_e))
    got = structured_ap(pred_v[perm], inverse[pred_e][order][:, ::-1], HOUSE_V, HOUSE_E, thresh=0.4, scores=scores[order])
    assert got == pytest.approx(ref)
    assert 0.0 < ref < 1.0


# ---------------------------------------------------------- S23DR reference values


@pytest.mark.parametrize("case", CASES, ids=[c["name"] for c in CASES])
def test_against_s23dr_reference(case):
    args = (case["pred_vertices"], case["pred_edges"], case["gt_vertices"], case["gt_edges"])
    for key in ("wed", "wed_no_prereg_unnormalized"):
        rec = case[key]
        assert wed(*args, **rec["kwargs"]) == pytest.approx(rec["expected"], rel=1e-9)
        if not rec["diverges"]:
            assert rec["reference"] == pytest.approx(rec["expected"], rel=1e-12)
    assert corner_f1(case["pred_vertices"], case["gt_vertices"], case["corner_f1"]["thresh"]) == case["corner_f1"]["value"]


def test_reference_divergence_cases_match_hand_derived_values():
    # GT edges (1, 9) and (0, 8) predicted reversed: with sorted pairs all edges match,
    # so the raw WED is the translation cost alone (identity matching, small noise)
    cases = [c for c in CASES if c["name"].startswith("gable_reversed_high_index_edges")]
    assert cases
    for case in cases:
        pred, gt = np.array(case["pred_vertices"]), np.array(case["gt_vertices"])
        translation = np.linalg.norm(pred - gt, axis=1).sum()
        got = wed(pred, case["pred_edges"], gt, case["gt_edges"], preregister=False, normalized=False)
        assert got == pytest.approx(translation, rel=1e-12)
        assert case["wed_no_prereg_unnormalized"]["reference"] > translation + 1.0  # the bug


# -------------------------------------------------------------------------- HSS


def test_hss_harmonic_mean():
    pred = _moved_house(6, 0.2)
    res = hss(pred, HOUSE_E, HOUSE_V, HOUSE_E, vert_thresh=0.5, edge_thresh=0.5)
    assert isinstance(res, HSSResult)
    assert res.corner_f1 == corner_f1(pred, HOUSE_V, 0.5)
    assert res.edge_iou == pytest.approx(edge_iou(pred, HOUSE_E, HOUSE_V, HOUSE_E, 0.5, "mesh"))
    assert res.hss == pytest.approx(2 * res.corner_f1 * res.edge_iou / (res.corner_f1 + res.edge_iou))
    assert hss(EMPTY_V, EMPTY_E, HOUSE_V, HOUSE_E) == HSSResult(0.0, 0.0, 0.0)


# ------------------------------------------------------------------------ registry


def test_standard_metrics_registry():
    specs = standard_metrics()
    assert list(specs) == [
        "corner_f1", "edge_f1", "wed", "edge_chamfer_nn", "edge_chamfer_mutual", "edge_chamfer_hungarian",
        "spectral", "hausdorff", "sap", "edge_iou", "hss",
    ]
    gt = Wireframe(HOUSE_V, HOUSE_E)
    pred = Wireframe(_moved_house(7, 0.4), HOUSE_E)
    for name, spec in specs.items():
        assert isinstance(spec, MetricSpec) and spec.name == name and spec.description
        perfect, value = spec.fn(gt, gt), spec.fn(pred, gt)
        assert isinstance(value, float)
        if spec.higher_is_better:
            assert perfect == pytest.approx(1.0) and value < perfect, name
        else:
            assert perfect == pytest.approx(0.0, abs=1e-9) and value > perfect, name
    assert specs["edge_iou"].fn(pred, gt) == edge_iou(pred.vertices, pred.edges, HOUSE_V, HOUSE_E, 0.5, "points")
    with pytest.raises(ValueError, match="iou_method"):
        standard_metrics(iou_method="exact")


# ---------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    "vertices, edges, message",
    [
        (np.zeros((4, 2)), [[0, 1]], r"pred_vertices must have shape \(N, 3\)"),
        (np.zeros((4, 3)), [[0, 1, 2]], r"pred_edges must have shape \(M, 2\)"),
        (np.zeros((4, 3)), [[0, 4]], r"pred_edges indices must lie in \[0, 3\]"),
        (np.zeros((4, 3)), [[-1, 2]], r"pred_edges indices must lie in \[0, 3\]"),
        (np.zeros((4, 3)), [[0.5, 2]], "integer vertex indices"),
        (np.full((4, 3), np.nan), [[0, 1]], "pred_vertices must be finite"),
    ],
)
def test_input_validation(vertices, edges, message):
    for fn in (wed, edge_prf, spectral_distance, lambda a, b, c, d: edge_iou(a, b, c, d, 0.5)):
        args = (vertices, edges, HOUSE_V, HOUSE_E) if fn is not edge_prf else (vertices, edges, HOUSE_V, HOUSE_E, 0.5)
        with pytest.raises(ValueError, match=message):
            fn(*args)


def test_every_function_accepts_empty_predictions():
    for v, e in ((EMPTY_V, EMPTY_E), (HOUSE_V, EMPTY_E), ([], [])):
        values = [
            wed(v, e, HOUSE_V, HOUSE_E),
            corner_f1(v, HOUSE_V, 0.5),
            *edge_prf(v, e, HOUSE_V, HOUSE_E, 0.5),
            *(edge_chamfer(v, e, HOUSE_V, HOUSE_E, assignment=k) for k in ("nn", "mutual", "hungarian")),
            spectral_distance(v, e, HOUSE_V, HOUSE_E),
            hausdorff_distance(v, e, HOUSE_V, HOUSE_E),
            structured_ap(v, e, HOUSE_V, HOUSE_E, thresh=0.5),
            *(edge_iou(v, e, HOUSE_V, HOUSE_E, 0.5, m) for m in ("mesh", "voxel", "points")),
            *hss(v, e, HOUSE_V, HOUSE_E),
        ]
        assert all(isinstance(x, float) and not np.isnan(x) for x in values)
        assert edge_prf(v, e, HOUSE_V, HOUSE_E, 0.5) == (0.0, 0.0, 0.0)
        assert edge_iou(v, e, HOUSE_V, HOUSE_E, 0.5, "points") == 0.0


def test_matched_pred_edges_flags_each_given_row():
    from semstruct.metrics.wireframe import matched_pred_edges

    gt_v = np.array([[0.0, 0, 0], [10, 0, 0]])
    pred_v = np.array([[0.0, 0.2, 0], [10, 0.2, 0], [5, 5, 0]])
    flags = matched_pred_edges(pred_v, [[0, 1], [1, 0], [0, 2]], gt_v, [[0, 1]], 0.5)
    assert flags.tolist() == [True, True, False]
    assert matched_pred_edges(pred_v, [[0, 1]], gt_v, [[0, 1]], 0.1).tolist() == [False]
    assert matched_pred_edges(pred_v, np.zeros((0, 2), int), gt_v, [[0, 1]], 0.5).shape == (0,)
