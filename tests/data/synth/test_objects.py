import numpy as np
import pytest

from semstruct.data.synth.objects import BACK_PARTS, FRONT_PARTS, PALETTE, make_object, random_object
from semstruct.types.procedural_object import CATEGORIES


@pytest.fixture(scope="module")
def objects():
    return {c: make_object(c, np.random.default_rng(7)) for c in CATEGORIES}


def test_at_least_eight_categories_with_front_parts():
    assert len(CATEGORIES) >= 8
    assert set(FRONT_PARTS) == set(BACK_PARTS) == set(CATEGORIES)
    assert all(FRONT_PARTS[c] for c in CATEGORIES)


@pytest.mark.parametrize("category", CATEGORIES)
def test_object_is_closed_inside_unit_sphere_and_centred(objects, category):
    obj = objects[category]
    mesh = obj.mesh
    assert mesh.is_watertight
    radius = np.linalg.norm(mesh.vertices, axis=1)
    assert radius.max() == pytest.approx(1.0)
    np.testing.assert_allclose((mesh.vertices.min(0) + mesh.vertices.max(0)) / 2, 0.0, atol=1e-12)
    F = len(mesh.faces)
    assert obj.face_colors.shape == (F, 3) and obj.face_colors.dtype == np.uint8
    assert obj.face_parts.shape == (F,) and obj.face_parts.max() < len(obj.part_names)
    assert obj.category == category and obj.caption.endswith(category)
    assert obj.caption.split()[-2] in PALETTE


@pytest.mark.parametrize("category", CATEGORIES)
def test_front_parts_in_front_and_back_parts_behind(objects, category):
    obj = objects[category]
    centres = obj.mesh.triangles_center
    for part in FRONT_PARTS[category]:
        assert obj.part_mask(part).any(), part
        assert centres[obj.part_mask(part), 1].mean() > 0.1, part
    for part in BACK_PARTS[category]:
        assert obj.part_mask(part).any(), part
        assert centres[obj.part_mask(part), 1].mean() < -0.1, part
    # Up is +z: heads sit above bodies, legs below them.
    for upper, lower in (("head", "body"), ("body", "legs"), ("seat", "front_legs"), ("shade", "base")):
        if obj.part_mask(upper).any() and obj.part_mask(lower).any():
            assert centres[obj.part_mask(upper), 2].mean() > centres[obj.part_mask(lower), 2].mean()


def test_same_seed_same_object_and_variation_across_seeds():
    a, b = (make_object("cat", np.random.default_rng(3)) for _ in range(2))
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)
    np.testing.assert_array_equal(a.face_colors, b.face_colors)
    assert a.caption == b.caption
    captions = {make_object("cat", np.random.default_rng(s)).caption for s in range(12)}
    assert len(captions) > 2


def test_captions_and_random_object():
    rng = np.random.default_rng(0)
    objs = [random_object(rng) for _ in range(16)]
    assert len({o.category for o in objs}) > 3
    for o in objs:
        article = "an" if o.caption.split()[1][0] in "aeiou" else "a"
        assert o.caption.startswith(article + " ")
    assert random_object(np.random.default_rng(1), ("mug",)).category == "mug"
    with pytest.raises(ValueError, match="unknown category"):
        make_object("dragon", rng)
