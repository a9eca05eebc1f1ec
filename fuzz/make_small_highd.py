#!/usr/bin/env python3
"""Writes a small highD-format recording (12 vehicles, 12 s, three lanes, one direction) for the
fuzzers' cache and run-directory seeds: large enough for a few windows of the paper's protocol
in every split of the legacy split, small enough for a fast fuzz input."""
import sys, os

out = sys.argv[1]
n_vehicles = int(sys.argv[2]) if len(sys.argv) > 2 else 12
seconds = int(sys.argv[3]) if len(sys.argv) > 3 else 12
os.makedirs(out, exist_ok=True)
rate = 25
frames = seconds * rate
markings = [20.0, 24.0, 28.0, 32.0]
rows, meta = [], []
for vid in range(1, n_vehicles + 1):
    lane = vid % 3
    cy = markings[lane] + 2.0  # box centre in image y
    x0 = 5.0 + 15.0 * vid
    v = 25.0 + 0.3 * vid
    w, h = 4.5, 1.9
    for f in range(1, frames + 1):
        t = (f - 1) / rate
        x = x0 + v * t
        rows.append(f"{f},{vid},{x - w / 2:.3f},{cy - h / 2:.3f},{w:.2f},{h:.2f},{v:.3f},0.000,0.000,0.000")
    meta.append(f"{vid},{w:.2f},{h:.2f},1,{frames},{frames},Car,2")
with open(f"{out}/01_recordingMeta.csv", "w") as fh:
    fh.write("id,frameRate,upperLaneMarkings,lowerLaneMarkings\n")
    fh.write(f"1,{rate},8.00;12.00;16.00,{';'.join(f'{m:.2f}' for m in markings)}\n")
with open(f"{out}/01_tracksMeta.csv", "w") as fh:
    fh.write("id,width,height,initialFrame,finalFrame,numFrames,class,drivingDirection\n")
    fh.write("\n".join(meta) + "\n")
rows.sort(key=lambda r: (int(r.split(",")[0]), int(r.split(",")[1])))
with open(f"{out}/01_tracks.csv", "w") as fh:
    fh.write("frame,id,x,y,width,height,xVelocity,yVelocity,xAcceleration,yAcceleration\n")
    fh.write("\n".join(rows) + "\n")
