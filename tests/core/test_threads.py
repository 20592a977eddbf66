"""Tests of semstruct.core.threads: the thread share, the job registry and the re-evaluated policy (no timing)."""

import json
import os
import subprocess
import sys
import threading

import pytest
import torch

from semstruct.core import threads
from semstruct.core.threads import JobRegistry, ThreadPolicy, parse_threads, share, usable_cores


@pytest.fixture
def registry(tmp_path, monkeypatch):
    """A private registry folder for the test; the installed policy and torch's thread count are restored afterwards."""
    folder = tmp_path / "jobs"
    monkeypatch.setenv(threads.JOBS_DIR_ENV, str(folder))
    n = torch.get_num_threads()
    yield JobRegistry(folder)
    threads.uninstall()
    torch.set_num_threads(n)


@pytest.fixture
def sleeper():
    """A live process that is not a semstruct job (its pid stands for one)."""
    child = subprocess.Popen([sys.executable, "-c", "import sys; sys.stdin.read()"], stdin=subprocess.PIPE)
    yield child
    child.stdin.close()
    child.wait()


@pytest.mark.parametrize(
    ("cores", "jobs", "expected"),
    [(2, 1, 2), (2, 2, 1), (2, 3, 1), (4, 2, 2), (8, 3, 2), (16, 5, 3), (1, 4, 1), (3, 0, 3), (1, 1, 1)],
)
def test_each_of_n_jobs_gets_its_share_of_c_cores(cores, jobs, expected):
    assert share(cores, jobs) == expected


def test_usable_cores_are_the_affinity_set(monkeypatch):
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0, 2, 5}, raising=False)
    assert usable_cores() == 3
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: set(), raising=False)
    assert usable_cores() == 1


@pytest.mark.parametrize(("value", "expected"), [("auto", "auto"), ("AUTO ", "auto"), (0, 0), (3, 3), ("2", 2)])
def test_thread_settings_parse(value, expected):
    assert parse_threads(value) == expected


@pytest.mark.parametrize("value", [-1, True, 1.5, "many", "-2", None, [2]])
def test_bad_thread_settings_are_refused(value):
    with pytest.raises(ValueError, match="must be 'auto'"):
        parse_threads(value)


def test_auto_yields_to_an_explicit_openmp_count_where_a_job_starts(monkeypatch):
    monkeypatch.setenv("OMP_NUM_THREADS", "3")
    assert threads.entry_setting("auto") == 3 and threads.entry_setting(2) == 2 and threads.entry_setting(0) == 0
    for value in ("", "0", "x", "-1"):
        monkeypatch.setenv("OMP_NUM_THREADS", value)
        assert threads.entry_setting("auto") == "auto"
    monkeypatch.delenv("OMP_NUM_THREADS")
    assert threads.entry_setting("auto") == "auto"


def test_a_registered_job_is_live_until_it_unregisters(registry):
    assert registry.live() == set()
    assert registry.register()
    assert registry.live() == {os.getpid()}
    assert oct(registry.folder.stat().st_mode & 0o777) == "0o700"
    assert not [p for p in registry.folder.iterdir() if p.suffix == ".tmp"]  # written under a temporary name, then renamed
    registry.unregister()
    assert registry.live() == set()


def test_a_stale_pid_does_not_count_and_its_file_is_removed(registry, sleeper):
    ended = subprocess.Popen([sys.executable, "-c", "pass"])
    ended.wait()
    assert registry.register(ended.pid)
    # a live pid whose process started after the file was written: the pid was reused
    registry.folder.joinpath(f"{sleeper.pid}.job").write_text(json.dumps({"pid": sleeper.pid, "start": "1"}))
    assert registry.live() == set()
    assert not registry.path(ended.pid).exists() and not registry.path(sleeper.pid).exists()
    assert registry.register(sleeper.pid)
    assert registry.live() == {sleeper.pid}


def test_garbage_and_hostile_files_are_ignored(registry, sleeper):
    registry.register()
    folder, live = registry.folder, sleeper.pid
    folder.joinpath("1.job").write_bytes(b"\x00\xff not json")
    folder.joinpath("2.job").write_text("[1, 2]")
    folder.joinpath("3.job").write_text(json.dumps({"pid": live, "start": None}))  # names another pid
    folder.joinpath("4.job").write_text("{" * 100 + "}" * 100)
    folder.joinpath(f"{live}.job").write_text(" " * 4096 + json.dumps({"pid": live, "start": None}))  # too long
    folder.joinpath("5.job").mkdir()
    folder.joinpath("\u0663.job").write_text(json.dumps({"pid": 3, "start": None}))  # a non-ASCII digit
    folder.joinpath("notes.txt").write_text("hello")
    os.symlink("/dev/zero", folder / "6.job")
    os.mkfifo(folder / "7.job")  # opening it for reading must not block
    os.symlink(registry.path(os.getpid()), folder / "8.job")
    assert registry.live() == {os.getpid()}
    # malformed files are left as found; only stale registrations are removed
    assert folder.joinpath(f"{live}.job").exists() and folder.joinpath("1.job").exists()


def test_a_folder_others_may_write_to_is_not_trusted(tmp_path, sleeper):
    folder = tmp_path / "shared"
    folder.mkdir()
    folder.chmod(0o777)
    folder.joinpath(f"{sleeper.pid}.job").write_text(json.dumps({"pid": sleeper.pid, "start": None}))
    registry = JobRegistry(folder)
    with pytest.warns(UserWarning, match="not a private folder"):
        assert registry.live() == set()
    assert not registry.register()
    assert ThreadPolicy("auto", registry, cores=4, registers=False).jobs() == 1


_WORKER = """
import sys
from semstruct.core.threads import JobRegistry
registry = JobRegistry(sys.argv[1])
ok = registry.register()
seen = registry.live()  # reading while the others write
print(int(ok), len(seen), flush=True)
sys.stdin.read()
registry.unregister()
"""


def test_concurrent_registrations_are_all_counted(registry):
    workers = [subprocess.Popen([sys.executable, "-c", _WORKER, str(registry.folder)], stdin=subprocess.PIPE,
                                stdout=subprocess.PIPE, text=True) for _ in range(8)]
    try:
        reports = [w.stdout.readline().split() for w in workers]
        assert all(r[0] == "1" and 1 <= int(r[1]) <= 8 for r in reports), reports
        assert registry.live() == {w.pid for w in workers}
    finally:
        for w in workers:
            w.stdin.close()
            w.wait()
    assert registry.live() == set()


def test_auto_adapts_when_a_second_job_starts_and_ends(registry, sleeper):
    policy = ThreadPolicy("auto", registry, cores=4, every_s=0.0)
    assert policy.apply() == 4 and registry.live() == {os.getpid()}
    registry.register(sleeper.pid)  # a second job starts
    assert policy.refresh() == 2
    sleeper.stdin.close()
    sleeper.wait()  # it ends
    assert policy.refresh() == 4


def test_refresh_waits_for_its_interval_and_acts_only_on_the_main_thread(registry, sleeper):
    policy = threads.install("auto", registry=registry)
    policy.cores, policy.every_s = 4, 3600.0
    assert policy.apply() == 4
    registry.register(sleeper.pid)
    assert threads.refresh() is None and torch.get_num_threads() == 4  # not due yet
    policy.every_s = 0.0
    counts = []
    worker = threading.Thread(target=lambda: counts.append(threads.refresh()))
    worker.start()
    worker.join()
    assert torch.get_num_threads() == 4  # another thread does not resize the main thread's pool
    assert threads.refresh() == 2


def test_fixed_and_default_settings_ignore_the_other_jobs(registry, sleeper):
    registry.register(sleeper.pid)
    torch.set_num_threads(1)
    assert ThreadPolicy(3, registry, cores=4).apply() == 3
    assert ThreadPolicy(0, registry, cores=4).apply() == 3  # torch's default: left as it is
    assert registry.live() == {os.getpid(), sleeper.pid}  # both registered: they count for the others' auto


def test_an_installed_policy_unregisters_at_uninstall(registry):
    threads.install("auto", registry=registry)
    assert registry.live() == {os.getpid()}
    threads.uninstall()
    assert registry.live() == set() and threads.installed() is None


def _forked_worker_state(count: int) -> tuple[bool, int, int | None]:
    threads.fixed_in_forked_worker(count)
    return threads.installed() is None, torch.get_num_threads(), threads.refresh()


def test_a_forked_worker_drops_the_inherited_policy_and_keeps_its_fixed_count(registry):
    import multiprocessing

    threads.install("auto", registry=registry)
    with multiprocessing.get_context("fork").Pool(1) as pool:
        dropped, count, refreshed = pool.apply(_forked_worker_state, (1,))
    assert dropped and count == 1 and refreshed is None  # no policy left to resize the worker
    assert registry.live() == {os.getpid()}  # the worker did not register; the parent's file stays
    assert threads.installed() is not None and threads.installed().setting == "auto"
