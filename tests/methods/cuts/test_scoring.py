"""Tests for semstruct.methods.cuts.scoring (dense cut curves and the editing aids of §6.6)."""

import numpy as np
import pytest
import torch

from semstruct.methods.cuts.features import clip_tensor, collate
from semstruct.methods.cuts.scoring import (
    CutCurves,
    CutModels,
    avoid_regions,
    candidate_clip,
    cut_points,
    load_cut_models,
    save_cut_models,
    score_curves,
    snap_selection,
)
from semstruct.methods.cuts.training import CutModel

CHANNELS = ("rgb", "flow")
FPS, SIZE, T = 16.0, 32, 64


def _tiny_models(seed=0, channels=CHANNELS, stem_pool=False, rgb_input="pixels", mask_input="labels"):
    torch.manual_seed(seed)
    nets = [CutModel(channels, width=0.125, stem_pool=stem_pool, rgb_input=rgb_input, mask_input=mask_input).eval() for _ in range(2)]
    return CutModels(start=nets[0], end=nets[1], channels=channels, width=0.125, size=SIZE, fps=FPS, stem_pool=stem_pool,
                     rgb_input=rgb_input, mask_input=mask_input)


@pytest.fixture(scope="module")
def video():
    rng = np.random.default_rng(0)
    frames = rng.integers(0, 256, (T, SIZE, SIZE, 3), dtype=np.uint8)
    flow = rng.normal(size=(T, SIZE, SIZE, 2)).astype(np.float32)
    return frames, flow


def test_cut_points_on_hand_made_curve():
    curve = np.zeros(40)
    curve[[10, 35]] = [0.95, 0.92]
    curve[22] = 0.85  # a peak below the threshold
    assert cut_points(curve, 10.0).tolist() == [10, 35]
    assert cut_points(curve, 10.0, threshold=0.8).tolist() == [10, 22, 35]
    assert cut_points(curve, 10.0).dtype == np.int64


def test_cut_points_at_first_and_last_frame():
    curve = np.linspace(0.0, 1.0, 30)
    assert cut_points(curve, 10.0, threshold=0.5).tolist() == [29]
    assert cut_points(curve[::-1], 10.0, threshold=0.5).tolist() == [0]
    # NaN (no full window) does not hide a maximum next to it.
    with_nan = np.concatenate([[np.nan] * 5, curve[::-1], [np.nan] * 5])
    assert cut_points(with_nan, 10.0, threshold=0.5).tolist() == [5]


def test_cut_points_min_gap_keeps_the_higher_peak():
    curve = np.zeros(60)
    curve[[10, 14, 40]] = [0.91, 0.97, 0.93]
    assert cut_points(curve, 10.0, min_gap_s=1.0).tolist() == [14, 40]
    assert cut_points(curve, 10.0, min_gap_s=0.3).tolist() == [10, 14, 40]
    assert cut_points(curve, 10.0, min_gap_s=0.0).tolist() == [10, 14, 40]
    with pytest.raises(ValueError, match="min_gap_s"):
        cut_points(curve, 10.0, min_gap_s=-1.0)


def test_avoid_regions_on_hand_made_curves():
    start = np.full(50, 0.5)
    end = np.full(50, 0.5)
    start[5:15] = end[5:15] = 0.05  # both low: avoid, 10 frames = 1 s
    start[20:30] = 0.05  # only start low: the end model still allows a cut
    start[33:35] = end[33:35] = 0.0  # too short (0.2 s)
    start[36:] = np.nan  # undefined start: the end score alone decides
    end[40:] = 0.0
    curves = CutCurves(start=start, end=end, fps=10.0)
    # The cut before frame t pairs end[t - 1] with start[t], so end-low runs shift by one frame.
    assert avoid_regions(curves) == [(6, 15), (41, 50)]
    assert avoid_regions(curves, min_length_s=0.1) == [(6, 15), (34, 35), (41, 50)]
    assert avoid_regions(curves, threshold=0.01) == [(41, 50)]


def test_snap_selection():
    starts, ends = [0, 20, 50], [15, 45, 70]
    assert snap_selection((18, 50), starts, ends) == (20, 45)
    assert snap_selection((40, 66), starts, ends) == (50, 70)
    # No candidates: the selection stays as it is.
    assert snap_selection((18, 50), [], []) == (18, 50)
    # No end point after the snapped start: the end stays.
    assert snap_selection((48, 60), starts, [15]) == (50, 60)
    with pytest.raises(ValueError, match="before its start"):
        snap_selection((10, 5), starts, ends)


def test_candidate_clip_length_limits():
    start = np.zeros(200)
    end = np.zeros(200)
    start[[10, 100]] = [0.9, 1.0]
    end[[25, 119, 190]] = [1.0, 0.8, 0.99]
    curves = CutCurves(start=start, end=end, fps=10.0)
    starts, ends = [10, 100], [25, 119, 190]
    # 100→190 is 9.1 s and the best product (0.99); 10→25 (1.6 s) is too short.
    assert candidate_clip(curves, starts, ends) == (100, 190)
    assert candidate_clip(curves, starts, ends, max_length_s=5.0) == (100, 119)
    assert candidate_clip(curves, starts, ends, min_length_s=1.0, max_length_s=1.6) == (10, 25)
    assert candidate_clip(curves, starts, ends, min_length_s=20.0, max_length_s=25.0) is None
    assert candidate_clip(curves, [], ends) is None


@pytest.mark.parametrize(("stem_pool", "rgb_input"), [(False, "pixels"), (True, "pixels"), (True, "differences")])
def test_save_load_round_trip(tmp_path, video, stem_pool, rgb_input):
    # Neither the stem pool nor the RGB input has weights: only the stored configuration can rebuild the same network.
    models = _tiny_models(stem_pool=stem_pool, rgb_input=rgb_input)
    for net in (models.start, models.end):
        net.first_frame_std.fill_(2.0)  # as if fitted: the file must carry the first frame's statistics too
    path = save_cut_models(tmp_path / "sub" / "models.pt", models)
    back = load_cut_models(path)
    assert back.config == models.config and back.stem_pool == stem_pool and back.rgb_input == rgb_input
    assert back.start.rgb_input == rgb_input and float(back.end.first_frame_std[0]) == 2.0
    frames, flow = video
    batch = collate([clip_tensor(frames, flow, None, np.arange(i, i + 16), channels=CHANNELS) for i in range(4)])
    with torch.no_grad():
        for task in ("start", "end"):
            assert torch.equal(getattr(models, task)(batch), getattr(back, task)(batch))


def test_label_differences_survive_the_round_trip(tmp_path):
    models = _tiny_models(channels=("rgb", "mask"), mask_input="differences")
    for net in (models.start, models.end):
        net.mask_change_std.fill_(0.25)
    back = load_cut_models(save_cut_models(tmp_path / "models.pt", models))
    assert back.mask_input == "differences" and back.end.mask_input == "differences" and float(back.end.mask_change_std) == 0.25
    batch = {"rgb": torch.rand(2, 3, 16, SIZE, SIZE), "labels": torch.randint(0, 5, (2, 16, SIZE, SIZE))}
    with torch.no_grad():
        assert torch.equal(models.start(batch), back.start(batch))


def test_a_file_from_before_rgb_and_label_differences_loads_as_pixels_and_labels(tmp_path):
    models = _tiny_models()
    path = save_cut_models(tmp_path / "models.pt", models)
    blob = torch.load(path, weights_only=True)
    del blob["config"]["rgb_input"], blob["config"]["mask_input"]
    for task in ("start", "end"):
        del blob[task]["first_frame_mean"], blob[task]["first_frame_std"], blob[task]["mask_change_std"]
    torch.save(blob, path)
    back = load_cut_models(path)
    assert back.rgb_input == "pixels" and back.start.rgb_input == "pixels"
    assert back.mask_input == "labels" and back.start.mask_input == "labels"
    assert torch.equal(back.start.r3d.fc.weight, models.start.r3d.fc.weight)


def test_load_errors(tmp_path):
    with pytest.raises(FileNotFoundError, match="missing.pt"):
        load_cut_models(tmp_path / "missing.pt")
    junk = tmp_path / "junk.pt"
    junk.write_bytes(b"certainly not a torch file" * 10)
    with pytest.raises(ValueError, match="junk.pt"):
        load_cut_models(junk)
    other = tmp_path / "other.pt"
    torch.save({"weights": torch.zeros(3)}, other)
    with pytest.raises(ValueError, match="other.pt.*format"):
        load_cut_models(other)


def test_score_curves_nan_layout_and_stride(video):
    frames, flow = video
    models = _tiny_models()
    curves = score_curves(models, frames, flow, stride=1, progress=False)
    n_src = 32  # 2 s at 16 fps
    assert curves.start.shape == curves.end.shape == (T,) and curves.fps == FPS
    assert np.flatnonzero(np.isfinite(curves.start)).tolist() == list(range(T - n_src + 1))
    assert np.flatnonzero(np.isfinite(curves.end)).tolist() == list(range(n_src - 1, T))
    for curve in (curves.start, curves.end):
        finite = curve[np.isfinite(curve)]
        assert finite.min() >= 0.0 and finite.max() <= 1.0
    strided = score_curves(models, frames, flow, stride=2, progress=False)
    scored = np.append(np.arange(0, T - n_src + 1, 2), T - n_src)
    np.testing.assert_allclose(strided.start[scored], curves.start[scored], rtol=1e-5)
    np.testing.assert_allclose(strided.end[scored + n_src - 1], curves.end[scored + n_src - 1], rtol=1e-5)
    assert np.array_equal(np.isnan(strided.start), np.isnan(curves.start))
    with pytest.raises(ValueError, match="fewer than one"):
        score_curves(models, frames[:20], flow[:20], progress=False)
