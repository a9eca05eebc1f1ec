"""The GIL is released while Rust computes, and set_num_threads controls the threads of a call."""

import os
import sys
import threading
import time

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
    ego, others, dt = workloads.ttc_workload()
    calls = []

    def work():
        for _ in range(5):
            t0 = time.perf_counter()
            trajrisk.ttc(ego, others, dt)
            calls.append((t0, time.perf_counter()))

    ticks = []
    worker = threading.Thread(target=work)
    worker.start()
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join()
    inside = sum(1 for t in ticks for (a, b) in calls if a + 1e-3 < t < b - 1e-3)
    assert inside > 100, f"{inside} Python steps ran inside {len(calls)} calls"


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


def _timed(target, threads):
    t0 = time.perf_counter()
    workers = [threading.Thread(target=target) for _ in range(threads)]
    for w in workers:
        w.start()
    for w in workers:
        w.join()
    return time.perf_counter() - t0


@pytest.mark.skipif(len(os.sched_getaffinity(0)) < 2, reason="needs 2 cores")
@pytest.mark.skipif(os.getloadavg()[0] > 2 * len(os.sched_getaffinity(0)),
                    reason="needs 2 free cores; the machine is busy with other work")
def test_two_threads_assess_in_parallel_faster_than_in_series(one_thread_per_call):
    # One rayon thread per call (set_num_threads(1)), so a call uses one core: two Python
    # threads finish two calls' work in less time than one thread doing both, only if the
    # GIL is released and the calls do not queue on one pool. Repeated to ride out other load.
    scene = workloads.scene12()
    trajrisk.assess(scene)
    reps = 40

    def half():
        for _ in range(reps):
            trajrisk.assess(scene)

    def both():
        for _ in range(2 * reps):
            trajrisk.assess(scene)

    ratios = []
    for _ in range(5):
        series = _timed(both, 1)
        parallel = _timed(half, 2)
        ratios.append(parallel / series)
        if ratios[-1] < 0.8:
            break
    assert min(ratios) < 0.8, f"parallel / series = {ratios}"
