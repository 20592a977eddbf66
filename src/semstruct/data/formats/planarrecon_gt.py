"""PlanarRecon's released ground-truth layout (Chapter 2), read and written.

PlanarRecon's ``tools/generate_gt.py`` writes, per ScanNet scene, under ``planes_9/<scene>/``:

* ``annotation/planes.npy`` — ``(K, 3)`` plane parameters ``p`` with ``p · x = 1`` (the
  least-squares fit of ``X p = 1`` in its ``fitPlane``), so the unit normal is
  ``p / |p|`` and the offset ``1 / |p|``;
* ``annotation/plane_points.npy`` — the mesh vertices of each plane, a pickled object array
  of ``(N_k, 3)`` arrays (``np.save`` of a ragged list);
* ``indices.npz`` — the per-voxel plane index of the scene volume (``arr_0``, ``-1`` for
  voxels farther than 0.36 m from every plane);
* ``fragments.pkl`` — the 9-keyframe fragments: dicts with ``scene``, ``fragment_id``,
  ``image_ids``, ``vol_origin``, ``vol_dim`` and ``voxel_size``.

The toolkit stores planes as ``n · x − d = 0`` with ``d ≥ 0`` (:mod:`semstruct.data.synth.rooms`);
``p = n / d`` converts between the two, which leaves planes through the origin (``d = 0``)
unrepresentable in PlanarRecon's form. Only ``annotation/`` is needed to evaluate against
the released ground truth; the volume files are optional.
"""

from __future__ import annotations

import pickle
import zipfile
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from semstruct.core.restricted_pickle import load_npy, load_pickle

__all__ = [
    "PlaneAnnotation",
    "PlanarReconFormatError",
    "read_planarrecon_annotation",
    "write_planarrecon_annotation",
    "read_voxel_indices",
    "write_voxel_indices",
    "read_fragments",
    "write_fragments",
]

_FRAGMENT_KEYS = ("scene", "fragment_id", "image_ids", "vol_origin", "vol_dim", "voxel_size")


class PlanarReconFormatError(ValueError):
    """A file of the PlanarRecon GT layout is missing or malformed; the message names it."""


@dataclass(frozen=True)
class PlaneAnnotation:
    """Ground-truth planes of one scene.

    Attributes
    ----------
    normals : np.ndarray
        ``(K, 3)`` unit normals.
    offsets : np.ndarray
        ``(K,)`` offsets ``d > 0`` of ``n · x − d = 0``.
    points : list[np.ndarray]
        ``K`` arrays ``(N_k, 3)`` of the mesh vertices on each plane.
    """

    normals: np.ndarray
    offsets: np.ndarray
    points: list[np.ndarray]

    @property
    def params(self) -> np.ndarray:
        """``(K, 3)`` PlanarRecon parameters ``p = n / d`` (``p · x = 1``)."""
        return self.normals / self.offsets[:, None]


def _load(path: Path, reader=load_npy):
    """``reader(path)``, with a missing or unreadable file raised as a format error naming it.

    Object arrays and pickles go through :mod:`semstruct.core.restricted_pickle`, so a
    crafted file cannot run code; its refusal is reported like any other malformed file.
    """
    if not path.is_file():
        raise PlanarReconFormatError(f"missing file: {path}")
    try:
        return reader(path)
    except (OSError, ValueError, zipfile.BadZipFile) as err:
        detail = str(err).removeprefix(f"{path}: ")  # the restricted loaders name the file already
        raise PlanarReconFormatError(f"{path} is not a readable {path.suffix} file: {detail}") from err


def read_planarrecon_annotation(scene_dir: str | Path) -> PlaneAnnotation:
    """Read ``<scene_dir>/annotation/{planes.npy, plane_points.npy}``.

    ``plane_points.npy`` is a pickled object array; it is read with the restricted
    unpickler, which rebuilds numpy arrays only.

    Raises :class:`PlanarReconFormatError` naming the file when a file is missing or holds
    anything but arrays, the plane array is not ``(K, 3)``, a plane has zero or non-finite
    parameters, a point set is not ``(N, 3)`` finite numbers or the two files disagree on
    the number of planes.
    """
    folder = Path(scene_dir) / "annotation"
    planes_path, points_path = folder / "planes.npy", folder / "plane_points.npy"
    params = np.asarray(_load(planes_path), np.float64)
    if params.ndim != 2 or params.shape[1] != 3:
        raise PlanarReconFormatError(f"{planes_path}: expected (K, 3) plane parameters, got shape {params.shape}")
    bad = ~np.isfinite(params).all(axis=1)
    if bad.any():
        raise PlanarReconFormatError(f"{planes_path}: planes {np.flatnonzero(bad).tolist()} have non-finite parameters")
    norms = np.linalg.norm(params, axis=1)
    if (norms <= 0).any():
        raise PlanarReconFormatError(f"{planes_path}: planes {np.flatnonzero(norms <= 0).tolist()} have zero parameters")
    raw = _load(points_path)
    # np.save turns a ragged list into an object array, equal-sized sets into one (K, N, 3) array.
    try:
        points = [np.asarray(p, np.float64) for p in raw]
    except (TypeError, ValueError) as err:
        raise PlanarReconFormatError(f"{points_path}: point sets must be arrays of numbers ({err})") from None
    if len(points) != len(params):
        raise PlanarReconFormatError(f"{points_path} holds {len(points)} point sets for {len(params)} planes in {planes_path}")
    for k, p in enumerate(points):
        if p.ndim != 2 or p.shape[1] != 3:
            raise PlanarReconFormatError(f"{points_path}: plane {k} points have shape {p.shape}, expected (N, 3)")
        if not np.isfinite(p).all():
            raise PlanarReconFormatError(f"{points_path}: plane {k} has non-finite points")
    return PlaneAnnotation(normals=params / norms[:, None], offsets=1.0 / norms, points=points)


def write_planarrecon_annotation(
    scene_dir: str | Path, normals: np.ndarray, offsets: np.ndarray, points: Sequence[np.ndarray]
) -> Path:
    """Write planes ``n · x − d = 0`` and their points in PlanarRecon's annotation layout.

    Returns the ``annotation`` folder. Raises ``ValueError`` for planes with ``d ≤ 0`` (not
    representable as ``p · x = 1``) or mismatched lengths.
    """
    normals = np.asarray(normals, np.float64).reshape(-1, 3)
    offsets = np.asarray(offsets, np.float64).reshape(-1)
    if len(normals) != len(offsets) or len(points) != len(normals):
        raise ValueError(f"{len(normals)} normals, {len(offsets)} offsets and {len(points)} point sets must match")
    if (offsets <= 0).any():
        raise ValueError(f"planes {np.flatnonzero(offsets <= 0).tolist()} pass through the origin (d <= 0): PlanarRecon's p = n / d cannot hold them")
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    folder = Path(scene_dir) / "annotation"
    folder.mkdir(parents=True, exist_ok=True)
    np.save(folder / "planes.npy", unit / offsets[:, None])
    ragged = np.empty(len(points), dtype=object)
    for k, p in enumerate(points):
        ragged[k] = np.asarray(p, np.float64).reshape(-1, 3)
    np.save(folder / "plane_points.npy", ragged, allow_pickle=True)
    return folder


def read_voxel_indices(scene_dir: str | Path) -> np.ndarray:
    """Per-voxel plane indices ``(X, Y, Z) int64`` from ``<scene_dir>/indices.npz`` (``-1``: no plane)."""
    path = Path(scene_dir) / "indices.npz"
    with _load(path, np.load) as data:
        if "arr_0" not in data:
            raise PlanarReconFormatError(f"{path} has no 'arr_0' array")
        indices = np.asarray(data["arr_0"])
    if indices.ndim != 3:
        raise PlanarReconFormatError(f"{path}: expected a 3-D voxel array, got shape {indices.shape}")
    return np.rint(indices).astype(np.int64)


def write_voxel_indices(scene_dir: str | Path, indices: np.ndarray) -> Path:
    """Write ``(X, Y, Z)`` per-voxel plane indices as ``indices.npz`` (PlanarRecon's ``savez_compressed``)."""
    indices = np.asarray(indices)
    if indices.ndim != 3:
        raise ValueError(f"indices must be a 3-D voxel array, got shape {indices.shape}")
    folder = Path(scene_dir)
    folder.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(folder / "indices", indices.astype(np.int64))
    return folder / "indices.npz"


def read_fragments(scene_dir: str | Path) -> list[dict]:
    """The fragment list of ``<scene_dir>/fragments.pkl``.

    The pickle is read with the restricted unpickler (numpy arrays inside builtins
    containers only), so a crafted file is refused before anything it names runs.
    """
    path = Path(scene_dir) / "fragments.pkl"
    fragments = _load(path, load_pickle)
    for i, frag in enumerate(fragments if isinstance(fragments, list) else [None]):
        missing = [k for k in _FRAGMENT_KEYS if not isinstance(frag, dict) or k not in frag]
        if missing:
            raise PlanarReconFormatError(f"{path}: fragment {i} lacks {missing}")
    return fragments


def write_fragments(scene_dir: str | Path, fragments: Sequence[dict]) -> Path:
    """Write fragment dicts (keys ``scene, fragment_id, image_ids, vol_origin, vol_dim, voxel_size``) as ``fragments.pkl``."""
    for i, frag in enumerate(fragments):
        missing = [k for k in _FRAGMENT_KEYS if k not in frag]
        if missing:
            raise ValueError(f"fragment {i} lacks {missing}")
    folder = Path(scene_dir)
    folder.mkdir(parents=True, exist_ok=True)
    with (folder / "fragments.pkl").open("wb") as f:
        pickle.dump(list(fragments), f)
    return folder / "fragments.pkl"
