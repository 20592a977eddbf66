import numpy as np
import pytest
import torch
import trimesh

from ea3d_settings import dmtet_config

from semstruct.methods.ea3d.distill import init_dmtet
from semstruct.methods.ea3d.editing import (
    PartMesh,
    composite_render,
    composite_trimesh,
    part_frame,
    replacement_transform,
    rotation_about,
    similarity,
    transform_points,
)
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _cube(centre, size, colour):
    m = trimesh.creation.box(extents=[size] * 3)
    m.apply_translation(centre)
    v = torch.as_tensor(m.vertices, dtype=torch.float32)
    return PartMesh(v, torch.as_tensor(m.faces, dtype=torch.long), torch.tensor(colour).expand(len(v), 3).clone())


def test_transform_points_and_similarity_compose_scale_rotation_translation():
    R = trimesh.transformations.rotation_matrix(np.pi / 2, [0, 0, 1])[:3, :3]
    G = similarity(2.0, R, [1.0, 0.0, 0.0])
    p = transform_points(torch.tensor([[1.0, 0.0, 0.0]]), G)
    assert torch.allclose(p, torch.tensor([[1.0, 2.0, 0.0]]), atol=1e-6)
    G = rotation_about([0, 0, 1], 180.0, [1.0, 0.0, 0.0])
    assert torch.allclose(transform_points(torch.tensor([[0.0, 0.0, 0.0]]), G), torch.tensor([[2.0, 0.0, 0.0]]), atol=1e-6)
    with pytest.raises(ValueError, match="scale"):
        similarity(0.0)
    with pytest.raises(ValueError, match="rotation"):
        similarity(1.0, np.diag([1.0, 1.0, -1.0]))


def test_a_part_moved_in_front_occludes_the_rest_eq_5_17():
    """Camera on +y looking at the origin: a red cube behind a big blue one is hidden until G brings it forward."""
    K = default_intrinsics(32, 32)
    pose = orbit_pose(0.0, 0.0)[None]
    rest = _cube([0.0, 0.0, 0.0], 0.8, [0.0, 0.0, 1.0])
    part = _cube([0.0, -0.8, 0.0], 0.3, [1.0, 0.0, 0.0])
    before = composite_render([part, rest], None, pose, K, 32, 32)
    centre = before.image[0, :, 16, 16]
    assert centre[2] > 0.9 and centre[0] < 0.1
    G = similarity(1.0, None, [0.0, 1.6, 0.0])  # to y = +0.8, between the camera (y = 2.5) and the blue cube
    after = composite_render([part, rest], [G, None], pose, K, 32, 32)
    centre = after.image[0, :, 16, 16]
    assert centre[0] > 0.9 and centre[2] < 0.1
    assert after.depth[0, 16, 16] == pytest.approx(2.5 - 0.8 - 0.15, abs=1e-3)
    with pytest.raises(ValueError, match="one transform per part"):
        composite_render([part, rest], [G], pose, K, 32, 32)
    mesh = composite_trimesh([part, rest], [G, None])
    assert len(mesh.faces) == 24 and mesh.vertices[:, 1].max() == pytest.approx(0.95)


def test_part_frame_and_replacement_map_one_box_onto_another():
    box = lambda x: ((x - torch.tensor([0.2, 0.0, 0.1])).abs() < 0.3).all(dim=-1).float()  # noqa: E731
    dmtet, _ = init_dmtet(None, dmtet_config(grid_resolution=20), "sphere", iterations=1)
    centre, scale = part_frame(box, dmtet)
    assert np.allclose(centre, [0.2, 0.0, 0.1], atol=dmtet.cell_size)
    assert scale == pytest.approx(0.3, abs=dmtet.cell_size)
    G = replacement_transform([0.0, 0.0, 0.0], 1.0, centre, scale)
    corners = transform_points(torch.tensor([[-1.0, -1.0, -1.0], [1.0, 1.0, 1.0]]), G).numpy()
    assert np.allclose(corners.mean(0), centre, atol=1e-6) and np.allclose(corners[1] - corners[0], 2 * scale, atol=1e-6)
    with pytest.raises(ValueError, match="claims no grid vertex"):
        part_frame(lambda x: torch.zeros(x.shape[0]), dmtet)
    with pytest.raises(ValueError, match="scales must be positive"):
        replacement_transform([0, 0, 0], 0.0, centre, scale)
