"""trajrisk.ttc against hand-worked kinematics and an independent numpy oracle."""

import math

import numpy as np
import pytest

import trajrisk
from oracle import first_contact, sample_distances, touching_time


def straight(x0, y0, vx, vy, heading=0.0, length=5.21, width=2.04, steps=51, dt=0.1):
    t = np.arange(steps) * dt
    return np.stack(
        [x0 + vx * t, y0 + vy * t, np.full_like(t, heading), np.full_like(t, length),
         np.full_like(t, width)],
        -1,
    )


def test_rear_end_ttc_is_gap_over_closing_speed():
    ego = straight(0.0, 2.0, 30.0, 0.0)
    lead = straight(40.0, 2.0, 20.0, 0.0)
    ttc_s, dist_m = trajrisk.ttc(ego, lead[None], 0.1)
    assert ttc_s.shape == (1,) and dist_m.shape == (1,)
    # Bumpers 40 - 5.21 = 34.79 m apart, closing at 10 m/s.
    assert 3.479 - 1e-6 <= ttc_s[0] <= 3.479 + 1e-3
    assert dist_m[0] == 0.0


def test_no_contact_gives_inf_and_the_lateral_gap():
    ego = straight(0.0, 2.0, 30.0, 0.0, length=5.0, width=2.0)
    side = straight(-20.0, 6.0, 40.0, 0.0, length=5.0, width=2.0)
    ttc_s, dist_m = trajrisk.ttc(ego, side[None], 0.1)
    assert math.isinf(ttc_s[0])
    # Side by side at t = 2 s: 4 m between the centre lines, 2 m between the sides.
    assert dist_m[0] == pytest.approx(2.0, abs=1e-9)


def test_pass_through_between_samples_is_found():
    ego = straight(0.0, 0.0, 0.0, 0.0)
    crossing = straight(0.0, -105.0, 0.0, 100.0, heading=math.pi / 2)
    ttc_s, _ = trajrisk.ttc(ego, crossing[None], 0.1)
    expected = 1.05 - (5.21 + 2.04) / 2 / 100.0
    assert expected - 1e-6 <= ttc_s[0] <= expected + 1e-3


def test_batched_egos_equal_one_call_per_ego():
    rng = np.random.default_rng(7)
    egos = np.stack([straight(0.0, 2.0, 25.0 + k, rng.uniform(-1, 1)) for k in range(6)])
    others = np.stack([straight(rng.uniform(-30, 60), rng.uniform(0, 8), rng.uniform(15, 35),
                                rng.uniform(-0.5, 0.5)) for _ in range(5)])
    ttc_b, dist_b = trajrisk.ttc(egos, others, 0.1)
    assert ttc_b.shape == (6, 5) and dist_b.shape == (6, 5)
    for c in range(6):
        ttc_1, dist_1 = trajrisk.ttc(egos[c], others, 0.1)
        np.testing.assert_array_equal(ttc_b[c], ttc_1)
        np.testing.assert_array_equal(dist_b[c], dist_1)


def test_no_other_vehicles_gives_empty_results():
    ttc_s, dist_m = trajrisk.ttc(straight(0, 0, 1, 0), np.zeros((0, 51, 5)), 0.1)
    assert ttc_s.shape == (0,) and dist_m.shape == (0,)


def curvy(rng, x0, y0):
    t = np.arange(51) * 0.1
    vx, vy, ax, wiggle = rng.uniform(0, 35), rng.uniform(-2, 2), rng.uniform(-4, 4), rng.uniform(-1, 1)
    x = x0 + vx * t + 0.5 * ax * t * t
    y = y0 + vy * t + wiggle * np.sin(1.3 * t)
    heading = np.arctan2(vy + 1.3 * wiggle * np.cos(1.3 * t), np.maximum(vx + ax * t, 0.5))
    length, width = rng.uniform(3.5, 12.0), rng.uniform(1.6, 2.6)
    return np.stack([x, y, heading, np.full_like(t, length), np.full_like(t, width)], -1)


def test_random_encounters_agree_with_the_numpy_oracle():
    rng = np.random.default_rng(12)
    hits = misses = 0
    for _ in range(60):
        ego = curvy(rng, 0.0, 2.0)
        other = curvy(rng, rng.uniform(-40, 60), rng.uniform(-4, 8))
        ttc_s, dist_m = trajrisk.ttc(ego, other[None], 0.1)
        reference = first_contact(ego, other, 0.1)
        if reference is None and math.isinf(ttc_s[0]):
            misses += 1
            # No contact: the distance is the smallest over the samples.
            assert dist_m[0] == pytest.approx(sample_distances(ego, other).min(), abs=1e-9)
        elif reference is not None and not math.isinf(ttc_s[0]):
            hits += 1
            # First contact c: c <= reference <= c + 0.25 ms and c <= ttc <= c + 1 ms.
            assert reference - 0.25e-3 - 1e-9 <= ttc_s[0] <= reference + 1e-3 + 1e-9
            assert dist_m[0] == 0.0
        else:
            # Only a graze shorter than the oracle's step or the tolerance may differ.
            t = reference if reference is not None else ttc_s[0]
            assert touching_time(ego, other, 0.1, t - 2e-3, t + 2e-3) < 1e-3
    assert hits >= 10 and misses >= 10, (hits, misses)


@pytest.mark.parametrize(
    "ego, others, step_s, error, message",
    [
        (np.zeros((51, 4)), np.zeros((1, 51, 5)), 0.1, ValueError,
         "ego: expected shape [T, 5] or [C, T, 5]"),
        (straight(0, 0, 1, 0), np.zeros((51, 5)), 0.1, ValueError, "others: expected shape [M, T, 5]"),
        (straight(0, 0, 1, 0), straight(0, 0, 1, 0, steps=50)[None], 0.1, ValueError,
         "others: 50 time steps, ego has 51"),
        (straight(0, 0, 1, 0), straight(9, 0, 1, 0)[None], 0.0, ValueError, "step_s = 0"),
        (straight(0, 0, 1, 0), straight(9, 0, 1, 0)[None], float("nan"), ValueError, "step_s = NaN"),
        (straight(0, 0, 1, 0, steps=1), straight(9, 0, 1, 0, steps=1)[None], 0.1, ValueError,
         "ego: needs at least 2 time steps"),
        ("ego", straight(9, 0, 1, 0)[None], 0.1, TypeError, "ego: expected an array of real numbers"),
        (None, straight(9, 0, 1, 0)[None], 0.1, TypeError, "ego: expected an array of numbers, got None"),
    ],
)
def test_bad_arguments_name_the_argument(ego, others, step_s, error, message):
    with pytest.raises(error) as info:
        trajrisk.ttc(ego, others, step_s)
    assert message in str(info.value)


def test_nan_is_reported_with_its_index():
    others = straight(9, 0, 1, 0)[None].copy()
    others[0, 7, 2] = np.nan
    with pytest.raises(ValueError, match=r"others: NaN at index \(0, 7, 2\)"):
        trajrisk.ttc(straight(0, 0, 1, 0), others, 0.1)


def test_a_box_that_changes_size_is_refused_with_vehicle_and_step():
    others = np.stack([straight(9, 0, 1, 0), straight(20, 0, 1, 0)])
    others[1, 12, 4] = 2.5
    with pytest.raises(ValueError, match=r"others\[1\]: step 12: width_m = 2.5 m differs"):
        trajrisk.ttc(straight(0, 0, 1, 0), others, 0.1)


def test_non_positive_size_is_refused():
    ego = straight(0, 0, 1, 0, length=0.0)
    with pytest.raises(ValueError, match="ego: step 0: length_m = 0 m"):
        trajrisk.ttc(ego, straight(9, 0, 1, 0)[None], 0.1)


def test_lists_and_integer_arrays_are_accepted():
    ego = straight(0.0, 2.0, 30.0, 0.0).tolist()
    lead = straight(40.0, 2.0, 20.0, 0.0).astype(np.float32)
    ttc_s, _ = trajrisk.ttc(ego, [lead], 0.1)
    assert 3.47 < ttc_s[0] < 3.481
