import numpy as np
import pytest
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from semstruct.data.synth.rooms import ROOM_SHAPES, canonical_planes, inside_outline, random_room
from semstruct.data.synth.trajectories import _wall_distance
from semstruct.render.textures import MATERIAL_IDS, MATERIALS, procedural_color, value_noise
from semstruct.types.plane_scene import PlaneScene

CASES = [(seed, shape) for seed in range(4) for shape in ROOM_SHAPES]


@pytest.fixture(scope="module")
def rooms() -> dict:
    return {(seed, shape): random_room(np.random.default_rng(seed), shape=shape) for seed, shape in CASES}


def face_plane_residual(scene: PlaneScene) -> np.ndarray:
    ids = scene.face_plane_ids
    tri = scene.mesh.vertices[scene.mesh.faces[ids > 0]]
    plane = scene.planes[ids[ids > 0] - 1]
    return np.einsum("fvi,fi->fv", tri, plane[:, :3]) - plane[:, 3:]


@pytest.mark.parametrize("case", CASES)
def test_planes_follow_the_convention(rooms, case):
    planes = rooms[case].planes
    assert planes.dtype == np.float64 and planes.shape[1] == 4
    np.testing.assert_allclose(np.linalg.norm(planes[:, :3], axis=1), 1.0, atol=1e-12)
    assert (planes[:, 3] >= 0).all()
    through_origin = planes[planes[:, 3] == 0, :3]
    first = through_origin[np.arange(len(through_origin)), np.argmax(np.abs(through_origin) > 1e-12, axis=1)]
    assert (first > 0).all()


@pytest.mark.parametrize("case", CASES)
def test_planar_faces_lie_on_their_plane_and_ids_are_contiguous(rooms, case):
    scene = rooms[case]
    assert np.abs(face_plane_residual(scene)).max() < 1e-6
    ids = scene.face_plane_ids
    assert ids.dtype == np.int32 and ids.shape == (len(scene.mesh.faces),)
    np.testing.assert_array_equal(np.unique(ids[ids > 0]), np.arange(1, len(scene.planes) + 1))
    assert (ids == 0).any(), "clutter=True gives non-planar faces"
    assert scene.face_material.dtype == np.int32
    assert 0 <= scene.face_material.min() and scene.face_material.max() < len(MATERIALS)
    assert 2_000 <= len(scene.mesh.faces) <= 20_000


@pytest.mark.parametrize("case", CASES)
def test_room_shell_floor_ceiling_and_walls(rooms, case):
    scene = rooms[case]
    _, shape = case
    z = scene.mesh.vertices[scene.mesh.faces][:, :, 2]
    materials = scene.face_material
    floor_ids = np.unique(scene.face_plane_ids[materials == MATERIAL_IDS["floor_planks"]])
    ceiling_ids = np.unique(scene.face_plane_ids[materials == MATERIAL_IDS["ceiling_white"]])
    assert len(floor_ids) == 1 and len(ceiling_ids) == 1
    np.testing.assert_allclose(scene.planes[floor_ids[0] - 1], [0, 0, 1, 0])
    np.testing.assert_allclose(scene.planes[ceiling_ids[0] - 1], [0, 0, 1, scene.height])
    assert 2.5 <= scene.height <= 3.0
    wall_ids = np.unique(scene.face_plane_ids[materials == MATERIAL_IDS["wall_plaster"]])
    assert len(wall_ids) == len(scene.footprint) == (4 if shape == "rect" else 6)
    sides = np.ptp(scene.footprint, axis=0)
    assert (sides >= 3.0).all() and (sides <= 8.0).all()
    assert z.min() >= 0 and z.max() <= scene.height + 1e-12


@pytest.mark.parametrize("case", CASES)
def test_furniture_inside_the_room_and_apart(rooms, case):
    scene = rooms[case]
    xy = scene.mesh.vertices[:, :2]
    on_boundary = _wall_distance(xy, scene.footprint) < 1e-9
    assert (inside_outline(xy, scene.footprint) | on_boundary).all()
    boxes = scene.obstacles
    assert len(boxes) >= 2
    for i in range(len(boxes)):
        for j in range(i + 1, len(boxes)):
            a, b = boxes[i], boxes[j]
            overlap = min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])
            assert not overlap, (a, b)
    corners = np.concatenate([boxes[:, [0, 1]], boxes[:, [2, 3]], boxes[:, [0, 3]], boxes[:, [2, 1]]])
    assert (inside_outline(corners, scene.footprint) | (_wall_distance(corners, scene.footprint) < 1e-9)).all()


def test_random_room_is_deterministic_per_seed():
    a, b = (random_room(np.random.default_rng(7)) for _ in range(2))
    c = random_room(np.random.default_rng(8))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.mesh.faces, b.mesh.faces)
    np.testing.assert_array_equal(a.face_plane_ids, b.face_plane_ids)
    np.testing.assert_array_equal(a.planes, b.planes)
    assert a.mesh.vertices.shape != c.mesh.vertices.shape or not np.array_equal(a.mesh.vertices, c.mesh.vertices)


def test_no_clutter_means_no_nonplanar_faces_and_n_furniture_is_respected():
    empty = random_room(np.random.default_rng(1), shape="rect", n_furniture=0, clutter=False)
    assert (empty.face_plane_ids > 0).all()
    assert len(empty.obstacles) <= 2  # doors only
    full = random_room(np.random.default_rng(1), shape="rect", n_furniture=6, clutter=False)
    assert len(full.planes) > len(empty.planes)


@pytest.mark.parametrize("case", CASES[:4])
def test_plane_ids_are_connected_instances(rooms, case):
    # Instances, not infinite planes: the faces of one id form a single connected surface,
    # so coplanar faces of different objects (or of disjoint wall pieces) must differ in id.
    scene = rooms[case]
    for k in range(1, len(scene.planes) + 1):
        faces = scene.mesh.faces[scene.face_plane_ids == k]
        n = len(faces)
        vertex_face = coo_matrix((np.ones(3 * n), (faces.ravel(), np.repeat(np.arange(n), 3))))
        adjacency = (vertex_face.T @ vertex_face).tocsr()
        assert connected_components(adjacency, directed=False)[0] == 1, k


def test_arguments_are_validated():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="shape"):
        random_room(rng, shape="round")
    with pytest.raises(ValueError, match="n_furniture"):
        random_room(rng, n_furniture=-1)
    with pytest.raises(ValueError, match="Generator"):
        random_room(0)


def test_canonical_planes_convention():
    planes = canonical_planes(np.array([[0, 0, -2.0], [-1, 0, 0], [0, -3, 4]]), np.array([-2.0, 0.0, 5.0]))
    np.testing.assert_allclose(planes, [[0, 0, 1, 1], [1, 0, 0, 0], [0, -0.6, 0.8, 1]])


def test_textures_are_functions_of_point_and_material():
    rng = np.random.default_rng(0)
    points = rng.uniform(-4, 8, (500, 3))
    materials = rng.integers(len(MATERIALS), size=500)
    colors = procedural_color(points, materials)
    assert colors.dtype == np.uint8 and colors.shape == (500, 3)
    np.testing.assert_array_equal(colors, procedural_color(points, materials))
    order = rng.permutation(500)
    np.testing.assert_array_equal(colors[order], procedural_color(points[order], materials[order]))
    means = np.array([procedural_color(points, np.full(500, m)).mean(0) for m in range(len(MATERIALS))])
    gaps = np.linalg.norm(means[:, None] - means[None], axis=2) + np.eye(len(MATERIALS)) * 1e9
    assert gaps.min() > 10, "every material has its own look"
    # Textured, not flat: colours vary over a surface.
    assert procedural_color(points, np.full(500, MATERIAL_IDS["wall_plaster"])).std(0).min() > 2


def test_value_noise_is_smooth_and_bounded():
    p = np.random.default_rng(1).uniform(-20, 20, (2000, 3))
    v = value_noise(p, 3.0)
    assert 0 <= v.min() and v.max() < 1
    step = np.abs(value_noise(p + 1e-4, 3.0) - v)
    assert step.max() < 1e-2


def test_texture_arguments_are_validated():
    with pytest.raises(ValueError, match="material"):
        procedural_color(np.zeros((2, 3)), np.array([0, len(MATERIALS)]))
    with pytest.raises(ValueError, match="shape"):
        procedural_color(np.zeros((2, 2)), np.array([0, 0]))

