import numpy as np
import pytest
import torch

from semstruct.methods.ea3d.segmenter.grounding import ground_boxes, relevance_boxes
from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_relevance_boxes_take_the_largest_component():
    logits = torch.full((3, 12, 16), -5.0)
    logits[0, 2:5, 3:9] = 4.0  # 18 pixels
    logits[0, 8:10, 12:14] = 4.0  # 4 pixels
    logits[1, 6, 6] = 0.1
    boxes = relevance_boxes(logits)
    np.testing.assert_array_equal(boxes[0], [3, 2, 8, 4])
    np.testing.assert_array_equal(boxes[1], [6, 6, 6, 6])
    assert np.isnan(boxes[2]).all()


def test_text_prompt_goes_through_the_grounder_box(view, monkeypatch):
    images = view[0]
    seg = PartSegmenter((4, 8))
    grounder = TextGrounder(["hat", "bunny"], channels=(4, 8))

    def relevance(x, ids):
        out = torch.full((len(x), *x.shape[2:]), -1.0)
        out[:, 4:10, 6:20] = 1.0
        return out

    monkeypatch.setattr(grounder, "forward", relevance)
    np.testing.assert_array_equal(ground_boxes(grounder, images, "the hat"), [[6, 4, 19, 9]])
    # At resolution 16 the box (columns 6–15, rows 4–9 of the 16 × 16 map) is reported in the 32 × 32 frame.
    np.testing.assert_allclose(ground_boxes(grounder, images, "hat", resolution=16), [[12.5, 8.5, 30.5, 18.5]])
    np.testing.assert_array_equal(
        segment(seg, images, text="hat", grounder=grounder),
        segment(seg, images, boxes=np.array([[6.0, 4.0, 19.0, 9.0]])),
    )
