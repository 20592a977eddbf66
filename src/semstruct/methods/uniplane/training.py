"""Training of UniPlane (§2.3): per-voxel losses, Eq. (2.1) and TrackFormer-style track queries.

One optimiser step per fragment. Rooms are visited in random order, the fragments of a room
in walk order; with queries and ``track=True``, the output embeddings of the queries matched
to GT planes in fragment i become the track queries of fragment i + 1 (§2.3.3), whose targets
are fixed by identity (:func:`~semstruct.methods.uniplane.loss.track_match`). The track
embeddings are detached, i.e. the previous fragment is treated as processed without
gradient, so a step costs one fragment's forward and backward pass.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from semstruct.core.progress import tqdm

from semstruct.methods.uniplane.loss import (
    NO_OBJECT_WEIGHT,
    FragmentTargets,
    fragment_targets,
    hungarian_match,
    mask_classification_loss,
    track_match,
    voxel_losses,
)
from semstruct.methods.uniplane.network import UniPlaneConfig, UniPlaneNet
from semstruct.nn.mnasnet import load_mnasnet_weights
from semstruct.nn.training_run import TrainingRun
from semstruct.types.fragments import Fragment, FragmentScene

__all__ = ["UniPlaneTrainSettings", "train_uniplane", "fragment_loss"]

Track = tuple[torch.Tensor, np.ndarray]  # (K, width) track query embeddings, (K,) their scene plane ids


@dataclass(frozen=True, kw_only=True)
class UniPlaneTrainSettings:
    """Optimisation of :class:`UniPlaneNet`: Adam ``lr`` for ``epochs`` passes over all fragments.

    ``min_plane_voxels``: GT planes with fewer occupied voxels get no mask target.
    ``track``: train track queries on consecutive fragments (only with ``config.use_queries``).
    ``query_weight`` scales Eq. (2.1) against the per-voxel losses.
    ``backbone_weights``: a local torchvision MnasNet state dict the 2D backbone starts from
    (§2.4.1 uses ImageNet weights); ``None`` trains it from scratch.
    Chapter 2's come from :func:`semstruct.chapters.ch2_uniplane.uniplane_train_settings`.
    """

    config: UniPlaneConfig
    epochs: int
    lr: float
    min_plane_voxels: int = 5
    no_object_weight: float = NO_OBJECT_WEIGHT
    track: bool = True
    query_weight: float = 1.0
    backbone_weights: str | None


def fragment_loss(
    net: UniPlaneNet, fragment: Fragment, targets: FragmentTargets, settings: UniPlaneTrainSettings, track: Track | None = None
) -> tuple[dict[str, torch.Tensor], Track | None]:
    """Loss terms of one fragment and the track queries it hands to the next fragment.

    With queries, the occupied GT voxels are the decoder's keys; ``track`` queries (if given)
    come first and are matched by identity, the N detection queries by Hungarian matching.
    """
    voxels = net.voxels(fragment)
    losses = voxel_losses(voxels, targets)
    if not net.config.use_queries:
        return losses, None
    queries = net.detect(voxels, targets.occupied, fragment, None if track is None else track[0])
    if track is None:
        match = hungarian_match(queries.class_logits, queries.mask_logits, targets.masks)
    else:
        match = track_match(queries.class_logits, queries.mask_logits, targets.masks, targets.plane_ids, track[1])
    query_losses = mask_classification_loss(queries, targets.masks, targets.planes, match, no_object_weight=settings.no_object_weight)
    losses.update({k: settings.query_weight * v for k, v in query_losses.items()})
    handed = (queries.embeddings[torch.as_tensor(match[0])].detach(), targets.plane_ids[match[1]]) if settings.track else None
    return losses, handed


def train_uniplane(
    rooms: list[FragmentScene], settings: UniPlaneTrainSettings, *, seed: int, progress: bool = True
) -> tuple[UniPlaneNet, pd.DataFrame]:
    """Train a :class:`UniPlaneNet` on the rooms' fragments.

    Returns
    -------
    tuple[UniPlaneNet, pd.DataFrame]
        the network in eval mode and a per-epoch history with the mean of every loss term,
        their sum ``loss``, ``seconds`` and ``s_per_step``.
    """
    if not rooms:
        raise ValueError("train_uniplane needs at least one room")
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    net = UniPlaneNet(settings.config)
    if settings.backbone_weights is not None:
        load_mnasnet_weights(net.backbone, settings.backbone_weights)
    optimiser = torch.optim.Adam(net.parameters(), lr=settings.lr)
    targets = [[fragment_targets(f, room.scene.planes, min_voxels=settings.min_plane_voxels) for f in room.fragments] for room in rooms]
    inputs = ([[_fragment_key(f) for f in r.fragments] for r in rooms], targets)
    run = TrainingRun("uniplane", {"settings": settings, "seed": seed}, inputs, code=__name__)
    run.track(modules={"net": net}, optimizers={"adam": optimiser}, numpy_rngs={"rooms": rng})
    status, last_epoch, saved = run.restore()
    rows = list(saved) if saved is not None else []
    if status != "finished":
        loss_of = run.distributed(_FragmentLoss(net, settings))
        device = run.device
        n_steps = (settings.epochs - last_epoch - 1) * sum(len(r.fragments) for r in rooms)
        bar = tqdm(total=n_steps, desc="training UniPlane", disable=not progress)
        for epoch in range(last_epoch + 1, settings.epochs):
            net.train()
            start, terms = time.perf_counter(), []
            # With several processes each takes every W-th room of the epoch's order.
            with run.joined(loss_of):
                for r in run.share(rng.permutation(len(rooms))):
                    track = None
                    for fragment, target in zip(rooms[r].fragments, targets[r]):
                        with run.autocast():
                            losses, track = loss_of(fragment, target.to(device), track)
                            loss = sum(losses.values())
                        run.step(loss, optimiser)
                        terms.append({"loss": loss.item(), **{k: v.item() for k, v in losses.items()}})
                        bar.update()
                        bar.set_postfix(loss=f"{loss.item():.3f}")
            seconds = time.perf_counter() - start
            rows.append({"epoch": epoch, **pd.DataFrame(terms).mean().to_dict(), "seconds": seconds, "s_per_step": seconds / len(terms)})
            run.checkpoint(epoch, rows)
        bar.close()
        run.finish(settings.epochs - 1, rows)
    return net.eval(), pd.DataFrame(rows)


class _FragmentLoss(torch.nn.Module):
    """:func:`fragment_loss` as the module DDP wraps."""

    def __init__(self, net: UniPlaneNet, settings: UniPlaneTrainSettings) -> None:
        super().__init__()
        self.net, self.settings = net, settings

    def forward(self, fragment: Fragment, targets: FragmentTargets, track: Track | None):
        return fragment_loss(self.net, fragment, targets, self.settings, track)


def _fragment_key(fragment: Fragment) -> list:
    """What of a fragment the training reads, for the checkpoint key."""
    return [fragment.colors, fragment.K, fragment.poses, fragment.origin, list(fragment.dims), fragment.voxel_size,
            fragment.occupancy, fragment.tsdf, fragment.labels]
