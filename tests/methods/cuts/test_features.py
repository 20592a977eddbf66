import cv2
import numpy as np
import pytest
import torch

from semstruct.data.synth.footage import CLASS_NAMES
from semstruct.methods.cuts.features import (
    FLOW_SCALE_PX,
    FOOTAGE_TO_COCO81,
    LabelSource,
    MaskRCNNLabels,
    OracleLabels,
    assemble_inputs,
    clip_tensor,
    compact_source,
    coco91_to_coco81,
    collate,
    expand_source,
    input_channels,
    make_clip,
    optical_flow,
    frame_differences,
)


def _moving_square(size=64, shift=(2, 1), seed=0):
    """Two frames: a blurred random-texture square on a flat background, moved by shift = (dx, dy)."""
    rng = np.random.default_rng(seed)
    side = size // 2
    texture = cv2.GaussianBlur((rng.random((side, side)) * 255).astype(np.uint8), (3, 3), 0)
    frames = []
    for dx, dy in ((0, 0), shift):
        frame = np.full((size, size), 60, np.uint8)
        y0, x0 = size // 4 + dy, size // 4 + dx
        frame[y0 : y0 + side, x0 : x0 + side] = texture
        frames.append(np.repeat(frame[..., None], 3, axis=-1))
    return np.stack(frames)


@pytest.mark.parametrize("method", ["farneback", "dis"])
@pytest.mark.parametrize("size", [32, 64])
def test_optical_flow_recovers_square_motion(method, size):
    frames = _moving_square(size)
    flow = optical_flow(frames, method=method)
    assert flow.shape == (2, size, size, 2) and flow.dtype == np.float32
    q, s = size // 4, size // 2
    inside = flow[0, q + 3 : q + s - 3, q + 3 : q + s - 3].reshape(-1, 2)
    np.testing.assert_allclose(np.median(inside, axis=0), [2.0, 1.0], atol=0.15)
    # The last frame repeats the previous flow.
    np.testing.assert_array_equal(flow[1], flow[0])


def test_optical_flow_single_frame_and_validation():
    frames = _moving_square(32)[:1]
    assert not optical_flow(frames).any()
    with pytest.raises(ValueError):
        optical_flow(frames.astype(np.float32))
    with pytest.raises(ValueError):
        optical_flow(frames, method="raft")


def test_oracle_labels_map_footage_classes_to_coco81():
    maps = np.arange(len(CLASS_NAMES), dtype=np.uint8).reshape(1, 1, -1).repeat(2, axis=0)
    source = OracleLabels(maps)
    assert isinstance(source, LabelSource)
    labels = source.labels(np.zeros((2, 1, len(CLASS_NAMES), 3), np.uint8))
    assert labels.dtype == np.int64
    np.testing.assert_array_equal(labels[0, 0], [0, 1, 17, 27, 33])
    assert [FOOTAGE_TO_COCO81[n] for n in CLASS_NAMES] == [0, 1, 17, 27, 33]
    with pytest.raises(ValueError):
        source.labels(np.zeros((3, 1, len(CLASS_NAMES), 3), np.uint8))


def test_coco91_ids_of_torchvision_map_to_contiguous_indices():
    # torchvision ids: person 1, dog 18, handbag 31, sports ball 37, toothbrush 90.
    np.testing.assert_array_equal(coco91_to_coco81(np.array([0, 1, 18, 31, 37, 90])), [0, 1, 17, 27, 33, 80])
    with pytest.raises(ValueError):
        coco91_to_coco81(np.array([12]))  # "N/A" in torchvision's list


def test_maskrcnn_labels_paint_higher_scores_on_top():
    def segmenter(frame):
        masks = np.zeros((2, *frame.shape[:2]), bool)
        masks[0, :2] = True  # person, highest score
        masks[1, 1:] = True  # dog, overlaps row 1
        return masks, np.array([1, 18])

    labels = MaskRCNNLabels(segmenter).labels(np.zeros((3, 4, 5, 3), np.uint8))
    assert labels.shape == (3, 4, 5)
    np.testing.assert_array_equal(labels[0, :, 0], [1, 1, 17, 17])


def _video(t=20, h=8, w=10):
    rng = np.random.default_rng(1)
    frames = rng.integers(0, 256, (t, h, w, 3), dtype=np.uint8)
    flow = rng.normal(size=(t, h, w, 2)).astype(np.float32)
    labels = rng.integers(0, 81, (t, h, w))
    return frames, flow, labels


def test_clip_tensor_shapes_dtypes_and_scaling():
    frames, flow, labels = _video()
    idx = np.arange(2, 18)
    clip = clip_tensor(frames, flow, labels, idx)
    assert clip["rgb"].shape == (3, 16, 8, 10) and clip["rgb"].dtype == torch.float32
    assert 0 <= clip["rgb"].min() and clip["rgb"].max() <= 1
    assert clip["flow"].shape == (2, 16, 8, 10) and clip["flow"].dtype == torch.float32
    assert clip["labels"].shape == (16, 8, 10) and clip["labels"].dtype == torch.uint8  # 81 classes fit a byte
    np.testing.assert_allclose(clip["rgb"][:, 0].permute(1, 2, 0).numpy(), frames[2] / 255.0, rtol=1e-6)
    np.testing.assert_allclose(clip["flow"][:, 3].permute(1, 2, 0).numpy(), flow[5] / FLOW_SCALE_PX, rtol=1e-6)
    np.testing.assert_array_equal(clip["labels"][15].numpy(), labels[17])


def test_compact_source_window_expands_to_the_clip_tensor_values():
    frames, flow, labels = _video()
    idx = np.arange(0, 20)
    full, compact = clip_tensor(frames, flow, labels, idx), compact_source(frames, flow, labels, idx)
    assert compact["rgb"].dtype == torch.uint8 and compact["flow"].dtype == torch.float16 and compact["labels"].dtype == torch.uint8
    back = expand_source(compact)
    torch.testing.assert_close(back["rgb"], full["rgb"], rtol=0, atol=1e-7)  # decoded bytes: exact
    torch.testing.assert_close(back["flow"], full["flow"], rtol=1e-3, atol=1e-4)  # float16
    torch.testing.assert_close(back["labels"], full["labels"], rtol=0, atol=0)
    # Under half the bytes of the float32 window.
    size = lambda d: sum(v.numel() * v.element_size() for v in d.values())  # noqa: E731
    assert size(compact) < 0.5 * size({**full, "labels": full["labels"].long()})


def test_clip_tensor_channel_selection():
    frames, flow, labels = _video()
    idx = np.arange(16)
    assert set(clip_tensor(frames, None, None, idx, channels=("rgb",))) == {"rgb"}
    assert set(clip_tensor(frames, flow, labels, idx, channels=("mask", "flow"))) == {"flow", "labels"}
    with pytest.raises(ValueError):
        clip_tensor(frames, None, labels, idx, channels=("flow",))
    with pytest.raises(ValueError):
        clip_tensor(frames, flow, labels, idx, channels=("depth",))
    with pytest.raises(ValueError):
        clip_tensor(frames, flow, labels, np.array([0, 20]))


def test_input_channels_and_assembly():
    assert input_channels(("rgb", "flow", "mask")) == 8
    assert input_channels(("rgb",)) == 3
    assert input_channels(("flow", "rgb")) == 5
    assert input_channels(("mask",)) == 3
    frames, flow, labels = _video()
    clips = [make_clip(frames, flow, labels, s, 8.0, t) for s, t in ((0, 1.0), (3, 0.0))]
    batch = collate(clips)
    assert batch["target"].tolist() == [1.0, 0.0]
    parts = assemble_inputs(batch, ("flow", "rgb", "mask"))
    assert parts.dense.shape == (2, 5, 16, 8, 10)
    # RGB first, then flow.
    torch.testing.assert_close(parts.dense[:, :3], batch["rgb"])
    torch.testing.assert_close(parts.dense[:, 3:], batch["flow"])
    assert parts.labels.shape == (2, 16, 8, 10)
    only_mask = assemble_inputs(batch, ("mask",))
    assert only_mask.dense is None and only_mask.labels is batch["labels"]
    with pytest.raises(KeyError):
        assemble_inputs({"rgb": batch["rgb"]}, ("rgb", "flow"))


def test_make_clip_frame_rounding_and_source_window():
    frames, flow, labels = _video(t=60)
    clip = make_clip(frames, flow, labels, 4, 24.0, 0.5, channels=("rgb", "mask"), keep_source=True)
    assert clip["target"] == 0.5
    # 24 fps → 8 fps by frame rounding: every third frame from the start.
    np.testing.assert_array_equal(clip["labels"].numpy(), labels[4:52:3])
    assert clip["source"]["rgb"].shape == (3, 48, 8, 10)
    np.testing.assert_array_equal(clip["source"]["labels"].numpy(), labels[4:52])


def test_frame_differences_keep_the_first_frame_and_invert_by_cumulative_sum():
    rgb = torch.rand(2, 3, 5, 4, 4)
    out = frame_differences(rgb)
    assert torch.equal(out[:, :, 0], rgb[:, :, 0])
    torch.testing.assert_close(out[:, :, 3], rgb[:, :, 3] - rgb[:, :, 2])
    torch.testing.assert_close(torch.cumsum(out, dim=2), rgb)
    with pytest.raises(ValueError, match="clips must be \\[B, C, T, H, W\\], got shape \\(3, 5, 4, 4\\)"):
        frame_differences(rgb[0])


def test_assembly_differences_only_the_rgb_frames():
    rgb, flow = torch.rand(2, 3, 4, 6, 6), torch.rand(2, 2, 4, 6, 6)
    parts = assemble_inputs({"rgb": rgb, "flow": flow}, ("flow", "rgb"), rgb_input="differences")
    assert torch.equal(parts.dense[:, :3], frame_differences(rgb)) and torch.equal(parts.dense[:, 3:], flow)
    assert torch.equal(assemble_inputs({"flow": flow}, ("flow",), rgb_input="differences").dense, flow)
    with pytest.raises(ValueError, match="rgb_input must be one of"):
        assemble_inputs({"rgb": rgb}, ("rgb",), rgb_input="gradients")
