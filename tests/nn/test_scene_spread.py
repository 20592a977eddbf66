"""Tests of semstruct.nn.scene_spread: per-scene optimisations dealt over torchrun ranks."""

import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import pytest
import torch

from semstruct.core import threads
from semstruct.core.runtime import current
from semstruct.nn.scene_spread import local_workers, side_by_side, spread, to_cpu

JOB = Path(__file__).resolve().parents[1] / "helpers" / "scene_jobs.py"
sys.path.insert(0, str(JOB.parent))

from scene_jobs import fit_scene  # noqa: E402


def test_one_process_with_one_worker_is_a_plain_loop_in_item_order(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    calls = []
    assert spread(lambda x: calls.append(x) or x * 2, [3, 1, 2], workers=1) == [6, 2, 4]
    assert calls == [3, 1, 2]


def test_one_process_deals_the_scenes_over_one_worker_per_thread_of_its_policy(monkeypatch):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    monkeypatch.delenv("SEMSTRUCT_THREADS", raising=False)
    n = torch.get_num_threads()
    try:
        threads.install(2, register=False)
        runtime = current()
        torch.set_num_threads(1)  # a notebook's own loops at one thread do not shrink the job's share
        assert local_workers(runtime) == 2
        pids = spread(lambda x: (x, os.getpid(), torch.get_num_threads()), [0, 1, 2, 3])
        threads.install(1, register=False)
        assert local_workers(current()) == 1
        threads.uninstall()
        torch.set_num_threads(3)
        assert local_workers(runtime) == 3  # no policy: torch's own count
    finally:
        threads.uninstall()
        torch.set_num_threads(n)
    assert [x for x, _, _ in pids] == [0, 1, 2, 3]
    assert os.getpid() not in {pid for _, pid, _ in pids} and {t for _, _, t in pids} == {1}


def test_forked_scenes_give_the_one_thread_loop_results(monkeypatch, one_torch_thread):
    monkeypatch.delenv("WORLD_SIZE", raising=False)
    forked = spread(fit_scene, [100, 101, 102], workers=2)
    for scene, seed in zip(forked, [100, 101, 102]):
        alone = fit_scene(seed)
        assert torch.equal(scene.weights, alone.weights) and scene.loss == alone.loss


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


def test_side_by_side_forks_with_one_process_and_loops_here_under_torchrun(monkeypatch):
    monkeypatch.delenv("SEMSTRUCT_THREADS", raising=False)
    try:
        threads.install(2, register=False)
        monkeypatch.delenv("WORLD_SIZE", raising=False)
        forked = side_by_side(lambda x: (x, os.getpid()), [1, 2, 3])
        monkeypatch.setenv("WORLD_SIZE", "2")  # every training is data-parallel over the ranks: one after the other
        here = side_by_side(lambda x: (x, os.getpid()), [1, 2, 3])
    finally:
        threads.uninstall()
    assert [x for x, _ in forked] == [1, 2, 3] and os.getpid() not in {pid for _, pid in forked}
    assert here == [(1, os.getpid()), (2, os.getpid()), (3, os.getpid())]
