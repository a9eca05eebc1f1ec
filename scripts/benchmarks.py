#!/usr/bin/env python3
"""Writes docs/benchmarks.md from the benchmark outputs (regenerated whole, never appended).

    python3 scripts/benchmarks.py --run     # run every benchmark below, then write the page
    python3 scripts/benchmarks.py           # write the page from the outputs already there

The outputs are criterion's `estimates.json` and the JSON of `trajrisk bench --json`, kept in
`<target>/benchmarks/` (`<target>`: `$CARGO_TARGET_DIR`, else `target/`). Each row names its figure and the exact command; the page's head names
the CPU model, the core count and the date of the run. Run it on an otherwise idle machine:
another job on the same cores moves every figure.
"""

import argparse
import datetime
import json
import os
import pathlib
import platform
import statistics
import subprocess
import sys
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
TARGET = pathlib.Path(os.environ.get("CARGO_TARGET_DIR", REPO / "target"))
OUT_DIR = TARGET / "benchmarks"
# criterion's own directory for these runs, so that they do not replace the baselines of
# comparisons made by hand in <target>/criterion.
CRITERION_HOME = OUT_DIR / "criterion"
CRITERION = "--warm-up-time 1 --measurement-time 4"

# (criterion id, what it measures, environment, the command that produces it)
CRITERION_ROWS = [
    ("sat_obb_pair", "one separating-axis test of two oriented boxes", "RAYON_NUM_THREADS=1",
     f"cargo bench -p trajrisk-risk --bench risk -- {CRITERION}"),
    ("distance_obb_pair", "one distance between two oriented boxes", "RAYON_NUM_THREADS=1",
     f"cargo bench -p trajrisk-risk --bench risk -- {CRITERION}"),
    ("risk_map_12_vehicles",
     "full risk map: 12 vehicles, 3 x 101 candidates, 5 s, TTC to 1 ms, 1 thread",
     "RAYON_NUM_THREADS=1", f"cargo bench -p trajrisk-risk --bench risk -- {CRITERION}"),
    ("ttc_sampled_300x12x51",
     "TTC and distance of 300 sampled candidates against 12 sampled vehicles, 51 samples, 1 thread",
     "RAYON_NUM_THREADS=1", f"cargo bench -p trajrisk-risk --bench sampled -- {CRITERION}"),
    ("assess/assess_scene_12",
     "`assess` of a recorded scene with 12 vehicles: batched prediction + risk map (mean mode), "
     "shipped model, all cores", "", f"cargo bench -p trajrisk-cli --bench assess -- {CRITERION}"),
    ("assess/assess_scene_12_k100", "the same with the uncertainty-aware mode, K = 100", "",
     f"cargo bench -p trajrisk-cli --bench assess -- {CRITERION}"),
    ("assess/assess_scene_12_modes6_k100",
     "the same scene's risk with six manoeuvre modes per vehicle, K = 100 draws per vehicle", "",
     f"cargo bench -p trajrisk-cli --bench assess -- {CRITERION}"),
]
BENCH_CMD = "cargo run --release --locked -- bench --json"
BENCH_MODES_CMD = "cargo run --release --locked -- bench --json --manoeuvres"
# The replay of the real US-101 files (the 2018a scenarios), when ../shared/data is there.
REPLAY_DATA = REPO.parent / "shared" / "data" / "real-us101"
PREPARE_RUNS = 5


def run(cmd: str, env_extra: str = "") -> str:
    env = dict(os.environ, CRITERION_HOME=str(CRITERION_HOME))
    for pair in env_extra.split():
        key, value = pair.split("=", 1)
        env[key] = value
    print(f"+ {env_extra} {cmd}".strip(), file=sys.stderr)
    done = subprocess.run(cmd, shell=True, cwd=REPO, env=env, check=True,
                          stdout=subprocess.PIPE, text=True)
    return done.stdout


def run_all() -> None:
    OUT_DIR.mkdir(parents=True, exist_ok=True)
    # The machine as the run begins (its load average before the benchmarks add their own).
    (OUT_DIR / "machine.json").write_text(json.dumps(machine()))
    seen = set()
    for _, _, env, cmd in CRITERION_ROWS:
        if (env, cmd) not in seen:
            seen.add((env, cmd))
            run(cmd, env)
    (OUT_DIR / "bench.json").write_text(run(BENCH_CMD))
    (OUT_DIR / "bench-modes.json").write_text(run(BENCH_MODES_CMD))
    # `prepare` of the embedded sample: the median wall time of a few runs of the release binary.
    binary = TARGET / "release" / "trajrisk"
    walls = []
    for i in range(PREPARE_RUNS):
        out = OUT_DIR / "prepare-cache"
        start = time.perf_counter()
        subprocess.run([str(binary), "prepare", "--format", "highd", "--input",
                        str(REPO / "testdata" / "highd-sample"), "--out", str(out), "--json"],
                       check=True, cwd=REPO, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        walls.append(time.perf_counter() - start)
    (OUT_DIR / "prepare.json").write_text(json.dumps({"wall_s": walls}))
    files = sorted(str(f) for f in REPLAY_DATA.glob("*.xml.gz") if "2020a" not in f.name)
    if files:
        start = time.perf_counter()
        subprocess.run([str(binary), "replay", "--format", "commonroad", "--input", *files,
                        "--json"], check=True, cwd=REPO, stdout=subprocess.DEVNULL,
                       stderr=subprocess.DEVNULL)
        (OUT_DIR / "replay.json").write_text(json.dumps(
            {"wall_s": time.perf_counter() - start, "files": len(files)}))


def machine() -> dict:
    model = platform.processor() or platform.machine()
    try:
        for line in pathlib.Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = None
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        # Other jobs on the same cores slow every figure down; the page says how busy they were.
        "load_1min": load,
        "date": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
    }


def fmt_ns(ns: float) -> str:
    if ns < 1e3:
        return f"{ns:.2f} ns"
    if ns < 1e6:
        return f"{ns / 1e3:.2f} µs"
    if ns < 1e9:
        return f"{ns / 1e6:.2f} ms"
    return f"{ns / 1e9:.2f} s"


def criterion_median(bench_id: str):
    path = CRITERION_HOME / bench_id / "new" / "estimates.json"
    if not path.exists():
        return None
    est = json.loads(path.read_text())
    median = est["median"]
    ci = median["confidence_interval"]
    return median["point_estimate"], ci["lower_bound"], ci["upper_bound"]


def page() -> str:
    m_path = OUT_DIR / "machine.json"
    m = json.loads(m_path.read_text()) if m_path.exists() else machine()
    lines = [
        "# Benchmarks",
        "",
        "Written by `python3 scripts/benchmarks.py --run`: every figure below comes from that",
        "run, and the page is regenerated whole. Criterion figures are medians with their 95 %",
        "confidence interval; `trajrisk bench` figures are its own medians after warm-up on",
        "synthetic batches of the paper's shapes.",
        "",
        f"Machine: {m['cpu']}, {m['cores']} cores. Date: {m['date']}. "
        + (f"1-minute load average when the run began: {m['load_1min']:.1f} (other jobs on "
           "these cores slow every figure down)." if m.get("load_1min") is not None
           else "Load average not recorded."),
        "",
        "| what | figure | command |",
        "|---|---|---|",
    ]
    for bench_id, what, env, cmd in CRITERION_ROWS:
        got = criterion_median(bench_id)
        figure = (f"{fmt_ns(got[0])} ({fmt_ns(got[1])} - {fmt_ns(got[2])})" if got
                  else "not measured")
        name = bench_id.split("/")[-1]
        lines.append(f"| {what} | {figure} | `{(env + ' ' + cmd).strip()}` (`{name}`) |")
    b_path = OUT_DIR / "bench.json"
    if b_path.exists():
        b = json.loads(b_path.read_text())
        threads = b.get("threads")
        lines.append(f"| training throughput, batch 256, full model, NLL + Adam, {threads} threads "
                     f"| {b['train_samples_per_s']:.0f} samples/s | `{BENCH_CMD}` |")
        lines.append(f"| inference of one scene (12 targets), {threads} threads "
                     f"| {b['infer_scene12_ms']:.2f} ms | same |")
        lines.append(f"| inference, batch 256, {threads} threads "
                     f"| {b['infer_batch256_ms']:.1f} ms | same |")
    bm_path = OUT_DIR / "bench-modes.json"
    if bm_path.exists():
        b = json.loads(bm_path.read_text())
        threads = b.get("threads")
        lines.append(f"| the same with the manoeuvre head (six modes decoded): training, "
                     f"{threads} threads | {b['train_samples_per_s']:.0f} samples/s | "
                     f"`{BENCH_MODES_CMD}` |")
        lines.append(f"| inference of one scene (12 targets, six modes each), {threads} threads "
                     f"| {b['infer_scene12_ms']:.2f} ms | same |")
        lines.append(f"| inference, batch 256, six modes, {threads} threads "
                     f"| {b['infer_batch256_ms']:.1f} ms | same |")
    p_path = OUT_DIR / "prepare.json"
    if p_path.exists():
        walls = json.loads(p_path.read_text())["wall_s"]
        lines.append(
            f"| `prepare` of the embedded sample (`testdata/highd-sample`, 5 min of traffic), "
            f"release binary, median of {len(walls)} | {statistics.median(walls):.2f} s wall | "
            "`trajrisk prepare --format highd --input testdata/highd-sample --out OUT` |")
    r_path = OUT_DIR / "replay.json"
    if r_path.exists():
        r = json.loads(r_path.read_text())
        lines.append(
            f"| `replay` of the {r['files']} real US-101 scenarios (all but the 2020a twins), "
            f"shipped real-traffic model, K = 100, every 3 s | {r['wall_s']:.1f} s wall | "
            "`trajrisk replay --format commonroad --input FILES --json` |")
    lines += [
        "",
        "Other figures, measured by hand with the commands given: the model against PyTorch in "
        "[model.md](model.md), the Python module against Rust in [python.md](python.md), "
        "`prepare` of the real CommonRoad scenarios in [data.md](data.md).",
        "",
    ]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--run", action="store_true", help="run the benchmarks first")
    parser.add_argument("--out", default=str(REPO / "docs" / "benchmarks.md"))
    args = parser.parse_args()
    if args.run:
        run_all()
    pathlib.Path(args.out).write_text(page())
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    main()
