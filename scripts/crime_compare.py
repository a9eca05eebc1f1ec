#!/usr/bin/env python3
"""trajrisk's TTC side by side with CommonRoad-CriMe's on the same CommonRoad files, egos and
time steps, both under constant velocity (not in CI).

    python3 scripts/crime_compare.py --install            # pip install commonroad-io commonroad-crime
    python3 scripts/crime_compare.py ../shared/data/real-us101/USA_US101-5_1_T-1.2020a.xml.gz \
        ../shared/data/real-us101/USA_US101-4_1_T-1.2020a.xml.gz [--every 10] [--horizon-s 10]

trajrisk is called through its Python package (`import trajrisk`; build it with
`pip install ./crates/trajrisk-py`): `trajrisk.ttc(ego[T, 5], others[M, T, 5], step_s)`, the
continuous TTC of oriented boxes between samples. CriMe: `commonroad_crime.measure.TTC` (the
closed-form TTC of the headway along the ego's lanelet, eq. 5.26 of Jansson's thesis), with
every acceleration in the scenario set to zero so both assume constant velocity.

Every dynamic obstacle is an ego at every `--every`-th time step; its partners are all other
vehicles present then. Where the two disagree by more than 0.05 s, an oracle samples the two
boxes (shapely polygons) every 1 ms under constant velocity and reports the first contact.
Prints a Markdown table and the per-call times.
"""
import argparse
import gzip
import math
import os
import subprocess
import sys
import tempfile
import time


def install():
    subprocess.check_call([sys.executable, "-m", "pip", "install", "commonroad-io", "commonroad-crime"])


def box(x, y, th, length, width):
    from shapely.geometry import Polygon

    c, s = math.cos(th), math.sin(th)
    hl, hw = length / 2, width / 2
    pts = [(hl, hw), (-hl, hw), (-hl, -hw), (hl, -hw)]
    return Polygon([(x + c * a - s * b, y + s * a + c * b) for a, b in pts])


def oracle_ttc(e, o, horizon_s, step_s=1e-3):
    """First sampled contact of two constant-velocity boxes, e/o = (x, y, th, v, L, W)."""
    n = int(round(horizon_s / step_s))
    for k in range(n + 1):
        t = k * step_s
        a = box(e[0] + e[3] * math.cos(e[2]) * t, e[1] + e[3] * math.sin(e[2]) * t, e[2], e[4], e[5])
        b = box(o[0] + o[3] * math.cos(o[2]) * t, o[1] + o[3] * math.sin(o[2]) * t, o[2], o[4], o[5])
        if a.intersects(b):
            return t
    return math.inf


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("files", nargs="*")
    ap.add_argument("--install", action="store_true")
    ap.add_argument("--every", type=int, default=10, help="ego time steps, every N-th")
    ap.add_argument("--horizon-s", type=float, default=10.0)
    args = ap.parse_args()
    if args.install:
        install()
        if not args.files:
            return
    import numpy as np
    import trajrisk
    from commonroad.common.file_reader import CommonRoadFileReader
    from commonroad_crime.data_structure.configuration import CriMeConfiguration
    from commonroad_crime.measure import TTC
    import commonroad_crime.utility.general as crime_general

    # CriMe re-derives every state's acceleration from the speeds (np.gradient) when a measure
    # is built, and its TTC is then constant-acceleration; zero the accelerations after that
    # step so it assumes constant velocity, as trajrisk does here.
    original_list, original_one = crime_general.check_elements_state_list, crime_general.check_elements_state

    def zero_accel(states):
        for st in states:
            if st is not None:
                st.acceleration = 0.0
                st.acceleration_y = 0.0

    def list_cv(state_list, dt):
        original_list(state_list, dt)
        zero_accel(state_list)

    def one_cv(state, *a, **k):
        original_one(state, *a, **k)
        zero_accel([state])

    crime_general.check_elements_state_list = list_cv
    crime_general.check_elements_state = one_cv

    rows = []
    t_crime, n_crime, t_ours, n_ours = 0.0, 0, 0.0, 0
    for path in args.files:
        data = open(path, "rb").read()
        if data[:2] == b"\x1f\x8b":
            data = gzip.decompress(data)
        with tempfile.NamedTemporaryFile(suffix=".xml", delete=False) as f:
            f.write(data)
        sce, _ = CommonRoadFileReader(f.name).open(lanelet_assignment=True)
        os.unlink(f.name)
        dt = sce.dt
        # CriMe rewrites states in place (speed split into x and y components): keep the
        # states as read for trajrisk and the oracle.
        snap = {}
        for ob in sce.dynamic_obstacles:
            for st in [ob.initial_state] + list(ob.prediction.trajectory.state_list):
                snap[(ob.obstacle_id, st.time_step)] = (
                    float(st.position[0]), float(st.position[1]), float(st.orientation),
                    float(st.velocity), ob.obstacle_shape.length, ob.obstacle_shape.width)
        T = int(round(args.horizon_s / dt)) + 1
        ts = np.arange(T) * dt
        name = os.path.basename(path)
        for ego in sce.dynamic_obstacles:
            cfg = CriMeConfiguration()
            cfg.update(ego_id=ego.obstacle_id, sce=sce)
            try:
                measure = TTC(cfg)
            except Exception as e:  # CriMe cannot build the ego's curvilinear frame
                print(f"{name} ego {ego.obstacle_id}: CriMe TTC not available: {e}", file=sys.stderr)
                continue
            first = ego.initial_state.time_step
            last = max(k for (i, k) in snap if i == ego.obstacle_id)
            for step in range(first, last + 1, args.every):
                e = snap.get((ego.obstacle_id, step))
                if e is None:
                    continue
                others = []
                for ob in sce.dynamic_obstacles:
                    if ob.obstacle_id == ego.obstacle_id:
                        continue
                    v = snap.get((ob.obstacle_id, step))
                    if v is not None:
                        others.append((ob, v))
                if not others:
                    continue

                def traj(v):
                    x = v[0] + v[3] * math.cos(v[2]) * ts
                    y = v[1] + v[3] * math.sin(v[2]) * ts
                    return np.stack([x, y, np.full(T, v[2]), np.full(T, v[4]), np.full(T, v[5])], axis=1)

                ego_tr = traj(e)
                oth_tr = np.stack([traj(v) for _, v in others])
                t0 = time.perf_counter()
                ours, _ = trajrisk.ttc(ego_tr, oth_tr, dt)
                t_ours += time.perf_counter() - t0
                n_ours += 1
                for (ob, v), our in zip(others, ours):
                    t0 = time.perf_counter()
                    try:
                        crime = measure.compute(ob.obstacle_id, step, verbose=False)
                    except Exception:
                        crime = math.nan
                    t_crime += time.perf_counter() - t0
                    n_crime += 1
                    crime = float(crime) if crime is not None else math.nan
                    if crime > args.horizon_s:
                        crime = math.inf
                    rows.append((name, ego.obstacle_id, step, ob.obstacle_id, crime, float(our), e, v))
    # Agreement, by kind of pair.
    def geometry(r):
        e, v = r[6], r[7]
        c, sn = math.cos(e[2]), math.sin(e[2])
        lon = (v[0] - e[0]) * c + (v[1] - e[1]) * sn
        lat = -(v[0] - e[0]) * sn + (v[1] - e[1]) * c
        closing = e[3] - v[3] * math.cos(v[2] - e[2])
        centre = lon / closing if lon > 0 and closing > 0 else math.inf
        bumper_gap = lon - (e[4] + v[4]) / 2
        bumper = bumper_gap / closing if bumper_gap > 0 and closing > 0 else math.inf
        return lon, lat, centre, bumper

    def close(a, b):
        return (math.isinf(a) and math.isinf(b)) or abs(a - b) <= 0.05

    crime_finite = [r for r in rows if math.isfinite(r[4])]
    ours_only = [r for r in rows if math.isinf(r[4]) and math.isfinite(r[5])]
    behind = [r for r in ours_only if geometry(r)[0] <= 0]
    nan = [r for r in rows if math.isnan(r[4])]
    print(f"pairs (ego, step, other): {len(rows)}; no contact within {args.horizon_s} s for either: "
          f"{sum(1 for r in rows if math.isinf(r[4]) and math.isinf(r[5]))}; CriMe NaN: {len(nan)}")
    print(f"CriMe finite: {len(crime_finite)}, of which trajrisk within 0.05 s: "
          f"{sum(1 for r in crime_finite if close(r[4], r[5]))}, trajrisk no contact: "
          f"{sum(1 for r in crime_finite if math.isinf(r[5]))}")
    print(f"trajrisk finite, CriMe inf: {len(ours_only)}, of which the other is behind the ego "
          f"(CriMe's TTC looks ahead only): {len(behind)}; ahead: {len(ours_only) - len(behind)}")
    print(f"time per call: CriMe TTC.compute {1e3 * t_crime / max(n_crime, 1):.3f} ms per pair ({n_crime} calls); "
          f"trajrisk.ttc {1e3 * t_ours / max(n_ours, 1):.3f} ms per call for all others of one ego "
          f"({n_ours} calls, {len(rows) / max(n_ours, 1):.1f} others per call, "
          f"{1e3 * t_ours / max(len(rows), 1):.4f} ms per pair)")
    print()
    print("Pairs where CriMe's TTC is finite, with the 1-D constant-velocity TTC along the ego's heading from "
          "the centre gap and from the bumper gap, and the oracle (boxes every 1 ms):")
    print()
    print("| file | ego | step | other | lateral offset (m) | CriMe (s) | trajrisk (s) | oracle (s) | 1-D centre gap (s) | 1-D bumper gap (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for r in crime_finite:
        lon, lat, centre, bumper = geometry(r)
        orc = oracle_ttc(r[6], r[7], args.horizon_s)
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {lat:.2f} | {r[4]:.3f} | {r[5]:.3f} | {orc:.3f} | {centre:.3f} | {bumper:.3f} |")
    print()
    print("Pairs where only trajrisk finds a contact and the other is ahead (first 15), with the oracle:")
    print()
    print("| file | ego | step | other | lateral offset (m) | heading difference (rad) | trajrisk (s) | oracle (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in [r for r in ours_only if geometry(r)[0] > 0][:15]:
        lon, lat, centre, bumper = geometry(r)
        orc = oracle_ttc(r[6], r[7], args.horizon_s)
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {lat:.2f} | {r[7][2] - r[6][2]:+.3f} | {r[5]:.3f} | {orc:.3f} |")


if __name__ == "__main__":
    main()
