"""The GIL is released while Rust computes, and set_num_threads controls the threads of a call."""

import os
import sys
import threading
import time

import numpy as np
import pytest

import trajrisk

sys.path.insert(0, str(__import__("conftest").REPO / "crates" / "trajrisk-py" / "bench"))
import workloads  # noqa: E402


@pytest.fixture
def one_thread_per_call():
    trajrisk.set_num_threads(1)
    yield
    trajrisk.set_num_threads(None)


def test_python_runs_while_a_call_computes(one_thread_per_call):
    # While one thread is inside trajrisk.ttc, another keeps executing Python bytecode: with
    # the GIL held it could not run at all between the call's start and its end.
    # Up to 200 calls, stopped once enough steps were seen inside, so that a loaded machine
    # (where this thread gets fewer time slices) only makes the test longer, not fail.
    ego, others, dt = workloads.ttc_workload()
    calls = []
    enough = threading.Event()

    def work():
        for _ in range(200):
            t0 = time.perf_counter()
            trajrisk.ttc(ego, others, dt)
            calls.append((t0, time.perf_counter()))
            if enough.is_set():
                break

    def inside(ticks):
        t = np.asarray(ticks)
        return int(sum(((a + 1e-3 < t) & (t < b - 1e-3)).sum() for (a, b) in list(calls)))

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
        if len(ticks) % 20000 == 0 and inside(ticks) > 100:
            enough.set()
    worker.join()
    assert inside(ticks) > 100, f"{inside(ticks)} Python steps ran inside {len(calls)} calls"


def test_set_num_threads():
    trajrisk.set_num_threads(3)
    try:
        assert trajrisk.get_num_threads() == 3
        ego, others, dt = workloads.ttc_workload()
        trajrisk.ttc(ego[:10], others, dt)
    finally:
        trajrisk.set_num_threads(None)
    assert trajrisk.get_num_threads() >= 1
    with pytest.raises(ValueError, match="n = 0 threads"):
        trajrisk.set_num_threads(0)


def _pool_threads():
    """Names of this process's threads that are trajrisk pool workers (Linux /proc)."""
    names = []
    for task in os.listdir("/proc/self/task"):
        try:
            with open(f"/proc/self/task/{task}/comm") as f:
                name = f.read().strip()
        except OSError:  # the thread ended meanwhile
            continue
        if name.startswith("trajrisk-"):
            names.append(name)
    return names


@pytest.mark.skipif(not os.path.isdir("/proc/self/task"), reason="needs Linux /proc")
def test_each_python_thread_computes_in_its_own_pool(one_thread_per_call):
    # With set_num_threads(1) the calls of two Python threads must not queue on one shared
    # worker: each thread gets its own one-worker pool, so two workers named trajrisk-0 exist
    # while both threads are alive. (Checked by structure, not by timing: a timed comparison
    # of parallel and serial calls fails whenever other work shares the cores.)
    ego, others, dt = workloads.ttc_workload()
    before = _pool_threads().count("trajrisk-0")
    called = threading.Barrier(3)
    done = threading.Event()

    def work():
        trajrisk.ttc(ego[:5], others, dt)
        called.wait()
        done.wait()

    workers = [threading.Thread(target=work) for _ in range(2)]
    for w in workers:
        w.start()
    called.wait()
    try:
        during = _pool_threads().count("trajrisk-0")
    finally:
        done.set()
        for w in workers:
            w.join()
    assert during - before == 2, f"{during - before} new one-worker pools for 2 Python threads"
