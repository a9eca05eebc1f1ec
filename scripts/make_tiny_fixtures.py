#!/usr/bin/env python3
"""Writes the tiny hand-checkable fixtures under testdata/ (highd-tiny, ngsim-tiny).

highd-tiny: 25 Hz, frames 1-26, markings upper 8;12;16 and lower 20;24;28 (image metres).
  id 1: direction 2 (towards +x), box 4.0 x 2.0, corner x = 10 + 0.8 (f - 1), y = 21: centre
        image y 22 -> road y = 28 - 22 = 6 (lane 0, next to the median), 20 m/s.
  id 2: direction 2, box 4.0 x 2.0, corner x = 30 + 0.8 (f - 1), y = 25: centre y 26 ->
        road y 2 (lane 1), 20 m/s; 20 m ahead of id 1, in the lane to its right.
  id 3: direction 1 (towards -x), box 5.0 x 2.0, corner x = 200 - 1.0 (f - 1), y = 13: centre
        image y 14 -> road y = 14 - 8 = 6 (lane 0), road x = -(x + 2.5), 25 m/s.
ngsim-tiny: 10 Hz, frames 1-30, feet. Vehicle 1 in lane 1 at Local_X 6 ft, Local_Y 100 + 6 (f - 1)
  ft (60 ft/s), length 15 ft, width 6 ft; vehicle 2 in lane 2 at Local_X 18 ft, Local_Y 150 + 5 (f - 1).
  Written twice: the classic 18-column whitespace file and a CSV export with a header, extra
  columns and another column order.
"""
import gzip
import os

root = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "testdata")


def highd():
    d = os.path.join(root, "highd-tiny")
    rows = []
    meta = []
    specs = [
        (1, 2, 4.0, 2.0, lambda f: 10 + 0.8 * (f - 1), 21.0, 20.0),
        (2, 2, 4.0, 2.0, lambda f: 30 + 0.8 * (f - 1), 25.0, 20.0),
        (3, 1, 5.0, 2.0, lambda f: 200 - 1.0 * (f - 1), 13.0, -25.0),
    ]
    for vid, direction, w, h, x, y, vx in specs:
        for f in range(1, 27):
            rows.append([f, vid, f"{x(f):.2f}", f"{y:.2f}", f"{w:.2f}", f"{h:.2f}", f"{vx:.2f}", "0.00", "0.00", "0.00",
                         "0.00", "0.00", "0.00", "0.00", "0.00", "0.00", 0, 0, 0, 0, 0, 0, 0, 0, 2 if direction == 1 else 5])
        meta.append([vid, f"{w:.2f}", f"{h:.2f}", 1, 26, 26, "Car", direction, f"{abs(vx) * 25 / 25:.2f}",
                     f"{abs(vx):.2f}", f"{abs(vx):.2f}", f"{abs(vx):.2f}", "-1.00", "-1.00", "-1.00", 0])
    header = ("frame,id,x,y,width,height,xVelocity,yVelocity,xAcceleration,yAcceleration,frontSightDistance,"
              "backSightDistance,dhw,thw,ttc,precedingXVelocity,precedingId,followingId,leftPrecedingId,"
              "leftAlongsideId,leftFollowingId,rightPrecedingId,rightAlongsideId,rightFollowingId,laneId")
    with open(os.path.join(d, "01_tracks.csv"), "w") as f:
        f.write(header + "\n")
        for r in rows:
            f.write(",".join(str(v) for v in r) + "\n")
    with open(os.path.join(d, "01_tracksMeta.csv"), "w") as f:
        f.write("id,width,height,initialFrame,finalFrame,numFrames,class,drivingDirection,traveledDistance,"
                "minXVelocity,maxXVelocity,meanXVelocity,minDHW,minTHW,minTTC,numLaneChanges\n")
        for r in meta:
            f.write(",".join(str(v) for v in r) + "\n")
    with open(os.path.join(d, "01_recordingMeta.csv"), "w") as f:
        f.write("id,frameRate,locationId,speedLimit,month,weekDay,startTime,duration,totalDrivenDistance,"
                "totalDrivenTime,numVehicles,numCars,numTrucks,upperLaneMarkings,lowerLaneMarkings\n")
        f.write("1,25,1,-1.00,01.2026,Mon,08:00,1.04,0.00,0.00,3,3,0,8.00;12.00;16.00,20.00;24.00;28.00\n")


def ngsim():
    d = os.path.join(root, "ngsim-tiny")
    rows = []
    for vid, lane, lx, y0, v in [(1, 1, 6.0, 100.0, 6.0), (2, 2, 18.0, 150.0, 5.0)]:
        for f in range(1, 31):
            ly = y0 + v * (f - 1)
            t = 1113433135300 + 100 * f
            rows.append(dict(Vehicle_ID=vid, Frame_ID=f, Total_Frames=30, Global_Time=t, Local_X=f"{lx:.3f}",
                             Local_Y=f"{ly:.3f}", Global_X=f"{6042000 + lx:.3f}", Global_Y=f"{2133000 + ly:.3f}",
                             v_Length="15.0", v_Width="6.0", v_Class=2, v_Vel=f"{v * 10:.2f}", v_Acc="0.00",
                             Lane_ID=lane, Preceding=0, Following=0, Space_Headway="0.00", Time_Headway="0.00"))
    raw_cols = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
                "Global_Y", "v_Length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "Preceding",
                "Following", "Space_Headway", "Time_Headway"]
    with open(os.path.join(d, "trajectories-tiny.txt"), "w") as f:
        for r in rows:
            f.write("  ".join(str(r[c]) for c in raw_cols) + "\n")
    csv_cols = ["Vehicle_ID", "Frame_ID", "Total_Frames", "Global_Time", "Local_X", "Local_Y", "Global_X",
                "Global_Y", "v_length", "v_Width", "v_Class", "v_Vel", "v_Acc", "Lane_ID", "O_Zone", "D_Zone",
                "Int_ID", "Section_ID", "Direction", "Movement", "Preceding", "Following", "Space_Headway",
                "Time_Headway", "Location"]
    extra = dict(O_Zone="", D_Zone="", Int_ID="", Section_ID="", Direction="", Movement="", Location="us-101")
    body = ",".join(csv_cols) + "\n"
    for r in rows:
        r = dict(r, **extra, v_length=r["v_Length"])
        body += ",".join(str(r[c]) for c in csv_cols) + "\n"
    with gzip.GzipFile(os.path.join(d, "trajectories-tiny-export.csv.gz"), "wb", mtime=0) as g:
        g.write(body.encode())


highd()
ngsim()
