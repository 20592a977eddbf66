import importlib.util
import sys
from functools import partial

import numpy as np
import pytest
import torch

from semstruct.methods.ea3d.sam_adapter import SamSegmenter, import_segment_anything, load_sam, preprocess_shape
from semstruct.methods.ea3d.segmenter import TextGrounder

pytestmark = [
    pytest.mark.usefixtures("one_torch_thread"),
    # find_spec, not importorskip: importing the package would run its __init__, which needs torchvision.
    pytest.mark.skipif(importlib.util.find_spec("segment_anything") is None, reason="needs segment_anything==1.0"),
]

IMG = 64  # the tiny SAM's encoder input side


def tiny_sam(seed: int = 0):
    """A random-weight SAM built from the package's own modeling classes, with a 1-block ViT on 64 × 64 inputs."""
    m = import_segment_anything("modeling")
    torch.manual_seed(seed)
    dim, patch = 32, 8
    return m.Sam(
        image_encoder=m.ImageEncoderViT(
            img_size=IMG, patch_size=patch, embed_dim=dim, depth=1, num_heads=2, mlp_ratio=2.0, out_chans=dim,
            norm_layer=partial(torch.nn.LayerNorm, eps=1e-6), qkv_bias=True, use_rel_pos=True, window_size=4,
            global_attn_indexes=(),
        ),
        prompt_encoder=m.PromptEncoder(
            embed_dim=dim, image_embedding_size=(IMG // patch, IMG // patch), input_image_size=(IMG, IMG), mask_in_chans=4
        ),
        mask_decoder=m.MaskDecoder(
            num_multimask_outputs=3,
            transformer=m.TwoWayTransformer(depth=1, embedding_dim=dim, mlp_dim=64, num_heads=2),
            transformer_dim=dim, iou_head_depth=1, iou_head_hidden_dim=16,
        ),
    ).eval()


@pytest.fixture(scope="module")
def sam():
    return tiny_sam()


@pytest.fixture(scope="module")
def images():
    return np.random.default_rng(0).integers(0, 256, (3, 30, 48, 3), dtype=np.uint8)


def test_modules_load_without_torchvision_and_package_init():
    modeling = import_segment_anything("modeling")
    build = import_segment_anything("build_sam")
    assert {"Sam", "ImageEncoderViT", "PromptEncoder", "MaskDecoder", "TwoWayTransformer"} <= set(dir(modeling))
    assert set(build.sam_model_registry) >= {"vit_b", "vit_l", "vit_h"}
    assert "torchvision" not in sys.modules
    with pytest.raises(ValueError, match="submodule must be 'modeling' or 'build_sam'"):
        import_segment_anything("predictor")


def test_preprocess_shape_matches_resize_longest_side():
    assert preprocess_shape(30, 48, 64) == (40, 64)
    assert preprocess_shape(480, 640, 1024) == (768, 1024)
    assert preprocess_shape(33, 20, 64) == (64, 39)


def test_box_prompt_reaches_the_prompt_encoder_in_resized_coordinates(sam, images):
    seen, encoded = [], []
    h1 = sam.prompt_encoder.register_forward_pre_hook(lambda mod, args, kwargs: seen.append(kwargs), with_kwargs=True)
    h2 = sam.image_encoder.register_forward_pre_hook(lambda mod, args: encoded.append(args[0].clone()))
    try:
        masks = SamSegmenter(sam).segment(images[:2], boxes=np.array([[3.0, 6.0, 20.0, 25.0], [0.0, 0.0, 47.0, 29.0]]))
    finally:
        h1.remove()
        h2.remove()
    assert masks.shape == (2, 30, 48) and masks.dtype == bool
    # 30 × 48 → 40 × 64: x scales by 64/48, y by 40/30, as ResizeLongestSide.apply_boxes.
    s = 64 / 48
    torch.testing.assert_close(seen[0]["boxes"], torch.tensor([[3 * s, 6 * s, 20 * s, 25 * s]]))
    torch.testing.assert_close(seen[1]["boxes"], torch.tensor([[0.0, 0.0, 47 * s, 29 * s]]))
    assert seen[0]["points"] is None and seen[0]["masks"] is None
    # The encoder sees the normalised resize padded to 64 × 64 with zeros below row 40.
    x = encoded[0]
    assert x.shape == (1, 3, IMG, IMG)
    assert torch.count_nonzero(x[..., 40:, :]) == 0
    from PIL import Image

    resized = torch.from_numpy(np.array(Image.fromarray(images[0]).resize((64, 40), Image.BILINEAR))).permute(2, 0, 1).float()
    torch.testing.assert_close(x[0, :, :40], (resized - sam.pixel_mean) / sam.pixel_std)


def test_point_prompt_and_matching_sam_forward(sam, images):
    seen = []
    hook = sam.prompt_encoder.register_forward_pre_hook(lambda mod, args, kwargs: seen.append(kwargs), with_kwargs=True)
    try:
        masks = SamSegmenter(sam).segment(images[:1], points=np.array([[12.0, 9.0]]))
    finally:
        hook.remove()
    coords, labels = seen[0]["points"]
    torch.testing.assert_close(coords, torch.tensor([[[12 * 64 / 48, 9 * 40 / 30]]]))
    assert labels.tolist() == [[1]]
    # Sam.forward (the package's own end-to-end path) gives the same mask for the same transformed input.
    from PIL import Image

    x = torch.from_numpy(np.array(Image.fromarray(images[0]).resize((64, 40), Image.BILINEAR))).permute(2, 0, 1)
    ref = sam([{"image": x, "original_size": (30, 48), "point_coords": coords, "point_labels": labels}], multimask_output=False)
    np.testing.assert_array_equal(masks[0], ref[0]["masks"][0, 0].numpy())


def test_invalid_prompts_give_empty_masks_without_running_sam(sam, images):
    calls = []
    hook = sam.image_encoder.register_forward_pre_hook(lambda mod, args: calls.append(1))
    try:
        seg = SamSegmenter(sam)
        out = seg.segment(images, points=np.array([[np.nan, 3.0], [48.0, 3.0], [5.0, -0.6]]))
        boxes = seg.segment(images, boxes=np.array([[10.0, 10.0, 5.0, 20.0], [60.0, 0.0, 70.0, 10.0], [np.nan] * 4]))
    finally:
        hook.remove()
    assert not out.any() and not boxes.any() and calls == []


def test_resolution_runs_sam_on_the_resized_image(sam, images):
    seen, encoded = [], []
    h1 = sam.prompt_encoder.register_forward_pre_hook(lambda mod, args, kwargs: seen.append(kwargs), with_kwargs=True)
    h2 = sam.image_encoder.register_forward_pre_hook(lambda mod, args: encoded.append(args[0].clone()))
    try:
        masks = SamSegmenter(sam).segment(images[:1], boxes=np.array([[3.0, 6.0, 20.0, 25.0]]), resolution=16)
    finally:
        h1.remove()
        h2.remove()
    assert masks.shape == (1, 30, 48) and masks.dtype == bool
    # The 30 × 48 view becomes 16 × 16 (x → (x + ½)·16/48 − ½, y → (y + ½)·16/30 − ½), which SAM scales by 64/16.
    x0, x1 = [(x + 0.5) * 16 / 48 - 0.5 for x in (3.0, 20.0)]
    y0, y1 = [(y + 0.5) * 16 / 30 - 0.5 for y in (6.0, 25.0)]
    torch.testing.assert_close(seen[0]["boxes"], 4 * torch.tensor([[x0, y0, x1, y1]], dtype=torch.float32))
    # A square input fills the encoder's 64 × 64 frame without padding.
    assert encoded[0].shape == (1, 3, IMG, IMG) and torch.count_nonzero(encoded[0][..., -1, :]) > 0
    with pytest.raises(ValueError, match="resolution must be a positive integer"):
        SamSegmenter(sam).segment(images[:1], boxes=np.array([[3.0, 6.0, 20.0, 25.0]]), resolution=0)


def test_text_prompt_goes_through_the_grounder_box(sam, images, monkeypatch):
    grounder = TextGrounder(["hat", "bunny"], channels=(4, 8))
    box = np.array([[2.0, 3.0, 30.0, 20.0]] * 3)
    calls = []

    def fake_ground(g, imgs, text, resolution=None):
        calls.append((g, text, resolution))
        return box

    monkeypatch.setattr("semstruct.methods.ea3d.segmenter.prompts.ground_boxes", fake_ground)
    seg = SamSegmenter(sam, grounder)
    np.testing.assert_array_equal(seg.segment(images, text="hat"), seg.segment(images, boxes=box))
    assert calls == [(grounder, "hat", None)]


def test_errors(sam, images, tmp_path):
    seg = SamSegmenter(sam)
    with pytest.raises(ValueError, match="exactly one prompt kind"):
        seg.segment(images)
    with pytest.raises(ValueError, match="exactly one prompt kind"):
        seg.segment(images, points=np.zeros((3, 2)), boxes=np.zeros((3, 4)))
    with pytest.raises(ValueError, match="text prompt needs a grounder"):
        seg.segment(images, text="hat")
    with pytest.raises(ValueError, match=r"points must have shape \(3, 2\)"):
        seg.segment(images, points=np.zeros((2, 2)))
    with pytest.raises(ValueError, match="images must be uint8"):
        seg.segment(images.astype(float), points=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="must be a segment_anything Sam model"):
        SamSegmenter(torch.nn.Linear(2, 2))
    with pytest.raises(FileNotFoundError, match="SAM checkpoint not found"):
        load_sam(tmp_path / "sam_vit_b_01ec64.pth")
    (tmp_path / "x.pth").write_bytes(b"")
    with pytest.raises(ValueError, match="model_type must be one of"):
        load_sam(tmp_path / "x.pth", "vit_s")


def test_load_sam_reads_a_state_dict_into_the_registry_architecture(tmp_path, monkeypatch):
    registry = import_segment_anything("build_sam").sam_model_registry
    # The tiny architecture stands in for vit_b so the test does not build a 90 M-parameter ViT.
    monkeypatch.setitem(registry, "vit_b", lambda checkpoint=None: tiny_sam(seed=1))
    trained = tiny_sam(seed=2)
    path = tmp_path / "sam.pth"
    torch.save(trained.state_dict(), path)
    loaded = load_sam(path, "vit_b")
    assert not loaded.training
    for (name, a), b in zip(trained.state_dict().items(), loaded.state_dict().values()):
        torch.testing.assert_close(a, b, msg=name)
    torch.save({"weight": torch.zeros(3)}, tmp_path / "foreign.pth")
    with pytest.raises(ValueError, match="is not a SAM vit_b state dict"):
        load_sam(tmp_path / "foreign.pth", "vit_b")
    (tmp_path / "garbage.pth").write_bytes(b"not a torch file")
    with pytest.raises(ValueError, match="is not a SAM vit_b state dict"):
        load_sam(tmp_path / "garbage.pth", "vit_b")
