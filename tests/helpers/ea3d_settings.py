"""Settings of Chapter 5's fits for the unit tests and benchmarks, which the library no longer fills in.

The tests were sized with the values below (the library's values before Chapter 5's
builders took them over), so they spell them out instead of taking the chapter's; a test
changes what it needs through keyword overrides.
"""

from __future__ import annotations

from typing import Any

from semstruct.methods.ea3d.distill import DistillSettings
from semstruct.methods.ea3d.masks import OccupancyConfig, OccupancySettings
from semstruct.methods.ea3d.object_field_fit import FieldFitSettings
from semstruct.nn.dmtet import DMTetConfig

FIELD_FIT: dict[str, Any] = {"iterations": 600, "rays_per_step": 1024}
OCCUPANCY: dict[str, Any] = {"iterations": 400, "rays_per_step": 1024, "n_samples": 32, "global_weight": 1.0}
OCCUPANCY_CONFIG: dict[str, Any] = {"seed": 0}
DMTET: dict[str, Any] = {"grid_resolution": 24, "seed": 0}
DISTILL: dict[str, Any] = {"iterations": 200, "views_per_step": 4, "seed": 0}


def field_fit_settings(**overrides: Any) -> FieldFitSettings:
    return FieldFitSettings(**{**FIELD_FIT, **overrides})


def occupancy_settings(**overrides: Any) -> OccupancySettings:
    return OccupancySettings(**{**OCCUPANCY, **overrides})


def occupancy_config(**overrides: Any) -> OccupancyConfig:
    return OccupancyConfig(**{**OCCUPANCY_CONFIG, **overrides})


def dmtet_config(**overrides: Any) -> DMTetConfig:
    return DMTetConfig(**{**DMTET, **overrides})


def distill_settings(**overrides: Any) -> DistillSettings:
    return DistillSettings(**{**DISTILL, **overrides})
