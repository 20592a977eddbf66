import numpy as np
import pytest
from planarnerf_settings import FITTER

from semstruct.geometry.planes import fit_plane_lstsq
from semstruct.methods.planarnerf.memory_bank import (
    SIMILARITIES,
    PlaneMemoryBank,
    corrected_distance,
    points_to_plane_distance,
    raw_distance,
)
from semstruct.methods.planarnerf.plane_fitting import lightweight_plane_fit


def _patch(plane, center, half=1.0, n=25, noise=0.0, rng=None):
    """``n`` points of a square patch (half-size ``half``) of ``plane`` around ``center``'s foot."""
    plane = np.asarray(plane, float)
    normal = plane[:3] / np.linalg.norm(plane[:3])
    center = np.asarray(center, float)
    foot = center - (center @ normal - plane[3] / np.linalg.norm(plane[:3])) * normal
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    g = np.linspace(-half, half, int(round(np.sqrt(n))))
    a, b = (x.ravel() for x in np.meshgrid(g, g))
    pts = foot + a[:, None] * u + b[:, None] * v
    if noise:
        pts = pts + rng.normal(0.0, noise, (len(pts), 1)) * normal
    return pts


def _tilted(theta, d):
    """Plane with normal (0, sin θ, cos θ) and offset ``d``."""
    return np.array([0.0, np.sin(theta), np.cos(theta), d])


def _bank_with(planes, similarity, tau_dist=1.0, psi=0.9):
    bank = PlaneMemoryBank(similarity=similarity, tau_dist=tau_dist, psi=psi)
    bank.planes = np.array(planes, float)
    bank.counts = np.ones(len(bank.planes), dtype=np.int64)
    return bank


# --- similarity measures ------------------------------------------------------------


def test_negated_copy_is_the_same_plane_except_for_raw():
    p = np.array([0.0, 0.6, 0.8, 2.0])
    pts = _patch(p, [0, 0, 0])
    np.testing.assert_allclose(raw_distance(p, -p[None]), [2 * np.sqrt(5.0)])
    np.testing.assert_allclose(corrected_distance(p, -p[None]), [0.0], atol=1e-12)
    np.testing.assert_allclose(corrected_distance(-p, p[None]), [0.0], atol=1e-12)
    np.testing.assert_allclose(points_to_plane_distance(pts, -p[None]), [0.0], atol=1e-12)


def test_negated_plane_through_origin_is_the_same_plane_for_corrected():
    np.testing.assert_allclose(corrected_distance([0, 0, 1, 0], np.array([[0, 0, -1, 0.0]])), [0.0])


def test_parallel_planes_differ_by_the_offset():
    p, q = np.array([0, 0, 1, 1.0]), np.array([[0, 0, 1, 1.3]])
    pts = _patch(p, [0, 0, 0])
    np.testing.assert_allclose(raw_distance(p, q), [0.3])
    np.testing.assert_allclose(corrected_distance(p, q), [0.3])
    np.testing.assert_allclose(points_to_plane_distance(pts, q), [0.3])


def test_perpendicular_planes():
    p, q = np.array([0, 0, 1, 1.0]), np.array([[1, 0, 0, 1.0]])
    pts = np.array([[x, 0.0, 1.0] for x in (-1.0, 0.0, 1.0, 2.0)])
    np.testing.assert_allclose(raw_distance(p, q), [np.sqrt(2.0)])
    np.testing.assert_allclose(corrected_distance(p, q), [1.0])  # 1 − cos 90° + |1 − 1|
    np.testing.assert_allclose(points_to_plane_distance(pts, q), [1.0])  # mean |x − 1|


def test_similarities_are_vectorised_over_the_bank_and_scale_free_where_the_equation_is():
    p = np.array([0, 0, 1, 1.0])
    bank = np.array([[0, 0, 1, 1.3], [1, 0, 0, 1.0], [0, 0, -1, -1.0], [0, 0, 2, 2.0]])
    pts = _patch(p, [0, 0, 0])
    assert raw_distance(p, bank).shape == (4,)
    np.testing.assert_allclose(corrected_distance(p, bank[:3]), [0.3, 1.0, 0.0], atol=1e-12)
    # Eq. (3.8) divides by ‖n₁‖: (0, 0, 2, 2) is the plane z = 1.
    np.testing.assert_allclose(points_to_plane_distance(pts, bank), [0.3, 1.0, 0.0, 0.0], atol=1e-12)


def test_similarity_inputs_are_validated():
    with pytest.raises(ValueError, match="p_new"):
        raw_distance([0, 0, 1], np.zeros((1, 4)) + 1)
    with pytest.raises(ValueError, match="bank"):
        corrected_distance([0, 0, 1, 1], [0, 0, 1, 1])
    with pytest.raises(ValueError, match="points_new"):
        points_to_plane_distance(np.zeros((0, 3)), np.array([[0, 0, 1, 1.0]]))


# --- the bank ----------------------------------------------------------------------


def test_first_update_adds_every_distinct_plane_canonically():
    bank = PlaneMemoryBank()
    planes = np.array([[0, 0, -1, -1.0], [1, 0, 0, 2.0]])
    labels = bank.update(planes, [_patch(p, [0, 0, 0]) for p in planes])
    assert labels.tolist() == [1, 2] and labels.dtype == np.int64
    np.testing.assert_allclose(bank.planes, [[0, 0, 1, 1], [1, 0, 0, 2]])
    assert bank.counts.tolist() == [1, 1] and len(bank) == 2


def test_ema_weights_the_new_plane_by_psi():
    bank = PlaneMemoryBank(psi=0.9)
    bank.update(np.array([[0, 0, 1, 1.0]]), [_patch([0, 0, 1, 1.0], [0, 0, 0])])
    new = np.array([0, 0, 1, 1.05])
    assert bank.update(new[None], [_patch(new, [0, 0, 0])]).tolist() == [1]
    np.testing.assert_allclose(bank.planes, [[0, 0, 1, 0.9 * 1.05 + 0.1 * 1.0]])  # Eq. (3.9)
    assert bank.counts.tolist() == [2]


def test_psi_one_replaces_and_a_negated_match_keeps_the_offset_non_negative():
    bank = _bank_with([[0, 0, 1, 1.0]], "corrected", tau_dist=0.1, psi=1.0)
    assert bank.update(np.array([[0, 0, -1, -1.02]])).tolist() == [1]
    np.testing.assert_allclose(bank.planes, [[0, 0, 1, 1.02]])


def test_new_plane_sign_is_aligned_to_the_bank_plane_near_the_origin():
    # z = 0.01 in the bank; z = −0.01 arrives canonically as (0, 0, −1, 0.01): averaging
    # without aligning the normals would cancel them.
    bank = _bank_with([[0, 0, 1, 0.01]], "points_to_plane", tau_dist=0.1, psi=0.5)
    new = np.array([0, 0, -1, 0.01])
    assert bank.update(new[None], [_patch(new, [0, 0, 0])]).tolist() == [1]
    np.testing.assert_allclose(bank.planes, [[0, 0, 1, 0.0]], atol=1e-12)


def test_repeated_noisy_plane_converges_and_keeps_its_id():
    rng = np.random.default_rng(0)
    truth = np.array([0.6, 0.0, 0.8, 2.0])
    bank = PlaneMemoryBank(psi=0.2)
    errors = []
    for _ in range(40):
        pts = _patch(truth, rng.uniform(-1, 1, 3), half=0.5, n=16, noise=0.01, rng=rng)
        est = fit_plane_lstsq(pts)
        errors.append(np.linalg.norm(est - truth))
        assert bank.update(est[None], [pts]).tolist() == [1]
    assert bank.counts.tolist() == [40]
    assert np.linalg.norm(bank.planes[0] - truth) < 0.5 * np.median(errors)


def test_distinct_plane_gets_a_new_id_and_ids_are_stable():
    a, b, c = np.array([0, 0, 1, 1.0]), np.array([1, 0, 0, 2.0]), np.array([0, 0, 1, 1.5])
    bank = PlaneMemoryBank()
    assert bank.update(np.stack([a, b]), [_patch(a, [0, 0, 0]), _patch(b, [0, 0, 0])]).tolist() == [1, 2]
    b2, a2 = b + [0, 0, 0, 0.02], a + [0, 0, 0, -0.03]
    new = np.stack([b2, c, a2])
    labels = bank.update(new, [_patch(p, [0, 0, 0]) for p in new])
    assert labels.tolist() == [2, 3, 1]  # c is parallel to a but 0.5 away: a new plane
    assert bank.counts.tolist() == [2, 2, 1]
    np.testing.assert_allclose(bank.planes[2], c)
    assert bank.update(c[None], [_patch(c, [0, 0, 0])]).tolist() == [3]


def test_two_new_planes_matching_one_bank_plane_share_its_label():
    bank = PlaneMemoryBank(psi=0.5)
    a = np.array([0, 0, 1, 1.0])
    bank.update(a[None], [_patch(a, [0, 0, 0])])
    # Two fragments of one wall, as the fitter's ε_cluster connectivity may return them.
    f1, f2 = a + [0, 0, 0, 0.02], a + [0, 0, 0, 0.04]
    labels = bank.update(np.stack([f1, f2]), [_patch(f1, [-3, 0, 0]), _patch(f2, [3, 0, 0])])
    assert labels.tolist() == [1, 1] and bank.counts.tolist() == [3]
    np.testing.assert_allclose(bank.planes[0, 3], 0.5 * 1.04 + 0.5 * (0.5 * 1.02 + 0.5 * 1.0))


def test_similar_new_planes_of_one_update_get_one_new_label():
    a, a2 = np.array([0, 0, 1, 1.0]), np.array([0, 0, 1, 1.03])
    labels = PlaneMemoryBank().update(np.stack([a, a2]), [_patch(a, [0, 0, 0]), _patch(a2, [0, 0, 0])])
    assert labels.tolist() == [1, 1]


def test_offsets_stay_non_negative_and_normals_unit():
    rng = np.random.default_rng(1)
    for similarity in SIMILARITIES:
        bank = PlaneMemoryBank(similarity=similarity, tau_dist=0.3, psi=0.7)
        for _ in range(10):
            n = rng.normal(size=(3, 3))
            planes = np.column_stack([n / np.linalg.norm(n, axis=1, keepdims=True), rng.uniform(-0.3, 0.3, 3)])
            bank.update(planes, [_patch(p, rng.uniform(-1, 1, 3), n=9) for p in planes])
            assert np.all(bank.planes[:, 3] >= 0)
            np.testing.assert_allclose(np.linalg.norm(bank.planes[:, :3], axis=1), 1.0)


def test_raw_and_points_to_plane_choose_differently_from_corrected():
    # New plane z = 1 seen on a patch at y ∈ [2, 3]. A: tilted 0.2 rad, same offset;
    # B: parallel, 0.1 away. Eq. (3.7) squares the tilt (1 − cos 0.2 ≈ 0.02 < 0.1), raw
    # does not (‖Δn‖ ≈ 0.2 > 0.1), and Eq. (3.8) sees the tilt's lever arm (≈ 0.48 > 0.1).
    new = np.array([0, 0, 1, 1.0])
    pts = _patch(new, [0, 2.5, 0], half=0.5)
    bank_planes = [_tilted(0.2, 1.0), [0, 0, 1, 1.1]]
    choice = {s: int(_bank_with(bank_planes, s).update(new[None], [pts])[0]) for s in SIMILARITIES}
    assert choice == {"raw": 2, "corrected": 1, "points_to_plane": 2}


def test_raw_chooses_differently_from_corrected_and_points_to_plane():
    # New plane z = 1 on a small patch at the origin's foot. A: parallel, 0.3 away;
    # B: tilted 0.4 rad through the patch centre. Raw: A 0.3 < B 0.41; Eq. (3.7): B 0.16 <
    # A 0.3; Eq. (3.8): B ≈ 0.02 < A 0.3.
    new = np.array([0, 0, 1, 1.0])
    pts = _patch(new, [0, 0, 0], half=0.1)
    bank_planes = [[0, 0, 1, 1.3], _tilted(0.4, np.cos(0.4))]
    choice = {s: int(_bank_with(bank_planes, s).update(new[None], [pts])[0]) for s in SIMILARITIES}
    assert choice == {"raw": 1, "corrected": 2, "points_to_plane": 2}


def test_match_needs_distance_strictly_below_tau():
    bank = _bank_with([[0, 0, 1, 1.0]], "raw", tau_dist=0.25)
    assert bank.update(np.array([[0, 0, 1, 1.25]])).tolist() == [2]
    assert bank.update(np.array([[0, 0, 1, 0.8]])).tolist() == [1]


def test_empty_update_returns_no_labels():
    bank = PlaneMemoryBank()
    assert bank.update(np.zeros((0, 4)), []).shape == (0,)
    assert len(bank) == 0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"similarity": "cosine"}, "similarity.*'cosine'"),
        ({"tau_dist": 0.0}, "tau_dist.*0.0"),
        ({"tau_dist": -0.1}, r"tau_dist.*-0\.1"),
        ({"tau_dist": float("nan")}, "tau_dist.*nan"),
        ({"psi": 0.0}, r"psi must be in \(0, 1\], got 0.0"),
        ({"psi": 1.5}, "psi.*1.5"),
        ({"psi": -0.2}, r"psi.*-0\.2"),
    ],
)
def test_constructor_names_the_bad_value(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PlaneMemoryBank(**kwargs)


def test_update_validates_its_inputs():
    bank = PlaneMemoryBank()
    planes = np.array([[0, 0, 1, 1.0]])
    with pytest.raises(ValueError, match="needs the new planes' points"):
        bank.update(planes)
    with pytest.raises(ValueError, match="one array per plane"):
        bank.update(planes, [])
    with pytest.raises(ValueError, match=r"points\[0\]"):
        bank.update(planes, [np.zeros((4, 2))])
    with pytest.raises(ValueError, match="planes"):
        bank.update(np.array([[0, 0, 0, 1.0]]), [np.zeros((1, 3))])


def test_label_points_maps_fit_labels_through_bank_labels():
    out = PlaneMemoryBank.label_points(np.array([0, 2, 1, 2, 0]), np.array([5, 3]))
    assert out.tolist() == [0, 3, 5, 3, 0]
    with pytest.raises(ValueError, match="0..2"):
        PlaneMemoryBank.label_points(np.array([3]), np.array([5, 3]))


def test_bank_gives_fitter_planes_consistent_labels_across_frames():
    # Three faces of a box corner, sampled twice; the fitter's indices are per call, the
    # bank's labels must agree with the ground truth across both calls.
    rng = np.random.default_rng(2)
    gt = np.array([[1, 0, 0, 1.0], [0, 1, 0, 1.0], [0, 0, 1, 0.5]])
    bank = PlaneMemoryBank()
    per_frame = []
    for seed in (0, 1):
        pts, nrm, gt_lab = [], [], []
        for k, p in enumerate(gt):
            q = rng.uniform(1.0, 2.0, (60, 3))
            q[:, k] = p[3]
            pts.append(q + rng.normal(0, 0.002, q.shape))
            nrm.append(np.tile(p[:3], (60, 1)))
            gt_lab.append(np.full(60, k))
        pts, nrm, gt_lab = np.concatenate(pts), np.concatenate(nrm), np.concatenate(gt_lab)
        planes, fit_labels = lightweight_plane_fit(pts, nrm, seed, FITTER)
        labels = bank.update_from_fit(pts, planes, fit_labels)
        per_frame.append([np.bincount(labels[gt_lab == k]).argmax() for k in range(3)])
    assert per_frame[0] == per_frame[1]
    assert sorted(per_frame[0]) == [1, 2, 3] and len(bank) == 3
