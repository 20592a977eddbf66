"""The chapters' ``real_scenes`` parameter: folders of real RGB-D scenes, checked at validation.

A :data:`RealSceneDir` entry must exist, be a folder, and parse as one of the layouts of
:func:`~semstruct.data.formats.rgbd_scene.read_rgbd_scene` (layout detected, poses and
intrinsics read); otherwise validation fails naming the key (``real_scenes.<i>``), the
value and the reader's message, before the notebook runs.
"""

from __future__ import annotations

from typing import Annotated

from pydantic import AfterValidator, ValidationInfo

from semstruct.chapters.schema import _existing_dir, _resolve

__all__ = ["RealSceneDir"]


def _parses(value: str, info: ValidationInfo) -> str:
    from semstruct.data.formats.rgbd_scene import read_rgbd_scene

    try:
        scene = read_rgbd_scene(_resolve(value, info))
    except (OSError, ValueError) as err:
        raise ValueError(f"{value} is not a readable RGB-D scene folder: {err}") from None
    if getattr(scene, "poses", None) is None:
        raise ValueError(f"{value}: the scene has no camera poses (TUM without groundtruth.txt)")
    return value


RealSceneDir = Annotated[str, AfterValidator(_existing_dir), AfterValidator(_parses)]
"""A folder of a real RGB-D scene (any layout :func:`~semstruct.data.formats.rgbd_scene.read_rgbd_scene` reads, with poses)."""
