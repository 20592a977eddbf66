import numpy as np
import pandas as pd
import pytest
import torch
from scipy import ndimage

from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.methods.ea3d.segmenter.training import SegmenterSettings, train_part_segmenter

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def box_of(mask):
    rows, cols = np.nonzero(mask)
    return np.array([[cols.min(), rows.min(), cols.max(), rows.max()]], dtype=float)


def test_overfits_one_view(view, overfit):
    images, part_ids, nouns = view
    seg, grounder, history = overfit
    for k, noun in enumerate(nouns):
        mask = part_ids[0] == k
        # The click a user makes: the pixel farthest from the part's outline.
        r, c = np.unravel_index(np.argmax(ndimage.distance_transform_edt(np.pad(mask, 1))[1:-1, 1:-1]), mask.shape)
        centre = np.array([[c, r]], dtype=float)
        # Memorised: IoU 1.0 for both prompt kinds (measured under every kernel set). A segmenter
        # that ignores its prompt returns one mask for both parts: as they are disjoint, the two
        # IoUs then sum to at most 1, and one of them is <= 0.5.
        assert iou(segment(seg, images, points=centre)[0], mask) > 0.9, noun
        assert iou(segment(seg, images, boxes=box_of(mask))[0], mask) > 0.9, noun
    assert isinstance(history, pd.DataFrame) and len(history) == 500
    assert list(history.columns) == ["step", "size", "segmenter_loss", "grounder_loss", "seconds"]
    first, last = history.segmenter_loss.iloc[:20].mean(), history.segmenter_loss.iloc[-20:].mean()
    assert last < 0.3 * first
    assert history.grounder_loss.iloc[-50:].mean() < history.grounder_loss.iloc[:20].mean()


def test_training_cycles_sizes_and_is_deterministic(view, tiny):
    images, part_ids, nouns = view
    settings = SegmenterSettings(steps=3, batch_size=2, image_size=32, train_sizes=(16, 32, 48), **tiny)
    a, ga, ha = train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    b, gb, hb = train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    assert ha["size"].tolist() == [16, 32, 48]
    for x, y in zip([*a.state_dict().values(), *ga.state_dict().values()], [*b.state_dict().values(), *gb.state_dict().values()]):
        torch.testing.assert_close(x, y)
    np.testing.assert_allclose(ha.segmenter_loss, hb.segmenter_loss, equal_nan=True)
    assert ga.vocabulary == ("bunny", "hat")


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(steps=0), "SegmenterSettings.steps must be a positive integer"),
        (dict(train_sizes=()), "SegmenterSettings.train_sizes must be a non-empty tuple"),
        (dict(prompt_mix=(0.5, 0.5, 0.5)), "prompt_mix must be three non-negative probabilities"),
        (dict(lr=-1.0), "SegmenterSettings.lr must be positive"),
        (dict(channels=(8,)), "channels must list at least two UNet levels"),
    ],
)
def test_settings_validation(kwargs, match):
    with pytest.raises(ValueError, match=match):
        SegmenterSettings(**kwargs)


def test_input_errors(view, tiny):
    images, part_ids, nouns = view
    settings = SegmenterSettings(steps=1, **tiny)
    with pytest.raises(ValueError, match="part_nouns must hold one list of nouns per view"):
        train_part_segmenter(images, part_ids, [nouns, nouns], settings, progress=False)
    with pytest.raises(ValueError, match=r"view 0 has part id 1 but part_nouns\[0\] lists 1 noun"):
        train_part_segmenter(images, part_ids, [nouns[:1]], settings, progress=False)
