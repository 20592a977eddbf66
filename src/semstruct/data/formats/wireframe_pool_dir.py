"""A pool of wireframes on disk: ``<dir>/<building>/gt.obj`` and ``<dir>/<building>/<name>.obj``.

This is the layout the §7.2 notebook exports and reads back, so a user's own study (the
ground truths and the reconstructions that experts ranked, with item ids
``<building>/<name>`` in the rankings CSV) goes through the same code as the generated pools.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from semstruct.data.formats.obj_wireframe import read_obj_wireframe, write_obj_wireframe
from semstruct.types.wireframe_pool import WireframePool

GT_NAME = "gt.obj"


def read_pool_dir(path: str | Path, pool_name: str = "real") -> WireframePool:
    """Read every ``<building>/<name>.obj`` beside its ``<building>/gt.obj`` into a pool.

    Raises
    ------
    FileNotFoundError
        ``path`` is not a folder, or a building folder has no ``gt.obj``.
    ValueError
        the folder holds no items.
    """
    root = Path(path)
    if not root.is_dir():
        raise FileNotFoundError(f"{root}: wireframe pool folder not found")
    rows, wireframes, gts = [], {}, {}
    for folder in sorted(p for p in root.iterdir() if p.is_dir()):
        files = sorted(folder.glob("*.obj"))
        if not files:
            continue
        if not (folder / GT_NAME).is_file():
            raise FileNotFoundError(f"{folder / GT_NAME}: every building folder needs its ground truth")
        gts[folder.name] = read_obj_wireframe(folder / GT_NAME)
        for file in files:
            if file.name == GT_NAME:
                continue
            item = f"{folder.name}/{file.stem}"
            wireframes[item] = read_obj_wireframe(file)
            rows.append({"item": item, "pool": pool_name, "building": folder.name, "corruption": None, "severity": float("nan")})
    if not rows:
        raise ValueError(f"{root}: no <building>/<name>.obj wireframes beside a <building>/gt.obj")
    return WireframePool(pd.DataFrame(rows).set_index("item"), wireframes, gts, {})


def write_pool_dir(pool: WireframePool, path: str | Path) -> Path:
    """Write every ground truth and item of ``pool`` in the layout :func:`read_pool_dir` reads."""
    root = Path(path)
    for building, gt in pool.gts.items():
        (root / building).mkdir(parents=True, exist_ok=True)
        write_obj_wireframe(root / building / GT_NAME, gt, comment=f"ground truth of {building}")
    for item, wf in pool.wireframes.items():
        building, name = item.split("/", 1)
        if "/" in name or name == GT_NAME[:-4]:
            raise ValueError(f"item id {item!r} must be <building>/<name> with a name other than 'gt'")
        write_obj_wireframe(root / building / f"{name}.obj", wf, comment=f"{pool.table.at[item, 'pool']} item {item}")
    return root
