import numpy as np
import pytest
import torch

from semstruct.methods.ea3d.segmenter.checkpoint import load_segmenter, save_segmenter
from semstruct.methods.ea3d.segmenter.grounding import ground_boxes
from semstruct.methods.ea3d.segmenter.inference import segment

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]


def test_save_load_round_trip(view, overfit, tmp_path):
    images = view[0]
    seg, grounder, _ = overfit
    path = save_segmenter(tmp_path / "models" / "segmenter.pt", seg, grounder)
    seg2, grounder2 = load_segmenter(path)
    assert grounder2.vocabulary == grounder.vocabulary and seg2.channels == seg.channels
    box = np.array([[2.0, 3.0, 25.0, 28.0]])
    np.testing.assert_array_equal(segment(seg, images, boxes=box), segment(seg2, images, boxes=box))
    np.testing.assert_array_equal(ground_boxes(grounder, images, "hat"), ground_boxes(grounder2, images, "hat"))
    save_segmenter(tmp_path / "alone.pt", seg)
    assert load_segmenter(tmp_path / "alone.pt")[1] is None
    with pytest.raises(FileNotFoundError, match="part segmenter file not found"):
        load_segmenter(tmp_path / "missing.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "foreign.pt")
    with pytest.raises(ValueError, match="is not a part segmenter file"):
        load_segmenter(tmp_path / "foreign.pt")
    (tmp_path / "text.pt").write_text("hello")
    with pytest.raises(ValueError, match="is not a part segmenter file"):
        load_segmenter(tmp_path / "text.pt")
