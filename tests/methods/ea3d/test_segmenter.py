import numpy as np
import pandas as pd
import pytest
import torch
from scipy import ndimage

from semstruct.data.synth.composite_objects import make_composite, render_composite_views
from semstruct.methods.ea3d.segmenter import (
    PartSegmenter,
    SegmenterSettings,
    TextGrounder,
    ground_boxes,
    load_segmenter,
    project_box_prompt,
    project_point_prompt,
    relevance_boxes,
    save_segmenter,
    segment,
    train_part_segmenter,
)
from semstruct.render.object_views import orbit_pose
from semstruct.render.raycast import default_intrinsics

pytestmark = [pytest.mark.trains, pytest.mark.usefixtures("one_torch_thread")]

TINY = dict(channels=(8, 16, 32), grounder_channels=(4, 8))


def pinhole(K, pose, point):
    """Hand-written projection: world → camera with the inverse pose, then K."""
    R, C = pose[:3, :3], pose[:3, 3]
    x, y, z = R.T @ (np.asarray(point, float) - C)
    return np.array([K[0, 0] * x / z + K[0, 2], K[1, 1] * y / z + K[1, 2]]), z


@pytest.fixture(scope="module")
def view():
    """One 32 × 32 view of a bunny wearing a hat: image (1, 32, 32, 3), part ids (1, 32, 32), nouns."""
    c = make_composite("bunny", ("hat",), np.random.default_rng(0))
    images, part_ids = render_composite_views(c.obj, orbit_pose(30, 25)[None], default_intrinsics(32, 32), 32, 32)
    return images, part_ids, c.obj.part_names


@pytest.fixture(scope="module")
def overfit(view):
    """A tiny segmenter and grounder trained on the one view only, until they have memorised it.

    After 300 steps the hat's box-prompt IoU was 0.818 under the default kernels and 0.795
    under AVX2/AVX-512; after 500 every prompt gives IoU 1.0 under all three.
    """
    images, part_ids, nouns = view
    settings = SegmenterSettings(
        steps=500, batch_size=6, lr=1e-2, image_size=32, train_sizes=(32,), prompt_mix=(0.3, 0.5, 0.2), **TINY
    )
    # Module-scoped fixtures run before the function-scoped one_torch_thread.
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        return train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    finally:
        torch.set_num_threads(threads)


def iou(a, b):
    return (a & b).sum() / (a | b).sum()


def box_of(mask):
    rows, cols = np.nonzero(mask)
    return np.array([[cols.min(), rows.min(), cols.max(), rows.max()]], dtype=float)


def test_project_point_prompt_is_the_pinhole_projection():
    K = default_intrinsics(64, 48)
    poses = np.stack([orbit_pose(a, e) for a, e in [(0, 10), (70, 35), (200, -5)]])
    p = np.array([0.1, -0.2, 0.3])
    uv = project_point_prompt(p, poses, K)
    assert uv.shape == (3, 2)
    for i, pose in enumerate(poses):
        np.testing.assert_allclose(uv[i], pinhole(K, pose, p)[0], atol=1e-9)
    # The origin projects onto the principal point of an orbit camera.
    np.testing.assert_allclose(project_point_prompt(np.zeros(3), poses, K), np.tile(K[:2, 2], (3, 1)), atol=1e-9)
    # A point behind the camera has no click.
    behind = poses[0][:3, 3] * 1.5
    assert np.isnan(project_point_prompt(behind, poses[:1], K)).all()


def test_project_box_prompt_bounds_the_eight_corners():
    K = default_intrinsics(64, 64)
    poses = np.stack([orbit_pose(30, 20), orbit_pose(135, 45)])
    lo, hi = np.array([-0.2, -0.1, 0.0]), np.array([0.3, 0.2, 0.4])
    boxes = project_box_prompt(lo, hi, poses, K)
    for i, pose in enumerate(poses):
        corners = np.array([pinhole(K, pose, [x, y, z])[0] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
        np.testing.assert_allclose(boxes[i], [*corners.min(0), *corners.max(0)], atol=1e-9)
    # A box around the camera cannot be projected.
    centre = poses[0][:3, 3]
    assert np.isnan(project_box_prompt(centre - 1, centre + 1, poses[:1], K)).all()
    with pytest.raises(ValueError, match="box_min <= box_max"):
        project_box_prompt(hi, lo, poses, K)
    with pytest.raises(ValueError, match=r"poses must have shape \(N, 4, 4\)"):
        project_point_prompt(lo, np.eye(4), K)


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


def test_segment_runs_the_network_at_the_requested_resolution(view):
    images, part_ids, _ = view
    images = np.concatenate([images, images])
    seg = PartSegmenter((4, 8))
    sizes = []
    hook = seg.register_forward_pre_hook(lambda mod, args: sizes.append(tuple(args[0].shape)))
    try:
        full = segment(seg, images, boxes=np.array([[2.0, 3.0, 20.0, 25.0]] * 2))
        low = segment(seg, images, points=np.array([[10.0, 12.0]] * 2), resolution=16)
        high = segment(seg, images, boxes=np.array([[2.0, 3.0, 20.0, 25.0]] * 2), resolution=48)
    finally:
        hook.remove()
    assert sizes == [(2, 3, 32, 32), (2, 3, 16, 16), (2, 3, 48, 48)]
    for m in (full, low, high):
        assert m.shape == (2, 32, 32) and m.dtype == bool


def test_segment_maps_prompts_into_the_resized_frame(view, monkeypatch):
    images = view[0]
    seg = PartSegmenter((4, 8))
    seen = []
    original = seg.encode_prompts

    def spy(size, points=None, boxes=None):
        seen.append((size, points, boxes))
        return original(size, points=points, boxes=boxes)

    monkeypatch.setattr(seg, "encode_prompts", spy)
    segment(seg, images, points=np.array([[7.5, 15.5]]), resolution=16)
    segment(seg, images, boxes=np.array([[-3.0, 0.0, 31.5, 9.0]]), resolution=64)
    assert seen[0][0] == (16, 16)
    # (x + ½)·16/32 − ½
    torch.testing.assert_close(seen[0][1], torch.tensor([[3.5, 7.5]]))
    # Clipped to the image, then (x + ½)·2 − ½.
    torch.testing.assert_close(seen[1][2], torch.tensor([[0.5, 0.5, 62.5, 18.5]]))


def test_invalid_prompts_give_all_false_masks_without_running_the_network(view):
    images = np.repeat(view[0], 4, axis=0)
    seg = PartSegmenter((4, 8))
    batches = []
    hook = seg.register_forward_pre_hook(lambda mod, args: batches.append(args[0].shape[0]))
    try:
        pts = segment(seg, images, points=np.array([[np.nan, 3.0], [32.0, 3.0], [5.0, -0.6], [5.0, 5.0]]))
        bxs = segment(seg, images, boxes=np.array([[10.0, 10.0, 5.0, 20.0], [40.0, 0.0, 50.0, 10.0], [np.nan] * 4, [0, 0, 31, 31]]))
    finally:
        hook.remove()
    assert not pts[:3].any() and not bxs[:3].any()
    assert batches == [1, 1]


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


def test_grounder_word_ids():
    g = TextGrounder(["bunny", "hat", "leaf"], channels=(4, 8))
    assert g.vocabulary == ("bunny", "hat", "leaf")
    ids = g.word_ids(["hat", "the red hat", "Bunny"])
    assert ids.tolist() == [5, 5, 4]
    with pytest.raises(ValueError, match=r"exactly one of the nouns \('bunny', 'hat', 'leaf'\), got 'a hat on a bunny'"):
        g.word_ids(["a hat on a bunny"])
    with pytest.raises(ValueError, match="exactly one of the nouns"):
        g.word_ids(["crown"])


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


def test_training_cycles_sizes_and_is_deterministic(view):
    images, part_ids, nouns = view
    settings = SegmenterSettings(steps=3, batch_size=2, image_size=32, train_sizes=(16, 32, 48), **TINY)
    a, ga, ha = train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    b, gb, hb = train_part_segmenter(images, part_ids, [nouns], settings, progress=False)
    assert ha["size"].tolist() == [16, 32, 48]
    for x, y in zip([*a.state_dict().values(), *ga.state_dict().values()], [*b.state_dict().values(), *gb.state_dict().values()]):
        torch.testing.assert_close(x, y)
    np.testing.assert_allclose(ha.segmenter_loss, hb.segmenter_loss, equal_nan=True)
    assert ga.vocabulary == ("bunny", "hat")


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


def test_input_errors(view):
    images, part_ids, nouns = view
    seg = PartSegmenter((4, 8))
    settings = SegmenterSettings(steps=1, **TINY)
    with pytest.raises(ValueError, match="part_nouns must hold one list of nouns per view"):
        train_part_segmenter(images, part_ids, [nouns, nouns], settings, progress=False)
    with pytest.raises(ValueError, match=r"view 0 has part id 1 but part_nouns\[0\] lists 1 noun"):
        train_part_segmenter(images, part_ids, [nouns[:1]], settings, progress=False)
    with pytest.raises(ValueError, match="images must be uint8"):
        segment(seg, images.astype(np.float32), points=np.zeros((1, 2)))
    with pytest.raises(ValueError, match="exactly one prompt kind"):
        segment(seg, images, points=np.zeros((1, 2)), boxes=np.zeros((1, 4)))
    with pytest.raises(ValueError, match="a text prompt needs a grounder"):
        segment(seg, images, text="hat")
    with pytest.raises(ValueError, match=r"boxes must have shape \(1, 4\)"):
        segment(seg, images, boxes=np.zeros((2, 4)))
    with pytest.raises(ValueError, match="resolution must be a positive integer"):
        segment(seg, images, points=np.zeros((1, 2)), resolution=0)
