"""Adapters to the pretrained evaluators of §4.4 for users who have their weights on disk.

The in-domain stand-ins (:mod:`semstruct.nn.contrastive_clip`,
:mod:`semstruct.nn.view_classifier`) are what runs here; with a local checkpoint
these adapters score with the real networks instead, through the same interfaces:

* :class:`OpenClipScorer`: a CLIP model from ``open_clip`` (``pip install open_clip_torch``),
  with ``encode_images`` / ``encode_texts``, so
  :func:`~semstruct.nn.contrastive_clip.clip_score` and
  :func:`~semstruct.nn.contrastive_clip.r_precision` take it as they take the
  in-domain model.
* :class:`LpipsDistance`: LPIPS (``pip install lpips``) with a backbone state dict loaded
  from disk, callable like
  :func:`~semstruct.metrics.image_generation.perceptual_distance`.

Nothing is downloaded: every weight comes from a path the user gives. Both packages are
imported only when an adapter is built.

Which real architectures run here (checked 2026-12 on this project's CPU machine, torch
2.13.0): neither adapter can be executed against its real network on this machine.
``open_clip_torch`` (4.3) and ``lpips`` both import ``torchvision`` at module level, and
PyPI's torchvision 0.28 fails to import beside torch 2.13 (``operator torchvision::nms does
not exist``); installing ``open_clip_torch`` with its dependencies even replaces the CPU
torch by a CUDA build. Both adapters therefore stop with an ImportError naming torchvision
here, and their tests skip; on a machine with a matching torchvision they load a local
checkpoint as documented below. SAM, which needs no torchvision, is exercised at its real
``vit_b`` size (random weights saved and loaded back) by
``tests/methods/ea3d/test_sam_vit_b.py``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
import torch

from semstruct.core.checkpoint import load_checkpoint
from semstruct.nn.view_classifier import unit_images

__all__ = ["OpenClipScorer", "LpipsDistance", "LPIPS_NETS"]

LPIPS_NETS = ("alex", "vgg", "squeeze")


def _existing_file(path, what: str) -> Path:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"{what} not found: {str(p)!r} is not a file (weights are never downloaded; give a local path)")
    return p


class OpenClipScorer:
    """A CLIP image–text scorer from an ``open_clip`` model and a local checkpoint.

    Parameters
    ----------
    model_name : str
        An ``open_clip`` architecture name, e.g. ``"ViT-B-32"`` or ``"ViT-L-14"``.
    checkpoint_path : str or Path
        Local checkpoint file that ``open_clip.create_model_and_transforms(model_name,
        pretrained=checkpoint_path)`` loads (a state dict saved by open_clip or an
        OpenAI CLIP ``.pt``).
    device : str

    Raises
    ------
    FileNotFoundError
        If ``checkpoint_path`` is not a file.
    ImportError
        If ``open_clip`` (PyPI package ``open_clip_torch``) is not installed.
    """

    def __init__(self, model_name: str, checkpoint_path, device: str = "cpu") -> None:
        path = _existing_file(checkpoint_path, "OpenClipScorer checkpoint_path")
        try:
            import open_clip
        except ImportError as err:
            if "torchvision" in str(err):
                raise ImportError(
                    "OpenClipScorer: open_clip imports 'torchvision', which is not importable here "
                    f"({err}); install a torchvision built for torch {torch.__version__}"
                ) from err
            raise ImportError(
                "OpenClipScorer needs the 'open_clip' package (pip install open_clip_torch), which is not installed"
            ) from err
        except RuntimeError as err:  # a torchvision built for another torch fails with RuntimeError
            raise ImportError(
                f"OpenClipScorer: open_clip imports 'torchvision', which fails beside torch {torch.__version__} ({err})"
            ) from err
        self.model, _, self.preprocess = open_clip.create_model_and_transforms(model_name, pretrained=str(path), device=device)
        self.model.eval()
        self.tokenizer = open_clip.get_tokenizer(model_name)
        self.device = device

    @torch.no_grad()
    def encode_images(self, images) -> torch.Tensor:
        """Unit-norm embeddings ``(N, E)`` of uint8 ``(N, H, W, 3 or 4)`` or float ``(N, 3, H, W)`` images in ``[0, 1]``.

        Images go through the model's own preprocessing (resize, centre crop, CLIP
        normalisation) as 8-bit PIL images, as CLIP saw them in training.
        """
        from PIL import Image

        x = unit_images(images)
        arrays = (x.permute(0, 2, 3, 1).numpy() * 255.0).round().astype(np.uint8)
        batch = torch.stack([self.preprocess(Image.fromarray(a)) for a in arrays]).to(self.device)
        return torch.nn.functional.normalize(self.model.encode_image(batch).float(), dim=-1).cpu()

    @torch.no_grad()
    def encode_texts(self, texts: Sequence[str]) -> torch.Tensor:
        """Unit-norm embeddings ``(N, E)`` of ``texts``."""
        tokens = self.tokenizer(list(texts)).to(self.device)
        return torch.nn.functional.normalize(self.model.encode_text(tokens).float(), dim=-1).cpu()


class LpipsDistance:
    """LPIPS (Zhang et al.) with its backbone loaded from a local state dict; A-LPIPS_Alex of Table 4.1.

    ``lpips`` ships only the linear heads (``weights/v0.1/{alex,vgg,squeeze}.pth``) and
    builds its backbone with torchvision, which **downloads** the ImageNet weights at
    construction. So the adapter builds LPIPS with a randomly initialised backbone
    (``pnet_rand=True``, nothing downloaded), then loads ``backbone_weights_path``: a
    torchvision state dict of the matching network (``alexnet``, ``vgg16`` or
    ``squeezenet1_1``, e.g. ``torch.save(torchvision.models.alexnet(weights="IMAGENET1K_V1").state_dict(), path)``
    on a machine that has them), whose ``features.*`` entries are mapped onto LPIPS'
    slices and the classifier entries ignored.

    ``lpips`` imports torchvision, and PyPI's torchvision does not import beside this
    project's torch (see ``NOTES.md``); the adapter then stops with an ImportError that
    says so.

    Parameters
    ----------
    backbone_weights_path : str or Path
    net : {"alex", "vgg", "squeeze"}
    device : str

    Raises
    ------
    ValueError
        For an unknown ``net``.
    FileNotFoundError
        If ``backbone_weights_path`` is not a file.
    ImportError
        If ``torchvision`` or ``lpips`` cannot be imported.
    KeyError
        If the state dict lacks backbone weights LPIPS needs.
    """

    def __init__(self, backbone_weights_path, net: str = "alex", device: str = "cpu") -> None:
        if net not in LPIPS_NETS:
            raise ValueError(f"net must be one of {LPIPS_NETS}, got {net!r}")
        path = _existing_file(backbone_weights_path, "LpipsDistance backbone_weights_path")
        try:
            import torchvision  # noqa: F401  (lpips builds its backbones from it)
        except Exception as err:  # a torchvision built for another torch raises RuntimeError, not ImportError
            raise ImportError(
                "LpipsDistance needs 'torchvision', which lpips builds its backbone from; it is not importable here "
                f"({type(err).__name__}: {err}). Install a torchvision built for torch {torch.__version__}."
            ) from err
        try:
            import lpips
        except ImportError as err:
            raise ImportError("LpipsDistance needs the 'lpips' package (pip install lpips), which is not installed") from err
        self.model = lpips.LPIPS(net=net, pretrained=True, pnet_rand=True, verbose=False).to(device)
        state = load_checkpoint(path, f"torchvision {net} state dict")
        self.model.net.load_state_dict(_to_lpips_slices(state, self.model.net), strict=True)
        self.model.eval()
        self.device = device

    @torch.no_grad()
    def __call__(self, images_a, images_b) -> np.ndarray:
        """LPIPS ``(B,)`` of paired uint8 ``(B, H, W, 3 or 4)`` or float ``(B, 3, H, W)`` images in ``[0, 1]``."""
        a, b = unit_images(images_a).to(self.device), unit_images(images_b).to(self.device)
        if a.shape != b.shape:
            raise ValueError(f"images_a and images_b must have the same shape, got {tuple(a.shape)} and {tuple(b.shape)}")
        return self.model(a, b, normalize=True).reshape(-1).double().cpu().numpy()


def _to_lpips_slices(state: dict, backbone: torch.nn.Module) -> dict:
    """torchvision ``features.<i>.<param>`` entries renamed to LPIPS' ``slice<k>.<i>.<param>``."""
    mapped = {}
    for name, _ in backbone.named_parameters():
        slice_name, rest = name.split(".", 1)  # "slice2.3.weight" → "slice2", "3.weight"
        key = f"features.{rest}"
        if key not in state:
            raise KeyError(f"backbone state dict has no {key!r} (needed for LPIPS' {name}); is it a torchvision state dict of the right net?")
        mapped[name] = state[key]
    return mapped
