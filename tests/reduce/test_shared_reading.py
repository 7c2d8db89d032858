"""The runs of a campaign are read by a pool and by the command's own process (``reading._shared``):
every chunk once, the summaries in the jobs' order, whichever process read them."""

from __future__ import annotations

import multiprocessing as mp
import os
import time
from concurrent.futures import ProcessPoolExecutor

import pytest

from benchkit.reduce import reading


def _tagged(chunk):
    time.sleep(0.005)  # long enough that the queue is not empty when this process looks at it
    return [(os.getpid(), job) for job in chunk]


@pytest.mark.skipif(not hasattr(os, "fork"), reason="needs fork")
def test_this_process_reads_the_queued_chunks_from_the_back_and_the_order_is_kept(monkeypatch):
    monkeypatch.setattr(reading, "summarise_chunk", _tagged)
    jobs = list(range(203))
    chunks = [tuple(jobs[k : k + 10]) for k in range(0, len(jobs), 10)]  # 21 chunks of 10, the last one short
    with ProcessPoolExecutor(1, mp_context=mp.get_context("fork")) as ex:
        got = list(reading._shared(ex, chunks))
    assert [job for _, job in got] == jobs  # each job once, in order
    by = [pid for pid, _ in got]
    here = [k for k, pid in enumerate(by) if pid == os.getpid()]
    assert here and len(here) < len(jobs)  # both read
    assert here == list(range(here[0], len(jobs)))  # this process: a tail of the list
