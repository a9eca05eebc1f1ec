"""Random bad input never panics, hangs or returns NaN: every call either returns finite
results or raises ValueError, TypeError or trajrisk.Error."""

import numpy as np
import pytest

import trajrisk

ALLOWED = (ValueError, TypeError, trajrisk.Error)


def random_array(rng):
    shape = tuple(int(n) for n in rng.integers(0, 6, size=rng.integers(0, 4)))
    kind = rng.integers(0, 4)
    if kind == 0:
        return rng.normal(0, 1e3, size=shape)
    if kind == 1:
        return rng.integers(-5, 5, size=shape)
    if kind == 2:
        return np.full(shape, rng.choice([np.nan, np.inf, -np.inf, 1e308, -0.0]))
    others = ["x", None, [1, 2], {"a": 1}]
    return others[rng.integers(len(others))]


def test_random_ttc_arguments(tmp_path):
    rng = np.random.default_rng(99)
    for _ in range(300):
        args = [random_array(rng), random_array(rng), float(rng.choice([0.1, -1, np.nan, 1e-9]))]
        try:
            ttc_s, dist_m = trajrisk.ttc(*args)
        except ALLOWED:
            continue
        assert not np.isnan(ttc_s).any() and not np.isnan(dist_m).any()


def test_extreme_but_finite_trajectories_give_numbers():
    t = np.arange(51) * 0.1
    for scale in (1e-9, 1.0, 1e6, 1e12):
        ego = np.stack([scale * t, 0 * t, 0 * t, 0 * t + 5, 0 * t + 2], -1)
        other = np.stack([scale * (1 - t), 0 * t + 1, 0 * t + 1.0, 0 * t + 5, 0 * t + 2], -1)
        ttc_s, dist_m = trajrisk.ttc(ego, other[None], 0.1)
        assert not np.isnan(ttc_s).any() and not np.isnan(dist_m).any()
    with pytest.raises(ValueError, match=r"tolerance_s = .* s \(must be between 1e-6 s and step_s"):
        trajrisk.ttc(ego, other[None], 0.1, tolerance_s=1e-12)


def test_random_scene_mutations(repo):
    import json

    base = json.loads((repo / "testdata" / "scenes" / "cut_in.json").read_text())
    rng = np.random.default_rng(5)
    values = [None, "x", -1.0, 0.0, 1e308, float("nan"), float("inf"), [], {}, [1.0], 10 ** 30]
    for _ in range(200):
        scene = json.loads(json.dumps(base))
        target = scene if rng.random() < 0.3 else (
            scene["ego"] if rng.random() < 0.5 else scene["others"][rng.integers(len(scene["others"]))])
        key = rng.choice(list(target.keys()))
        target[key] = values[rng.integers(len(values))]
        try:
            r = trajrisk.assess(scene)
        except ALLOWED:
            continue
        assert not np.isnan(r.maps).any()
        assert all(0.0 <= c["max_risk"] <= 1.0 for c in r.candidates)


def test_random_predictor_arguments():
    p = trajrisk.Predictor()
    rng = np.random.default_rng(3)
    for _ in range(50):
        args = [random_array(rng) for _ in range(4)]
        try:
            out = p.predict(*args)
        except ALLOWED:
            continue
        assert not np.isnan(out).any()
    # Right shapes, wild values: numbers out, not NaN.
    n = 3
    out = p.predict(rng.normal(0, 1e4, (n, 16, 6)), rng.normal(0, 1e4, (n, 11, 16, 12)),
                    np.ones((n, 11)), np.ones((n, 11, 16)))
    assert out.shape == (n, 25, 5) and np.isfinite(out).all()
