import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components
from scipy.spatial import ConvexHull

from semstruct.data.synth.buildings import ROOF_TYPES, random_building, random_scene
from semstruct.types.wireframe import Wireframe, canonical_edges

SEEDS = range(12)


def components(wf: Wireframe) -> tuple[int, np.ndarray]:
    adjacency = coo_matrix((np.ones(wf.n_edges), (wf.edges[:, 0], wf.edges[:, 1])), shape=(wf.n_vertices,) * 2)
    return connected_components(adjacency, directed=False)


def n_components(wf: Wireframe) -> int:
    return components(wf)[0]


def min_vertex_distance(wf: Wireframe) -> float:
    d = np.linalg.norm(wf.vertices[:, None] - wf.vertices[None], axis=-1)
    d[np.diag_indices_from(d)] = np.inf
    return float(d.min())


@pytest.mark.parametrize("roof", ROOF_TYPES)
@pytest.mark.parametrize("seed", SEEDS)
def test_building_is_a_valid_house(roof, seed):
    wf = random_building(np.random.default_rng(seed), roof)
    assert 10 <= wf.n_vertices <= 26
    assert 15 <= wf.n_edges <= 40
    assert min_vertex_distance(wf) > 0.1
    assert len(canonical_edges(wf.edges)) == wf.n_edges
    assert n_components(wf) == 1
    assert wf.vertices[:, 2].min() >= 0.0
    assert np.isclose(wf.vertices[:, 2].min(), 0.0)  # stands on the ground
    assert (wf.edge_lengths() > 0.1).all()
    extent = np.ptp(wf.vertices[:, :2], axis=0)
    assert 6.0 <= np.linalg.norm(extent) <= 2 * 20.0 * np.sqrt(2)


@pytest.mark.parametrize("roof", ROOF_TYPES)
def test_roof_shapes(roof):
    wf = random_building(np.random.default_rng(7), roof)
    z = wf.vertices[:, 2]
    ground = np.isclose(z, 0.0)
    levels = np.unique(np.round(z[~ground], 6))
    if roof == "flat":
        assert len(levels) <= 2  # roof ring and, with a parapet, its top
    elif roof in ("gable", "hip"):
        assert wf.n_vertices == 10 and len(levels) == 2  # eave and ridge
        ridge = np.flatnonzero(np.isclose(z, z.max()))
        ridge_length = np.linalg.norm(np.subtract(*wf.vertices[ridge]))
        eave = wf.vertices[np.isclose(z, levels[0])]
        body_length = max(np.linalg.norm(a - b) for a in eave for b in eave)
        if roof == "hip":
            assert ridge_length < body_length / np.sqrt(2)
    else:
        assert len(levels) >= 3  # eave, two ridge heights (or dormer levels)


def test_all_roof_types_and_deterministic():
    a = random_building(np.random.default_rng(3))
    b = random_building(np.random.default_rng(3))
    np.testing.assert_array_equal(a.vertices, b.vertices)
    np.testing.assert_array_equal(a.edges, b.edges)
    sizes = {random_building(np.random.default_rng(s)).n_edges for s in range(40)}
    assert len(sizes) >= 4  # roof=None draws several types


def test_yaw_and_translation_vary():
    houses = [random_building(np.random.default_rng(s), "gable") for s in range(10)]
    centres = np.array([h.vertices[:, :2].mean(axis=0) for h in houses])
    assert len(np.unique(np.round(centres, 3), axis=0)) == 10
    assert np.abs(centres).max() <= 50.0 + 1e-9
    # direction of the ridge (the two highest vertices) gives the yaw modulo pi
    yaws = []
    for h in houses:
        top = h.vertices[np.argsort(h.vertices[:, 2])[-2:]]
        d = top[1] - top[0]
        yaws.append(np.arctan2(d[1], d[0]) % np.pi)
    assert np.ptp(yaws) > 0.5


def test_invalid_roof_lists_allowed_names():
    with pytest.raises(ValueError, match="gable.*hip.*flat.*l_shaped.*dormer"):
        random_building(np.random.default_rng(0), "mansard")


@pytest.mark.parametrize("target", [1, 200, 500])
def test_scene(target):
    scene = random_scene(np.random.default_rng(target), n_edges_target=target)
    assert scene.n_edges >= target
    assert len(canonical_edges(scene.edges)) == scene.n_edges
    assert scene.vertices[:, 2].min() >= 0.0
    assert min_vertex_distance(scene) > 0.1
    # one component per house, and no two houses' footprint hulls overlap
    n, labels = components(scene)
    hulls = [hull_polygon(scene.vertices[labels == k, :2]) for k in range(n)]
    for k in range(n):
        for m in range(k + 1, n):
            assert hulls_disjoint(hulls[k], hulls[m])
    if target > 1:
        assert n >= 2


def hull_polygon(points: np.ndarray) -> np.ndarray:
    return points[ConvexHull(points).vertices]


def hulls_disjoint(p: np.ndarray, q: np.ndarray) -> bool:
    """Separating-axis test for two convex polygons (K, 2)."""
    for poly in (p, q):
        d = np.roll(poly, -1, axis=0) - poly
        for axis in np.stack([-d[:, 1], d[:, 0]], axis=1):
            a, b = p @ axis, q @ axis
            if a.max() < b.min() or b.max() < a.min():
                return True
    return False


def test_hulls_disjoint_helper():
    square = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float)
    assert hulls_disjoint(square, square + 1.5)
    assert not hulls_disjoint(square, square + 0.5)


def test_scene_rejects_bad_target():
    with pytest.raises(ValueError, match="n_edges_target"):
        random_scene(np.random.default_rng(0), 0)
