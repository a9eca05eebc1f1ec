"""Speed of the Python module against the same work in Rust (criterion), side by side.

    python crates/trajrisk-py/bench/compare.py [--threads 1] [--rounds 30] [--no-rust] [--out FILE]

run from the repository root in a venv with the wheel installed. It runs the Rust benches
(`cargo bench -p trajrisk-risk --bench risk risk_map_12_vehicles` and `--bench sampled`) with
RAYON_NUM_THREADS set, then times the module on the same workloads (bench/workloads.py) in a
child process with the same RAYON_NUM_THREADS, and prints medians, ratios and the load average
before and after. The workloads:

- assess: the 12-vehicle benchmark scene (3 lateral x 101 a_x candidates, 5 s, TTC to 1 ms),
  passed as a dict (what a user passes) and as a JSON string;
- ttc: 300 candidates x 12 vehicles x 51 samples at 0.1 s, from numpy arrays.
"""

import argparse
import json
import os
import pathlib
import statistics
import subprocess
import sys
import time

HERE = pathlib.Path(__file__).resolve().parent
REPO = HERE.parents[2]


def criterion_median_ms(bench_id: str) -> float:
    est = REPO / "target" / "criterion" / bench_id / "new" / "estimates.json"
    return json.loads(est.read_text())["median"]["point_estimate"] / 1e6


def run_rust(threads: int) -> dict:
    env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
    for bench, name in (("risk", "risk_map_12_vehicles"), ("sampled", "ttc_sampled_300x12x51")):
        subprocess.run(["cargo", "bench", "--locked", "-p", "trajrisk-risk", "--bench", bench, "--",
                        "--warm-up-time", "1", "--measurement-time", "4", name],
                       cwd=REPO, env=env, check=True, stdout=subprocess.DEVNULL)
    return {
        "assess": criterion_median_ms("risk_map_12_vehicles"),
        "ttc": criterion_median_ms("ttc_sampled_300x12x51"),
    }


def time_python(rounds: int) -> dict:
    """Median time per call, ms, over `rounds` batches (after a warm-up batch)."""
    sys.path.insert(0, str(HERE))
    import trajrisk
    import workloads

    scene = workloads.scene12()
    text = json.dumps(scene)
    ego, others, dt = workloads.ttc_workload()
    jobs = {
        "assess": lambda: trajrisk.assess(scene),
        "assess_json": lambda: trajrisk.assess(text),
        "ttc": lambda: trajrisk.ttc(ego, others, dt),
    }
    out = {}
    for name, job in jobs.items():
        # Batches of about 50 ms, as criterion times batches of iterations.
        t0 = time.perf_counter()
        job()
        per_call = time.perf_counter() - t0
        batch = max(1, int(0.05 / max(per_call, 1e-6)))
        for _ in range(batch):
            job()
        samples = []
        for _ in range(rounds):
            t0 = time.perf_counter()
            for _ in range(batch):
                job()
            samples.append((time.perf_counter() - t0) / batch * 1e3)
        out[name] = statistics.median(samples)
    r = trajrisk.assess(scene)
    assert r.maps.shape == (3, 101, 51) and len(r.candidates) == 303
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=1, help="RAYON_NUM_THREADS for both sides")
    ap.add_argument("--rounds", type=int, default=30)
    ap.add_argument("--no-rust", action="store_true",
                    help="reuse the last criterion results in target/criterion")
    ap.add_argument("--out", type=pathlib.Path, help="also write the figures as JSON")
    ap.add_argument("--python-only", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.python_only:
        print(json.dumps(time_python(args.rounds)))
        return
    load_before = os.getloadavg()
    rust = (
        {"assess": criterion_median_ms("risk_map_12_vehicles"),
         "ttc": criterion_median_ms("ttc_sampled_300x12x51")}
        if args.no_rust else run_rust(args.threads)
    )
    env = dict(os.environ, RAYON_NUM_THREADS=str(args.threads))
    child = subprocess.run([sys.executable, __file__, "--python-only", "--rounds",
                            str(args.rounds)], env=env, check=True, capture_output=True, text=True)
    py = json.loads(child.stdout)
    load_after = os.getloadavg()
    rows = [
        ("assess, 12-vehicle scene (dict)", py["assess"], rust["assess"]),
        ("assess, 12-vehicle scene (JSON string)", py["assess_json"], rust["assess"]),
        ("ttc, 300 x 12 x 51", py["ttc"], rust["ttc"]),
    ]
    print(f"RAYON_NUM_THREADS={args.threads}; load average {load_before[0]:.2f} before, "
          f"{load_after[0]:.2f} after (1 min)")
    print(f"{'work':<40} {'Python ms':>10} {'Rust ms':>10} {'ratio':>7}")
    for name, p, r in rows:
        print(f"{name:<40} {p:>10.3f} {r:>10.3f} {p / r:>7.3f}")
    if args.out:
        args.out.write_text(json.dumps({
            "threads": args.threads, "load_before": load_before, "load_after": load_after,
            "python_ms": py, "rust_ms": rust,
        }, indent=2))


if __name__ == "__main__":
    main()
