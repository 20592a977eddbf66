"""The real Segment Anything Model (Kirillov et al. 2023) behind the interface of :func:`~semstruct.methods.ea3d.segmenter.segment`.

EA3D (§5.3.1, §5.4.1) prompts the original SAM with points and boxes, and with text through
Grounding DINO's boxes. With a SAM checkpoint on disk, :func:`load_sam` builds the model
from the ``segment_anything`` package (``segment_anything==1.0``, no required dependencies)
and :class:`SamSegmenter` runs it as ``SamPredictor`` does: resize the longest image side
to ``sam.image_encoder.img_size``, normalise with ``sam.pixel_mean`` / ``sam.pixel_std``
and pad (``sam.preprocess``), encode, transform the prompt coordinates by the same resize,
run ``sam.prompt_encoder`` and ``sam.mask_decoder`` with one mask per prompt, and
upsample with ``sam.postprocess_masks``. Text prompts go through a
:class:`~semstruct.methods.ea3d.segmenter.TextGrounder` (the Grounding DINO stand-in) to a
box first. Nothing is downloaded.

Why the package is imported the way it is: ``segment_anything/__init__.py`` imports
``SamPredictor`` and the automatic mask generator, which import torchvision for
``ResizeLongestSide``, and PyPI's torchvision does not import beside this project's torch.
The network itself (``segment_anything.modeling`` and ``segment_anything.build_sam``) needs
only torch and numpy. So :func:`import_segment_anything` loads those two modules from the
installed package's own directory under a private package name, without executing the
package ``__init__``, and this module does the one thing it would have taken from
torchvision, the resize, with PIL's bilinear filter (what ``ResizeLongestSide.apply_image``
does: torchvision resizes PIL images with PIL). Model classes and weights are the
package's own; the name ``segment_anything`` itself is left untouched, so where torchvision
works (and the package was already imported) the regular modules are used instead.
"""

from __future__ import annotations

import importlib
import importlib.util
import sys
import types
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from PIL import Image

from semstruct.core.checkpoint import checkpoint_contents, load_checkpoint
from semstruct.methods.ea3d.segmenter.images import _check_images
from semstruct.methods.ea3d.segmenter.networks import TextGrounder
from semstruct.methods.ea3d.segmenter.prompts import prepare_prompts

__all__ = ["SAM_MODEL_TYPES", "import_segment_anything", "load_sam", "SamSegmenter", "preprocess_shape"]

SAM_MODEL_TYPES = ("vit_b", "vit_l", "vit_h")
"""Architectures of ``segment_anything.build_sam.sam_model_registry`` (``"default"`` is ``vit_h``)."""

_ALIAS = "semstruct.methods.ea3d._segment_anything"


def import_segment_anything(submodule: str = "modeling") -> types.ModuleType:
    """``segment_anything.modeling`` or ``segment_anything.build_sam``, without the package ``__init__`` (no torchvision).

    Raises
    ------
    ImportError
        If ``segment_anything`` is not installed.
    """
    if submodule not in ("modeling", "build_sam"):
        raise ValueError(f"submodule must be 'modeling' or 'build_sam', got {submodule!r}")
    if "segment_anything" in sys.modules:
        return importlib.import_module(f"segment_anything.{submodule}")
    if _ALIAS not in sys.modules:
        spec = importlib.util.find_spec("segment_anything")
        if spec is None or not spec.submodule_search_locations:
            raise ImportError(
                "the SAM adapter needs the 'segment_anything' package: pip install segment_anything==1.0"
            )
        package = types.ModuleType(_ALIAS, "segment_anything's modules, loaded without its __init__ (which needs torchvision)")
        package.__path__ = list(spec.submodule_search_locations)
        sys.modules[_ALIAS] = package
    return importlib.import_module(f"{_ALIAS}.{submodule}")


def load_sam(checkpoint, model_type: str = "vit_b"):
    """A SAM of ``model_type`` with the weights of the local state-dict file ``checkpoint``, in eval mode on the CPU.

    The architecture comes from ``segment_anything.build_sam.sam_model_registry`` (built
    without weights), then the file, read by :func:`semstruct.core.checkpoint.load_checkpoint`
    (``torch.load(..., weights_only=True)``), is loaded into it strictly.

    Raises
    ------
    FileNotFoundError
        If ``checkpoint`` is not a file.
    ValueError
        For an unknown ``model_type`` or a file that is not a state dict of that architecture.
    """
    path = Path(checkpoint)
    if not path.is_file():
        raise FileNotFoundError(f"SAM checkpoint not found: {str(path)!r} is not a file (weights are never downloaded; give a local path)")
    if model_type not in SAM_MODEL_TYPES:
        raise ValueError(f"model_type must be one of {SAM_MODEL_TYPES}, got {model_type!r}")
    sam = import_segment_anything("build_sam").sam_model_registry[model_type](checkpoint=None)
    what = f"SAM {model_type} state dict"
    state = load_checkpoint(path, what)
    with checkpoint_contents(path, what):
        sam.load_state_dict(state)
    return sam.eval()


def preprocess_shape(height: int, width: int, long_side: int) -> tuple[int, int]:
    """``(h, w)`` of an image resized so its longest side is ``long_side`` (``ResizeLongestSide.get_preprocess_shape``)."""
    scale = long_side / max(height, width)
    return int(height * scale + 0.5), int(width * scale + 0.5)


class SamSegmenter:
    """Point, box and text prompts → per-view masks with a real SAM.

    Parameters
    ----------
    sam : segment_anything.modeling.Sam
        E.g. from :func:`load_sam`; used in eval mode.
    grounder : TextGrounder, optional
        Turns text into boxes (Grounding DINO's role, §5.4.1); needed for text prompts.
    """

    def __init__(self, sam, grounder: TextGrounder | None = None) -> None:
        for name in ("image_encoder", "prompt_encoder", "mask_decoder", "postprocess_masks", "pixel_mean", "pixel_std"):
            if not hasattr(sam, name):
                raise ValueError(f"sam must be a segment_anything Sam model, got {type(sam).__name__} without {name!r}")
        self.sam = sam.eval()
        self.grounder = grounder

    @torch.no_grad()
    def segment(self, images, *, points=None, boxes=None, text: str | None = None, resolution: int | None = None) -> np.ndarray:
        """Masks ``(N, H, W)`` bool, as :func:`~semstruct.methods.ea3d.segmenter.segment` (same prompts, same validity rules).

        ``images`` (N, H, W, 3) uint8 RGB; one point ``(N, 2)`` (a foreground click), one
        box ``(N, 4)`` or one ``text`` for all views. With ``resolution=r`` each image is
        first resized to ``r × r`` and SAM's mask logits at ``r × r`` are resized back to
        ``H × W`` bilinearly (Fig. 5.6's ablation).
        """
        images = _check_images(images)
        n, h, w = images.shape[:3]
        prompts = prepare_prompts(images, points=points, boxes=boxes, text=text, grounder=self.grounder, resolution=resolution)
        size = prompts.size
        masks = np.zeros((n, h, w), dtype=bool)
        for i in np.flatnonzero(prompts.valid):
            image = images[i] if size == (h, w) else np.asarray(Image.fromarray(images[i]).resize(size[::-1], Image.BILINEAR))
            logits = self._logits(image, prompts.coords[i], point=prompts.kind == "points")
            if size != (h, w):
                logits = F.interpolate(logits, size=(h, w), mode="bilinear", align_corners=False)
            masks[i] = (logits[0, 0] > self.sam.mask_threshold).numpy()
        return masks

    def _logits(self, image: np.ndarray, prompt: np.ndarray, point: bool) -> torch.Tensor:
        """SAM's mask logits ``(1, 1, h, w)`` for one ``(h, w, 3)`` image and one point ``(2,)`` or box ``(4,)``."""
        sam = self.sam
        if sam.image_format != "RGB":
            image = image[..., ::-1]
        h, w = image.shape[:2]
        new_h, new_w = preprocess_shape(h, w, sam.image_encoder.img_size)
        resized = np.array(Image.fromarray(np.ascontiguousarray(image)).resize((new_w, new_h), Image.BILINEAR))
        x = torch.from_numpy(resized).permute(2, 0, 1)[None].to(sam.device)
        features = sam.image_encoder(sam.preprocess(x))
        scale = torch.tensor([new_w / w, new_h / h], dtype=torch.float32)
        coords = (torch.from_numpy(prompt).float().reshape(-1, 2) * scale).to(sam.device)
        if point:
            labels = torch.ones((1, 1), dtype=torch.int, device=sam.device)  # 1 = foreground click
            sparse, dense = sam.prompt_encoder(points=(coords[None], labels), boxes=None, masks=None)
        else:
            sparse, dense = sam.prompt_encoder(points=None, boxes=coords.reshape(1, 4), masks=None)
        low_res, _ = sam.mask_decoder(
            image_embeddings=features,
            image_pe=sam.prompt_encoder.get_dense_pe(),
            sparse_prompt_embeddings=sparse,
            dense_prompt_embeddings=dense,
            multimask_output=False,
        )
        return sam.postprocess_masks(low_res, (new_h, new_w), (h, w))
