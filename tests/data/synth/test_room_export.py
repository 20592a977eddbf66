import numpy as np
from repo_tools import run_tool

from semstruct.data.formats.plane_ply import read_plane_mesh_ply
from semstruct.data.formats.scannet import read_scannet_scene
from semstruct.data.synth.room_export import plane_mesh_arrays
from semstruct.data.synth.rooms import random_room


def test_plane_mesh_arrays_give_every_vertex_its_face_plane():
    scene = random_room(np.random.default_rng(0))
    vertices, faces, ids = plane_mesh_arrays(scene)
    assert len(faces) == len(scene.mesh.faces) and len(vertices) == 3 * len(faces)
    planar = ids[faces[:, 0]] > 0
    plane = scene.planes[ids[faces[planar, 0]] - 1]
    for corner in range(3):
        p = vertices[faces[planar, corner]]
        assert np.abs(np.sum(p * plane[:, :3], axis=1) - plane[:, 3]).max() < 1e-6


def test_synth_room_cli_writes_a_scannet_scene_and_gt_mesh(tmp_path, repo_root):
    out = tmp_path / "scene0000_00"
    result = run_tool("semstruct", "synth", "room", "--out", str(out), "--seed", "3", "--frames", "4", "--width", "64", "--height", "48", cwd=repo_root)
    assert result.returncode == 0, result.stderr
    scene = read_scannet_scene(out)
    assert len(scene) == 4 and scene.color(scene.frame_ids[0]).shape == (48, 64, 3)
    depth = scene.depth(scene.frame_ids[0])
    assert depth.shape == (48, 64) and (depth > 0).mean() > 0.9
    vertices, faces, ids = read_plane_mesh_ply(out / "gt_mesh.ply")
    assert len(vertices) == 3 * len(faces) and ids.max() > 5 and (ids == 0).any()
    again = run_tool("semstruct", "synth", "room", "--out", str(out), "--frames", "2", cwd=repo_root)
    assert again.returncode == 2 and str(out) in again.stderr
    bad = run_tool("semstruct", "synth", "room", "--out", str(tmp_path / "x"), "--frames", "0", cwd=repo_root)
    assert bad.returncode == 2 and "must be a positive integer" in bad.stderr
