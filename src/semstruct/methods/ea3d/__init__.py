"""EA3D (Chapter 5): part-level 3D masks from prompted 2D segmentations, dual-DMTet distillation and part edits.

Modules:

* :mod:`~semstruct.methods.ea3d.distill` — EA3D §5.3.2: 3D-mask-guided dual DMTet distillation.
* :mod:`~semstruct.methods.ea3d.editing` — EA3D §5.3.3: editing the decomposed object — transformations, content edits, replacements.
* :mod:`~semstruct.methods.ea3d.evaluation` — Scores of Chapter 5 (§5.4): UP-CLIP, 2D/3D mask quality and cross-view consistency of part masks.
* :mod:`~semstruct.methods.ea3d.masks` — EA3D §5.3.1: 3D masks of prompted parts as occupancy fields distilled from per-view 2D segmentations.
* :mod:`~semstruct.methods.ea3d.object_field_fit` — Reconstruction of an :class:`~semstruct.nn.object_field.ObjectField` from posed views (the initial NeRF of Ch. 5).
* :mod:`~semstruct.methods.ea3d.runs` — The Chapter 5 pipeline on one composite object: initial NeRF → 3D masks → dual DMTets → edits, with scores.
* :mod:`~semstruct.methods.ea3d.sam_adapter` — The real Segment Anything Model (Kirillov et al. 2023) behind the interface of :func:`~semstruct.methods.ea3d.segmenter.segment`.
* :mod:`~semstruct.methods.ea3d.segmenter` — Promptable 2D part segmenter and text-to-box grounder: the SAM and Grounding DINO stand-ins of Ch. 5.

The names below are the package's public API (``from semstruct.methods.ea3d import …``),
each loaded from its module on first use.
"""

from semstruct.core.lazy_api import lazy_api

__getattr__, __dir__, __all__ = lazy_api(
    __name__,
    {
        "DistillSettings": "distill",
        "FieldFitSettings": "object_field_fit",
        "OccupancyConfig": "masks",
        "OccupancySettings": "masks",
        "SegmenterSettings": "segmenter",
        "composite_trimesh": "editing",
        "decompose": "runs",
        "dreamfusion_edit": "runs",
        "edit_region": "runs",
        "edit_scores": "runs",
        "localize": "runs",
        "mask_cost": "evaluation",
        "part_frame": "editing",
        "part_mesh": "editing",
        "prepare_scene": "runs",
        "render_parts": "runs",
        "replace_item": "runs",
        "replacement_dmtet": "runs",
        "rotation_about": "editing",
        "save_segmenter": "segmenter",
        "sds_part_edit": "runs",
        "segment_items": "runs",
        "segmenter_iou": "evaluation",
        "similarity": "editing",
        "train_part_segmenter": "segmenter",
    },
)
