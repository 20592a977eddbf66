"""Names of the plane methods that run on real scenes, and where the learned ones find their weights.

Kept apart from :mod:`semstruct.chapters.real_scenes` so that the command line can list the
choices without loading the methods.
"""

from __future__ import annotations

__all__ = ["GEOMETRIC_METHODS", "LEARNED_WEIGHTS", "METHODS"]

GEOMETRIC_METHODS = ("planarnerf-ss", "tsdf-ransac", "peac")
"""Methods that need no trained network (``uniplane`` and ``planarrecon`` run Chapter 2's saved ones, ``ominiplane`` §7.1's)."""

LEARNED_WEIGHTS = {
    "uniplane": ("reports/ch2_uniplane/models/uniplane.pt", "dvc repro ch2_uniplane"),
    "planarrecon": ("reports/ch2_uniplane/models/planarrecon.pt", "dvc repro ch2_uniplane"),
    "ominiplane": ("reports/ch7_omniplane/models/ominiplane.pt", "dvc repro ch7_omniplane"),
}
"""Learned method → (weights file relative to the repository root, the command that makes it; None: no stage saves it yet)."""

METHODS = (*GEOMETRIC_METHODS, *LEARNED_WEIGHTS)
"""Every method of ``semstruct planes --method``."""
