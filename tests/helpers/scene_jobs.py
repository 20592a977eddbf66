"""A per-scene optimisation that the scene-spread test runs under torchrun.

``python scene_jobs.py N OUT`` fits ``N`` small seeded problems through
:func:`semstruct.nn.scene_spread.spread` and writes, on rank 0, every result with the
rank that computed it to ``OUT``.
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass
from pathlib import Path

import torch

from semstruct.nn.scene_spread import spread


@dataclass
class Fit:
    """One scene's result: the fitted weights, its last loss and the rank that fitted it."""

    weights: torch.Tensor
    loss: float
    rank: int


def fit_scene(seed: int) -> Fit:
    """Least squares on a scene's own seeded data by 50 Adam steps (no global random state)."""
    gen = torch.Generator().manual_seed(seed)
    x, w_true = torch.randn(64, 3, generator=gen), torch.randn(3, generator=gen)
    y = x @ w_true
    w = torch.zeros(3, requires_grad=True)
    optimizer = torch.optim.Adam([w], lr=0.1)
    for _ in range(50):
        loss = ((x @ w - y) ** 2).mean()
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
    return Fit(w.detach(), loss.item(), int(os.environ.get("RANK", "0")))


if __name__ == "__main__":
    n, out = int(sys.argv[1]), Path(sys.argv[2])
    results = spread(fit_scene, list(range(100, 100 + n)))
    if int(os.environ.get("RANK", "0")) == 0:
        torch.save([(r.weights, r.loss, r.rank) for r in results], out)
