import numpy as np
import pytest

from semstruct.data.synth.composite_objects import (
    ITEM_NOUNS,
    MAX_ITEMS,
    SUPPORT_ITEMS,
    SUPPORTS,
    make_composite,
    random_composite,
    render_composite_views,
)
from semstruct.data.synth.objects import PALETTE
from semstruct.render.object_views import orbit_pose, render_object
from semstruct.render.raycast import default_intrinsics

CASES = [(s, (i,)) for s, items in SUPPORT_ITEMS.items() for i in items] + [
    ("leaf", ("ladybug", "mug")),
    ("leaf", ("bird", "mouse")),
]
ORBIT = np.stack([orbit_pose(a, 20) for a in range(0, 360, 45)])


@pytest.fixture(scope="module")
def composites():
    return {case: make_composite(*case, np.random.default_rng(i)) for i, case in enumerate(CASES)}


def test_tables():
    assert SUPPORTS == ("leaf", "bunny", "pear")
    assert set(ITEM_NOUNS) == {i for items in SUPPORT_ITEMS.values() for i in items}
    assert {"ladybug", "mouse", "bird", "mug"} <= set(SUPPORT_ITEMS["leaf"])
    assert set(MAX_ITEMS) == set(SUPPORTS)


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join([c[0], *c[1]]))
def test_parts_are_the_prompt_nouns_in_the_canonical_pose(composites, case):
    support, items = case
    c = composites[case]
    obj = c.obj
    assert c.support == support and c.items == items and obj.category == support
    assert obj.part_names == (support, *items)
    assert obj.caption == c.caption
    assert len(c.item_phrases) == len(items)
    for noun, phrase in zip(items, c.item_phrases):
        assert phrase.split()[-1] == noun and phrase in c.caption
    F = len(obj.mesh.faces)
    assert obj.face_parts.shape == (F,) and obj.face_colors.shape == (F, 3) and obj.face_colors.dtype == np.uint8
    assert set(np.unique(obj.face_parts)) == set(range(len(obj.part_names)))
    v = obj.mesh.vertices
    assert np.linalg.norm(v, axis=1).max() == pytest.approx(1.0)
    np.testing.assert_allclose((v.min(0) + v.max(0)) / 2, 0, atol=1e-12)
    # Closed primitives, not booleaned: every edge has exactly two faces.
    assert obj.mesh.is_watertight
    # Items sit on top of their support.
    support_z = v[np.unique(obj.mesh.faces[obj.part_mask(support)])][:, 2]
    for noun in items:
        item_z = v[np.unique(obj.mesh.faces[obj.part_mask(noun)])][:, 2]
        assert item_z.mean() > np.median(support_z)


def test_captions(composites):
    assert composites[("leaf", ("ladybug",))].caption == "a ladybug on a leaf"
    assert composites[("leaf", ("mouse",))].caption == "a mouse on a leaf"
    assert composites[("pear", ("stem",))].caption == "a pear with its stem"
    assert composites[("pear", ("candle",))].caption == "a pear with a candle"
    assert composites[("bunny", ("crown",))].caption.endswith("bunny wearing a golden crown")
    hat = composites[("bunny", ("hat",))]
    words = hat.caption.split()
    assert words[0] == "a" and "bunny wearing a" in hat.caption and words[-1] == "hat"
    # The hat's colour is named and differs from the bunny's, so a prompt can tell them apart.
    bunny_colour = next(w for w in words[: words.index("wearing")] if w in PALETTE)
    assert words[-2] in PALETTE and words[-2] != bunny_colour
    bird = composites[("leaf", ("bird",))]
    assert bird.item_phrases[0].split()[-2] in PALETTE  # Ch. 4 items keep their colour word
    assert bird.caption == f"{bird.item_phrases[0]} on a leaf"
    two = composites[("leaf", ("ladybug", "mug"))]
    assert two.caption == f"a ladybug and {two.item_phrases[1]} on a leaf"
    assert two.item_phrases[1].split()[-2] in PALETTE


@pytest.mark.parametrize("case", [("leaf", ("ladybug", "mug")), ("leaf", ("bird", "mouse"))], ids=lambda c: "-".join(c[1]))
def test_two_items_do_not_overlap(composites, case):
    obj = composites[case].obj
    boxes = []
    for noun in case[1]:
        xy = obj.mesh.vertices[np.unique(obj.mesh.faces[obj.part_mask(noun)])][:, :2]
        boxes.append((xy.min(0), xy.max(0)))
    (lo0, hi0), (lo1, hi1) = boxes
    assert (hi0 < lo1).any() or (hi1 < lo0).any()


@pytest.mark.parametrize("case", CASES, ids=lambda c: "-".join([c[0], *c[1]]))
def test_every_item_is_visible_from_most_orbit_views(composites, case):
    obj = composites[case].obj
    _, part_ids = render_composite_views(obj, ORBIT, default_intrinsics(64, 64), 64, 64)
    for k, noun in enumerate(obj.part_names):
        seen = ((part_ids == k).sum((1, 2)) >= 6).sum()
        assert seen >= 6, f"{noun} visible in only {seen} of 8 views"


def test_part_ids_match_render_object_and_part_colours(composites):
    obj = composites[("leaf", ("ladybug",))].obj
    K = default_intrinsics(48, 40)
    color, part_ids = render_composite_views(obj, ORBIT[:3], K, 48, 40)
    assert color.shape == (3, 40, 48, 3) and color.dtype == np.uint8
    assert part_ids.shape == (3, 40, 48) and part_ids.dtype == np.int16
    for i, pose in enumerate(ORBIT[:3]):
        ref_color, alpha, _ = render_object(obj, K, pose, 48, 40)
        np.testing.assert_array_equal(color[i], ref_color)
        np.testing.assert_array_equal(part_ids[i] >= 0, alpha)
        assert set(np.unique(part_ids[i])) <= {-1, 0, 1}
    # Leaf pixels are green, ladybug pixels red or black: the ids follow the faces hit.
    leaf = color[part_ids == 0].astype(int)
    bug = color[part_ids == 1].astype(int)
    assert (leaf[:, 1] > leaf[:, 0]).mean() > 0.95
    assert ((bug[:, 0] > bug[:, 1] + 40) | (bug.max(1) < 60)).mean() > 0.95


def test_render_composite_views_rejects_bad_poses(composites):
    with pytest.raises(ValueError, match="poses must have shape"):
        render_composite_views(composites[CASES[0]].obj, np.eye(4), default_intrinsics(8, 8), 8, 8)


def test_determinism_by_seed():
    a = make_composite("bunny", ("hat",), np.random.default_rng(7))
    b = make_composite("bunny", ("hat",), np.random.default_rng(7))
    c = make_composite("bunny", ("hat",), np.random.default_rng(8))
    np.testing.assert_array_equal(a.obj.mesh.vertices, b.obj.mesh.vertices)
    np.testing.assert_array_equal(a.obj.face_colors, b.obj.face_colors)
    assert a.caption == b.caption
    assert a.obj.mesh.vertices.shape != c.obj.mesh.vertices.shape or not np.allclose(a.obj.mesh.vertices, c.obj.mesh.vertices)
    r1, r2 = random_composite(np.random.default_rng(3)), random_composite(np.random.default_rng(3))
    assert r1.caption == r2.caption and np.array_equal(r1.obj.mesh.vertices, r2.obj.mesh.vertices)


def test_random_composite_respects_supports_and_item_count():
    rng = np.random.default_rng(0)
    seen = {random_composite(rng, supports=("bunny", "pear")).support for _ in range(12)}
    assert seen == {"bunny", "pear"}
    for _ in range(3):
        c = random_composite(rng, n_items=2)
        assert c.support == "leaf" and len(set(c.items)) == 2 and len(c.obj.part_names) == 3
    with pytest.raises(ValueError, match="n_items must be between 1 and 1"):
        random_composite(rng, supports=("bunny",), n_items=2)
    with pytest.raises(ValueError, match="supports must be"):
        random_composite(rng, supports=("table",))


@pytest.mark.parametrize(
    "support, items, match",
    [
        ("table", ("mug",), r"unknown support 'table'; expected one of \('leaf', 'bunny', 'pear'\)"),
        ("bunny", ("ladybug",), r"cannot go on a bunny; allowed on a bunny: \('hat', 'crown'\)"),
        ("pear", ("hat",), r"allowed on a pear: \('stem', 'candle'\)"),
        ("bunny", ("hat", "crown"), "a bunny holds 1 to 1 items, got 2"),
        ("leaf", (), "a leaf holds 1 to 2 items, got 0"),
        ("leaf", ("mug", "mug"), "distinct"),
        ("leaf", "ladybug", "items must be a tuple of item nouns"),
    ],
)
def test_errors(support, items, match):
    with pytest.raises(ValueError, match=match):
        make_composite(support, items, np.random.default_rng(0))


def test_parse_composite_spec_reads_and_checks_scene_strings():
    from semstruct.data.synth.composite_objects import parse_composite_spec

    assert parse_composite_spec("leaf:ladybug+mug") == ("leaf", ("ladybug", "mug"))
    assert parse_composite_spec("bunny:hat") == ("bunny", ("hat",))
    with pytest.raises(ValueError, match="look like"):
        parse_composite_spec("leaf")
    with pytest.raises(ValueError, match="unknown support 'table'"):
        parse_composite_spec("table:vase")
    with pytest.raises(ValueError, match="items must be distinct and among"):
        parse_composite_spec("leaf:hat")
    with pytest.raises(ValueError, match="at most 1"):
        parse_composite_spec("bunny:hat+crown")
