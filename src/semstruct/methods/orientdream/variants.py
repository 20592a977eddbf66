"""Chapter 4's diffusion variants: the base model, its view-conditioned fine-tunes, sampling and saving.

Every variant shares the base model's UNet and text encoder (§4.4.1: OrientDream
fine-tunes Stable Diffusion) and differs only in how the camera reaches it:

* ``base`` — the "SD" of Table 4.4: trained on single views with their captions only;
* ``text_suffix`` — the captions get the view words of threestudio
  (:func:`~semstruct.methods.orientdream.orientation_encoding.view_suffix`, ``", front view"`` …);
* ``quaternion_sine`` (OrientDream), ``rotation_matrix``, ``relative_position``,
  ``rotary`` — an :class:`~semstruct.methods.orientdream.orientation_encoding.OrientationEmbedding`
  turns the text context into ``c′`` (§4.3.1, Eq. (4.5));
* ``camera_matrix`` (MVDream-style) — the flattened camera-to-world matrix is embedded and
  added to the timestep embedding (a UNet with ``camera_dim = 16``).

Fine-tuning keeps the text encoder frozen (Stable Diffusion's CLIP is never trained) and
starts from the base model exactly: the new embeddings are zero-initialised.
"""

from __future__ import annotations

import copy
from collections.abc import Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np
import pandas as pd
import torch

from semstruct.core.checkpoint import checkpoint_contents, load_checkpoint
from semstruct.methods.orientdream.diffusion import (
    Condition,
    DiffusionTrainSettings,
    NoiseSchedule,
    ddim_sample,
    images_to_tensor,
    make_condition,
    tensor_to_images,
    train_diffusion,
)
from semstruct.methods.orientdream.orientation_encoding import KINDS, OrientationEmbedding, azimuth_elevation, view_suffix
from semstruct.methods.orientdream.text_to_3d import DiffusionGuidance, camera_guidance, orientation_guidance, text_guidance
from semstruct.methods.orientdream.unet import ConditionalUNet, UNetConfig
from semstruct.nn.text_encoder import CaptionTokenizer, TextEncoder

__all__ = [
    "ENCODINGS",
    "DiffusionModel",
    "caption_vocabulary",
    "with_view_suffixes",
    "train_base_model",
    "finetune_variant",
    "save_diffusion_model",
    "load_diffusion_model",
]

ENCODINGS = ("text_suffix", *KINDS, "camera_matrix")
_SUFFIXES = (", front view", ", side view", ", back view", ", overhead view")


@dataclass
class DiffusionModel:
    """One diffusion variant: ``name`` (``"base"`` or one of :data:`ENCODINGS`) and its modules.

    ``orientation`` is set for the four :data:`~semstruct.methods.orientdream.orientation_encoding.KINDS`;
    the UNet has ``camera_dim = 16`` for ``camera_matrix``; ``suffix`` appends the view
    words to every prompt (``text_suffix``, and the base model when it plays DreamFusion).
    """

    name: str
    unet: ConditionalUNet
    text_encoder: TextEncoder
    schedule: NoiseSchedule
    orientation: OrientationEmbedding | None = None
    suffix: bool = False

    @property
    def uses_camera(self) -> bool:
        return self.unet.config.camera_dim is not None

    def conditions(self, prompts: Sequence[str], poses) -> tuple[Condition, Condition]:
        """Conditional and unconditional inputs for ``B`` prompts seen from poses ``(B, 4, 4)`` (camera-to-world)."""
        poses = torch.as_tensor(np.asarray(poses), dtype=torch.float64)
        if tuple(poses.shape) != (len(prompts), 4, 4):
            raise ValueError(f"poses must have shape ({len(prompts)}, 4, 4), got {tuple(poses.shape)}")
        captions = with_view_suffixes(prompts, poses) if self.suffix else list(prompts)
        kwargs = {}
        if self.orientation is not None:
            kwargs.update(orientation=self.orientation, poses=poses)
        if self.uses_camera:
            kwargs.update(camera=poses.reshape(len(prompts), 16).float())
        return make_condition(self.text_encoder, captions, **kwargs), make_condition(self.text_encoder, [""] * len(prompts), **kwargs)

    @torch.no_grad()
    def sample(
        self, prompts: Sequence[str], poses, *, size: int, guidance_scale: float, steps: int, generator: torch.Generator, eta: float = 0.0
    ) -> np.ndarray:
        """Images ``(B, size, size, 3)`` uint8 by DDIM with classifier-free guidance."""
        for module in (self.unet, self.text_encoder, self.orientation):
            if module is not None:
                module.eval()
        cond, uncond = self.conditions(prompts, poses)
        x = ddim_sample(
            self.unet, (len(prompts), self.unet.config.in_channels, size, size), cond, uncond, guidance_scale, steps, generator,
            schedule=self.schedule, eta=eta,
        )
        return tensor_to_images(x)

    def guidance(self, prompt: str, scale: float) -> DiffusionGuidance:
        """This variant as the 2D prior of text-to-3D (:mod:`semstruct.methods.orientdream.text_to_3d`), in eval mode.

        ``base`` + ``suffix`` is DreamFusion's prior, ``quaternion_sine`` OrientDream's,
        ``camera_matrix`` MVDream's.
        """
        for module in (self.unet, self.text_encoder, self.orientation):
            if module is not None:
                module.eval()
        if self.uses_camera:
            return camera_guidance(self.unet, self.text_encoder, None, prompt, scale, self.schedule)
        if self.orientation is not None:
            return orientation_guidance(self.unet, self.text_encoder, self.orientation, prompt, scale, self.schedule)
        return text_guidance(self.unet, self.text_encoder, prompt, scale, self.schedule, suffix=self.suffix)


def with_view_suffixes(prompts: Sequence[str], poses) -> list[str]:
    """``prompt + view_suffix(azimuth, elevation)`` of each pose ``(B, 4, 4)``."""
    az, el = azimuth_elevation(torch.as_tensor(np.asarray(poses), dtype=torch.float64))
    return [p + view_suffix(float(a), float(e)) for p, a, e in zip(prompts, az, el)]


def caption_vocabulary(captions: Sequence[str], max_length: int = 16) -> CaptionTokenizer:
    """Tokenizer over ``captions`` and the view suffixes, so every variant's prompts encode without ``UNK``."""
    return CaptionTokenizer.from_captions([*captions, *_SUFFIXES], max_length)


def train_base_model(
    images: np.ndarray, captions: Sequence[str], tokenizer: CaptionTokenizer, unet_config: UNetConfig, settings: DiffusionTrainSettings,
    *, text_layers: int = 2, progress: bool = True,
) -> tuple[DiffusionModel, pd.DataFrame]:
    """The base model ("SD"): UNet and text encoder trained together on ``images (N, H, W, 3)`` uint8 with ``captions``."""
    torch.manual_seed(settings.seed)
    text_encoder = TextEncoder(tokenizer, dim=unet_config.context_dim, layers=text_layers)
    unet = ConditionalUNet(replace(unet_config, camera_dim=None))
    history = train_diffusion(unet, text_encoder, images_to_tensor(images), list(captions), settings, progress=progress)
    return DiffusionModel("base", unet, text_encoder, settings.noise_schedule()), history


def finetune_variant(
    base: DiffusionModel, encoding: str, images: np.ndarray, captions: Sequence[str], poses: np.ndarray,
    settings: DiffusionTrainSettings, *, progress: bool = True,
) -> tuple[DiffusionModel, pd.DataFrame]:
    """Fine-tune a copy of ``base`` on views ``images (N, H, W, 3)`` with their ``captions`` and camera-to-world ``poses (N, 4, 4)``.

    The text encoder stays frozen (``settings.train_text_encoder`` is forced off); the base
    model is not modified.
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding must be one of {ENCODINGS}, got {encoding!r}")
    settings = replace(settings, train_text_encoder=False)
    torch.manual_seed(settings.seed)
    text_encoder = copy.deepcopy(base.text_encoder)
    x = images_to_tensor(images)
    poses_t = torch.as_tensor(np.asarray(poses), dtype=torch.float64)
    if encoding == "camera_matrix":
        unet = ConditionalUNet(replace(base.unet.config, camera_dim=16))
        missing, unexpected = unet.load_state_dict(base.unet.state_dict(), strict=False)
        if unexpected or any(not k.startswith("camera_embed.") for k in missing):
            raise RuntimeError(f"base UNet does not match: missing {missing}, unexpected {unexpected}")
        history = train_diffusion(unet, text_encoder, x, list(captions), settings, camera=poses_t.reshape(-1, 16).float(), progress=progress)
        return DiffusionModel(encoding, unet, text_encoder, base.schedule), history
    unet = copy.deepcopy(base.unet)
    if encoding == "text_suffix":
        history = train_diffusion(unet, text_encoder, x, with_view_suffixes(captions, poses_t), settings, progress=progress)
        return DiffusionModel(encoding, unet, text_encoder, base.schedule, suffix=True), history
    orientation = OrientationEmbedding(encoding, base.unet.config.context_dim)
    history = train_diffusion(unet, text_encoder, x, list(captions), settings, poses=poses_t, orientation=orientation, progress=progress)
    return DiffusionModel(encoding, unet, text_encoder, base.schedule, orientation=orientation), history


def save_diffusion_model(model: DiffusionModel, path: str | Path) -> Path:
    """Write ``model`` (configs, vocabulary, weights) to one torch file, for Chapter 5 and users."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    te = model.text_encoder
    blob = {
        "format": "semstruct-diffusion-1",
        "name": model.name,
        "suffix": model.suffix,
        "unet_config": asdict(model.unet.config),
        "vocabulary": list(te.tokenizer.vocabulary),
        "max_length": te.tokenizer.max_length,
        "text_layers": len(te.encoder.layers),
        "text_heads": te.encoder.layers[0].self_attn.num_heads,
        "schedule": {"timesteps": model.schedule.timesteps, "kind": model.schedule.kind, "prediction": model.schedule.prediction},
        "orientation": model.orientation.kind if model.orientation is not None else None,
        "unet": model.unet.state_dict(),
        "text_encoder": te.state_dict(),
        "orientation_state": model.orientation.state_dict() if model.orientation is not None else {},
    }
    torch.save(blob, path)
    return path


def load_diffusion_model(path: str | Path) -> DiffusionModel:
    """Read a file written by :func:`save_diffusion_model` (eval mode).

    Raises ``FileNotFoundError`` naming a missing file and
    :class:`~semstruct.core.checkpoint.CheckpointError` (a ``ValueError``) naming the file for
    a file of another kind, a missing entry or weights that do not fit its configuration.
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"diffusion model not found: {path}")
    what = "semstruct diffusion model file"
    blob = load_checkpoint(path, what, fmt="semstruct-diffusion-1")
    with checkpoint_contents(path, what):
        tokenizer = CaptionTokenizer(blob["vocabulary"], blob["max_length"])
        cfg = UNetConfig(**blob["unet_config"])
        text_encoder = TextEncoder(tokenizer, dim=cfg.context_dim, layers=blob["text_layers"], heads=blob["text_heads"])
        text_encoder.load_state_dict(blob["text_encoder"])
        unet = ConditionalUNet(cfg)
        unet.load_state_dict(blob["unet"])
        orientation = None
        if blob["orientation"] is not None:
            orientation = OrientationEmbedding(blob["orientation"], cfg.context_dim)
            orientation.load_state_dict(blob["orientation_state"])
        schedule = NoiseSchedule(blob["schedule"]["timesteps"], blob["schedule"]["kind"], prediction=blob["schedule"].get("prediction", "epsilon"))
    model = DiffusionModel(blob["name"], unet.eval(), text_encoder.eval(), schedule, orientation, blob["suffix"])
    if orientation is not None:
        orientation.eval()
    return model
