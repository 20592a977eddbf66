"""PlanarNeRF settings for the unit tests, which the library no longer fills in.

``FITTER`` is the chapter's Θ, built from the schema's defaults. The online and tracking
tests were sized with the values below (Co-SLAM's tracking section; ψ 0.9 and 32 plane
classes for the online loop), so they spell them out instead of taking Chapter 3's.
"""

from __future__ import annotations

from typing import Any

from semstruct.chapters.ch3_planarnerf import Ch3PlanarnerfParams, field_config, fitter_params
from semstruct.methods.planarnerf.field import PlanarNeRFConfig
from semstruct.methods.planarnerf.online import OnlineSettings
from semstruct.methods.planarnerf.tracking import TrackingSettings

FITTER = fitter_params(Ch3PlanarnerfParams())
TRUNC = field_config(Ch3PlanarnerfParams()).trunc

#: Co-SLAM ``tracking:`` (Replica and ScanNet agree): iter 10, sample 1024, lr_rot = lr_trans = 0.001, n_samples_d 32.
COSLAM_TRACKING: dict[str, Any] = {"iterations": 10, "rays": 1024, "lr_rot": 1e-3, "lr_trans": 1e-3, "n_samples": 32}

ONLINE: dict[str, Any] = {
    "iterations_per_frame": 10,
    "first_frame_iterations": None,
    "rays": 768,
    "keyframe_every": 5,
    "n_samples": 32,
    "lr": 0.01,
    "labels": "self_supervised",
    "fitter": FITTER,
    "similarity": "points_to_plane",
    "tau_dist": 0.1,
    "psi": 0.9,
    "block_plane_gradients": True,
    "n_planes": 32,
    "tracking": None,
    "seed": 0,
}


def field(**overrides: Any) -> PlanarNeRFConfig:
    """A field config with the chapter's truncation and ``overrides``."""
    return PlanarNeRFConfig(**{"trunc": TRUNC, **overrides})


def tracking(**overrides: Any) -> TrackingSettings:
    """Co-SLAM's tracking settings with ``overrides``."""
    return TrackingSettings(**{**COSLAM_TRACKING, **overrides})


def online(**overrides: Any) -> OnlineSettings:
    """The online loop the unit tests were sized with, with ``overrides`` (``field_config`` defaults to :func:`field`)."""
    values = {**ONLINE, **overrides}
    values.setdefault("field_config", field())
    return OnlineSettings(**values)
