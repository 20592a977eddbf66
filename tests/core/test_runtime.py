"""Tests of semstruct.core.runtime and semstruct.core.source_digest."""

import os
import subprocess
import sys

import pytest
import torch

from semstruct.core import threads as thread_policy
from semstruct.core import source_digest
from semstruct.core.runtime import Runtime, RuntimeUnavailable, current, environment, resolve_device


def test_environment_round_trips_through_current(monkeypatch, tmp_path):
    monkeypatch.setenv(thread_policy.JOBS_DIR_ENV, str(tmp_path / "jobs"))
    for name, value in environment("cpu", "bf16-mixed", 1, tmp_path, 5.0).items():
        monkeypatch.setenv(name, value)
    threads = torch.get_num_threads()
    try:
        runtime = current()
        assert torch.get_num_threads() == 1
        assert thread_policy.JobRegistry().live() == {os.getpid()}  # SEMSTRUCT_JOB=1: a job for the others
    finally:
        thread_policy.uninstall()
        torch.set_num_threads(threads)
    assert runtime == Runtime(device="cpu", precision="bf16-mixed", threads=1, checkpoints=tmp_path, checkpoint_every_s=5.0)


def test_current_keeps_a_policy_the_process_installed(monkeypatch, tmp_path):
    monkeypatch.setenv(thread_policy.JOBS_DIR_ENV, str(tmp_path / "jobs"))
    monkeypatch.delenv("SEMSTRUCT_THREADS", raising=False)
    threads = torch.get_num_threads()
    try:
        assert current().threads == 0  # nothing installed: torch's default
        thread_policy.install(2, register=True)  # as `semstruct cuts` does
        assert current().threads == 2 and thread_policy.installed().registers
    finally:
        thread_policy.uninstall()
        torch.set_num_threads(threads)


def test_auto_threads_start_the_kernel_at_its_share(monkeypatch, tmp_path):
    monkeypatch.setenv(thread_policy.JOBS_DIR_ENV, str(tmp_path / "jobs"))
    monkeypatch.setattr(thread_policy, "usable_cores", lambda: 4)
    monkeypatch.setattr("semstruct.core.runtime.usable_cores", lambda: 4)
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    env = environment("cpu", "32", "auto", None)
    assert env["SEMSTRUCT_THREADS"] == "auto" and env["SEMSTRUCT_JOB"] == "1" and env["OMP_NUM_THREADS"] == "4"
    other = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    try:
        thread_policy.JobRegistry().register(other.pid)  # another job runs: the kernel will be the second
        assert environment("cpu", "32", "auto", None)["OMP_NUM_THREADS"] == "2"
    finally:
        other.stdin.close()
        other.wait()
    assert "OMP_NUM_THREADS" not in environment("cpu", "32", 0, None)
    assert "OMP_NUM_THREADS" not in environment("cpu", "32", "0", None)  # an OpenMP pool of 0 threads is invalid
    assert environment("cpu", "32", "3", None)["OMP_NUM_THREADS"] == "3"
    monkeypatch.setenv("OMP_NUM_THREADS", "3")  # the caller's explicit OpenMP choice fixes the kernel's count
    env = environment("cpu", "32", "auto", None)
    assert (env["SEMSTRUCT_THREADS"], env["OMP_NUM_THREADS"]) == ("3", "3")
    with pytest.raises(RuntimeUnavailable, match="threads 'lots': must be 'auto'"):
        Runtime(threads="lots")


def test_autocast_follows_the_precision():
    a = torch.randn(4, 4)
    with Runtime(precision="bf16-mixed").autocast():
        assert (a @ a).dtype == torch.bfloat16
    with Runtime(precision="32").autocast():
        assert (a @ a).dtype == torch.float32


def test_devices_and_precisions_this_machine_lacks_are_refused(monkeypatch):
    monkeypatch.setattr(torch.cuda, "is_available", lambda: False)
    assert resolve_device("auto") == "cpu"
    with pytest.raises(RuntimeUnavailable, match="torch sees no CUDA device"):
        resolve_device("cuda:0")
    with pytest.raises(RuntimeUnavailable, match="is not a device"):
        resolve_device("cuda0")
    with pytest.raises(RuntimeUnavailable, match="needs a CUDA device"):
        Runtime(device="cpu", precision="16-mixed")


def test_code_digest_covers_the_import_closure(tmp_path, monkeypatch):
    package = tmp_path / "semstruct"
    (package / "sub").mkdir(parents=True)
    (package / "__init__.py").write_text("")
    (package / "sub" / "__init__.py").write_text("")
    (package / "sub" / "loop.py").write_text("from semstruct.sub.net import Net\nfrom . import helper\n")
    (package / "sub" / "net.py").write_text("class Net: pass\n")
    (package / "sub" / "helper.py").write_text("x = 1\n")
    (package / "sub" / "plots.py").write_text("y = 1\n")
    monkeypatch.setattr(source_digest, "_PACKAGE_ROOT", package)
    digest = source_digest.code_digest.__wrapped__
    before = digest("semstruct.sub.loop")
    (package / "sub" / "plots.py").write_text("y = 2\n")  # not imported by the loop
    assert digest("semstruct.sub.loop") == before
    for changed in ("net.py", "helper.py"):
        (package / "sub" / changed).write_text("# edited\n")
        assert digest("semstruct.sub.loop") != before
        before = digest("semstruct.sub.loop")
