"""Fixtures shared by the tests of :mod:`semstruct.methods.ea3d.segmenter`: one rendered view and a segmenter that memorised it."""

import numpy as np
import pytest
import torch

from semstruct.data.synth.composite_objects import make_composite, render_composite_views
from semstruct.methods.ea3d.segmenter import SegmenterSettings, train_part_segmenter
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

TINY = dict(channels=(8, 16, 32), grounder_channels=(4, 8))


@pytest.fixture(scope="session")
def tiny():
    """Settings of a tiny segmenter and grounder, for tests that train."""
    return dict(TINY)


@pytest.fixture(scope="session")
def view():
    """One 32 × 32 view of a bunny wearing a hat: image (1, 32, 32, 3), part ids (1, 32, 32), nouns."""
    c = make_composite("bunny", ("hat",), np.random.default_rng(0))
    images, part_ids = render_composite_views(c.obj, orbit_pose(30, 25)[None], default_intrinsics(32, 32), 32, 32)
    return images, part_ids, c.obj.part_names


@pytest.fixture(scope="session")
def overfit(view):
    """A tiny segmenter and grounder trained on the one view only, until they have memorised it.

    After 300 steps the hat's box-prompt IoU was 0.818 under the default kernels and 0.795
    under AVX2/AVX-512; after 500 every prompt gives IoU 1.0 under all three.
    """
    images, part_ids, nouns = view
    settings = SegmenterSettings(
        steps=500, batch_size=6, lr=1e-2, image_size=32, train_sizes=(32,), prompt_mix=(0.3, 0.5, 0.2), **TINY
    )
    # Session-scoped fixtures run before the function-scoped one_torch_thread.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    finally:
        torch.set_num_threads(threads)
