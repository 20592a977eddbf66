import numpy as np
import pytest
import torch

from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_segment_runs_the_network_at_the_requested_resolution(view):
    images, part_ids, _ = view
    images = np.concatenate([images, images])
    seg = PartSegmenter((4, 8))
    sizes = []
    hook = seg.register_forward_pre_hook(lambda mod, args: sizes.append(tuple(args[0].shape)))
    try:
        full = segment(seg, images, boxes=np.array([[2.0, 3.0, 20.0, 25.0]] * 2))
        low = segment(seg, images, points=np.array([[10.0, 12.0]] * 2), resolution=16)
        high = segment(seg, images, boxes=np.array([[2.0, 3.0, 20.0, 25.0]] * 2), resolution=48)
    finally:
        hook.remove()
    assert sizes == [(2, 3, 32, 32), (2, 3, 16, 16), (2, 3, 48, 48)]
    for m in (full, low, high):
        assert m.shape == (2, 32, 32) and m.dtype == bool


def test_segment_maps_prompts_into_the_resized_frame(view, monkeypatch):
    images = view[0]
    seg = PartSegmenter((4, 8))
    seen = []
    original = seg.encode_prompts

    def spy(size, points=None, boxes=None):
        seen.append((size, points, boxes))
        return original(size, points=points, boxes=boxes)

    monkeypatch.setattr(seg, "encode_prompts", spy)
    segment(seg, images, points=np.array([[7.5, 15.5]]), resolution=16)
    segment(seg, images, boxes=np.array([[-3.0, 0.0, 31.5, 9.0]]), resolution=64)
    assert seen[0][0] == (16, 16)
    # (x + ½)·16/32 − ½
    torch.testing.assert_close(seen[0][1], torch.tensor([[3.5, 7.5]]))
    # Clipped to the image, then (x + ½)·2 − ½.
    torch.testing.assert_close(seen[1][2], torch.tensor([[0.5, 0.5, 62.5, 18.5]]))


def test_invalid_prompts_give_all_false_masks_without_running_the_network(view):
    images = np.repeat(view[0], 4, axis=0)
    seg = PartSegmenter((4, 8))
    batches = []
    hook = seg.register_forward_pre_hook(lambda mod, args: batches.append(args[0].shape[0]))
    try:
        pts = segment(seg, images, points=np.array([[np.nan, 3.0], [32.0, 3.0], [5.0, -0.6], [5.0, 5.0]]))
        bxs = segment(seg, images, boxes=np.array([[10.0, 10.0, 5.0, 20.0], [40.0, 0.0, 50.0, 10.0], [np.nan] * 4, [0, 0, 31, 31]]))
    finally:
        hook.remove()
    assert not pts[:3].any() and not bxs[:3].any()
    assert batches == [1, 1]


def test_input_errors(view):
    images = view[0]
    seg = PartSegmenter((4, 8))
    with pytest.raises(ValueError, match="images must be uint8"):
        segment(seg, images.astype(np.float32), points=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="exactly one prompt kind"):
        segment(seg, images, points=np.zeros((1, 2)), boxes=np.zeros((1, 4)))
    with pytest.raises(ValueError, match="a text prompt needs a grounder"):
        segment(seg, images, text="hat")
    with pytest.raises(ValueError, match=r"boxes must have shape \(1, 4\)"):
        segment(seg, images, boxes=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="resolution must be a positive integer"):
        segment(seg, images, points=np.zeros((1, 2)), resolution=0)
