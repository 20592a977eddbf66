"""OrientDream (Chapter 4): camera-orientation conditioned diffusion and decoupled text-to-3D optimisation.

Modules:

* :mod:`~semstruct.methods.orientdream.diffusion` — Denoising diffusion for Ch. 4: noise schedule, DDIM (Eqs. (4.6)–(4.7)), guidance, training (Eq. (4.5)), SDS.
* :mod:`~semstruct.methods.orientdream.evaluation` — Chapter 4 view measurements: camera rings, orientation accuracy of generated views, a Zero123grad stand-in.
* :mod:`~semstruct.methods.orientdream.janus` — Counting Janus scenes from view-classifier predictions on a camera ring (Table 4.2, §4.4.4).
* :mod:`~semstruct.methods.orientdream.orientation_encoding` — Camera orientation encodings of OrientDream (§4.3.1, Eqs. (4.3)–(4.4)) and their alternatives.
* :mod:`~semstruct.methods.orientdream.text_to_3d` — Text-to-3D of §4.3.2–4.3.3: score distillation (SDS) and decoupled back-propagation into an :class:`ObjectField`.
* :mod:`~semstruct.methods.orientdream.unet` — A small text-conditioned UNet ``ε_θ(x_t, t, c)`` for 32×32 and 64×64 images (the SD 2.1 UNet stand-in, §4.4.1).
* :mod:`~semstruct.methods.orientdream.variants` — Chapter 4's diffusion variants: the base model, its view-conditioned fine-tunes, sampling and saving.

The names below are the package's public API (``from semstruct.methods.orientdream import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "CameraRanges": "text_to_3d",
        "DecoupledSettings": "text_to_3d",
        "DiffusionTrainSettings": "diffusion",
        "ENCODINGS": "variants",
        "SDSSettings": "text_to_3d",
        "UNetConfig": "unet",
        "caption_vocabulary": "variants",
        "count_janus": "janus",
        "finetune_variant": "variants",
        "load_diffusion_model": "variants",
        "optimize_decoupled": "text_to_3d",
        "optimize_sds": "text_to_3d",
        "orientation_scores": "evaluation",
        "ring_poses": "evaluation",
        "save_diffusion_model": "variants",
        "train_base_model": "variants",
        "view_gradient_norm": "evaluation",
    },
)
