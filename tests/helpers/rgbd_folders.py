"""Small RGB-D scene folders written by tests: 7-Scenes / KinectFusion and TUM RGB-D layouts."""

from pathlib import Path

import numpy as np
from PIL import Image
from scipy.spatial.transform import Rotation


def write_seven_scenes(folder: Path, n=3, depth_value=1500, intrinsics=None):
    """``n`` 8x6 frames ``frame-XXXXXX.*`` (depth ``depth_value`` mm, pixel (0, 0) = 0 and (0, 1) = 65535), camera i at x = i."""
    folder.mkdir(parents=True, exist_ok=True)
    for i in range(n):
        Image.fromarray(np.full((6, 8, 3), 40 * i, np.uint8)).save(folder / f"frame-{i:06d}.color.png")
        depth = np.full((6, 8), depth_value, np.uint16)
        depth[0, 0], depth[0, 1] = 0, 65535
        Image.fromarray(depth).save(folder / f"frame-{i:06d}.depth.png")
        pose = np.eye(4)
        pose[0, 3] = i
        np.savetxt(folder / f"frame-{i:06d}.pose.txt", pose)
    if intrinsics is not None:
        (folder / "camera-intrinsics.txt").write_text(intrinsics)
    return folder


def write_tum(folder: Path, n=4, gt=True, depth_dt=0.004):
    """A TUM sequence of ``n`` 8x6 frames at 30 Hz (depth ``depth_dt`` s later, 5000 (i + 1) units) with 120 Hz ground truth."""
    (folder / "rgb").mkdir(parents=True)
    (folder / "depth").mkdir()
    rgb_lines, depth_lines, gt_lines = ["# color images", "# timestamp filename"], ["# depth maps"], ["# ground truth"]
    for i in range(n):
        t = 100.0 + i / 30
        Image.fromarray(np.full((6, 8, 3), 10 * i, np.uint8)).save(folder / f"rgb/{t:.6f}.png")
        Image.fromarray(np.full((6, 8), 5000 * (i + 1), np.uint16)).save(folder / f"depth/{t + depth_dt:.6f}.png")
        rgb_lines.append(f"{t:.6f} rgb/{t:.6f}.png")
        depth_lines.append(f"{t + depth_dt:.6f} depth/{t + depth_dt:.6f}.png")
    for k in range(4 * n):
        t = 100.0 + k / 120 + 0.001
        q = Rotation.from_euler("z", 0.01 * k).as_quat()
        gt_lines.append(f"{t:.6f} {0.1 * k} 0 1.5 {q[0]} {q[1]} {q[2]} {q[3]}")
    (folder / "rgb.txt").write_text("\n".join(rgb_lines) + "\n")
    (folder / "depth.txt").write_text("\n".join(depth_lines) + "\n")
    if gt:
        (folder / "groundtruth.txt").write_text("\n".join(gt_lines) + "\n")
    return folder
