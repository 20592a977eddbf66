import numpy as np
import pytest
import torch

from semstruct.data.synth.plane_fragments import make_fragment_scene
from semstruct.methods.uniplane.texture import (
    height_regularizer,
    photometric_error,
    refine_textures,
    textured_plane_mesh,
    textured_scene_mesh,
)
from semstruct.render.plane_render import camera_rays, planes_from_set, render_planes, texel_centers, trace_rays
from semstruct.render.textures import MATERIAL_IDS, procedural_color
from semstruct.types.fragments import FragmentSettings
from semstruct.types.plane_set import PlaneSet

pytestmark = pytest.mark.trains


@pytest.fixture(scope="module", autouse=True)
def one_thread():
    """These small ops gain nothing from intra-op threads, and lose a lot on a shared 2-core machine."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture(scope="module")
def fragment():
    """A generated room, its first 9-view fragment and that fragment's voxel plane set (as Ch. 2 reconstructs it)."""
    room = make_fragment_scene(0, np.random.default_rng(0), FragmentSettings())
    frag = room.fragments[0]
    labels = frag.labels.reshape(-1)
    plane_set = PlaneSet(room.scene.planes, frag.centers()[labels > 0], labels[labels > 0], frag.voxel_size)
    return room.scene, frag, planes_from_set(plane_set)


@pytest.fixture(scope="module")
def refined(fragment):
    _, frag, tp = fragment
    return refine_textures(tp, frag.colors, frag.K, frag.poses, steps=50, height_lr=0.0, progress=False)


def test_refinement_lowers_the_photometric_error(fragment, refined):
    _, frag, tp = fragment
    tp2, history = refined
    before = photometric_error(tp, frag.colors, frag.K, frag.poses)
    after = photometric_error(tp2, frag.colors, frag.K, frag.poses)
    assert before > 0.15 and after < 0.3 * before
    assert list(history.columns) == ["step", "photometric_mse", "height_reg", "depth_mse", "loss"] and len(history) == 50
    assert history.photometric_mse.iloc[-1] < 0.2 * history.photometric_mse.iloc[0]
    assert torch.equal(tp2.height, tp.height) and tp2.texture.min() >= 0 and tp2.texture.max() <= 1


def test_learned_texels_have_the_true_colour(fragment, refined):
    scene, frag, tp = fragment
    tp2, _ = refined
    # Texels observed by at least 3 pixel rays, on the most observed plaster wall.
    rays = [camera_rays(frag.K, pose, frag.colors.shape[2], frag.colors.shape[1]) for pose in frag.poses]
    hits = trace_rays(tp, torch.cat([o.expand_as(d) for o, d in rays]), torch.cat([d for _, d in rays]))
    r = tp.resolution
    cell = torch.floor(hits.uv0 + hits.t[:, None] * hits.duv).long()
    counts = torch.bincount((hits.plane * r + cell[:, 1]) * r + cell[:, 0], minlength=len(tp) * r * r).reshape(len(tp), r, r)
    plaster = [k for k in range(len(tp)) if set(scene.face_material[scene.face_plane_ids == k + 1]) == {MATERIAL_IDS["wall_plaster"]}]
    k = max(plaster, key=lambda k: int((counts[k] >= 3).sum()))
    seen = (counts[k] >= 3) & tp.support[k]
    assert seen.sum() > 200
    face = np.flatnonzero(scene.face_plane_ids == k + 1)[0]
    true = procedural_color(texel_centers(tp, k)[seen].numpy(), scene.face_material[np.full(int(seen.sum()), face)]) / 255.0
    learned = tp2.texture[k].permute(1, 2, 0)[seen].numpy()
    assert np.abs(learned - true).mean() < 0.04
    assert np.abs(learned - true).mean() < 0.25 * np.abs(0.5 - true).mean()


def test_depth_term_recovers_a_plane_offset_as_height(fragment):
    _, frag, tp = fragment
    # Move the first plane the views see most by 3 cm along its normal; heights should undo it.
    index = render_planes(tp, frag.K, frag.poses[0], frag.colors.shape[2], frag.colors.shape[1])["plane_index"]
    k = int(torch.mode(index[index >= 0]).values)
    planes = tp.planes.clone()
    planes[k, 3] += 0.03
    origins = tp.origins + 0.03 * tp.planes[:, :3] * (torch.arange(len(tp)) == k)[:, None]
    shifted = type(tp)(planes, origins, tp.axes, tp.texel, tp.support, tp.texture, tp.height)
    out, history = refine_textures(
        shifted, frag.colors, frag.K, frag.poses, steps=60, height_lr=3e-3, height_weight=0.0, depths=frag.depths, progress=False
    )
    seen = tp.support[k] & (out.height[k, 0] != 0)
    assert seen.sum() > 100
    assert torch.median(out.height[k, 0][seen]).item() == pytest.approx(-0.03, abs=0.005)
    assert history.depth_mse.iloc[-1] < 0.25 * history.depth_mse.iloc[0]
    h, w = frag.depths.shape[1:]
    on_k = (index == k).numpy() & (frag.plane_ids[0] == k + 1)
    before, after = (np.abs(render_planes(p, frag.K, frag.poses[0], w, h)["depth"].numpy() - frag.depths[0])[on_k] for p in (shifted, out))
    # The photometric term also moves heights (parallax against a texture still being
    # learned), so the joint fit is looser than a depth-only one (~0.2 mm).
    assert np.median(before) > 0.025 and np.median(after) < 0.01


def test_height_regularizer_is_zero_for_flat_planes_and_grows_with_relief(fragment):
    _, _, tp = fragment
    assert height_regularizer(tp).item() == 0
    bumpy = tp.with_maps(tp.texture, 0.01 * torch.rand_like(tp.height))
    raised = tp.with_maps(tp.texture, torch.full_like(tp.height, 0.01))
    assert height_regularizer(bumpy) > 0 and height_regularizer(raised) > 0
    assert height_regularizer(raised).item() == pytest.approx(torch.mean((0.01 / tp.texel[:, None, None]).expand_as(tp.support)[tp.support] ** 2).item(), rel=1e-4)


def test_textured_meshes_cover_the_support_with_texture_colours(fragment, refined):
    _, _, tp = fragment
    tp2, _ = refined
    k = int(torch.argmax(tp.support.flatten(1).sum(1)))
    mesh = textured_plane_mesh(tp2, k)
    assert len(mesh.faces) == 2 * int(tp.support[k].sum())
    assert mesh.area == pytest.approx(int(tp.support[k].sum()) * tp.texel[k].item() ** 2, rel=1e-4)
    plane = tp.planes[k].double().numpy()
    np.testing.assert_allclose(mesh.vertices @ plane[:3] - plane[3], 0, atol=1e-4)
    np.testing.assert_allclose(mesh.face_normals @ plane[:3], 1, atol=1e-4)
    colors = mesh.visual.vertex_colors
    assert colors.dtype == np.uint8 and colors[:, 3].min() == 255 and np.ptp(colors[:, :3]) > 20
    scene = textured_scene_mesh(tp2)
    assert len(scene.faces) == 2 * int(tp.support.sum())
