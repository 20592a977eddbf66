import math

import numpy as np
import pytest
import torch

from semstruct.methods.cuts.features import collate
from semstruct.methods.cuts.training import (
    DIFFICULTIES,
    MIN_DISTANCE_S,
    CutModel,
    accuracy,
    curriculum,
    train_classifier,
    train_contrastive,
)
from semstruct.nn.losses import soft_cross_entropy

pytestmark = pytest.mark.trains

SIZE, T = 32, 16
# The paper's 0.1 (§6.4.3) diverges in eval mode with these 4-step epochs: batch-norm
# running statistics lag behind weights that move that fast.
LR = 0.01


def _toy_clips(n, seed, *, flip=False, source=False):
    """Positives are bright noisy frames, negatives dark ones (``flip`` swaps the labels)."""
    rng = np.random.default_rng(seed)

    def frames(base, length):
        return torch.from_numpy(np.clip(base + 0.15 * rng.standard_normal((3, length, SIZE, SIZE)), 0, 1).astype(np.float32))

    clips = []
    for i in range(n):
        bright = i % 2 == 0
        base = 0.7 if bright else 0.3
        clip = {"rgb": frames(base, T), "target": float(bright != flip)}
        if source:
            clip["source"] = {"rgb": frames(base, 2 * T)}
        clips.append(clip)
    return clips


def _val_loss(model, clips):
    model.eval()
    with torch.no_grad():
        batch = collate(clips)
        target = torch.stack([1 - batch["target"], batch["target"]], 1)
        return soft_cross_entropy(model(batch), target).item()


@pytest.mark.parametrize(
    ("channels", "expected"),
    [(("rgb", "flow", "mask"), 8), (("rgb",), 3), (("flow",), 2), (("mask",), 3), (("rgb", "mask"), 6)],
)
def test_cut_model_input_channels(channels, expected):
    model = CutModel(channels, width=0.25)
    assert model.r3d.stem[0].in_channels == expected
    assert (model.mask_projection is not None) == ("mask" in channels)


def test_cut_model_forward_all_channels_and_gradients():
    torch.manual_seed(0)
    model = CutModel(width=0.25)
    batch = {
        "rgb": torch.rand(2, 3, T, SIZE, SIZE),
        "flow": torch.randn(2, 2, T, SIZE, SIZE),
        "labels": torch.randint(0, 81, (2, T, SIZE, SIZE)),
    }
    assert model.inputs(batch).shape == (2, 8, T, SIZE, SIZE)
    logits = model(batch)
    assert logits.shape == (2, 2)
    logits.sum().backward()
    assert model.mask_projection.conv.weight.grad.abs().sum() > 0


def test_train_classifier_learns_toy_problem():
    torch.manual_seed(0)
    model = CutModel(("rgb",), width=0.25)
    model, history = train_classifier(
        model, _toy_clips(32, 0), _toy_clips(16, 1), epochs=4, lr=LR, batch_size=8, seed=0, progress=False
    )
    assert len(history.train_loss) == len(history.val_acc) == 4
    assert history.train_acc[-1] > 0.9
    assert accuracy(model, _toy_clips(32, 0)) > 0.9
    assert history.val_loss[-1] < history.val_loss[0]


def test_early_stopping_restores_best_validation_weights():
    torch.manual_seed(0)
    model = CutModel(("rgb",), width=0.25)
    val = _toy_clips(16, 1, flip=True)  # learning the training rule makes validation worse
    model, history = train_classifier(
        model, _toy_clips(32, 0), val, epochs=10, lr=LR, batch_size=8, patience=3, seed=0, progress=False
    )
    best = int(np.argmin(history.val_loss))
    assert history.best_epoch == best
    # Stopped `patience` epochs after the best one, before the epoch budget.
    assert len(history.val_loss) == best + 4 < 10
    assert max(history.val_loss[best + 1 :]) > history.val_loss[best]
    assert _val_loss(model, val) == pytest.approx(history.val_loss[best], rel=1e-5)


@pytest.mark.parametrize("temporal_augmentation", [True, False])
def test_train_contrastive_runs_and_probe_beats_chance(temporal_augmentation):
    torch.manual_seed(0)
    model = CutModel(("rgb",), width=0.25)
    train, val = _toy_clips(32, 0, source=True), _toy_clips(16, 1, source=True)
    model, history = train_contrastive(
        model,
        train,
        val,
        epochs=1,
        lr=LR,
        batch_size=8,
        seed=0,
        probe_epochs=20,
        temporal_augmentation=temporal_augmentation,
        progress=False,
    )
    assert len(history.train_loss) == len(history.val_loss) == 1
    assert all(math.isfinite(v) for v in history.train_loss + history.val_loss + history.probe.val_loss)
    assert accuracy(model, val) > 0.6


def test_train_contrastive_ta_needs_source_window_and_accepts_epoch_function():
    model = CutModel(("rgb",), width=0.25)
    with pytest.raises(KeyError):
        train_contrastive(model, _toy_clips(4, 0), _toy_clips(4, 1), epochs=1, batch_size=4, progress=False)
    seen = []

    def clips_for(epoch):
        seen.append(curriculum(epoch, [1]))
        return _toy_clips(4, epoch)

    train_contrastive(
        model, clips_for, _toy_clips(4, 9), epochs=2, lr=LR, batch_size=4, temporal_augmentation=False,
        probe_epochs=1, progress=False,
    )
    assert seen[-2:] == ["easy", "medium"]


def test_curriculum_boundaries():
    schedule = [2, 4, 6]
    assert [curriculum(e, schedule) for e in range(8)] == [
        "easy", "easy", "medium", "medium", "hard", "hard", "very_hard", "very_hard"
    ]
    assert curriculum(100, []) == "easy"
    assert curriculum(3, [3]) == "medium"
    # Negatives move closer to cuts as difficulty grows (Fig. 6.3).
    distances = [MIN_DISTANCE_S[d] for d in DIFFICULTIES]
    assert distances == sorted(distances, reverse=True) and distances[1] == 2.0
    for bad in ([3, 2], [1, 1], [1, 2, 3, 4]):
        with pytest.raises(ValueError):
            curriculum(0, bad)
    with pytest.raises(ValueError):
        curriculum(-1, schedule)


def test_input_normalization_standardises_dense_channels_and_is_saved():
    rng = np.random.default_rng(0)
    clips = [
        {"rgb": torch.rand(3, T, 8, 8) * 0.5 + 0.25, "flow": torch.from_numpy(0.02 * rng.standard_normal((2, T, 8, 8)).astype(np.float32)), "target": 0.0}
        for _ in range(6)
    ]
    model = CutModel(("rgb", "flow"), width=0.125)
    model.fit_input_normalization(clips)
    batch = collate(clips)
    x = model.inputs(batch)
    np.testing.assert_allclose(x.mean(dim=(0, 2, 3, 4)).numpy(), 0.0, atol=1e-5)
    np.testing.assert_allclose(x.std(dim=(0, 2, 3, 4)).numpy(), 1.0, atol=1e-4)
    # Flow (std 0.02) and RGB (std 0.14) arrive at the same scale.
    assert model.dense_std[3:].max() < 0.05 < model.dense_std[:3].min()
    copy = CutModel(("rgb", "flow"), width=0.125)
    copy.load_state_dict(model.state_dict())
    torch.testing.assert_close(copy.inputs(batch), x)


def test_rgb_differences_are_standardised_apart_from_the_first_frame():
    """With ``rgb_input="differences"`` the network sees frame 0's pixels and then frame-to-frame changes, each
    standardised with its own training statistics; flow keeps its own. Checked against a direct computation."""
    rng = np.random.default_rng(1)
    clips = [
        {"rgb": torch.rand(3, T, 8, 8) * 0.1 + float(rng.uniform(0.2, 0.8)), "flow": torch.from_numpy(0.02 * rng.standard_normal((2, T, 8, 8)).astype(np.float32)), "target": 0.0}
        for _ in range(6)
    ]
    model = CutModel(("rgb", "flow"), width=0.125, rgb_input="differences")
    model.fit_input_normalization(clips)
    batch = collate(clips)
    x = model.inputs(batch)
    rgb = batch["rgb"].double()
    first, changes = rgb[:, :, 0], rgb.diff(dim=2)
    standard = lambda v, dims: (v - v.mean(dim=dims, keepdim=True)) / v.std(dim=dims, keepdim=True)  # noqa: E731
    torch.testing.assert_close(x[:, :3, 0].double(), standard(first.transpose(0, 1), (1, 2, 3)).transpose(0, 1), atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(x[:, :3, 1:].double(), standard(changes.transpose(0, 1), (1, 2, 3, 4)).transpose(0, 1), atol=1e-4, rtol=1e-4)
    flow = batch["flow"].double()
    torch.testing.assert_close(x[:, 3:].double(), standard(flow.transpose(0, 1), (1, 2, 3, 4)).transpose(0, 1), atol=1e-4, rtol=1e-4)
    pixels = CutModel(("rgb", "flow"), width=0.125)
    pixels.fit_input_normalization(clips)
    torch.testing.assert_close(pixels.inputs(batch)[:, :3].double(), standard(rgb.transpose(0, 1), (1, 2, 3, 4)).transpose(0, 1), atol=1e-4, rtol=1e-4)
    with pytest.raises(ValueError, match="rgb_input must be one of \\('pixels', 'differences'\\), got 'edges'"):
        CutModel(("rgb",), rgb_input="edges")


def test_the_rgb_input_is_part_of_a_training_s_identity(tmp_path, monkeypatch):
    """A stored pixel-input training is not restored for a differences model with the same weights and clips."""
    monkeypatch.setenv("SEMSTRUCT_CHECKPOINTS", str(tmp_path))
    clips = _toy_clips(8, 0)
    histories = {}
    for rgb_input in ("pixels", "differences"):
        torch.manual_seed(0)
        model = CutModel(("rgb",), width=0.125, rgb_input=rgb_input)
        _, histories[rgb_input] = train_classifier(model, clips, clips, epochs=1, lr=LR, batch_size=4, progress=False)
    assert len([p for p in tmp_path.iterdir() if p.name.startswith("cut_xe-")]) == 2
    assert histories["pixels"].train_loss != histories["differences"].train_loss


def test_label_differences_follow_the_first_frame_s_projection_at_the_scale_of_the_training_changes():
    """With ``mask_input="differences"`` the projected labels enter as frame 0's projection, then the change of the
    projection divided by its standard deviation over the training clips (fixed at the initial weights)."""
    torch.manual_seed(0)  # the projection's initial weights
    g = torch.Generator().manual_seed(0)
    clips = []
    for _ in range(5):
        labels = torch.zeros(T, 8, 8, dtype=torch.long)
        labels[:, 2:6, 2:6] = 1 + int(torch.randint(0, 3, (1,), generator=g))
        for t in range(T):  # an actor's outline moves one column per frame: a few pixels change label
            labels[t, :, (t % 8)] = 0
        clips.append({"labels": labels, "target": 0.0})
    model = CutModel(("mask",), width=0.125, mask_input="differences")
    model.fit_input_normalization(clips)
    batch = collate(clips)
    with torch.no_grad():
        projected = model.mask_projection(batch["labels"]).double()  # [B, 3, T, H, W]
        x = model.inputs(batch).double()
    changes = projected.diff(dim=2)
    torch.testing.assert_close(x[:, :, 0], projected[:, :, 0])
    torch.testing.assert_close(x[:, :, 1:], changes / changes.std(), atol=1e-5, rtol=1e-5)
    assert 0.0 < float(model.mask_change_std) < 1.0  # sparse changes: standardising scales them up
    labels_model = CutModel(("mask",), width=0.125)
    labels_model.load_state_dict(model.state_dict())
    with torch.no_grad():
        torch.testing.assert_close(labels_model.inputs(batch).double(), projected)
    with pytest.raises(ValueError, match="mask_input must be one of \\('labels', 'differences'\\), got 'edges'"):
        CutModel(("mask",), mask_input="edges")


def test_the_mask_input_is_part_of_a_training_s_identity(tmp_path, monkeypatch):
    monkeypatch.setenv("SEMSTRUCT_CHECKPOINTS", str(tmp_path))
    clips = [{"labels": torch.randint(0, 3, (T, 8, 8)), "target": float(i % 2)} for i in range(8)]
    for mask_input in ("labels", "differences"):
        torch.manual_seed(0)
        train_classifier(CutModel(("mask",), width=0.125, mask_input=mask_input), clips, clips, epochs=1, lr=LR, batch_size=4,
                         progress=False)
    assert len([p for p in tmp_path.iterdir() if p.name.startswith("cut_xe-")]) == 2


def test_mask_only_model_has_no_dense_statistics():
    model = CutModel(("mask",), width=0.125)
    assert model.dense_mean.numel() == 0
    model.fit_input_normalization([{"labels": torch.zeros(T, 8, 8, dtype=torch.long), "target": 0.0}])
    assert model.inputs({"labels": torch.zeros(1, T, 8, 8, dtype=torch.long)}).shape == (1, 3, T, 8, 8)


def test_lr_factor_warms_up_then_decays_to_zero():
    from semstruct.methods.cuts.training import lr_factor

    total, warm = 100, 10
    f = np.array([lr_factor(s, total, warm) for s in range(total)])
    np.testing.assert_allclose(f[:warm], np.arange(1, warm + 1) / warm)
    assert f[warm] == pytest.approx(1.0) and np.all(np.diff(f[warm:]) <= 1e-12) and f[-1] < 0.01
    assert lr_factor(total + 5, total, warm) == 0.0


def test_make_optimizer_names():
    from semstruct.methods.cuts.training import make_optimizer

    params = [torch.nn.Parameter(torch.zeros(2))]
    assert isinstance(make_optimizer("sgd", params, lr=0.1, momentum=0.9), torch.optim.SGD)
    adam = make_optimizer("adamw", params, lr=1e-3, momentum=0.8)
    assert isinstance(adam, torch.optim.AdamW) and adam.param_groups[0]["betas"][0] == 0.8
    with pytest.raises(ValueError, match="optimizer"):
        make_optimizer("lbfgs", params, lr=1.0, momentum=0.0)


@pytest.fixture(scope="module")
def real_clips(tmp_path_factory):
    """Start-task clips of two edited videos of the Chapter 6 generator, through mp4, cut detection and flow."""
    from semstruct.methods.cuts.dataset import make_edited_corpus, prepare_video, task_clips

    rng = np.random.default_rng(0)
    corpus = make_edited_corpus(rng, 2, fps=16.0, size=24, take_seconds=24.0, takes_per_video=2, clip_seconds=(3.0, 6.0),
                                n_clips=(4, 5), editor_noise=0.1, actor_scale=1.8, progress=False)
    d = tmp_path_factory.mktemp("mp4")
    videos = [prepare_video(f"v{i}", e.frames, e.fps, e.class_maps, true_cuts=e.cuts, mp4_dir=d) for i, (e, _) in enumerate(corpus)]
    return [c for v in videos for c in task_clips(v, "start", rng, negatives_per_cut=1.0)]


@pytest.mark.parametrize("channels", [("rgb",), ("rgb", "flow", "mask")], ids="+".join)
def test_tiny_model_fits_a_small_set_of_real_clips(real_clips, channels):
    """The optimisation works on the chapter's own data: AdamW with warm-up and cosine decay fits a dozen-odd
    clips of the generator's edited videos (hard and soft positives, negatives) in eval mode, where the chance
    rate is one half. Measured 1.0 on both channel sets; the bound leaves room for other CPUs' kernels."""
    clips = real_clips[:16]
    assert 0.3 < np.mean([c["target"] >= 0.5 for c in clips]) < 0.7
    torch.manual_seed(0)
    model = CutModel(channels, width=0.125, stem_pool=True)
    model, history = train_classifier(model, clips, clips, epochs=25, lr=3e-3, optimizer="adamw", batch_size=8,
                                      patience=25, seed=0, progress=False)
    assert accuracy(model, clips) >= 0.9
    assert min(history.val_loss) < 0.5 * history.val_loss[0]
