#!/usr/bin/env python3
"""Pools the per-file replays of scripts/real_us101_replay_cv.sh (or any JSON lines of
{"file", "replay": the --json object of `trajrisk replay`}) into one table: the contacts of the
recommendations with the predictions and with constant velocity, the median change of a_x,
and the reliability of P(contact) over every candidate."""

import json
import statistics
import sys

EDGES = [0.001, 0.01, 0.05, 0.1, 0.2, 0.4, 0.6, 0.8, 1.0]


def main(path):
    scenes, bins, files, failed = [], None, 0, []
    for line in open(path):
        row = json.loads(line)
        if "replay" not in row:
            failed.append(row["file"])
            continue
        files += 1
        scenes += row["replay"]["scenes"]
        b = row["replay"]["summary"]["reliability"]
        if bins is None:
            bins = [dict(x, mean_sum=x["mean_predicted"] * x["candidates"]) for x in b]
        else:
            for acc, x in zip(bins, b):
                acc["candidates"] += x["candidates"]
                acc["touching"] += x["touching"]
                acc["mean_sum"] += x["mean_predicted"] * x["candidates"]
    n = len(scenes)
    print(f"{n} scenes from {files} files (no scene: {', '.join(failed) or 'none'})\n")
    print("| engine fed | touches ahead | touches behind | nothing admissible | median abs(a_x change) |")
    print("|---|---|---|---|---|")
    for key, name in [("predicted", "the predictions"), ("constant_velocity", "constant velocity")]:
        ahead = sum(s[key]["touches_ahead"] is not None for s in scenes)
        behind = sum(s[key]["touches_behind"] is not None for s in scenes)
        na = sum(not s[key]["admissible"] for s in scenes)
        med = statistics.median(abs(s[key]["accel_mps2"] - s["accel_now_mps2"]) for s in scenes)
        print(f"| {name} | {ahead} ({100 * ahead / n:.1f} %) | {behind} ({100 * behind / n:.1f} %) "
              f"| {na} | {med:.2f} m/s² |")
    print("\n| predicted P | candidates | touching | mean predicted | observed |")
    print("|---|---|---|---|---|")
    for b in bins or []:
        c = b["candidates"]
        obs = f"{b['touching'] / c:.3f}" if c else "-"
        mean = b["mean_sum"] / c if c else 0.0
        print(f"| {b['p_min']:.3f} - {b['p_max']:.3f} | {c} | {b['touching']} | {mean:.3f} | {obs} |")


if __name__ == "__main__":
    main(sys.argv[1])
