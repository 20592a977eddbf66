"""Promptable 2D part segmenter and text-to-box grounder: the SAM and Grounding DINO stand-ins of Ch. 5.

§5.3.1 renders ``N`` views ``I_i`` of the object and asks the Segment Anything Model for a
binary mask ``S_i`` of the part a user prompt ``p`` names; a point or a box goes to SAM
directly, text goes through Grounding DINO first, which turns it into a box (§5.4.1). SAM's
weights cannot be loaded here (:mod:`semstruct.methods.ea3d.sam_adapter` runs a real local
checkpoint when there is one), so the default is trained inside the pipeline on part-id
renders of the composite objects (:mod:`semstruct.data.synth.composite_objects`).

Modules, one per concern:

* :mod:`~semstruct.methods.ea3d.segmenter.networks` — :class:`PartSegmenter` (a small UNet
  with prompt channels at every level and per-pixel embeddings scored against the one under
  the click) and :class:`TextGrounder` (per-pixel features scored against a learned noun
  embedding), both on :class:`semstruct.nn.unet.UNet`;
* :mod:`~semstruct.methods.ea3d.segmenter.training` — :class:`SegmenterSettings` and
  :func:`train_part_segmenter`, which trains both in one loop;
* :mod:`~semstruct.methods.ea3d.segmenter.losses` — the mask loss and the segmenter's
  prototype grouping loss;
* :mod:`~semstruct.methods.ea3d.segmenter.grounding` — :func:`ground_boxes` and
  :func:`relevance_boxes`, text → relevance map → box;
* :mod:`~semstruct.methods.ea3d.segmenter.prompts` — :func:`prepare_prompts`, the prompt
  rules shared with :mod:`~semstruct.methods.ea3d.sam_adapter`;
* :mod:`~semstruct.methods.ea3d.segmenter.inference` — :func:`segment`, the inference path
  for all three prompt kinds, with the chapter's resolution ablation (Fig. 5.6);
* :mod:`~semstruct.methods.ea3d.segmenter.projection` — :func:`project_point_prompt` and
  :func:`project_box_prompt`, which turn a 3D point or 3D box prompt into per-view 2D prompts;
* :mod:`~semstruct.methods.ea3d.segmenter.checkpoint` — :func:`save_segmenter` and
  :func:`load_segmenter`;
* :mod:`~semstruct.methods.ea3d.segmenter.images` — image tensors, resizing and the pixel
  conventions every module above follows.

The names below are the public API (``from semstruct.methods.ea3d.segmenter import …``).
"""

from semstruct.methods.ea3d.segmenter.checkpoint import load_segmenter, save_segmenter
from semstruct.methods.ea3d.segmenter.grounding import ground_boxes, relevance_boxes
from semstruct.methods.ea3d.segmenter.inference import segment
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder
from semstruct.methods.ea3d.segmenter.projection import project_box_prompt, project_point_prompt
from semstruct.methods.ea3d.segmenter.prompts import SegmentPrompts, prepare_prompts
from semstruct.methods.ea3d.segmenter.training import SegmenterSettings, train_part_segmenter

__all__ = [
    "PartSegmenter",
    "TextGrounder",
    "SegmenterSettings",
    "train_part_segmenter",
    "segment",
    "SegmentPrompts",
    "prepare_prompts",
    "ground_boxes",
    "relevance_boxes",
    "project_point_prompt",
    "project_box_prompt",
    "save_segmenter",
    "load_segmenter",
]
