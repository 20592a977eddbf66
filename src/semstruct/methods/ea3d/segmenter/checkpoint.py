"""Checkpoint I/O of the segmenter and the grounder: weights, architecture and vocabulary in one torch file."""

from __future__ import annotations

from pathlib import Path

import torch

from semstruct.core.checkpoint import checkpoint_contents, load_checkpoint
from semstruct.methods.ea3d.segmenter.networks import PartSegmenter, TextGrounder

__all__ = ["save_segmenter", "load_segmenter"]

_FORMAT = "semstruct.part_segmenter/1"


def save_segmenter(path, segmenter: PartSegmenter, grounder: TextGrounder | None = None) -> Path:
    """Write ``segmenter`` and ``grounder`` (weights, architecture and vocabulary) to one torch file; returns the path."""
    path = Path(path)
    record = {
        "format": _FORMAT,
        "segmenter": {
            "channels": list(segmenter.channels),
            "embed_dim": segmenter.embed_dim,
            "point_sigma": segmenter.point_sigma,
            "context_sigma": segmenter.context_sigma,
            "state": segmenter.state_dict(),
        },
        "grounder": None if grounder is None else {
            "vocabulary": list(grounder.vocabulary),
            "channels": list(grounder.channels),
            "embed_dim": grounder.embed_dim,
            "input_size": grounder.input_size,
            "state": grounder.state_dict(),
        },
    }
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(record, path)
    return path


def load_segmenter(path) -> tuple[PartSegmenter, TextGrounder | None]:
    """Read a file of :func:`save_segmenter`: ``(segmenter, grounder or None)``, in eval mode."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"part segmenter file not found: {str(path)!r}")
    what = "part segmenter file written by save_segmenter"
    record = load_checkpoint(path, what, fmt=_FORMAT, keys=("segmenter", "grounder"))
    with checkpoint_contents(path, what):
        s = record["segmenter"]
        segmenter = PartSegmenter(s["channels"], s["embed_dim"], s["point_sigma"], s["context_sigma"])
        segmenter.load_state_dict(s["state"])
        grounder = None
        if record["grounder"] is not None:
            g = record["grounder"]
            grounder = TextGrounder(g["vocabulary"], g["channels"], g["embed_dim"], g["input_size"])
            grounder.load_state_dict(g["state"])
            grounder.eval()
    return segmenter.eval(), grounder
