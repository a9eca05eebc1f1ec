#!/usr/bin/env python3
"""trajrisk's TTC side by side with CommonRoad-CriMe's on the same CommonRoad files, egos and
time steps, both under constant velocity (not in CI).

    python3 scripts/crime_compare.py --install            # pip install commonroad-io commonroad-crime
    python3 scripts/crime_compare.py ../shared/data/real-us101/USA_US101-5_1_T-1.2020a.xml.gz \
        ../shared/data/real-us101/USA_US101-4_1_T-1.2020a.xml.gz [--every 10] [--horizon-s 10]

trajrisk is called through its Python package (`import trajrisk`; build it with
`pip install ./crates/trajrisk-py`): `trajrisk.ttc(ego[T, 5], others[M, T, 5], dt_s)`, the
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
        # Constant velocity for CriMe too: no acceleration anywhere.
        for ob in sce.dynamic_obstacles:
            for st in [ob.initial_state] + list(ob.prediction.trajectory.state_list):
                if hasattr(st, "acceleration"):
                    st.acceleration = 0.0
                if hasattr(st, "acceleration_y"):
                    st.acceleration_y = 0.0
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
            last = ego.prediction.final_time_step
            for step in range(first, last + 1, args.every):
                es = ego.state_at_time(step)
                if es is None:
                    continue
                e = (es.position[0], es.position[1], es.orientation, es.velocity,
                     ego.obstacle_shape.length, ego.obstacle_shape.width)
                others = []
                for ob in sce.dynamic_obstacles:
                    if ob.obstacle_id == ego.obstacle_id:
                        continue
                    s = ob.state_at_time(step)
                    if s is None:
                        continue
                    others.append((ob, (s.position[0], s.position[1], s.orientation, s.velocity,
                                        ob.obstacle_shape.length, ob.obstacle_shape.width)))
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
    # Agreement.
    both_inf = [r for r in rows if math.isinf(r[4]) and math.isinf(r[5])]
    nan = [r for r in rows if math.isnan(r[4])]
    finite = [r for r in rows if not math.isnan(r[4]) and not (math.isinf(r[4]) and math.isinf(r[5]))]
    agree = [r for r in finite if abs(r[4] - r[5]) <= 0.05 or (math.isinf(r[4]) and math.isinf(r[5]))]
    dis = [r for r in finite if r not in agree]
    print(f"pairs (ego, step, other): {len(rows)}; both no contact within {args.horizon_s} s: {len(both_inf)}; "
          f"CriMe NaN (no lanelet / projection): {len(nan)}; a contact in at least one: {len(finite)}, "
          f"of which agree within 0.05 s: {len(agree)}")
    print(f"time per call: CriMe TTC.compute {1e3 * t_crime / max(n_crime, 1):.3f} ms per pair ({n_crime} calls); "
          f"trajrisk.ttc {1e3 * t_ours / max(n_ours, 1):.3f} ms per call of all others of one ego "
          f"({n_ours} calls, {len(rows) / max(n_ours, 1):.1f} others per call)")
    print()
    print("| file | ego | step | other | CriMe TTC (s) | trajrisk TTC (s) | oracle, boxes every 1 ms (s) | lateral offset (m) |")
    print("|---|---|---|---|---|---|---|---|")
    for r in dis:
        e, v = r[6], r[7]
        # Lateral offset of the other's centre from the ego's heading line.
        lat = -(v[0] - e[0]) * math.sin(e[2]) + (v[1] - e[1]) * math.cos(e[2])
        orc = oracle_ttc(e, v, args.horizon_s)
        print(f"| {r[0]} | {r[1]} | {r[2]} | {r[3]} | {r[4]:.3f} | {r[5]:.3f} | {orc:.3f} | {lat:.2f} |")


if __name__ == "__main__":
    main()
