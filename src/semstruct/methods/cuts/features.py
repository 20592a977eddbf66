"""Input features of the cut classifier (§6.3–§6.4.1, Fig. 6.2): RGB, optical flow, Mask R-CNN labels.

Each 2-second clip is shown to the network in three ways (§6.4.1): RGB frames
(3 × 16 × H × W, 8 fps), optical flow (2 × 16 × H × W) and per-pixel Mask R-CNN labels in
the 81-class COCO space, which :class:`semstruct.nn.r3d.MaskProjection` projects to 3
channels inside :class:`semstruct.methods.cuts.training.CutModel`.

* :func:`optical_flow` stands in for the pretrained flow network of §6.4.1 ([211]) with
  OpenCV's Farneback or DIS flow, the peers the project uses for flow.
* :class:`LabelSource` adapts where the labels come from: :class:`OracleLabels` maps the
  synthetic footage's own class maps into the COCO space; :class:`MaskRCNNLabels` wraps a
  user-supplied instance-segmentation callable.
* :func:`clip_tensor` cuts one clip out of per-frame arrays; :func:`collate` stacks clips
  into a dict batch and :func:`assemble_inputs` concatenates its dense channels into a
  :class:`ClipBatch`, with the RGB frames as pixel values (§6.4.1) or as the first frame
  followed by frame-to-frame differences (:func:`frame_differences`, see :data:`RGB_INPUTS`;
  :data:`MASK_INPUTS` does the same for the projected labels inside the model).

Label space. The dissertation's Mask R-CNN "has 81 classes": background plus the 80 COCO
object categories, indexed contiguously (Detectron / Matterport convention). torchvision's
Mask R-CNN instead returns the original COCO category ids 1…90 (with 10 unused ids), which
do not fit an 81-way projection; :func:`coco91_to_coco81` converts them.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import cv2
import numpy as np
import torch

from semstruct.data.synth.footage import CLASS_NAMES
from semstruct.methods.cuts.clip_sampling import clip_frame_indices, clip_length

__all__ = [
    "CHANNELS",
    "FLOW_SCALE_PX",
    "N_COCO_CLASSES",
    "FOOTAGE_TO_COCO81",
    "optical_flow",
    "coco91_to_coco81",
    "LabelSource",
    "OracleLabels",
    "MaskRCNNLabels",
    "clip_tensor",
    "make_clip",
    "compact_source",
    "expand_source",
    "canonical_channels",
    "collate",
    "ClipBatch",
    "MASK_INPUTS",
    "RGB_INPUTS",
    "frame_differences",
    "assemble_inputs",
    "input_channels",
]

CHANNELS = ("rgb", "flow", "mask")
"""Input modalities of Fig. 6.2, in the order they are concatenated."""

DENSE_CHANNELS = {"rgb": 3, "flow": 2}
"""Channels each dense modality contributes; "mask" adds 3 after :class:`MaskProjection`."""

MASK_OUT_CHANNELS = 3
"""Channels of the projected Mask R-CNN labels (§6.4.1)."""

FLOW_SCALE_PX = 4.0
"""Flow is divided by this many pixels per frame, so that typical motions of a few pixels
at 112 × 112 and below land in about [−1, 1], the range of the RGB input."""

RGB_INPUTS = ("pixels", "differences")
"""How the RGB frames enter the network. ``"pixels"``: the pixel values of §6.4.1.
``"differences"``: the first frame, then each frame minus the one before
(:func:`frame_differences`), the same information (a cumulative sum gives the pixels back),
with the static appearance of the shot split from its change. On a few hundred training
clips an R3D fed pixels fits the shots' appearance and stays at chance on held-out videos,
where the same network fed differences learns the motion cue (the CPU profiles' choice; the
``paper`` profile, at the dissertation's scale, keeps pixels)."""

MASK_INPUTS = ("labels", "differences")
"""How the projected Mask R-CNN labels enter the network. ``"labels"``: the projection of
each frame's label map (§6.4.1). ``"differences"``: the projection of the first frame, then
the :func:`frame_differences` of the projected frames, standardised with the training clips'
statistics (:class:`~semstruct.methods.cuts.training.CutModel`). Labels change at about one
pixel in a hundred per frame on the CPU profiles' footage, at the actors' outlines; fed label
maps, the R3D fits the shots' content and its early-stopped weights stay at chance, as with
RGB pixels (the CPU profiles use differences; the ``paper`` profile keeps labels)."""

N_COCO_CLASSES = 81
"""Background + the 80 COCO categories, the Mask R-CNN label space of §6.4.1."""

FOOTAGE_TO_COCO81 = {"background": 0, "person": 1, "dog": 17, "bag": 27, "ball": 33}
"""Synthetic footage class → contiguous 81-class COCO index (background 0, person 1,
dog 17, handbag 27, sports ball 33). In torchvision's 91-id list these are 0, 1, 18, 31, 37."""

# COCO category ids that torchvision's 91-entry label list marks "N/A".
_COCO91_UNUSED = (12, 26, 29, 30, 45, 66, 68, 69, 71, 83)
_COCO91_TO_81 = np.full(91, -1, np.int64)
_COCO91_TO_81[np.setdiff1d(np.arange(91), _COCO91_UNUSED)] = np.arange(N_COCO_CLASSES)

_FOOTAGE_LUT = np.array([FOOTAGE_TO_COCO81[name] for name in CLASS_NAMES], np.int64)


def _flow_pair(prev: np.ndarray, nxt: np.ndarray, method: str, dis: cv2.DISOpticalFlow | None) -> np.ndarray:
    if method == "farneback":
        # OpenCV's documented defaults for dense tracking: 3-level pyramid, 15 px window.
        return cv2.calcOpticalFlowFarneback(prev, nxt, None, 0.5, 3, 15, 3, 5, 1.2, 0)
    return dis.calc(prev, nxt, None)


def optical_flow(frames: np.ndarray, *, method: str = "farneback") -> np.ndarray:
    """Dense optical flow between consecutive frames, ``(T, H, W, 3) uint8 → (T, H, W, 2) float32``.

    ``flow[t]`` is the motion from frame ``t`` to ``t + 1`` in pixels, ``(dx, dy)``, computed by
    OpenCV on grey frames (Farneback, or DIS with the "medium" preset); it stands in for
    the pretrained flow model of §6.4.1. The last frame has no successor and repeats the
    previous flow, so every frame has a motion vector; a single frame gets zero flow.

    Flow is taken between consecutive *source* frames, not between the frames a clip
    samples, so a clip's flow channel measures the same per-frame motion whatever the
    frame-rate conversion (frame rounding or the randomized conversion of §6.4.3).
    """
    frames = np.asarray(frames)
    if frames.ndim != 4 or frames.shape[-1] != 3 or frames.dtype != np.uint8:
        raise ValueError(f"frames must be (T, H, W, 3) uint8, got {frames.dtype} {frames.shape}")
    if method not in ("farneback", "dis"):
        raise ValueError(f"method must be 'farneback' or 'dis', got {method!r}")
    n, h, w, _ = frames.shape
    flow = np.zeros((n, h, w, 2), np.float32)
    dis = cv2.DISOpticalFlow_create(cv2.DISOPTICAL_FLOW_PRESET_MEDIUM) if method == "dis" else None
    grey = [cv2.cvtColor(f, cv2.COLOR_RGB2GRAY) for f in frames]
    for t in range(n - 1):
        flow[t] = _flow_pair(grey[t], grey[t + 1], method, dis)
    if n > 1:
        flow[-1] = flow[-2]
    return flow


def coco91_to_coco81(labels: np.ndarray) -> np.ndarray:
    """Map torchvision COCO category ids (0…90) to the contiguous 81-class index space.

    Raises ``ValueError`` for ids outside 0…90 or on torchvision's unused ("N/A") ids.
    """
    labels = np.asarray(labels, np.int64)
    if labels.size and (labels.min() < 0 or labels.max() > 90):
        raise ValueError("COCO category ids must lie in [0, 90]")
    mapped = _COCO91_TO_81[labels]
    if (mapped < 0).any():
        raise ValueError(f"labels contain unused COCO ids {sorted(set(labels[mapped < 0].tolist()))}")
    return mapped


@runtime_checkable
class LabelSource(Protocol):
    """Where the per-pixel semantic labels of the mask channel come from (§6.4.1)."""

    def labels(self, frames: np.ndarray) -> np.ndarray:
        """``(T, H, W, 3) uint8`` frames → ``(T, H, W) int64`` labels in ``[0, 81)``."""
        ...


class OracleLabels:
    """The generator's own class maps as Mask R-CNN labels (the synthetic stand-in).

    ``class_maps`` is ``(T, H, W)`` with indices into
    :data:`semstruct.data.synth.footage.CLASS_NAMES`; :meth:`labels` maps them through
    :data:`FOOTAGE_TO_COCO81` and checks that they belong to the given frames.
    """

    def __init__(self, class_maps: np.ndarray) -> None:
        class_maps = np.asarray(class_maps)
        if class_maps.ndim != 3:
            raise ValueError(f"class_maps must be (T, H, W), got shape {class_maps.shape}")
        if class_maps.size and (class_maps.min() < 0 or class_maps.max() >= len(CLASS_NAMES)):
            raise ValueError(f"class_maps must index CLASS_NAMES (0…{len(CLASS_NAMES) - 1})")
        self.class_maps = class_maps

    def labels(self, frames: np.ndarray) -> np.ndarray:
        if np.shape(frames)[:3] != self.class_maps.shape:
            raise ValueError(f"frames {np.shape(frames)[:3]} do not match class_maps {self.class_maps.shape}")
        return _FOOTAGE_LUT[self.class_maps]


InstanceSegmenter = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]
"""``frame (H, W, 3) uint8 → (masks (N, H, W) bool, labels (N,) int)``, highest score first."""


class MaskRCNNLabels:
    """Per-pixel labels from an instance-segmentation model (Mask R-CNN in §6.4.1).

    ``model`` is any callable ``frame (H, W, 3) uint8 → (masks (N, H, W) bool,
    labels (N,) int)`` with instances sorted by decreasing score, as Mask R-CNN returns
    them after score thresholding. torchvision cannot be imported beside this project's
    torch build and no weights can be downloaded, so no checkpoint loading lives here: a
    user with torchvision wraps ``maskrcnn_resnet50_fpn`` in a function that converts the
    frame to a tensor, thresholds ``scores`` and ``masks > 0.5`` and returns numpy arrays.

    Where instances overlap the higher-scoring one wins (instances are painted from the
    lowest score up); uncovered pixels are background (0). ``label_space="coco91"``
    (torchvision's category ids) is converted with :func:`coco91_to_coco81`;
    ``"coco81"`` takes contiguous indices as they are.
    """

    def __init__(self, model: InstanceSegmenter, *, label_space: str = "coco91") -> None:
        if label_space not in ("coco91", "coco81"):
            raise ValueError(f"label_space must be 'coco91' or 'coco81', got {label_space!r}")
        self.model = model
        self.label_space = label_space

    def _frame_labels(self, frame: np.ndarray) -> np.ndarray:
        masks, labels = self.model(frame)
        masks = np.asarray(masks, bool).reshape(-1, *frame.shape[:2])
        labels = np.asarray(labels, np.int64).reshape(-1)
        if len(masks) != len(labels):
            raise ValueError(f"model returned {len(masks)} masks but {len(labels)} labels")
        if self.label_space == "coco91":
            labels = coco91_to_coco81(labels)
        elif labels.size and (labels.min() < 0 or labels.max() >= N_COCO_CLASSES):
            raise ValueError(f"coco81 labels must lie in [0, {N_COCO_CLASSES})")
        out = np.zeros(frame.shape[:2], np.int64)
        for mask, label in zip(masks[::-1], labels[::-1]):
            out[mask] = label
        return out

    def labels(self, frames: np.ndarray) -> np.ndarray:
        return np.stack([self._frame_labels(f) for f in np.asarray(frames)])


def clip_tensor(
    frames: np.ndarray,
    flow: np.ndarray | None,
    labels: np.ndarray | None,
    indices: np.ndarray,
    *,
    channels: Sequence[str] = CHANNELS,
) -> dict[str, torch.Tensor]:
    """The selected modalities of one clip, at the frames ``indices`` (§6.4.1, Fig. 6.2).

    Parameters
    ----------
    frames : np.ndarray
        ``(T, H, W, 3) uint8`` video frames.
    flow : np.ndarray or None
        ``(T, H, W, 2)`` from :func:`optical_flow`; needed when "flow" is selected.
    labels : np.ndarray or None
        ``(T, H, W)`` integer labels in ``[0, 81)`` from a :class:`LabelSource`;
        needed when "mask" is selected.
    indices : np.ndarray
        ``(n,)`` frame indices of the clip (16 for a 2-second clip at 8 fps), e.g.
        from :func:`semstruct.methods.cuts.clip_sampling.clip_frame_indices`.
    channels : Sequence[str], optional
        a subset of ``("rgb", "flow", "mask")``.

    Returns
    -------
    dict[str, torch.Tensor]
        A dict with, for each selected modality, ``"rgb"``: ``[3, n, H, W] float32`` in
        [0, 1]; ``"flow"``: ``[2, n, H, W] float32``, pixels per frame divided by
        :data:`FLOW_SCALE_PX`; ``"labels"`` (for "mask"): ``[n, H, W] uint8``.
    """
    channels = canonical_channels(channels)
    idx = np.asarray(indices, np.int64)
    if idx.ndim != 1 or idx.size == 0 or idx.min() < 0 or idx.max() >= len(frames):
        raise ValueError(f"indices must be a non-empty 1-D array within [0, {len(frames)})")
    out: dict[str, torch.Tensor] = {}
    if "rgb" in channels:
        # Transposed in numpy: torch's multi-threaded permute-copy is slow on small clips.
        rgb = np.asarray(frames)[idx].transpose(3, 0, 1, 2).astype(np.float32) / 255.0
        out["rgb"] = torch.from_numpy(np.ascontiguousarray(rgb))
    if "flow" in channels:
        if flow is None:
            raise ValueError("the flow channel needs flow")
        scaled = np.asarray(flow, np.float32)[idx].transpose(3, 0, 1, 2) / FLOW_SCALE_PX
        out["flow"] = torch.from_numpy(np.ascontiguousarray(scaled))
    if "mask" in channels:
        if labels is None:
            raise ValueError("the mask channel needs labels")
        # 81 classes fit a byte: an eighth of int64's memory for the clip sets; the projection reads any integer type.
        out["labels"] = torch.from_numpy(np.asarray(labels)[idx].astype(np.uint8))
    return out


def compact_source(frames: np.ndarray, flow: np.ndarray | None, labels: np.ndarray | None, indices: np.ndarray,
                   *, channels: Sequence[str] = CHANNELS) -> dict[str, torch.Tensor]:
    """A clip's source window in compact storage: :func:`clip_tensor`'s modalities as ``uint8`` RGB
    (the decoded frames themselves, no rounding), ``float16`` flow and ``uint8`` labels.

    Temporal augmentation keeps every source frame of every training clip; at float32 these
    windows were most of the clip sets' memory. :func:`expand_source` restores
    :func:`clip_tensor`'s dtypes (RGB exactly, flow to float16 precision).
    """
    channels = canonical_channels(channels)
    idx = np.asarray(indices, np.int64)
    out = clip_tensor(frames, flow, labels, idx, channels=tuple(c for c in channels if c != "rgb")) if set(channels) - {"rgb"} else {}
    if "flow" in out:
        out["flow"] = out["flow"].half()
    if "rgb" in channels:
        out["rgb"] = torch.from_numpy(np.ascontiguousarray(np.asarray(frames)[idx].transpose(3, 0, 1, 2)))
    return out


def expand_source(source: Mapping[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The :func:`clip_tensor` form (float32 RGB in [0, 1] and flow, integer labels) of a compact source window."""
    out = dict(source)
    if "rgb" in out and out["rgb"].dtype == torch.uint8:
        out["rgb"] = out["rgb"].float() / 255.0
    if "flow" in out:
        out["flow"] = out["flow"].float()
    return out


def make_clip(
    frames: np.ndarray,
    flow: np.ndarray | None,
    labels: np.ndarray | None,
    start: int,
    fps: float,
    target: float,
    *,
    channels: Sequence[str] = CHANNELS,
    seconds: float = 2.0,
    n: int = 16,
    keep_source: bool = False,
) -> dict:
    """A training clip dict for the clip window starting at frame ``start`` (§6.4.1, §6.4.3).

    Holds the :func:`clip_tensor` entries at the frame-rounded indices of
    :func:`semstruct.methods.cuts.clip_sampling.clip_frame_indices` (``n`` frames over ``seconds``)
    and ``"target"``, the soft probability of the positive class (e.g. from
    :func:`semstruct.methods.cuts.clip_sampling.sample_clips`). With ``keep_source=True`` it also
    holds ``"source"``: the same modalities at every source frame of the window
    (``round(seconds · fps)`` frames, stored by :func:`compact_source`), from which temporal augmentation
    (:func:`semstruct.methods.cuts.clip_sampling.random_frame_rate`) draws new views. At
    ``fps == n / seconds`` the window has exactly ``n`` frames and that augmentation is the
    identity, so footage for TA must have a higher frame rate than 8 fps.
    """
    indices = clip_frame_indices(start, fps, seconds=seconds, n=n, out_fps=n / seconds)
    clip: dict = clip_tensor(frames, flow, labels, indices, channels=channels)
    clip["target"] = float(target)
    if keep_source:
        window = np.arange(start, start + clip_length(fps, seconds))
        clip["source"] = compact_source(frames, flow, labels, window, channels=channels)
    return clip


def canonical_channels(channels: Sequence[str]) -> tuple[str, ...]:
    """Validate a channel selection and put it in the concatenation order of :data:`CHANNELS`."""
    channels = tuple(channels)
    unknown = set(channels) - set(CHANNELS)
    if unknown or not channels or len(set(channels)) != len(channels):
        raise ValueError(f"channels must be a non-empty subset of {CHANNELS} without repeats, got {channels}")
    return tuple(c for c in CHANNELS if c in channels)


def input_channels(channels: Sequence[str]) -> int:
    """Input channels of the 3D CNN for a channel selection: 3·rgb + 2·flow + 3·mask (8 for all)."""
    channels = canonical_channels(channels)
    return sum(DENSE_CHANNELS.get(c, MASK_OUT_CHANNELS) for c in channels)


def collate(clips: Sequence[Mapping[str, torch.Tensor | float]]) -> dict[str, torch.Tensor]:
    """Stack clip dicts into a dict batch: each tensor key gains a leading batch axis.

    ``"target"`` (a float, the soft probability of the positive class, or a length-K
    class distribution) becomes ``[B] float32`` (or ``[B, K]``); other keys must hold tensors of equal shape across clips.
    """
    if not clips:
        raise ValueError("no clips to collate")
    batch: dict[str, torch.Tensor] = {}
    for key in clips[0]:
        if key == "target":
            batch[key] = torch.as_tensor(np.array([np.asarray(c[key], np.float32) for c in clips]))
        elif isinstance(clips[0][key], torch.Tensor):
            batch[key] = torch.stack([c[key] for c in clips])
    return batch


def to_device(batch: Mapping[str, torch.Tensor], device: torch.device | str) -> dict[str, torch.Tensor]:
    """A collated batch on ``device``: clips stay on the CPU until a batch is made.

    Parameters
    ----------
    batch : Mapping[str, torch.Tensor]
        the output of :func:`collate`.
    device : torch.device or str
        where the network runs.

    Returns
    -------
    dict[str, torch.Tensor]
        the same keys, tensors on ``device``.
    """
    return {key: value.to(device) for key, value in batch.items()}


@dataclass(frozen=True)
class ClipBatch:
    """Network inputs of a batch before the mask projection (Fig. 6.2).

    Attributes
    ----------
    dense : torch.Tensor or None
        ``[B, 3·rgb + 2·flow, T, H, W] float32`` concatenated RGB and flow, or
        ``None`` when neither is selected.
    labels : torch.Tensor or None
        ``[B, T, H, W] int64`` label maps for :class:`MaskProjection`, or ``None``.
    """

    dense: torch.Tensor | None
    labels: torch.Tensor | None


def frame_differences(clips: torch.Tensor) -> torch.Tensor:
    """``[B, C, T, H, W]`` clips (RGB, projected labels) → the same shape: frame 0 as it is, frame ``t`` minus frame ``t − 1`` after it.

    Invertible: ``torch.cumsum(out, dim=2)`` gives ``clips`` back.
    """
    if clips.dim() != 5:
        raise ValueError(f"clips must be [B, C, T, H, W], got shape {tuple(clips.shape)}")
    return torch.cat([clips[:, :, :1], clips.diff(dim=2)], dim=2)


def assemble_inputs(batch: Mapping[str, torch.Tensor], channels: Sequence[str], *, rgb_input: str = "pixels") -> ClipBatch:
    """Concatenate the selected dense channels of a dict batch (RGB, then flow) into a :class:`ClipBatch`.

    ``rgb_input`` (one of :data:`RGB_INPUTS`) says whether the RGB frames go in as pixel
    values or as :func:`frame_differences`. The mask channel is passed on as integer labels;
    its projection belongs to the model (:class:`semstruct.methods.cuts.training.CutModel`)
    because it is learned.
    """
    if rgb_input not in RGB_INPUTS:
        raise ValueError(f"rgb_input must be one of {RGB_INPUTS}, got {rgb_input!r}")
    channels = canonical_channels(channels)
    keys = ["labels" if c == "mask" else c for c in channels]
    missing = [k for k in keys if k not in batch]
    if missing:
        raise KeyError(f"batch lacks {missing} for channels {channels}")
    dense = [batch[c].float() for c in channels if c in DENSE_CHANNELS]
    if "rgb" in channels and rgb_input == "differences":
        dense[0] = frame_differences(dense[0])
    return ClipBatch(
        dense=torch.cat(dense, dim=1) if dense else None,
        labels=batch["labels"] if "mask" in channels else None,
    )
