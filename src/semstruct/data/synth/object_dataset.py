"""Chapter 4's multi-view object set (the MVImgNet stand-in), written one object per folder.

Every object is rendered from ``views`` random orbit cameras (azimuth all round, elevation
in ``elevation_range``) in its canonical pose, so azimuth 0 is the front view of every
object, as COLMAP-normalised MVImgNet captures give it. Each folder holds the NeRF
``transforms.json`` layout (:mod:`semstruct.data.formats.nerf_transforms`) with the category and
caption at the top level and each frame's azimuth and elevation.

``style="plain"`` renders every part in one colour (:func:`~semstruct.data.synth.objects.plain_textures`):
the simplified synthetic-asset look of the 3D set MVDream fine-tunes on, next to the
textured "captured" set OrientDream fine-tunes on (§4.4.5). :func:`read_object_dataset`
reads a written set back for training.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from semstruct.core.progress import tqdm

from semstruct.data.formats.nerf_transforms import read_transforms, read_transforms_extra, write_transforms
from semstruct.data.synth.objects import plain_textures, random_object
from semstruct.render.object_views import render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics
from semstruct.types.procedural_object import CATEGORIES

__all__ = ["STYLES", "ObjectViews", "write_object_dataset", "read_object_dataset"]

STYLES = ("textured", "plain")


def write_object_dataset(
    folder: str | Path,
    n_objects: int,
    views: int,
    *,
    size: int = 32,
    seed: int = 0,
    elevation_range: tuple[float, float] = (-10.0, 60.0),
    categories: tuple[str, ...] = CATEGORIES,
    style: str = "textured",
    progress: bool = True,
) -> list[Path]:
    """Write ``folder/object_%04d/{images/, transforms.json}`` for ``n_objects`` random objects.

    Object ``i`` and its cameras come from the generator seeded ``(seed, i)``. Images are
    ``size × size`` RGBA (alpha = object coverage). Returns the object folders.

    Raises
    ------
    ValueError
        for ``n_objects < 1``, ``views < 1``, ``size < 8``, an unknown category or style.
    """
    if style not in STYLES:
        raise ValueError(f"style must be one of {STYLES}, got {style!r}")
    if n_objects < 1 or views < 1 or size < 8:
        raise ValueError(f"need n_objects >= 1, views >= 1 and size >= 8, got {n_objects}, {views}, {size}")
    unknown = sorted(set(categories) - set(CATEGORIES))
    if unknown:
        raise ValueError(f"unknown categories {unknown}; known: {CATEGORIES}")
    K = default_intrinsics(size, size)
    out = []
    for i in tqdm(range(n_objects), desc="objects", disable=not progress):
        rng = np.random.default_rng((seed, i))
        obj = random_object(rng, tuple(categories))
        if style == "plain":
            obj = plain_textures(obj)
        poses, azimuths, elevations = sample_orbit(rng, views, elevation_range)
        images = []
        for pose in poses:
            color, alpha, _ = render_object(obj, K, pose, size, size)
            images.append(np.dstack([color, np.where(alpha, 255, 0).astype(np.uint8)]))
        path = Path(folder) / f"object_{i:04d}"
        write_transforms(
            path,
            np.stack(images),
            poses,
            K,
            extra={"category": obj.category, "caption": obj.caption},
            frame_extra=[{"azimuth": float(a), "elevation": float(e)} for a, e in zip(azimuths, elevations)],
        )
        out.append(path)
    return out


@dataclass(frozen=True)
class ObjectViews:
    """Every view of a written object set, flattened over ``N`` views of all objects.

    ``images`` (N, H, W, 3) uint8 composited over white; ``poses`` (N, 4, 4) camera-to-world
    (OpenCV); ``K`` (3, 3); ``azimuths``, ``elevations`` (N,) degrees; ``object_ids`` (N,)
    index of the object folder; ``captions``, ``categories`` (N,) per view.
    """

    images: np.ndarray
    poses: np.ndarray
    K: np.ndarray
    azimuths: np.ndarray
    elevations: np.ndarray
    object_ids: np.ndarray
    captions: np.ndarray
    categories: np.ndarray


def read_object_dataset(folders: list[str | Path]) -> ObjectViews:
    """Read object folders written by :func:`write_object_dataset` (``transforms.json`` + RGBA PNGs).

    Raises
    ------
    ValueError
        for no folders, or folders whose images or intrinsics differ in size.
    """
    if not folders:
        raise ValueError("no object folders given")
    images, poses, az, el, ids, captions, categories, K = [], [], [], [], [], [], [], None
    for i, folder in enumerate(folders):
        rgba, pose, k = read_transforms(folder)
        top, frames = read_transforms_extra(folder)
        if K is not None and (not np.allclose(k, K) or rgba.shape[1:3] != images[0].shape[1:3]):
            raise ValueError(f"{folder}: image size or intrinsics differ from {folders[0]}")
        K = k
        alpha = rgba[..., 3:4].astype(np.float64) / 255.0 if rgba.shape[-1] == 4 else 1.0
        images.append(np.round(rgba[..., :3] * alpha + 255.0 * (1.0 - alpha)).astype(np.uint8))
        poses.append(pose)
        az += [f["azimuth"] for f in frames]
        el += [f["elevation"] for f in frames]
        ids += [i] * len(frames)
        captions += [top["caption"]] * len(frames)
        categories += [top["category"]] * len(frames)
    return ObjectViews(
        np.concatenate(images), np.concatenate(poses), K, np.asarray(az, float), np.asarray(el, float),
        np.asarray(ids), np.asarray(captions), np.asarray(categories),
    )
