#!/usr/bin/env python3
"""Writes the tiny CommonRoad fixtures of testdata/commonroad/ (standard library only).

Every coordinate is worked out by hand in a road frame (s along the road, d to the left) and
mapped to world coordinates here, so the tests can check the reader against those values:
- straight_2018a.xml / straight_2020a.xml: the same traffic in both layouts. A straight
  two-lane road along the direction (0.6, 0.8) from (10, 20), lanes 4 m wide, each lane two
  lanelets of 50 m (lane 0 centre at d = 0, lane 1 at d = -4). Vehicle 10 keeps lane 0 at
  10 m/s from s = 40 (crossing from lanelet 1 into lanelet 2 at t = 1 s); vehicle 11 changes
  from lane 1 to lane 0 (d = -4 + 2 t, 15 m/s along the road); obstacle 12 is set-based,
  13 static.
- curved_2020a.xml: a quarter circle turning right (centre (0, -100)): lane 0 centre radius
  100 m, lane 1 centre 96 m, one lanelet each, a point per degree. Vehicle 20 drives the
  lane 1 centre at 12 m/s from 0.2 rad: s = 100 theta, d = -4.
"""
import math, sys, os

DT = 0.1
N = 21  # states per vehicle, 2 s


def pt(x, y, ind):
    return f"{ind}<point>\n{ind}  <x>{x:.6f}</x>\n{ind}  <y>{y:.6f}</y>\n{ind}</point>\n"


def lanelet(lid, left, right, extra, ind="  "):
    s = f'{ind}<lanelet id="{lid}">\n{ind}  <leftBound>\n'
    s += "".join(pt(x, y, ind + "    ") for x, y in left)
    s += f"{ind}  </leftBound>\n{ind}  <rightBound>\n"
    s += "".join(pt(x, y, ind + "    ") for x, y in right)
    s += f"{ind}  </rightBound>\n"
    s += "".join(f"{ind}  {e}\n" for e in extra)
    return s + f"{ind}</lanelet>\n"


def state(tag, x, y, th, t, v, a, ind):
    s = f"{ind}<{tag}>\n{ind}  <position>\n" + pt(x, y, ind + "    ") + f"{ind}  </position>\n"
    s += f"{ind}  <orientation>\n{ind}    <exact>{th:.6f}</exact>\n{ind}  </orientation>\n"
    s += f"{ind}  <time>\n{ind}    <exact>{t}</exact>\n{ind}  </time>\n"
    s += f"{ind}  <velocity>\n{ind}    <exact>{v:.6f}</exact>\n{ind}  </velocity>\n"
    if a is not None:
        s += f"{ind}  <acceleration>\n{ind}    <exact>{a:.6f}</exact>\n{ind}  </acceleration>\n"
    return s + f"{ind}</{tag}>\n"


def obstacle(layout, oid, length, width, states, ind="  "):
    """states: (x, y, orientation, step, speed, accel)."""
    head = f'{ind}<obstacle id="{oid}">\n{ind}  <role>dynamic</role>\n' if layout == "2018a" else f'{ind}<dynamicObstacle id="{oid}">\n'
    s = head + f"{ind}  <type>car</type>\n{ind}  <shape>\n{ind}    <rectangle>\n"
    s += f"{ind}      <length>{length}</length>\n{ind}      <width>{width}</width>\n"
    s += f"{ind}    </rectangle>\n{ind}  </shape>\n"
    def t(step):
        return f"{step * DT:.1f}" if layout == "2018a" else str(step)
    if layout == "2018a":
        s += f"{ind}  <trajectory>\n"
        s += "".join(state("state", x, y, th, t(k), v, a, ind + "    ") for x, y, th, k, v, a in states)
        s += f"{ind}  </trajectory>\n{ind}</obstacle>\n"
    else:
        x, y, th, k, v, a = states[0]
        s += state("initialState", x, y, th, t(k), v, a, ind + "  ")
        s += f"{ind}  <trajectory>\n"
        s += "".join(state("state", x, y, th, t(k), v, a, ind + "    ") for x, y, th, k, v, a in states[1:])
        s += f"{ind}  </trajectory>\n{ind}</dynamicObstacle>\n"
    return s


def extra_obstacles(layout, ind="  "):
    occ = (f"{ind}  <occupancySet>\n{ind}    <occupancy>\n{ind}      <shape>\n{ind}        <rectangle>\n"
           f"{ind}          <length>4</length>\n{ind}          <width>2</width>\n{ind}        </rectangle>\n"
           f"{ind}      </shape>\n{ind}      <time>\n{ind}        <exact>{'0.1' if layout == '2018a' else '1'}</exact>\n"
           f"{ind}      </time>\n{ind}    </occupancy>\n{ind}  </occupancySet>\n")
    shape = (f"{ind}  <shape>\n{ind}    <rectangle>\n{ind}      <length>4</length>\n{ind}      <width>2</width>\n"
             f"{ind}    </rectangle>\n{ind}  </shape>\n")
    if layout == "2018a":
        return (f'{ind}<obstacle id="12">\n{ind}  <role>dynamic</role>\n{ind}  <type>car</type>\n' + shape + occ + f"{ind}</obstacle>\n"
                + f'{ind}<obstacle id="13">\n{ind}  <role>static</role>\n{ind}  <type>parkedVehicle</type>\n' + shape
                + f"{ind}  <trajectory>\n" + state("state", 0, 0, 0, "0", 0, None, ind + "    ") + f"{ind}  </trajectory>\n{ind}</obstacle>\n")
    init = state("initialState", 0, 0, 0, "0", 0, None, ind + "  ")
    return (f'{ind}<dynamicObstacle id="12">\n{ind}  <type>car</type>\n' + shape + init + occ + f"{ind}</dynamicObstacle>\n"
            + f'{ind}<staticObstacle id="13">\n{ind}  <type>parkedVehicle</type>\n' + shape + init + f"{ind}</staticObstacle>\n")


def straight(layout):
    u, n, o = (0.6, 0.8), (-0.8, 0.6), (10.0, 20.0)
    w = lambda s, d: (o[0] + s * u[0] + d * n[0], o[1] + s * u[1] + d * n[1])
    heading = math.atan2(u[1], u[0])
    line = lambda d, s0, s1: [w(s0, d), w(s1, d)]
    out = ""
    out += lanelet(1, line(2, 0, 50), line(-2, 0, 50), ['<successor ref="2"/>', '<adjacentRight ref="3" drivingDir="same"/>'])
    out += lanelet(2, line(2, 50, 100), line(-2, 50, 100), ['<predecessor ref="1"/>', '<adjacentRight ref="4" drivingDir="same"/>'])
    out += lanelet(3, line(-2, 0, 50), line(-6, 0, 50), ['<successor ref="4"/>', '<adjacentLeft ref="1" drivingDir="same"/>'])
    out += lanelet(4, line(-2, 50, 100), line(-6, 50, 100), ['<predecessor ref="3"/>', '<adjacentLeft ref="2" drivingDir="same"/>'])
    v10 = [(*w(40 + 10 * k * DT, 0.0), heading, k, 10.0, 0.0) for k in range(N)]
    sp = math.hypot(15, 2)
    v11 = [(*w(20 + 15 * k * DT, -4 + 2 * k * DT), heading + math.atan2(2, 15), k, sp, 0.0) for k in range(N)]
    out += obstacle(layout, 10, 4.5, 1.8, v10)
    out += obstacle(layout, 11, 4.8, 1.9, v11)
    out += extra_obstacles(layout)
    return out


def curved():
    c = (0.0, -100.0)
    p = lambda r, th: (c[0] + r * math.sin(th), c[1] + r * math.cos(th))
    arc = lambda r: [p(r, math.radians(k)) for k in range(91)]
    out = lanelet(1, arc(102), arc(98), ['<adjacentRight ref="2" drivingDir="same"/>'])
    out += lanelet(2, arc(98), arc(94), ['<adjacentLeft ref="1" drivingDir="same"/>'])
    v20 = []
    for k in range(N):
        th = 0.2 + 12 * k * DT / 96
        v20.append((*p(96, th), -th, k, 12.0, None))
    out += obstacle("2020a", 20, 4.5, 1.8, v20)
    return out


def doc(layout, body, name):
    return (f'<?xml version="1.0" encoding="utf-8"?>\n<commonRoad benchmarkID="{name}" '
            f'commonRoadVersion="{layout}" timeStepSize="{DT}">\n{body}</commonRoad>\n')


if __name__ == "__main__":
    out = sys.argv[1] if len(sys.argv) > 1 else "testdata/commonroad"
    os.makedirs(out, exist_ok=True)
    for name, text in [
        ("straight_2018a.xml", doc("2018a", straight("2018a"), "TEST_straight-1")),
        ("straight_2020a.xml", doc("2020a", straight("2020a"), "TEST_straight-1")),
        ("curved_2020a.xml", doc("2020a", curved(), "TEST_curved-1")),
    ]:
        with open(os.path.join(out, name), "w") as f:
            f.write(text)
