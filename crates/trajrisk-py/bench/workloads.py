"""The benchmark workloads, defined here and in the Rust benches with the same formulas:

- `ttc_workload()`: 300 ego candidates (3 lateral targets x 100 accelerations) against the 12
  vehicles of the risk benchmark scene, 51 samples at 0.1 s (`trajrisk-risk/benches/sampled.rs`).
- `scene12()`: the 12-vehicle risk benchmark scene (`trajrisk-risk/benches/scene12.rs`) as a
  scene-JSON dict.
"""

import math

import numpy as np

# (x_m, y_m, vx_mps, ax_mps2, target_y_m) of the other vehicles at t0 (scene12.rs).
OTHERS = [
    (-60.0, 10.0, 34.0, 0.2, 10.0),
    (-25.0, 10.0, 33.0, 0.0, 10.0),
    (20.0, 10.0, 32.0, -0.1, 10.0),
    (70.0, 10.0, 31.0, 0.0, 10.0),
    (-40.0, 6.0, 31.0, 0.3, 6.0),
    (35.0, 6.0, 27.0, -0.5, 6.0),
    (90.0, 6.0, 28.0, 0.0, 6.0),
    (-50.0, 2.0, 26.0, 0.0, 2.0),
    (-10.0, 2.0, 25.0, 0.1, 2.0),
    (25.0, 2.0, 24.0, 0.0, 2.0),
    (60.0, 2.0, 25.0, -0.2, 2.0),
    (15.0, 10.0, 29.0, 0.0, 6.0),
]
LENGTH_M, WIDTH_M = 5.21, 2.04


def _lateral(y0, target, t):
    """Position and speed of the scene's lateral move: a cosine profile over the first 3 s."""
    s = np.minimum(t / 3.0, 1.0)
    y = y0 + (target - y0) * 0.5 * (1.0 - np.cos(math.pi * s))
    vy = np.where(t < 3.0, (target - y0) * 0.5 * math.pi / 3.0 * np.sin(math.pi * s), 0.0)
    return y, vy


def ttc_workload():
    """(ego [300, 51, 5], others [12, 51, 5], step_s)."""
    dt, n = 0.1, 51
    t = np.arange(n) * dt
    egos = []
    for target in (6.0, 10.0, 2.0):
        for k in range(100):
            a = -5.0 + 0.1 * k
            x, vx = 30.0 * t + 0.5 * a * t * t, 30.0 + a * t
            # Quintic from the middle lane (6 m) to the target over the 5 s.
            s = t / 5.0
            y = 6.0 + (target - 6.0) * (10 * s**3 - 15 * s**4 + 6 * s**5)
            vy = (target - 6.0) * (30 * s**2 - 60 * s**3 + 30 * s**4) / 5.0
            egos.append(np.stack([x, y, np.arctan2(vy, vx), np.full(n, LENGTH_M),
                                  np.full(n, WIDTH_M)], -1))
    others = []
    for x0, y0, vx0, ax, target in OTHERS:
        x, vx = x0 + vx0 * t + 0.5 * ax * t * t, vx0 + ax * t
        y, vy = _lateral(y0, target, t)
        others.append(np.stack([x, y, np.arctan2(vy, vx), np.full(n, LENGTH_M),
                                np.full(n, WIDTH_M)], -1))
    return np.stack(egos), np.stack(others), dt


def scene12():
    """The 12-vehicle scene (horizon 5 s, predictions every 0.2 s) as a scene-JSON dict."""
    dt, n = 0.2, 25
    t = dt * np.arange(1, n + 1)
    others = []
    for i, (x0, y0, vx, ax, target) in enumerate(OTHERS):
        y, _ = _lateral(y0, target, t)
        x = x0 + vx * t + 0.5 * ax * t * t
        others.append({
            "id": i + 1, "x_m": x0, "y_m": y0, "vx_mps": vx, "vy_mps": 0.0, "ax_mps2": ax,
            "ay_mps2": 0.0, "length_m": LENGTH_M, "width_m": WIDTH_M,
            "predicted": np.stack([x, y], -1).tolist(),
        })
    return {
        "horizon_s": 5.0, "step_s": dt, "lanes_y_m": [2.0, 6.0, 10.0],
        "ego": {"x_m": 0.0, "y_m": 6.0, "vx_mps": 30.0, "vy_mps": 0.0, "ax_mps2": 0.0,
                "ay_mps2": 0.0, "length_m": LENGTH_M, "width_m": WIDTH_M},
        "others": others,
    }
