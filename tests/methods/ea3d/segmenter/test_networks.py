import numpy as np
import pytest
import torch

from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder

pytestmark = pytest.mark.usefixtures("one_torch_thread")


def test_prompt_channels():
    seg = PartSegmenter((4, 8), point_sigma=0.1)
    heat = seg.encode_prompts((10, 20), points=torch.tensor([[3.0, 4.0]]))
    assert heat.shape[:2] == (1, seg.prompt_channels) and heat.shape[2:] == (10, 20)
    sigma = 0.1 * 15
    assert heat[0, 0, 4, 3] == pytest.approx(1.0)
    assert heat[0, 0, 6, 4] == pytest.approx(np.exp(-(1 + 4) / (2 * sigma**2)), rel=1e-5)
    assert (heat[0, -1] == 0).all()
    box = seg.encode_prompts((10, 20), boxes=torch.tensor([[2.0, 1.0, 5.0, 3.0], [7.2, 4.3, 7.4, 4.5]]))
    expected = np.zeros((10, 20))
    expected[1:4, 2:6] = 1
    np.testing.assert_array_equal(box[0, -1].numpy(), expected)
    assert (box[:, :-1] == 0).all()
    # A box too thin to hold a pixel centre marks the pixel nearest to its centre.
    assert box[1, -1].nonzero().tolist() == [[4, 7]]


def test_grounder_word_ids():
    g = TextGrounder(["bunny", "hat", "leaf"], channels=(4, 8))
    assert g.vocabulary == ("bunny", "hat", "leaf")
    ids = g.word_ids(["hat", "the red hat", "Bunny"])
    assert ids.tolist() == [5, 5, 4]
    with pytest.raises(ValueError, match=r"exactly one of the nouns \('bunny', 'hat', 'leaf'\), got 'a hat on a bunny'"):
        g.word_ids(["a hat on a bunny"])
    with pytest.raises(ValueError, match="exactly one of the nouns"):
        g.word_ids(["crown"])
