"""Chapter 4's object set on disk: one transforms.json folder per object."""

import numpy as np
import pytest

from semstruct.data.formats.nerf_transforms import read_transforms, read_transforms_extra
from semstruct.data.synth.object_dataset import read_object_dataset, write_object_dataset
from semstruct.data.synth.objects import make_object, plain_textures
from semstruct.render.object_views import orbit_pose
from semstruct.types.procedural_object import CATEGORIES


def test_objects_are_written_and_read_back_with_their_captions_and_angles(tmp_path):
    folders = write_object_dataset(tmp_path, 3, 4, size=16, seed=1, progress=False)
    assert [f.name for f in folders] == ["object_0000", "object_0001", "object_0002"]
    images, poses, K = read_transforms(folders[0])
    assert images.shape == (4, 16, 16, 4) and poses.shape == (4, 4, 4)
    top, frames = read_transforms_extra(folders[0])
    assert top["caption"].split()[0] in ("a", "an") and top["category"] in top["caption"]
    # each stored pose is the orbit camera of its stored angles
    for pose, frame in zip(poses, frames):
        assert -10.0 <= frame["elevation"] <= 60.0
        np.testing.assert_allclose(pose, orbit_pose(frame["azimuth"], frame["elevation"]), atol=1e-9)
    # the object covers part of every image, not all of it
    coverage = (images[..., 3] > 0).mean(axis=(1, 2))
    assert np.all((coverage > 0.05) & (coverage < 0.95))


def test_same_seed_same_data_and_bad_arguments(tmp_path):
    a = write_object_dataset(tmp_path / "a", 1, 2, size=16, seed=3, progress=False)[0]
    b = write_object_dataset(tmp_path / "b", 1, 2, size=16, seed=3, progress=False)[0]
    np.testing.assert_array_equal(read_transforms(a)[0], read_transforms(b)[0])
    with pytest.raises(ValueError, match="unknown categories"):
        write_object_dataset(tmp_path / "c", 1, 1, categories=("dragon",))
    with pytest.raises(ValueError, match="views >= 1"):
        write_object_dataset(tmp_path / "d", 1, 0)


def test_the_set_reads_back_as_flat_views_composited_over_white(tmp_path):
    folders = write_object_dataset(tmp_path, 3, 4, size=16, seed=1, progress=False)
    views = read_object_dataset(folders)
    assert views.images.shape == (12, 16, 16, 3) and views.poses.shape == (12, 4, 4)
    np.testing.assert_array_equal(views.object_ids, np.repeat([0, 1, 2], 4))
    rgba, poses, _ = read_transforms(folders[1])
    np.testing.assert_allclose(views.poses[4:8], poses)
    background = rgba[..., 3] == 0
    assert background.any() and (views.images[4:8][background] == 255).all()
    np.testing.assert_array_equal(views.images[4:8][~background], rgba[..., :3][~background])
    assert len(set(views.captions[4:8])) == 1 and views.categories[5] in CATEGORIES
    assert ((views.azimuths >= 0) & (views.azimuths < 360)).all()
    with pytest.raises(ValueError, match="no object folders"):
        read_object_dataset([])


def test_plain_style_keeps_shapes_and_drops_patterns(tmp_path):
    textured = read_object_dataset(write_object_dataset(tmp_path / "t", 4, 2, size=16, seed=2, progress=False))
    plain = read_object_dataset(write_object_dataset(tmp_path / "p", 4, 2, size=16, seed=2, style="plain", progress=False))
    np.testing.assert_array_equal(textured.poses, plain.poses)
    np.testing.assert_array_equal(textured.images == 255, plain.images == 255)  # same silhouettes
    obj = make_object("cat", np.random.default_rng(3))
    flat = plain_textures(obj)
    for part in np.unique(obj.face_parts):
        assert len(np.unique(flat.face_colors[obj.face_parts == part], axis=0)) == 1
    assert flat.mesh is obj.mesh and flat.category == obj.category
    striped = next(o for o in (make_object("cat", np.random.default_rng(k)) for k in range(50)) if "striped" in o.caption)
    assert plain_textures(striped).caption == striped.caption.replace("striped ", "").replace("a orange", "an orange")
    with pytest.raises(ValueError, match="style must be one of"):
        write_object_dataset(tmp_path / "x", 1, 1, style="cartoon")
