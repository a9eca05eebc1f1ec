"""Load: eight Python threads assessing random scenes for a while give exactly the results of
one thread, and the process does not grow.

The duration is TRAJRISK_LOAD_TEST_S seconds (default 60; 0 skips the test, reported as
skipped). Memory is the resident set size from /proc/self/statm, taken once every scene has
been assessed by every thread (allocator pools and thread pools then exist) and again at the
end; it may not grow by more than 5 %.
"""

import os
import sys
import threading
import time

import numpy as np
import pytest

import trajrisk

sys.path.insert(0, str(__import__("conftest").REPO / "crates" / "trajrisk-py" / "bench"))
import workloads  # noqa: E402

DURATION_S = float(os.environ.get("TRAJRISK_LOAD_TEST_S", "60"))
THREADS = 8
SCENES = 24


def _random_scenes(seed):
    """The 12-vehicle benchmark scene with each vehicle's start, speed and acceleration
    drawn anew (its predicted path recomputed from them), so that the scenes differ in which
    candidates touch whom."""
    rng = np.random.default_rng(seed)
    base = workloads.scene12()
    dt, n = base["step_s"], len(base["others"][0]["predicted"])
    t = dt * np.arange(1, n + 1)
    scenes = []
    for _ in range(SCENES):
        others = []
        for o in base["others"]:
            x0 = o["x_m"] + rng.uniform(-15.0, 15.0)
            vx = max(0.0, o["vx_mps"] + rng.uniform(-5.0, 5.0))
            ax = rng.uniform(-3.0, 1.5)
            # No reversing: the path stops where the speed reaches zero.
            tt = np.minimum(t, vx / -ax) if ax < 0 else t
            x = x0 + vx * tt + 0.5 * ax * tt * tt
            y = np.array(o["predicted"])[:, 1]
            others.append({**o, "x_m": x0, "vx_mps": vx, "ax_mps2": ax,
                           "predicted": np.stack([x, y], -1).tolist()})
        scenes.append({**base, "others": others})
    return scenes


def _result(r):
    return (r.maps.copy(), r.max_risk.copy(), repr(r.recommended), repr(r.candidates))


def _same(a, b):
    return (np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1]) and a[2] == b[2]
            and a[3] == b[3])


def _rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


@pytest.mark.skipif(DURATION_S <= 0, reason="TRAJRISK_LOAD_TEST_S=0")
@pytest.mark.skipif(not os.path.exists("/proc/self/statm"), reason="needs Linux /proc")
def test_eight_threads_for_a_while_equal_one_thread_and_do_not_grow():
    scenes = _random_scenes(2024)
    trajrisk.set_num_threads(1)
    try:
        reference = [_result(trajrisk.assess(s)) for s in scenes]
    finally:
        trajrisk.set_num_threads(None)
    # The draws differ: a load test of one scene repeated would prove little.
    assert len({r[2] for r in reference}) > 1 or len({r[1].tobytes() for r in reference}) > 1

    lock = threading.Lock()
    mismatches, counts = [], [0] * THREADS
    warm = threading.Barrier(THREADS + 1)
    deadline = [float("inf")]

    def work(k):
        # Every thread assesses every scene once before the memory baseline is taken.
        for i in range(SCENES):
            j = (i + k) % SCENES
            if not _same(_result(trajrisk.assess(scenes[j])), reference[j]):
                with lock:
                    mismatches.append((k, j))
        warm.wait()
        i = k
        while time.monotonic() < deadline[0]:
            j = i % SCENES
            if not _same(_result(trajrisk.assess(scenes[j])), reference[j]):
                with lock:
                    mismatches.append((k, j))
            counts[k] += 1
            i += 1

    threads = [threading.Thread(target=work, args=(k,)) for k in range(THREADS)]
    for t in threads:
        t.start()
    warm.wait()
    baseline = _rss_bytes()
    # The threads loop until they see the deadline, set once the baseline is taken.
    deadline[0] = time.monotonic() + DURATION_S
    for t in threads:
        t.join()
    end = _rss_bytes()
    assert not mismatches, f"{len(mismatches)} results differ from one thread's: {mismatches[:5]}"
    assert min(counts) > 0, counts
    assert end <= baseline * 1.05, (
        f"resident memory grew from {baseline / 1e6:.1f} MB to {end / 1e6:.1f} MB "
        f"over {sum(counts)} assessments"
    )
