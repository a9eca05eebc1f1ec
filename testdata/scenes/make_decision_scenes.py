"""Writes the decision fixtures of testdata/scenes (run from the repository root).

Three-lane carriageway, lane centres 2 / 6 / 10 m, the ego in the middle lane at 30 m/s, every
box 5.21 x 2.04 m. Vehicles without `predicted` move at constant velocity; the cut-in's
lane change follows a half cosine over 3 s. The expected decisions, worked out from the
kinematics, are in crates/trajrisk-risk/tests/it/decisions.rs.
"""
import json
import math

DT, N = 0.2, 25


def car(i, x, y, vx, slot=None, predicted=None):
    v = {"id": i, "x_m": x, "y_m": y, "vx_mps": vx, "vy_mps": 0.0, "ax_mps2": 0.0,
         "ay_mps2": 0.0, "length_m": 5.21, "width_m": 2.04}
    if slot:
        v["slot"] = slot
    if predicted:
        v["predicted"] = predicted
    return v


def scene(others):
    return {"horizon_s": 5.0, "step_s": DT, "lanes_y_m": [2.0, 6.0, 10.0],
            "ego": {"x_m": 0.0, "y_m": 6.0, "vx_mps": 30.0, "vy_mps": 0.0, "ax_mps2": 0.0,
                    "ay_mps2": 0.0, "length_m": 5.21, "width_m": 2.04},
            "others": others}


def cutting(x, y0, y1, vx):
    out = []
    for k in range(1, N + 1):
        t = DT * k
        s = min(t / 3.0, 1.0)
        out.append([round(x + vx * t, 6), round(y0 + (y1 - y0) * 0.5 * (1 - math.cos(math.pi * s)), 6)])
    return out


scenes = {
    # Matched-speed following: leader 31 m ahead, follower 60 m behind, ten cars 150-285 m
    # ahead that never interact.
    "decision_following.json": scene(
        [car(1, 31.0, 6.0, 30.0, "ef"), car(2, -60.0, 6.0, 30.0, "eb")]
        + [car(10 + k, 150.0 + 15.0 * k, [2.0, 6.0, 10.0][k % 3], 30.0,
               {0: "rf", 1: "eff", 2: "lf", 3: "rff", 5: "lff"}.get(k)) for k in range(10)]),
    # A slower leader (22 m/s, 30 m ahead) and a car alongside in each side lane.
    "decision_slower_leader.json": scene(
        [car(1, 30.0, 6.0, 22.0, "ef"), car(2, 1.0, 10.0, 30.0, "la"),
         car(3, -1.0, 2.0, 30.0, "ra")]),
    # A fast car (42 m/s) 25 m behind in the left lane, a mildly slower leader 40 m ahead.
    "decision_fast_car_behind.json": scene(
        [car(1, 40.0, 6.0, 28.0, "ef"), car(2, -25.0, 10.0, 42.0, "lb")]),
    # No way out: a car at 5 m/s 20 m ahead, both side lanes blocked alongside.
    "decision_no_way_out.json": scene(
        [car(1, 20.0, 6.0, 5.0, "ef"), car(2, 0.5, 10.0, 30.0, "la"),
         car(3, -0.5, 2.0, 30.0, "ra")]),
    # A cut-in: a car 15 m ahead in the left lane at 27 m/s moves into the ego's lane over
    # 3 s; a car behind in the left lane at 31 m/s, one alongside in the right lane.
    "decision_cut_in.json": scene(
        [car(1, 15.0, 10.0, 27.0, "lf", cutting(15.0, 10.0, 6.0, 27.0)),
         car(2, -20.0, 10.0, 31.0, "lb"), car(3, 0.0, 2.0, 30.0, "ra")]),
    # The ego already overlaps the car ahead at t0.
    "decision_overlap.json": scene([car(1, 3.0, 6.0, 30.0, "ef")]),
}

for name, s in scenes.items():
    with open(f"testdata/scenes/{name}", "w") as f:
        json.dump(s, f, indent=1)
        f.write("\n")
