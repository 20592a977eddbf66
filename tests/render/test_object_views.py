import numpy as np
import pytest
import trimesh

from semstruct.data.synth.objects import FRONT_PARTS, make_object
from semstruct.render.object_views import orbit_pose, render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics
from semstruct.types.procedural_object import ProceduralObject


def project(K, pose, point):
    cam = np.linalg.inv(pose) @ np.append(point, 1.0)
    return (K @ cam[:3])[:2] / cam[2], cam[2]


@pytest.mark.parametrize("azimuth, elevation", [(0, 0), (37, 20), (180, -10), (271, 60)])
def test_orbit_pose_looks_at_origin_upright(azimuth, elevation):
    pose = orbit_pose(azimuth, elevation, 2.0)
    R = pose[:3, :3]
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    assert np.linalg.norm(pose[:3, 3]) == pytest.approx(2.0)
    K = default_intrinsics(32, 32)
    uv, z = project(K, pose, np.zeros(3))
    np.testing.assert_allclose(uv, [15.5, 15.5], atol=1e-9)
    assert z == pytest.approx(2.0)
    # World up projects upwards (smaller v) in the image.
    assert project(K, pose, np.array([0, 0, 0.1]))[0][1] < 15.5


def test_orbit_convention_front_left_back():
    np.testing.assert_allclose(orbit_pose(0, 0, 3)[:3, 3], [0, 3, 0], atol=1e-12)
    np.testing.assert_allclose(orbit_pose(90, 0, 3)[:3, 3], [-3, 0, 0], atol=1e-12)
    np.testing.assert_allclose(orbit_pose(180, 0, 3)[:3, 3], [0, -3, 0], atol=1e-12)
    assert orbit_pose(0, 30, 3)[2, 3] == pytest.approx(1.5)
    with pytest.raises(ValueError):
        orbit_pose(0, 90, 3)


def test_sample_orbit_ranges_and_seed():
    poses, az, el = sample_orbit(np.random.default_rng(0), 200)
    assert poses.shape == (200, 4, 4)
    assert az.min() >= 0 and az.max() < 360 and np.ptp(az) > 300
    assert el.min() >= -10 and el.max() <= 60
    np.testing.assert_allclose(poses[5], orbit_pose(az[5], el[5]))
    again = sample_orbit(np.random.default_rng(0), 200)[0]
    np.testing.assert_array_equal(poses, again)


@pytest.fixture(scope="module")
def bunny():
    return make_object("bunny", np.random.default_rng(0))


def test_render_shapes_alpha_depth(bunny):
    K = default_intrinsics(32, 32)
    color, alpha, depth = render_object(bunny, K, orbit_pose(30, 20), 32, 32)
    assert color.shape == (32, 32, 3) and color.dtype == np.uint8
    assert alpha.shape == depth.shape == (32, 32) and alpha.dtype == bool
    assert 0.1 < alpha.mean() < 0.9
    assert (color[~alpha] == 255).all() and (depth[~alpha] == 0).all()
    # Everything lies inside the unit sphere around the origin, 2.5 away.
    assert depth[alpha].min() > 1.5 - 1e-6 and depth[alpha].max() < 3.5
    color64, alpha64, _ = render_object(bunny, default_intrinsics(64, 64), orbit_pose(30, 20), 64, 64, background=0)
    assert color64.shape == (64, 64, 3) and (color64[~alpha64] == 0).all()


def test_depth_is_z_depth_of_a_sphere():

    mesh = trimesh.creation.icosphere(subdivisions=4, radius=0.5)
    F = len(mesh.faces)
    obj = ProceduralObject(mesh, np.full((F, 3), 200, np.uint8), np.zeros(F, np.int32), ("body",), "ball", "a ball")
    color, alpha, depth = render_object(obj, default_intrinsics(33, 33), orbit_pose(0, 0, 2.0), 33, 33)
    assert depth[16, 16] == pytest.approx(1.5, abs=2e-3)
    # Head light: the centre faces the camera (full brightness), the rim is darker.
    rim = color[alpha][:, 0].min()
    assert color[16, 16, 0] >= 198 and rim < 150


@pytest.mark.parametrize("category", ["bunny", "bird", "car"])
def test_front_view_shows_front_parts_and_back_view_does_not(category):
    obj = make_object(category, np.random.default_rng(1))
    front = np.zeros(len(obj.face_parts), bool)
    for part in FRONT_PARTS[category]:
        front |= obj.part_mask(part)
    # Recolour: front parts magenta, everything else green, to find them in the image.
    colors = np.where(front[:, None], np.array([255, 0, 255], np.uint8), np.array([0, 255, 0], np.uint8))
    marked = ProceduralObject(obj.mesh, colors, obj.face_parts, obj.part_names, obj.category, obj.caption)
    K = default_intrinsics(64, 64)
    views = {az: render_object(marked, K, orbit_pose(az, 0), 64, 64) for az in (0, 180)}
    shows_front = {az: ((c[..., 0] > 0) & (c[..., 1] == 0) & a).sum() for az, (c, a, _) in views.items()}
    assert shows_front[0] > 5
    assert shows_front[0] > 3 * shows_front[180]
    # With the real colours the two views differ too.
    plain = [render_object(obj, K, orbit_pose(az, 0), 64, 64)[0].astype(int) for az in (0, 180)]
    assert np.abs(plain[0] - plain[1]).mean() > 5
