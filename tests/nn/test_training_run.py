"""Tests of semstruct.nn.training_run: DDP under torchrun, resume after SIGKILL, reuse, keys."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from semstruct.core.runtime import Runtime
from semstruct.nn import training_run
from semstruct.nn.training_run import TrainingRun, fingerprint

JOBS = Path(__file__).resolve().parents[1] / "helpers" / "training_jobs.py"
pytestmark = pytest.mark.usefixtures("one_torch_thread")


def _job(job: str, steps: int, out: Path, env: dict[str, str], nproc: int = 1, **popen) -> subprocess.Popen:
    launcher = [sys.executable]
    if nproc > 1:
        port = str(29400 + os.getpid() % 500)
        launcher += ["-m", "torch.distributed.run", "--nproc-per-node", str(nproc), "--master-port", port]
    env = {**os.environ, "OMP_NUM_THREADS": "1", **env}
    return subprocess.Popen([*launcher, str(JOBS), job, str(steps), str(out)], env=env, **popen)


def _finish(process: subprocess.Popen) -> None:
    _, err = process.communicate(timeout=240)
    assert process.returncode == 0, err


def _max_difference(a: dict, b: dict) -> float:
    assert a.keys() == b.keys()
    return max(float((a[k].double() - b[k].double()).abs().max()) for k in a)


def test_fingerprint_follows_content_dtype_and_nesting():
    x = torch.arange(6.0).reshape(2, 3)
    assert fingerprint({"a": x, "b": [1, "s"]}) == fingerprint({"b": [1, "s"], "a": x.clone()})
    assert fingerprint(x) != fingerprint(x.double())
    assert fingerprint(x) != fingerprint(x.reshape(3, 2))
    assert fingerprint(np.float64(0.5)) == fingerprint(0.5)
    assert fingerprint([1, 2]) != fingerprint([[1], 2])
    with pytest.raises(TypeError, match="cannot fingerprint a object"):
        fingerprint(object())


def test_shards_cover_the_batch_and_weights_restore_the_global_mean(monkeypatch):
    run = TrainingRun("t", {}, code=__name__, runtime=Runtime())
    assert run.shard(5) == slice(0, 5) and run.weight(5) == 1.0
    monkeypatch.setattr(TrainingRun, "world_size", property(lambda self: 3))
    shards, weights = [], []
    for rank in range(3):
        monkeypatch.setattr(TrainingRun, "rank", property(lambda self, r=rank: r))
        shards.append(run.shard(7))
        weights.append(run.weight(7))
    assert [s.stop - s.start for s in shards] == [2, 3, 2] and shards[0].stop == shards[1].start
    # DDP averages over 3 ranks: mean_r(weight_r · mean_r) must equal the mean of the 7 rows.
    rows = np.arange(7.0)
    assert np.isclose(np.mean([w * rows[s].mean() for w, s in zip(weights, shards)]), rows.mean())
    with pytest.raises(ValueError, match="a batch of 2 rows cannot be split over 3 processes"):
        run.shard(2)


@pytest.mark.trains
@pytest.mark.parametrize("job", ["diffusion", "r3d_probe"])
def test_two_gloo_processes_train_as_one_process_on_the_combined_batch(job, tmp_path):
    """UNet (text encoder too) and the R3D classifier head: DDP over 2 ranks = 1 process, within float tolerance.

    The whole R3D under DDP on the CPU normalises each rank's half batch by its own batch
    statistics (SyncBatchNorm needs CUDA), so the check of the full backbone needs a GPU.
    """
    single, double = _job(job, 4, tmp_path / "one.pt", {}), _job(job, 4, tmp_path / "two.pt", {}, nproc=2, stderr=subprocess.PIPE)
    _finish(single)
    _finish(double)
    one, two = torch.load(tmp_path / "one.pt"), torch.load(tmp_path / "two.pt")
    assert _max_difference(one, two) < 1e-5
    # and the training moved the weights well beyond that tolerance
    sys.path.insert(0, str(JOBS.parent))
    from training_jobs import initial_weights

    assert _max_difference(one, initial_weights(job)) > 1e-3


@pytest.mark.trains
def test_a_training_killed_mid_way_resumes_to_the_uninterrupted_result(tmp_path):
    steps = 40
    reference = _job("diffusion", steps, tmp_path / "reference.pt", {})
    store = tmp_path / "checkpoints"
    env = {"SEMSTRUCT_CHECKPOINTS": str(store), "SEMSTRUCT_CHECKPOINT_EVERY_S": "0", "SLOW_STEP_S": "0.1"}
    victim = _job("diffusion", steps, tmp_path / "killed.pt", env)
    deadline = time.monotonic() + 120
    while not list(store.glob("*/last.pt")) and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(0.5)
    victim.send_signal(signal.SIGKILL)
    victim.wait()
    _finish(reference)
    (last,) = store.glob("*/last.pt")
    killed_at = torch.load(last, weights_only=True)["step"]
    assert 0 < killed_at < steps - 1 and not (tmp_path / "killed.pt").exists()
    resumed = _job("diffusion", steps, tmp_path / "resumed.pt", {"SEMSTRUCT_CHECKPOINTS": str(store)})
    _finish(resumed)
    assert not last.exists() and (last.parent / "final.pt").is_file()
    expected, got = torch.load(tmp_path / "reference.pt"), torch.load(tmp_path / "resumed.pt")
    assert all(torch.equal(expected[k], got[k]) for k in expected), "resumed weights differ from the uninterrupted run"


@pytest.mark.trains
def test_a_finished_training_is_loaded_and_a_changed_parameter_retrains(tmp_path, monkeypatch):
    sys.path.insert(0, str(JOBS.parent))
    from training_jobs import diffusion_job

    monkeypatch.setenv("SEMSTRUCT_CHECKPOINTS", str(tmp_path))
    steps_taken = []
    original = training_run.TrainingRun.step
    monkeypatch.setattr(training_run.TrainingRun, "step", lambda self, *a, **k: (steps_taken.append(1), original(self, *a, **k)))
    first = diffusion_job(6)
    after_training = torch.get_rng_state()
    assert len(steps_taken) == 6
    again = diffusion_job(6)
    assert len(steps_taken) == 6, "the second run with the same configuration trained again"
    assert all(torch.equal(first[k], again[k]) for k in first)
    assert torch.equal(torch.get_rng_state(), after_training), "what runs after a reused training would draw other numbers"
    longer = diffusion_job(7)
    assert len(steps_taken) == 13 and len(list(tmp_path.glob("diffusion-*/final.pt"))) == 2


def test_a_loop_state_with_numpy_numbers_loads_back(tmp_path, monkeypatch):
    """Histories often hold numpy scalars (a pandas mean, an array divided by n); the weights-only reader must take them."""
    monkeypatch.setenv("SEMSTRUCT_CHECKPOINTS", str(tmp_path))
    rows = [(0, np.float64(0.5), np.float32(2.0)), {"loss": np.float64(1.5), "step": np.int64(3)}]
    for finished in (False, True):
        run = TrainingRun("t", {"finished": finished}, code=__name__, runtime=Runtime(checkpoints=tmp_path, checkpoint_every_s=0))
        run.track(modules={"net": torch.nn.Linear(2, 2)})
        if finished:
            run.finish(0, rows)
        else:
            run.checkpoint(0, rows)
        status, step, extra = run.restore()
        assert (status, step) == ("finished" if finished else "resumed", 0)
        assert extra == [(0, 0.5, 2.0), {"loss": 1.5, "step": 3}] and type(extra[0][1]) is float


def test_a_checkpoint_of_another_kind_is_refused_naming_the_file(tmp_path, monkeypatch):
    monkeypatch.setenv("SEMSTRUCT_CHECKPOINTS", str(tmp_path))
    net = torch.nn.Linear(2, 2)
    run = TrainingRun("t", {"lr": 1}, code=__name__)
    run.track(modules={"net": net})
    run.folder.mkdir(parents=True)
    torch.save({"format": "something else"}, run.folder / "final.pt")
    with pytest.raises(ValueError, match=r"final\.pt is not a training checkpoint"):
        run.restore()


def test_each_step_lets_the_thread_policy_follow_the_jobs(monkeypatch, tmp_path):
    """A training that started alone takes its share at the next step once a second job registers, and the cores back after."""
    from semstruct.core import threads

    registry = threads.JobRegistry(tmp_path / "jobs")
    other = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        policy = threads.install("auto", registry=registry)
        policy.cores, policy.every_s = 4, 0.0  # re-evaluate at every step: no waiting in a test
        net = torch.nn.Linear(3, 1)
        optimizer = torch.optim.SGD(net.parameters(), lr=0.1)
        run = TrainingRun("t", {}, code=__name__, runtime=Runtime(threads="auto"))
        seen = []
        for step in range(3):
            if step == 1:
                registry.register(other.pid)  # a second job starts
            run.step(net(torch.ones(2, 3)).sum(), optimizer)
            seen.append(torch.get_num_threads())
        other.stdin.close()
        other.wait()  # it ends
        run.step(net(torch.ones(2, 3)).sum(), optimizer)
        seen.append(torch.get_num_threads())
    finally:
        threads.uninstall()
        if other.poll() is None:
            other.stdin.close()
            other.wait()
    assert seen == [4, 2, 2, 4]
