"""Tests for semstruct.methods.cuts.suggestion (the "where to cut" tool of §6.6) and its figure."""

import json

import numpy as np
import pytest
import torch
from matplotlib.figure import Figure

from semstruct.data.formats.video import write_mp4
from semstruct.data.synth.footage import generate_footage
from semstruct.methods.cuts.plots import plot_cut_curves, plot_suggestion
from semstruct.methods.cuts.scoring import CutModels
from semstruct.methods.cuts.suggestion import resample_for_models, suggest_cuts
from semstruct.methods.cuts.training import CutModel

VIDEO_FPS = 30.0


def _tiny_models(channels=("rgb", "flow")):
    torch.manual_seed(0)
    nets = [CutModel(channels, width=0.125).eval() for _ in range(2)]
    return CutModels(start=nets[0], end=nets[1], channels=channels, width=0.125, size=32, fps=16.0)


@pytest.fixture(scope="module")
def video(tmp_path_factory):
    """A 4-second 30-fps 48×36 mp4 (wider than high, so it is centre-cropped)."""
    footage = generate_footage(np.random.default_rng(0), n_frames=120, width=48, height=36, fps=VIDEO_FPS)
    return write_mp4(tmp_path_factory.mktemp("cuts") / "take.mp4", footage.frames, VIDEO_FPS)


@pytest.fixture(scope="module")
def suggestion(video):
    return suggest_cuts(video, _tiny_models(), threshold=0.0, min_gap_s=0.5, snap=(0.4, 3.5), progress=False)


def test_resample_30_to_16_fps():
    frames = np.zeros((60, 36, 48, 3), np.uint8)
    frames[:, :, 6:42] = np.arange(60, dtype=np.uint8)[:, None, None, None]  # the centre square holds the frame number
    small, index = resample_for_models(frames, VIDEO_FPS, _tiny_models())
    assert small.shape == (32, 32, 32, 3) and small.dtype == np.uint8
    assert index.tolist() == [int(i * 30 / 16) for i in range(32)]
    assert index[-1] == 58 and index.dtype == np.int64
    np.testing.assert_array_equal(small[:, 16, 16, 0], index)
    # The crop drops the black side bars entirely.
    assert (small[1:] > 0).all()


def test_resample_upsamples_a_slow_video():
    frames = np.zeros((10, 20, 20, 3), np.uint8)
    small, index = resample_for_models(frames, 8.0, _tiny_models())
    assert len(small) == 20 and index.tolist() == [i // 2 for i in range(20)]


def test_suggest_cuts_json(suggestion, video):
    result = suggestion.to_json()
    assert set(result) >= {
        "video", "fps", "n_frames", "duration_s", "model", "curves", "start_points", "end_points",
        "avoid", "candidate", "snapped", "realtime_factor",
    }
    assert result["video"] == str(video)
    assert result["fps"] == pytest.approx(VIDEO_FPS) and result["n_frames"] == 120
    assert result["duration_s"] == pytest.approx(4.0)
    assert result["model"]["channels"] == ["rgb", "flow"] and result["model"]["fps"] == 16.0
    curves = result["curves"]
    assert len(curves["time_s"]) == len(curves["start"]) == len(curves["end"]) == 64
    assert curves["start"][-1] is None and curves["end"][0] is None  # no full 2-s window there
    assert result["start_points"] and result["end_points"]
    for point in result["start_points"] + result["end_points"]:
        # Frames are the user's 30-fps frames, times their times.
        assert 0 <= point["frame"] < 120 and point["time_s"] == pytest.approx(point["frame"] / VIDEO_FPS)
        assert 0.0 <= point["score"] <= 1.0
    times = [p["time_s"] for p in result["start_points"] + result["end_points"]]
    times += [t for a in result["avoid"] for t in (a["start_s"], a["end_s"])]
    for clip in (result["candidate"], result["snapped"]):
        if clip is not None:
            assert clip["start_s"] < clip["end_s"]
            times += [clip["start_s"], clip["end_s"]]
    assert all(0.0 <= t <= result["duration_s"] for t in times)
    assert result["snapped"]["requested"] == [0.4, 3.5]
    assert result["realtime_factor"] > 0
    assert json.loads(json.dumps(result, allow_nan=False)) == result


def test_snapped_selection_lands_on_candidates(suggestion):
    result = suggestion.to_json()
    snapped = result["snapped"]
    assert snapped["start_frame"] in [p["frame"] for p in result["start_points"]]
    end_frames = [p["frame"] for p in result["end_points"]]
    assert snapped["end_frame"] in end_frames or snapped["end_s"] == pytest.approx(3.5 + 1 / VIDEO_FPS, abs=0.1)


def test_too_short_video(tmp_path):
    footage = generate_footage(np.random.default_rng(1), n_frames=45, width=32, height=32, fps=VIDEO_FPS)
    path = write_mp4(tmp_path / "short.mp4", footage.frames, VIDEO_FPS)
    with pytest.raises(ValueError, match=r"short\.mp4 is 1\.50 s long.*at least 2\.00 s"):
        suggest_cuts(path, _tiny_models(), progress=False)


def test_unreadable_and_missing_videos(tmp_path):
    empty = tmp_path / "empty.mp4"
    empty.write_bytes(b"")
    junk = tmp_path / "junk.mp4"
    junk.write_bytes(b"not a video at all" * 100)
    for path in (empty, junk):
        with pytest.raises(ValueError, match=path.name):
            suggest_cuts(path, _tiny_models(), progress=False)
    with pytest.raises(FileNotFoundError, match="missing.mp4"):
        suggest_cuts(tmp_path / "missing.mp4", _tiny_models(), progress=False)


def test_mask_model_is_refused(video):
    with pytest.raises(ValueError, match="mask channel.*Mask R-CNN.*without the mask channel"):
        suggest_cuts(video, _tiny_models(("rgb", "flow", "mask")), progress=False)


def test_bad_snap_selection(video):
    with pytest.raises(ValueError, match="after the end"):
        suggest_cuts(video, _tiny_models(), snap=(9.0, 10.0), progress=False)
    with pytest.raises(ValueError, match="start <= end"):
        suggest_cuts(video, _tiny_models(), snap=(3.0, 1.0), progress=False)


def test_plots(suggestion):
    fig = plot_suggestion(suggestion, cuts_s=[1.0, 2.5])
    assert isinstance(fig, Figure)
    ax = fig.axes[0]
    labels = ax.get_legend_handles_labels()[1]
    assert {"start", "end", "start point", "end point", "shot cut"} <= set(labels)
    t = np.linspace(0, 3, 31)
    bare = plot_cut_curves(t, np.full(31, 0.5), np.full(31, np.nan), avoid=[(1.0, 2.0)], candidate=(0.5, 2.5))
    assert {"avoid", "candidate clip"} <= set(bare.axes[0].get_legend_handles_labels()[1])
    with pytest.raises(ValueError, match="one length"):
        plot_cut_curves(t, np.zeros(30), np.zeros(31))
