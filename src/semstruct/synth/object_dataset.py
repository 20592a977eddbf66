"""Chapter 4's multi-view object set (the MVImgNet stand-in), written one object per folder.

Every object is rendered from ``views`` random orbit cameras (azimuth all round, elevation
in ``elevation_range``) in its canonical pose, so azimuth 0 is the front view of every
object, as COLMAP-normalised MVImgNet captures give it. Each folder holds the NeRF
``transforms.json`` layout (:mod:`semstruct.io.nerf_transforms`) with the category and
caption at the top level and each frame's azimuth and elevation.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from semstruct.io.nerf_transforms import write_transforms
from semstruct.render.object_views import render_object, sample_orbit
from semstruct.render.raycast import default_intrinsics
from semstruct.synth.objects import CATEGORIES, random_object

__all__ = ["write_object_dataset"]


def write_object_dataset(
    folder: str | Path,
    n_objects: int,
    views: int,
    *,
    size: int = 32,
    seed: int = 0,
    elevation_range: tuple[float, float] = (-10.0, 60.0),
    categories: tuple[str, ...] = CATEGORIES,
    progress: bool = True,
) -> list[Path]:
    """Write ``folder/object_%04d/{images/, transforms.json}`` for ``n_objects`` random objects.

    Object ``i`` and its cameras come from the generator seeded ``(seed, i)``. Images are
    ``size × size`` RGBA (alpha = object coverage). Returns the object folders.

    Raises:
        ValueError: for ``n_objects < 1``, ``views < 1``, ``size < 8`` or an unknown category.
    """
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
