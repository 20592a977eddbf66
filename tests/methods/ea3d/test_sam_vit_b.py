"""The SAM adapter against the real ``vit_b`` architecture of ``segment_anything`` (random weights, saved and loaded back).

Building, saving (375 MB) and running the 94 M-parameter ViT-B at 1024 x 1024 takes about
1.5 minutes on two CPU cores, so the test runs only with ``SEMSTRUCT_HEAVY_TESTS=1``; the
fast tests (``test_sam_adapter.py``) use a one-block SAM of the same classes.
"""

import importlib.util
import os

import numpy as np
import pytest
import torch

pytestmark = [
    pytest.mark.slow,
    pytest.mark.skipif(importlib.util.find_spec("segment_anything") is None, reason="needs segment_anything==1.0"),
    pytest.mark.skipif(os.environ.get("SEMSTRUCT_HEAVY_TESTS") != "1", reason="full-size SAM vit_b: set SEMSTRUCT_HEAVY_TESTS=1 (about 1.5 min)"),
]


def test_real_vit_b_weights_round_trip_through_the_adapter_and_match_sam_forward(tmp_path, one_torch_thread):
    from PIL import Image

    from semstruct.methods.ea3d.sam_adapter import SamSegmenter, import_segment_anything, load_sam

    torch.manual_seed(0)
    reference = import_segment_anything("build_sam").sam_model_registry["vit_b"](checkpoint=None).eval()
    assert sum(p.numel() for p in reference.parameters()) == 93_735_472  # SAM ViT-B as released
    path = tmp_path / "sam_vit_b_random.pth"
    torch.save(reference.state_dict(), path)
    loaded = load_sam(path, "vit_b")
    for (name, a), (_, b) in zip(reference.state_dict().items(), loaded.state_dict().items()):
        assert torch.equal(a, b), name
    image = np.random.default_rng(0).integers(0, 256, (1, 48, 64, 3), dtype=np.uint8)
    mask = SamSegmenter(loaded).segment(image, points=np.array([[20.0, 30.0]]))[0]
    # The package's own end-to-end path on the same resized image and prompt.
    x = torch.from_numpy(np.array(Image.fromarray(image[0]).resize((1024, 768), Image.BILINEAR))).permute(2, 0, 1)
    coords = torch.tensor([[[20.0 * 1024 / 64, 30.0 * 768 / 48]]])
    with torch.no_grad():
        out = reference([{"image": x, "original_size": (48, 64), "point_coords": coords, "point_labels": torch.tensor([[1]])}], multimask_output=False)
    np.testing.assert_array_equal(mask, out[0]["masks"][0, 0].numpy())
