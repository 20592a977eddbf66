"""Tests of semstruct.core.forked: independent jobs in forked one-thread workers."""

import os
import signal
from concurrent.futures.process import BrokenProcessPool

import pytest
import torch

from semstruct.core import forked
from semstruct.core.forked import forked_map, in_worker


def test_results_come_back_in_item_order_from_other_processes_with_their_threads():
    offset = 10  # a closure: the function reaches the workers through fork, not pickle
    out = forked_map(lambda x: (x + offset, os.getpid(), torch.get_num_threads(), in_worker()), [3, 1, 2, 5], workers=2)
    assert [x for x, *_ in out] == [13, 11, 12, 15]
    pids = {pid for _, pid, _, _ in out}
    assert os.getpid() not in pids and 1 <= len(pids) <= 2
    assert all(threads == 1 and inside for _, _, threads, inside in out)
    assert not in_worker() and forked._SHARED == {}


def test_one_worker_or_one_item_runs_here():
    assert forked_map(lambda x: os.getpid(), [1, 2], workers=1) == [os.getpid()] * 2
    assert forked_map(lambda x: os.getpid(), [1], workers=4) == [os.getpid()]
    assert forked_map(lambda x: x, [], workers=2) == []


def test_a_map_inside_a_worker_is_a_plain_loop_in_that_worker():
    def inner(x):
        return forked_map(lambda y: (y, os.getpid()), [x, x + 1], workers=2), os.getpid()

    for pairs, worker_pid in forked_map(inner, [0, 10], workers=2):
        assert [pid for _, pid in pairs] == [worker_pid, worker_pid]


def test_a_failing_job_fails_the_map_with_its_own_error():
    def job(x):
        if x == 2:
            raise ValueError(f"bad item {x}")
        return x

    with pytest.raises(ValueError, match="bad item 2"):
        forked_map(job, [1, 2, 3], workers=2)
    assert forked._SHARED == {}


def test_a_worker_that_dies_fails_the_map_instead_of_hanging_it():
    def job(x):
        if x == 1:
            os.kill(os.getpid(), signal.SIGKILL)
        return x

    with pytest.raises(BrokenProcessPool):
        forked_map(job, [0, 1, 2], workers=2)


@pytest.mark.parametrize("workers, threads", [(0, 1), (2, 0)])
def test_worker_and_thread_counts_below_one_are_refused(workers, threads):
    with pytest.raises(ValueError, match="at least 1"):
        forked_map(lambda x: x, [1, 2], workers=workers, threads=threads)
