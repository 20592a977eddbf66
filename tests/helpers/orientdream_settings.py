"""Settings of Chapter 4's networks and optimisers for the unit tests, which the library no longer fills in.

The unit tests were sized with the values below (the library's values before Chapter 4's
builders took them over), so they spell them out instead of taking the chapter's; a test
changes what it needs through keyword overrides.
"""

from __future__ import annotations

from typing import Any

from semstruct.methods.orientdream.diffusion import DiffusionTrainSettings
from semstruct.methods.orientdream.text_to_3d import DecoupledSettings, SDSSettings
from semstruct.methods.orientdream.unet import UNetConfig
from semstruct.nn.contrastive_clip import ClipConfig
from semstruct.nn.view_classifier import ViewClassifierConfig

UNET: dict[str, Any] = {"channels": (32, 48, 64), "context_dim": 64, "heads": 4, "groups": 8}
DIFFUSION: dict[str, Any] = {"steps": 2000, "batch_size": 32, "lr": 3e-4, "p_uncond": 0.1, "prediction": "epsilon", "seed": 0}
SDS: dict[str, Any] = {"iterations": 1000, "batch": 4, "lr": 1e-2, "width": 32, "height": 32, "n_samples": 32, "seed": 0}
DECOUPLED: dict[str, Any] = {
    "iterations": 250, "nerf_steps_per_eval": 4, "batch": 4, "lr": 1e-2, "step_start": 1.0, "step_end": 0.25,
    "width": 32, "height": 32, "n_samples": 32, "seed": 0,
}
VIEW_CLASSIFIER: dict[str, Any] = {"epochs": 10, "seed": 0}
CLIP: dict[str, Any] = {"text_dim": 64, "epochs": 10, "seed": 0}


def unet_config(**overrides: Any) -> UNetConfig:
    return UNetConfig(**{**UNET, **overrides})


def diffusion_settings(**overrides: Any) -> DiffusionTrainSettings:
    return DiffusionTrainSettings(**{**DIFFUSION, **overrides})


def sds_settings(**overrides: Any) -> SDSSettings:
    return SDSSettings(**{**SDS, **overrides})


def decoupled_settings(**overrides: Any) -> DecoupledSettings:
    return DecoupledSettings(**{**DECOUPLED, **overrides})


def view_classifier_config(**overrides: Any) -> ViewClassifierConfig:
    return ViewClassifierConfig(**{**VIEW_CLASSIFIER, **overrides})


def clip_config(**overrides: Any) -> ClipConfig:
    return ClipConfig(**{**CLIP, **overrides})
