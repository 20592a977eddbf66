"""Layout detection, the one reader entry point, and scene frames as a walkthrough at a working resolution."""

import numpy as np
import pytest
from realdata import REDKITCHEN, needs_redkitchen
from rgbd_folders import write_seven_scenes, write_tum

from semstruct.data.formats.replica import write_replica_scene
from semstruct.data.formats.rgbd_scene import FORMATS, detect_format, read_rgbd_scene, scene_views
from semstruct.data.formats.scannet import write_scannet_scene
from semstruct.data.formats.seven_scenes import SevenScenesScene
from semstruct.geometry.camera import backproject
from semstruct.render.raycast import default_intrinsics

H, W = 12, 16
K = default_intrinsics(W, H)


def _frames(n=2):
    colors = [np.full((H, W, 3), 100, np.uint8) for _ in range(n)]
    depths = [np.full((H, W), 2.0) for _ in range(n)]
    return colors, depths, np.repeat(np.eye(4)[None], n, axis=0)


def test_each_layout_is_detected(tmp_path):
    write_scannet_scene(tmp_path / "scannet", *_frames(), K)
    write_replica_scene(tmp_path / "replica", *_frames(), K)
    write_tum(tmp_path / "tum")
    write_seven_scenes(tmp_path / "7scenes")
    for layout in ("scannet", "replica", "tum", "7scenes"):
        assert detect_format(tmp_path / layout) == layout
    assert isinstance(read_rgbd_scene(tmp_path / "7scenes"), SevenScenesScene)
    assert set(FORMATS) == {"scannet", "replica", "neural_rgbd", "tum", "7scenes"}


def test_unknown_and_ambiguous_folders_are_refused(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="not an RGB-D scene folder of a known layout .*tum: rgb.txt and depth.txt"):
        detect_format(tmp_path / "empty")
    both = write_tum(tmp_path / "both")
    write_seven_scenes(both)
    with pytest.raises(ValueError, match=r"matches several layouts \(tum, 7scenes\)"):
        read_rgbd_scene(both)
    assert len(read_rgbd_scene(both, "7scenes")) == 3
    with pytest.raises(ValueError, match="format must be 'auto' or one of"):
        read_rgbd_scene(both, "kinect")
    with pytest.raises(FileNotFoundError):
        detect_format(tmp_path / "missing")


def test_views_without_poses_are_refused(tmp_path):
    scene = read_rgbd_scene(write_tum(tmp_path / "tum", gt=False))
    with pytest.raises(ValueError, match="no camera poses"):
        scene_views(scene)


@needs_redkitchen
def test_reduced_resolution_keeps_the_geometry():
    scene = read_rgbd_scene(REDKITCHEN)
    full = scene_views(scene, [0])
    small = scene_views(scene, [0], width=160, max_depth=3.0)
    assert small.frames[0].depth.shape == (120, 160) and small.frames[0].color.shape == (120, 160, 3)
    np.testing.assert_allclose(small.K[[0, 1, 0, 1], [0, 1, 2, 2]], [146.25, 146.25, 79.625, 59.625])
    assert small.frames[0].depth.max() <= 3.0
    # Nearest-neighbour resizing samples the full image: the same point of a pixel lands at the same place.
    p_small, _ = backproject(small.frames[0].depth.astype(np.float64), small.K, small.poses[0])
    p_full, _ = backproject(full.frames[0].depth.astype(np.float64), full.K, full.poses[0])
    lo, hi = p_full.min(0) - 1e-3, p_full.max(0) + 1e-3
    assert ((p_small >= lo) & (p_small <= hi)).all()
    assert abs(np.median(p_small[:, 2]) - np.median(p_full[p_full[:, 2] <= p_small[:, 2].max() + 1, 2])) < 0.1
