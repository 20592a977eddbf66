import numpy as np
import pytest

from semstruct.geometry.planes import (
    canonical_plane,
    fit_plane_lstsq,
    plane_from_points,
    planes_from_labels,
    point_plane_distance,
)


def _plane_points(rng, normal, d, n, noise):
    """``n`` points on ``normal · x = d`` (unit normal) with Gaussian noise along it."""
    normal = np.asarray(normal, float) / np.linalg.norm(normal)
    u = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    u /= np.linalg.norm(u)
    v = np.cross(normal, u)
    ab = rng.uniform(-1.0, 1.0, (n, 2))
    return d * normal + ab[:, :1] * u + ab[:, 1:] * v + rng.normal(0.0, noise, (n, 1)) * normal


def test_canonical_plane_flips_to_non_negative_offset():
    np.testing.assert_allclose(canonical_plane([0, 0, -2], -4), [0, 0, 1, 2])
    np.testing.assert_allclose(canonical_plane([0, 3, 4], -10), [0, -0.6, -0.8, 2])


def test_canonical_plane_through_origin_has_first_nonzero_component_positive():
    np.testing.assert_allclose(canonical_plane([0, -1, 1], 0.0), [0, np.sqrt(0.5), -np.sqrt(0.5), 0])
    plane = canonical_plane([0, -1, 1], 0.0)
    assert not np.signbit(plane[plane == 0]).any()  # no negative zeros
    assert canonical_plane([0, 0, -1], 0.0).tolist() == [0, 0, 1, 0]
    assert not np.signbit(canonical_plane([0, 0, -1], -0.0)[3])


def test_canonical_plane_rejects_zero_normal():
    with pytest.raises(ValueError, match="non-zero"):
        canonical_plane([0, 0, 0], 1.0)


def test_plane_from_points_and_degenerate_triples():
    plane = plane_from_points([0, 0, 2], [1, 0, 2], [0, 1, 2])
    np.testing.assert_allclose(plane, [0, 0, 1, 2])
    assert plane_from_points([0, 0, 0], [1, 1, 1], [2, 2, 2]) is None
    assert plane_from_points([1, 2, 3], [1, 2, 3], [0, 1, 0]) is None


def test_point_plane_distance_is_signed():
    plane = canonical_plane([0, 0, 2], 2.0)  # z = 1
    pts = np.array([[0, 0, 1], [5, -3, 3], [0, 0, -1.5]])
    np.testing.assert_allclose(point_plane_distance(pts, plane), [0.0, 2.0, -2.5])
    # x + y = 1 at distance 1/sqrt(2) from the origin
    plane = canonical_plane([1, 1, 0], 1.0)
    np.testing.assert_allclose(point_plane_distance(np.array([[0.0, 0.0, 7.0]]), plane), [-np.sqrt(0.5)])


def test_fit_plane_lstsq_recovers_noisy_plane():
    rng = np.random.default_rng(0)
    truth = canonical_plane([0.3, -0.5, 0.8], 1.7)
    pts = _plane_points(rng, truth[:3], truth[3], 2000, noise=0.002)
    plane = fit_plane_lstsq(pts)
    np.testing.assert_allclose(plane, truth, atol=1e-3)
    assert plane[3] >= 0 and np.isclose(np.linalg.norm(plane[:3]), 1.0)


def test_fit_plane_lstsq_matches_eq_7_6_form():
    """Eq. (7.4) writes a x + b y + c z + d' = 0: with d' = -d the residuals vanish."""
    rng = np.random.default_rng(1)
    pts = _plane_points(rng, [1, 2, 2], 3.0, 50, noise=0.0)
    a, b, c, d = fit_plane_lstsq(pts)
    np.testing.assert_allclose(pts @ [a, b, c] + (-d), 0.0, atol=1e-12)


def test_fit_plane_lstsq_weights_ignore_zero_weight_outliers():
    rng = np.random.default_rng(2)
    pts = np.vstack([_plane_points(rng, [0, 0, 1], 1.0, 100, noise=0.0), [[0, 0, 50.0]]])
    w = np.r_[np.ones(100), 0.0]
    np.testing.assert_allclose(fit_plane_lstsq(pts, w), [0, 0, 1, 1], atol=1e-12)
    assert abs(fit_plane_lstsq(pts)[3] - 1.0) > 0.1


def test_fit_plane_lstsq_validates_inputs():
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        fit_plane_lstsq(np.zeros((5, 2)))
    with pytest.raises(ValueError, match="at least 3"):
        fit_plane_lstsq(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="finite"):
        fit_plane_lstsq(np.array([[0, 0, 0], [1, 0, 0], [0, np.nan, 0]]))
    with pytest.raises(ValueError, match="collinear"):
        fit_plane_lstsq(np.outer(np.arange(5.0), [1, 1, 0]))
    with pytest.raises(ValueError, match="weights"):
        fit_plane_lstsq(np.eye(3), weights=np.array([1.0, -1.0, 1.0]))


def test_planes_from_labels_refits_each_label():
    rng = np.random.default_rng(3)
    floor = _plane_points(rng, [0, 0, 1], 0.0, 60, noise=0.001)
    wall = _plane_points(rng, [1, 0, 0], 2.0, 60, noise=0.001)
    pts = np.vstack([floor, wall, [[9, 9, 9], [8, 8, 8]]])
    labels = np.r_[np.full(60, 2), np.full(60, 1), 0, 3]
    planes = planes_from_labels(pts, labels)
    assert planes.shape == (3, 4)
    np.testing.assert_allclose(planes[0], [1, 0, 0, 2], atol=2e-3)
    np.testing.assert_allclose(planes[1], [0, 0, 1, 0], atol=2e-3)
    assert np.isnan(planes[2]).all()  # a single point has no plane
    assert planes_from_labels(pts, np.zeros(len(pts), int)).shape == (0, 4)
