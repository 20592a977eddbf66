"""Hostile inputs to the PlanarRecon GT readers: no code runs from a file, nonsense is refused with the file named."""

import builtins
import pickle
import subprocess

import numpy as np
import pytest
from hostile import TouchPayload

from semstruct.core.restricted_pickle import UnsafePickleError, load_npy, load_pickle
from semstruct.data.formats.planarrecon_gt import (
    PlanarReconFormatError,
    read_fragments,
    read_planarrecon_annotation,
    write_fragments,
    write_planarrecon_annotation,
)


def _annotation(tmp_path, planes=((0, 0, 0.5), (0.25, 0, 0)), points=None):
    folder = tmp_path / "annotation"
    folder.mkdir(exist_ok=True)
    np.save(folder / "planes.npy", np.array(planes, dtype=float))
    if points is not None:
        np.save(folder / "plane_points.npy", points, allow_pickle=True)
    return folder


def _ragged(*items):
    array = np.empty(len(items), dtype=object)
    for k, item in enumerate(items):
        array[k] = item
    return array


def test_payload_in_plane_points_does_not_run(tmp_path):
    marker = tmp_path / "ran"
    folder = _annotation(tmp_path, points=_ragged(np.zeros((3, 3)), TouchPayload(marker)))
    with pytest.raises(PlanarReconFormatError, match=r"plane_points\.npy.*refused global (posix|os)\.system"):
        read_planarrecon_annotation(tmp_path)
    assert not marker.exists()
    with pytest.raises(UnsafePickleError, match=str(folder / "plane_points.npy")):
        load_npy(folder / "plane_points.npy")
    assert not marker.exists()


def test_payload_in_fragments_does_not_run(tmp_path):
    marker = tmp_path / "ran"
    (tmp_path / "fragments.pkl").write_bytes(pickle.dumps([{"scene": TouchPayload(marker)}]))
    with pytest.raises(PlanarReconFormatError, match=r"fragments\.pkl.*refused global"):
        read_fragments(tmp_path)
    assert not marker.exists()


class _Calls:
    """Pickles to ``function(*args)``."""

    def __init__(self, function, *args):
        self.call = function, args

    def __reduce__(self):
        return self.call


@pytest.mark.parametrize(
    ("payload", "refused"),
    [
        (lambda m: _Calls(builtins.eval, f"open({str(m)!r}, 'w')"), "builtins.eval"),
        (lambda m: _Calls(builtins.getattr, np.ndarray, "dump"), "builtins.getattr"),
        (lambda m: _Calls(subprocess.call, ["touch", str(m)]), "subprocess.call"),
        (lambda m: _Calls(np.save, str(m), np.zeros(1)), "numpy.save"),
        (lambda m: _Calls(builtins.__import__, "os"), "builtins.__import__"),
    ],
)
def test_every_global_outside_the_format_is_refused(tmp_path, payload, refused):
    marker = tmp_path / "ran"
    path = tmp_path / "fragments.pkl"
    path.write_bytes(pickle.dumps([{"scene": payload(marker)}]))
    with pytest.raises(UnsafePickleError, match=rf"^{path}: refused global {refused}"):
        load_pickle(path)
    assert not marker.exists() and not marker.with_suffix(".npy").exists()


@pytest.mark.parametrize("protocol", [2, 3, 4, 5])
def test_restricted_loader_reads_every_protocol_of_the_real_formats(tmp_path, protocol):
    """Fragments as generate_gt writes them: dicts of numpy arrays, scalars, lists, under any pickle protocol."""
    frags = [{"scene": "scene0000_00", "fragment_id": 0, "image_ids": list(range(9)), "vol_origin": np.zeros(3, np.float32),
              "vol_dim": np.array([4, 5, 6]), "voxel_size": np.float64(0.04), "extra": ({1, 2}, frozenset(), 1j, b"x")}]
    path = tmp_path / "f.pkl"
    path.write_bytes(pickle.dumps(frags, protocol=protocol))
    back = load_pickle(path)
    assert back[0]["image_ids"] == list(range(9)) and back[0]["voxel_size"] == 0.04
    np.testing.assert_array_equal(back[0]["vol_dim"], [4, 5, 6])


def test_reads_what_the_writer_writes(tmp_path):
    normals = np.array([[0, 0, 1.0], [1.0, 0, 0]])
    points = [np.ones((4, 3)), np.zeros((2, 3))]
    write_planarrecon_annotation(tmp_path, normals, [2.0, 1.0], points)
    ann = read_planarrecon_annotation(tmp_path)
    assert [p.shape for p in ann.points] == [(4, 3), (2, 3)]
    write_fragments(tmp_path, [dict(scene="s", fragment_id=0, image_ids=[1], vol_origin=np.zeros(3), vol_dim=[1, 1, 1], voxel_size=0.04)])
    assert read_fragments(tmp_path)[0]["scene"] == "s"


@pytest.mark.parametrize(
    "planes, points, message",
    [
        (((0, 0, 0.5), (np.nan, 0, 0)), _ragged(np.zeros((1, 3)), np.zeros((1, 3))), r"planes\.npy: planes \[1\] have non-finite"),
        (((0, 0, 0.5), (np.inf, 0, 0)), _ragged(np.zeros((1, 3)), np.zeros((1, 3))), r"planes\.npy: planes \[1\] have non-finite"),
        (((0, 0, 0.5),), _ragged(np.full((2, 3), np.nan)), r"plane_points\.npy: plane 0 has non-finite points"),
        (((0, 0, 0.5),), _ragged(np.zeros(3)), r"plane_points\.npy: plane 0 points have shape"),
        (((0, 0, 0.5),), _ragged("text"), r"plane_points\.npy: point sets must be arrays of numbers"),
        (((0, 0, 0.5),), _ragged({"a": 1}), r"plane_points\.npy: point sets must be arrays of numbers"),
    ],
)
def test_nonsense_values_are_refused_naming_file_and_entry(tmp_path, planes, points, message):
    _annotation(tmp_path, planes, points)
    with pytest.raises(PlanarReconFormatError, match=message):
        read_planarrecon_annotation(tmp_path)


@pytest.mark.parametrize("content", [b"", b"\x93NUMPY\x01\x00", b"\x93NUMPY\x03\x00" + b"x" * 20, b"not numpy at all"])
def test_truncated_or_foreign_npy_names_the_file(tmp_path, content):
    folder = _annotation(tmp_path)
    (folder / "planes.npy").write_bytes(content)
    with pytest.raises(PlanarReconFormatError, match=r"planes\.npy is not a readable \.npy file"):
        read_planarrecon_annotation(tmp_path)


def test_truncated_pickle_names_the_file(tmp_path):
    data = pickle.dumps([{"scene": "s"}])
    (tmp_path / "fragments.pkl").write_bytes(data[: len(data) // 2])
    with pytest.raises(PlanarReconFormatError, match=r"fragments\.pkl is not a readable \.pkl file.*not a readable pickle"):
        read_fragments(tmp_path)
