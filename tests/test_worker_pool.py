"""The worker pool: batched calls across processes, and failures that name their slot."""

from __future__ import annotations

import os
import time

import pytest

from when2ask_manip.worker_pool import WorkerError, WorkerPool


class Counter:
    """A slot object with state, a failure on demand and a hard crash on demand."""

    def __init__(self, slot: int) -> None:
        self.slot, self.n = slot, 0

    def add(self, k: int) -> tuple[int, int, int]:
        self.n += k
        return self.slot, self.n, os.getpid()

    def fail(self) -> None:
        raise KeyError(f"slot {self.slot} was told to fail")

    def crash(self) -> None:
        os._exit(3)


def make_counter(slot: int) -> Counter:
    return Counter(slot)


@pytest.mark.parametrize("workers", [0, 2])
def test_calls_reach_their_slots_and_keep_state(workers):
    pool = WorkerPool(make_counter, 5, workers)
    try:
        out = pool.call("add", {0: (1,), 3: (2,), 4: (5,)})
        assert {s: r[:2] for s, r in out.items()} == {0: (0, 1), 3: (3, 2), 4: (4, 5)}
        out = pool.call("add", {3: (10,)})
        assert out[3][:2] == (3, 12)  # the same object, its state kept
        pids = {r[2] for r in pool.call_all("add", 0)}
        assert len(pids) == max(1, workers) and (workers == 0) == (pids == {os.getpid()})
    finally:
        pool.close()


@pytest.mark.parametrize("workers", [0, 2])
def test_submitted_calls_run_while_this_process_works_and_collect_in_order(workers):
    pool = WorkerPool(make_counter, 4, workers)
    try:
        first = pool.submit("add", {0: (1,), 2: (1,)})  # one slot on each worker
        second = pool.submit("add", {0: (2,), 3: (4,)})  # queued behind the first on worker 0
        assert pool.owner(0) == 0 and pool.owner(3) == (1 if workers else 0)
        with pytest.raises(RuntimeError, match="out of order"):
            pool.collect(second)
        assert {s: r[1] for s, r in pool.collect(first).items()} == {0: 1, 2: 1}
        assert {s: r[1] for s, r in pool.collect(second).items()} == {0: 3, 3: 4}
        assert pool.call("add", {0: (0,)})[0][1] == 3  # nothing left in flight
    finally:
        pool.close()


def test_a_raising_slot_is_named_and_the_pool_shuts_down():
    pool = WorkerPool(make_counter, 4, 2)
    with pytest.raises(WorkerError, match="slot 2: fail raised KeyError") as err:
        pool.call("fail", {2: ()})
    assert err.value.slot == 2 and pool.closed
    with pytest.raises(RuntimeError, match="closed"):
        pool.call("add", {0: (1,)})


def test_a_dead_worker_is_reported_without_hanging():
    pool = WorkerPool(make_counter, 4, 2)
    start = time.perf_counter()
    with pytest.raises(WorkerError, match="exit code 3") as err:
        pool.call("crash", {3: ()})
    assert err.value.slot == 2  # slots 2-3 live in worker 1; the report names its first slot
    assert time.perf_counter() - start < 30 and pool.closed


def test_bad_sizes_are_named():
    with pytest.raises(ValueError, match="n_slots=0"):
        WorkerPool(make_counter, 0, 1)
    with pytest.raises(ValueError, match="n_workers=-1"):
        WorkerPool(make_counter, 2, -1)
    pool = WorkerPool(make_counter, 2, 0)
    with pytest.raises(ValueError, match=r"slots \[7\] do not exist"):
        pool.call("add", {7: (1,)})
