"""An independent numpy implementation of the geometry, to check trajrisk against: box corners
and the separating-axis test, on the same motion between samples (centre linear, heading along
the smaller rotation of the box)."""

import numpy as np


def interpolate(rows: np.ndarray, dt_s: float, times_s: np.ndarray) -> np.ndarray:
    """Poses [len(times), 3] (x, y, heading) of a trajectory [T, 5] at `times_s`."""
    n = rows.shape[0]
    d = np.diff(rows[:, 2])
    d = d - np.pi * np.floor((d + 0.5 * np.pi) / np.pi)
    heading = np.concatenate([[rows[0, 2]], rows[0, 2] + np.cumsum(d)])
    j = np.minimum((times_s / dt_s).astype(int), n - 2)
    s = (times_s - j * dt_s) / dt_s
    x = rows[j, 0] + (rows[j + 1, 0] - rows[j, 0]) * s
    y = rows[j, 1] + (rows[j + 1, 1] - rows[j, 1]) * s
    h = heading[j] + (heading[j + 1] - heading[j]) * s
    return np.stack([x, y, h], -1)


def corners(pose: np.ndarray, length_m: float, width_m: float) -> np.ndarray:
    """Corners [..., 4, 2] of boxes at poses [..., 3]."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    u = np.stack([c, s], -1) * (0.5 * length_m)
    v = np.stack([-s, c], -1) * (0.5 * width_m)
    centre = pose[..., :2]
    return np.stack([centre + u + v, centre - u + v, centre - u - v, centre + u - v], -2)


def separation(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest gap between the projections of corner sets a, b [..., 4, 2] over the four edge
    normals: > 0 exactly when the boxes are disjoint."""
    best = np.full(a.shape[:-2], -np.inf)
    for box in (a, b):
        for k in range(2):
            edge = box[..., k + 1, :] - box[..., k, :]
            axis = edge / np.linalg.norm(edge, axis=-1, keepdims=True)
            pa = np.einsum("...ij,...j->...i", a, axis)
            pb = np.einsum("...ij,...j->...i", b, axis)
            gap = np.maximum(pb.min(-1) - pa.max(-1), pa.min(-1) - pb.max(-1))
            best = np.maximum(best, gap)
    return best


def first_contact(ego: np.ndarray, other: np.ndarray, dt_s: float, step_s: float = 2.5e-4):
    """First time (on a grid of `step_s`) at which the boxes touch, or None."""
    horizon = (ego.shape[0] - 1) * dt_s
    times = np.linspace(0.0, horizon, int(round(horizon / step_s)) + 1)
    a = corners(interpolate(ego, dt_s, times), ego[0, 3], ego[0, 4])
    b = corners(interpolate(other, dt_s, times), other[0, 3], other[0, 4])
    touching = np.nonzero(separation(a, b) <= 1e-6)[0]
    return None if touching.size == 0 else float(times[touching[0]])


def point_box_distance(p: np.ndarray, pose: np.ndarray, length_m: float, width_m: float):
    """Distance from points p [..., 2] to boxes at poses [..., 3]."""
    c, s = np.cos(pose[..., 2]), np.sin(pose[..., 2])
    d = p - pose[..., :2]
    u = np.abs(c * d[..., 0] + s * d[..., 1]) - 0.5 * length_m
    v = np.abs(-s * d[..., 0] + c * d[..., 1]) - 0.5 * width_m
    return np.hypot(np.maximum(u, 0.0), np.maximum(v, 0.0))


def sample_distances(ego: np.ndarray, other: np.ndarray) -> np.ndarray:
    """Box distance at every sample of two disjoint trajectories (corner to box, both ways)."""
    ca = corners(ego[:, :3], ego[0, 3], ego[0, 4])
    cb = corners(other[:, :3], other[0, 3], other[0, 4])
    da = point_box_distance(ca, other[:, None, :3], other[0, 3], other[0, 4]).min(-1)
    db = point_box_distance(cb, ego[:, None, :3], ego[0, 3], ego[0, 4]).min(-1)
    return np.minimum(da, db)


def touching_time(ego: np.ndarray, other: np.ndarray, dt_s: float, t0: float, t1: float,
                  step_s: float = 1e-5) -> float:
    """How long (s, to `step_s`) the boxes touch within [t0, t1]."""
    horizon = (ego.shape[0] - 1) * dt_s
    times = np.arange(max(t0, 0.0), min(t1, horizon) + step_s / 2, step_s)
    a = corners(interpolate(ego, dt_s, times), ego[0, 3], ego[0, 4])
    b = corners(interpolate(other, dt_s, times), other[0, 3], other[0, 4])
    return float((separation(a, b) <= 1e-6).sum() * step_s)
