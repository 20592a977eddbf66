"""Tests of semstruct.nn.scene_spread: per-scene optimisations dealt over torchrun ranks."""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch

from semstruct.nn.scene_spread import spread, to_cpu

JOB = Path(__file__).resolve().parents[1] / "helpers" / "scene_jobs.py"
sys.path.insert(0, str(JOB.parent))

from scene_jobs import fit_scene  # noqa: E402


def test_one_process_is_a_plain_loop_in_item_order(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    calls = []
    assert spread(lambda x: calls.append(x) or x * 2, [3, 1, 2]) == [6, 2, 4]
    assert calls == [3, 1, 2]


def test_to_cpu_walks_containers_and_dataclasses():
    @dataclass
    class Box:
        t: torch.Tensor
        rest: dict

    box = to_cpu(Box(torch.ones(2), {"m": torch.nn.Linear(2, 1), "xs": [torch.zeros(1), 3]}))
    assert isinstance(box, Box) and box.t.device.type == "cpu" and box.rest["xs"][1] == 3
    assert next(box.rest["m"].parameters()).device.type == "cpu"


def test_two_ranks_split_the_scenes_and_both_get_every_result(tmp_path):
    out = tmp_path / "spread.pt"
    port = str(29900 + os.getpid() % 90)
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    done = subprocess.run(
        [sys.executable, "-m", "torch.distributed.run", "--nproc-per-node", "2", "--master-port", port, str(JOB), "5", str(out)],
        env=env, capture_output=True, text=True, timeout=240,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    results = torch.load(out, weights_only=True)
    assert [rank for _, _, rank in results] == [0, 1, 0, 1, 0]
    for (weights, loss, _), seed in zip(results, range(100, 105)):
        alone = fit_scene(seed)
        assert torch.equal(weights, alone.weights) and loss == pytest.approx(alone.loss, abs=0)
