#!/usr/bin/env python3
"""Cut a time window out of a highD-format recording, keeping the format exact.

Rows with frame in [first, last] are kept; tracks crossing the cut are truncated and their
tracksMeta rows recomputed (frames, distance, speeds, lane changes, min DHW/THW/TTC from the
kept rows); recordingMeta's duration and vehicle counts are updated. Used to make
testdata/highd-sample from the development recordings (see testdata/README.md).

usage: make_highd_sample.py SRC_DIR REC OUT_DIR FIRST_FRAME LAST_FRAME
"""
import csv
import gzip
import io
import sys
from collections import defaultdict


def main():
    src, rec, out, first, last = sys.argv[1], sys.argv[2], sys.argv[3], int(sys.argv[4]), int(sys.argv[5])
    with gzip.open(f"{src}/{rec}_tracks.csv.gz", "rt", newline="") as f:
        reader = csv.reader(f)
        header = next(reader)
        col = {n: i for i, n in enumerate(header)}
        rows = [r for r in reader if first <= int(r[col["frame"]]) <= last]
    by_id = defaultdict(list)
    for r in rows:
        by_id[int(r[col["id"]])].append(r)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for vid in sorted(by_id):
        w.writerows(by_id[vid])
    with gzip.GzipFile(f"{out}/{rec}_tracks.csv.gz", "wb", mtime=0) as g:
        g.write(buf.getvalue().encode())

    with open(f"{src}/{rec}_tracksMeta.csv", newline="") as f:
        reader = csv.reader(f)
        mheader = next(reader)
        mcol = {n: i for i, n in enumerate(mheader)}
        meta = {int(r[mcol["id"]]): r for r in reader}
    out_meta = []
    classes = defaultdict(int)
    for vid in sorted(by_id):
        rs = by_id[vid]
        m = list(meta[vid])
        frames = [int(r[col["frame"]]) for r in rs]
        xs = [float(r[col["x"]]) for r in rs]
        vx = [float(r[col["xVelocity"]]) for r in rs]
        lanes = [int(r[col["laneId"]]) for r in rs]

        def positive_min(name):
            vals = [float(r[col[name]]) for r in rs if float(r[col[name]]) > 0]
            return f"{min(vals):.2f}" if vals else "-1.00"

        m[mcol["initialFrame"]] = str(frames[0])
        m[mcol["finalFrame"]] = str(frames[-1])
        m[mcol["numFrames"]] = str(len(frames))
        m[mcol["traveledDistance"]] = f"{abs(xs[-1] - xs[0]):.2f}"
        m[mcol["minXVelocity"]] = f"{min(abs(v) for v in vx):.2f}"
        m[mcol["maxXVelocity"]] = f"{max(abs(v) for v in vx):.2f}"
        m[mcol["meanXVelocity"]] = f"{sum(abs(v) for v in vx) / len(vx):.2f}"
        m[mcol["minDHW"]] = positive_min("dhw")
        m[mcol["minTHW"]] = positive_min("thw")
        m[mcol["minTTC"]] = positive_min("ttc")
        m[mcol["numLaneChanges"]] = str(sum(1 for a, b in zip(lanes, lanes[1:]) if a != b))
        classes[m[mcol["class"]]] += 1
        out_meta.append(m)
    with open(f"{out}/{rec}_tracksMeta.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(mheader)
        w.writerows(out_meta)

    with open(f"{src}/{rec}_recordingMeta.csv", newline="") as f:
        reader = csv.reader(f)
        rheader = next(reader)
        rcol = {n: i for i, n in enumerate(rheader)}
        r = next(reader)
    fps = float(r[rcol["frameRate"]])
    r[rcol["duration"]] = f"{(last - first + 1) / fps:.2f}"
    r[rcol["numVehicles"]] = str(len(out_meta))
    r[rcol["numCars"]] = str(classes.get("Car", 0))
    r[rcol["numTrucks"]] = str(classes.get("Truck", 0))
    with open(f"{out}/{rec}_recordingMeta.csv", "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(rheader)
        w.writerow(r)


if __name__ == "__main__":
    main()
