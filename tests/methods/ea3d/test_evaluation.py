import numpy as np
import pytest
import torch
import trimesh

from ea3d_settings import occupancy_config

from semstruct.data.synth.objects import make_object
from semstruct.methods.ea3d.evaluation import (
    cross_view_consistency,
    mask_cost,
    mask_iou,
    part_occupancy,
    segmenter_iou,
    up_clip,
    winding_numbers,
)
from semstruct.methods.ea3d.masks import OccupancyNetwork
from semstruct.methods.ea3d.segmenter import PartSegmenter, segment
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import cast_pixels, default_intrinsics
from semstruct.types.procedural_object import ProceduralObject


def test_mask_iou():
    a = np.array([True, True, False, False])
    b = np.array([True, False, True, False])
    assert mask_iou(a, b) == pytest.approx(1 / 3)
    assert mask_iou(np.zeros(3, bool), np.zeros(3, bool)) == 1.0
    with pytest.raises(ValueError, match="same shape"):
        mask_iou(a, b[:3])


def test_winding_numbers_count_the_shells_around_a_point():
    box = trimesh.creation.box(extents=[1, 1, 1])
    shifted = box.copy()
    shifted.apply_translation([0.5, 0, 0])
    tris = np.concatenate([box.triangles, shifted.triangles])
    w = winding_numbers(np.array([[-0.2, 0, 0], [0.3, 0, 0], [0.8, 0, 0], [2.0, 0, 0]]), tris)
    assert np.allclose(w, [1, 2, 1, 0], atol=1e-6)


def test_part_occupancy_labels_points_inside_each_part():
    """Two overlapping boxes as parts 0 and 1: the overlap goes to either, the rest to its own box, outside to −1."""
    a = trimesh.creation.box(extents=[1, 1, 1])
    b = trimesh.creation.box(extents=[1, 1, 1])
    b.apply_translation([0.8, 0, 0])
    mesh = trimesh.util.concatenate([a, b])
    parts = np.repeat([0, 1], [len(a.faces), len(b.faces)]).astype(np.int32)
    obj = ProceduralObject(mesh, np.zeros((len(parts), 3), np.uint8), parts, ("left", "right"), "mug", "two boxes")
    labels = part_occupancy(obj, np.array([[-0.3, 0, 0], [1.1, 0, 0], [0.35, 0.1, 0], [0.0, 0.0, 2.0]]))
    assert labels[0] == 0 and labels[1] == 1 and labels[2] in (0, 1) and labels[3] == -1


class MeanColour:
    """A stand-in image encoder: the mean RGB of each image."""

    def encode_images(self, images):
        x = torch.as_tensor(np.asarray(images), dtype=torch.float32).mean(dim=(1, 2))
        return x / x.norm(dim=-1, keepdim=True)


def test_up_clip_ignores_the_masked_region():
    rng = np.random.default_rng(0)
    orig = rng.integers(0, 255, (2, 8, 8, 3), dtype=np.uint8)
    edit = orig.copy()
    mask = np.zeros((2, 8, 8), bool)
    mask[:, :4] = True
    edit[:, :4] = 0
    assert up_clip(MeanColour(), orig, edit, mask) == pytest.approx(1.0)
    edit[:, 5:, :, 0] = 255
    assert up_clip(MeanColour(), orig, edit, mask) < 0.999
    with pytest.raises(ValueError, match="same views"):
        up_clip(MeanColour(), orig, edit[:1], mask)


def test_cross_view_consistency_is_one_for_true_part_masks_and_lower_for_noisy_ones():
    obj = make_object("bunny", np.random.default_rng(0))
    K = default_intrinsics(48, 48)
    poses = np.stack([orbit_pose(a, 20.0) for a in np.linspace(0, 360, 6, endpoint=False)])
    part = obj.part_names.index("ears")
    masks = []
    for p in poses:
        face, *_ = cast_pixels(obj, K, p, 48, 48)
        masks.append(((face >= 0) & (obj.face_parts[np.maximum(face, 0)] == part)).reshape(48, 48))
    masks = np.stack(masks)
    exact = cross_view_consistency(masks, obj, poses, K, samples=2000)
    noisy = masks.copy()
    noisy[0] = ~noisy[0]
    assert exact > 0.97
    assert cross_view_consistency(noisy, obj, poses, K, samples=2000) < exact - 0.1
    with pytest.raises(ValueError, match="poses"):
        cross_view_consistency(masks, obj, poses[:2], K)


def test_mask_cost_counts_the_networks_matrix_products_per_sample():
    config = occupancy_config(levels=4, features=2, hidden_dim=16)
    net = OccupancyNetwork(config)
    size, samples = 8, 5
    cost = mask_cost(net, PartSegmenter(), size, samples, repeats=1)
    # Linear(L·F → H) and Linear(H → 1): 2 FLOPs per multiply-add; the hash lookups are gathers.
    per_point = 2 * (config.levels * config.features * config.hidden_dim + config.hidden_dim)
    assert cost.loc["occupancy network", "GFLOPs per query"] * 1e9 == pytest.approx(per_point)
    assert cost.loc["occupancy network", "GFLOPs per view"] * 1e9 == pytest.approx(per_point * size * size * samples)
    assert cost.loc["segmenter", "GFLOPs per view"] > cost.loc["occupancy network", "GFLOPs per view"]
    assert cost.loc["occupancy network", "parameters"] == sum(p.numel() for p in net.parameters())
    assert (cost["ms per view"] > 0).all()


def test_segmenter_iou_averages_the_iou_of_every_prompted_part():
    rng = np.random.default_rng(0)
    images = rng.integers(0, 255, (2, 16, 16, 3), dtype=np.uint8)
    parts = np.full((2, 16, 16), -1, np.int16)
    parts[:, 4:12, 4:12] = 0
    parts[0, 5:8, 5:9] = 1
    parts[1, 9:12, 9:12] = 1
    parts[1, 0, 0] = 2  # one pixel: too small to prompt
    nouns = [("leaf", "mug"), ("leaf", "mug", "bird")]
    seg = PartSegmenter()
    expected = [mask_iou(segment(seg, images[0:1], boxes=[[5, 5, 8, 7]])[0], parts[0] == 1),
                mask_iou(segment(seg, images[1:2], boxes=[[9, 9, 11, 11]])[0], parts[1] == 1)]
    assert segmenter_iou(seg, images, parts, nouns, "box") == pytest.approx(np.mean(expected))
    assert np.isnan(segmenter_iou(seg, images, np.full_like(parts, -1), nouns, "point"))
    with pytest.raises(ValueError, match="kind must be"):
        segmenter_iou(seg, images, parts, nouns, "scribble")
