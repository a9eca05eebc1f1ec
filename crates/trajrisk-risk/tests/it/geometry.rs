//! The box queries against independent oracles, on seeded random pairs.

use parry2d_f64::math::{Pose, Vector};
use parry2d_f64::shape::Cuboid;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use trajrisk_risk::obb::{
    Obb, distance_obb_obb, intersects_obb_obb, margins_obb_obb, separation_obb_obb,
};

type P = [f64; 2];

fn random_box(rng: &mut ChaCha8Rng, spread_m: f64) -> Obb {
    Obb::new(
        [
            rng.random_range(-spread_m..spread_m),
            rng.random_range(-spread_m..spread_m),
        ],
        rng.random_range(-std::f64::consts::PI..std::f64::consts::PI),
        rng.random_range(0.2..8.0),
        rng.random_range(0.2..4.0),
    )
}

fn cross(o: P, a: P, b: P) -> f64 {
    (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])
}

fn on_segment(p: P, a: P, b: P) -> bool {
    p[0] >= a[0].min(b[0])
        && p[0] <= a[0].max(b[0])
        && p[1] >= a[1].min(b[1])
        && p[1] <= a[1].max(b[1])
}

/// Closed segments intersect (orientation predicates, collinear cases included).
fn segments_intersect(a: P, b: P, c: P, d: P) -> bool {
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    if ((d1 > 0.0 && d2 < 0.0) || (d1 < 0.0 && d2 > 0.0))
        && ((d3 > 0.0 && d4 < 0.0) || (d3 < 0.0 && d4 > 0.0))
    {
        return true;
    }
    (d1 == 0.0 && on_segment(a, c, d))
        || (d2 == 0.0 && on_segment(b, c, d))
        || (d3 == 0.0 && on_segment(c, a, b))
        || (d4 == 0.0 && on_segment(d, a, b))
}

/// Point in a closed counter-clockwise convex polygon.
fn inside(p: P, poly: &[P; 4]) -> bool {
    (0..4).all(|k| cross(poly[k], poly[(k + 1) % 4], p) >= 0.0)
}

/// Brute-force convex polygon intersection: a vertex inside the other polygon, or crossing
/// edges. Independent of the separating-axis theorem.
fn polygons_intersect(a: &[P; 4], b: &[P; 4]) -> bool {
    a.iter().any(|&p| inside(p, b))
        || b.iter().any(|&p| inside(p, a))
        || (0..4)
            .any(|i| (0..4).any(|j| segments_intersect(a[i], a[(i + 1) % 4], b[j], b[(j + 1) % 4])))
}

fn point_segment(p: P, a: P, b: P) -> f64 {
    let (ux, uy) = (b[0] - a[0], b[1] - a[1]);
    let t = (((p[0] - a[0]) * ux + (p[1] - a[1]) * uy) / (ux * ux + uy * uy)).clamp(0.0, 1.0);
    (p[0] - a[0] - t * ux).hypot(p[1] - a[1] - t * uy)
}

/// Brute-force polygon distance: every vertex against every edge, both ways.
fn polygon_distance(a: &[P; 4], b: &[P; 4]) -> f64 {
    if polygons_intersect(a, b) {
        return 0.0;
    }
    let mut best = f64::INFINITY;
    for (p, q) in [(a, b), (b, a)] {
        for &v in p {
            for k in 0..4 {
                best = best.min(point_segment(v, q[k], q[(k + 1) % 4]));
            }
        }
    }
    best
}

fn parry_distance(a: &Obb, b: &Obb) -> f64 {
    let pose = |o: &Obb| {
        Pose::new(
            Vector::new(o.centre_m[0], o.centre_m[1]),
            o.axis[1].atan2(o.axis[0]),
        )
    };
    let shape = |o: &Obb| Cuboid::new(Vector::new(o.half_length_m, o.half_width_m));
    parry2d_f64::query::distance(&pose(a), &shape(a), &pose(b), &shape(b))
        .unwrap()
        .distance
}

#[test]
fn sat_agrees_with_polygon_oracle_on_100k_random_pairs() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0001);
    let (mut hits, mut misses) = (0, 0);
    for _ in 0..100_000 {
        let a = random_box(&mut rng, 6.0);
        let b = random_box(&mut rng, 6.0);
        let sat = intersects_obb_obb(&a, &b);
        assert_eq!(
            sat,
            polygons_intersect(&a.corners(), &b.corners()),
            "{a:?} {b:?}"
        );
        if sat { hits += 1 } else { misses += 1 }
    }
    // Both outcomes are well represented, so the agreement means something.
    assert!(
        hits > 20_000 && misses > 20_000,
        "{hits} hits, {misses} misses"
    );
}

#[test]
fn sat_agrees_on_touching_and_nearly_touching_pairs() {
    // Exactly representable touching configurations: edge to edge, corner to corner, corner
    // on an edge, and quarter turns.
    let a = Obb::new([0.0, 0.0], 0.0, 4.0, 2.0);
    let quarter = std::f64::consts::FRAC_PI_2;
    let touching = [
        Obb::new([4.0, 0.0], 0.0, 4.0, 2.0),
        Obb::new([4.0, 2.0], 0.0, 4.0, 2.0),
        Obb::new([0.0, 2.0], 0.0, 4.0, 2.0),
        Obb::new([-3.0, -1.5], 0.0, 2.0, 1.0),
        Obb::from_axis([3.0, 0.0], [0.0, 1.0], 4.0, 2.0),
        Obb::from_axis([0.0, 3.0], [0.0, -1.0], 4.0, 2.0),
    ];
    for b in touching {
        assert!(intersects_obb_obb(&a, &b), "{b:?}");
        assert!(polygons_intersect(&a.corners(), &b.corners()), "{b:?}");
        assert_eq!(distance_obb_obb(&a, &b), 0.0);
    }
    // A diamond whose corner touches a's right edge: |corner - centre| = sqrt(2).
    let diamond = Obb::new([2.0 + 2f64.sqrt(), 0.0], quarter / 2.0, 2.0, 2.0);
    assert!(separation_obb_obb(&a, &diamond).abs() < 1e-12);

    // Nearly touching: random pairs pushed along their separating axis to ±1e-7 m.
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0002);
    let mut checked = 0;
    while checked < 20_000 {
        let a = random_box(&mut rng, 6.0);
        let b = random_box(&mut rng, 6.0);
        let gaps = trajrisk_risk::obb::axis_gaps_obb_obb(&a, &b);
        let (k, &g) = gaps
            .gaps_m
            .iter()
            .enumerate()
            .max_by(|x, y| x.1.total_cmp(y.1))
            .unwrap();
        if g <= 0.0 {
            continue;
        }
        let l = gaps.axes[k];
        let d = [b.centre_m[0] - a.centre_m[0], b.centre_m[1] - a.centre_m[1]];
        let sign = (d[0] * l[0] + d[1] * l[1]).signum();
        for eps in [1e-7, -1e-7] {
            let shift = g - eps;
            let mut c = b;
            c.centre_m = [
                b.centre_m[0] - sign * shift * l[0],
                b.centre_m[1] - sign * shift * l[1],
            ];
            assert_eq!(
                intersects_obb_obb(&a, &c),
                polygons_intersect(&a.corners(), &c.corners()),
                "eps {eps}: {a:?} {c:?}"
            );
        }
        checked += 1;
    }
}

#[test]
fn distance_agrees_with_brute_force_and_parry() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0003);
    for k in 0..100_000 {
        let a = random_box(&mut rng, 10.0);
        let b = random_box(&mut rng, 10.0);
        let d = distance_obb_obb(&a, &b);
        let brute = polygon_distance(&a.corners(), &b.corners());
        assert!((d - brute).abs() < 1e-9, "{d} vs {brute}: {a:?} {b:?}");
        if d > 0.0 {
            let fast = trajrisk_risk::obb::distance_disjoint_obb_obb(&a, &b);
            assert!((fast - d).abs() < 1e-9, "{fast} vs {d}");
        }
        // Separation and margins are lower bounds of the distance.
        assert!(separation_obb_obb(&a, &b) <= d + 1e-9);
        let m = margins_obb_obb(&a, &b);
        assert!(m.longitudinal_m.hypot(m.lateral_m) <= d + 1e-9);
        if k % 10 == 0 {
            let p = parry_distance(&a, &b);
            assert!((d - p).abs() < 1e-6, "{d} vs parry {p}: {a:?} {b:?}");
        }
    }
}

#[test]
fn margins_equal_distance_for_parallel_boxes() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0004);
    for _ in 0..10_000 {
        let a = random_box(&mut rng, 10.0);
        let mut b = random_box(&mut rng, 10.0);
        b.axis = a.axis;
        let m = margins_obb_obb(&a, &b);
        let d = distance_obb_obb(&a, &b);
        assert!((m.longitudinal_m.hypot(m.lateral_m) - d).abs() < 1e-9);
    }
}

#[test]
fn queries_are_symmetric_and_invariant_under_rigid_motions() {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5A7_0005);
    for _ in 0..50_000 {
        let a = random_box(&mut rng, 6.0);
        let b = random_box(&mut rng, 6.0);
        let sep = separation_obb_obb(&a, &b);
        assert!((sep - separation_obb_obb(&b, &a)).abs() < 1e-12);
        assert!((distance_obb_obb(&a, &b) - distance_obb_obb(&b, &a)).abs() < 1e-12);
        if sep.abs() > 1e-9 {
            assert_eq!(intersects_obb_obb(&a, &b), intersects_obb_obb(&b, &a));
        }
        // A common rotation about the origin and translation.
        let angle = rng.random_range(-std::f64::consts::PI..std::f64::consts::PI);
        let shift = [rng.random_range(-1e3..1e3), rng.random_range(-1e3..1e3)];
        let (s, c) = angle.sin_cos();
        let moved = |o: &Obb| Obb {
            centre_m: [
                c * o.centre_m[0] - s * o.centre_m[1] + shift[0],
                s * o.centre_m[0] + c * o.centre_m[1] + shift[1],
            ],
            axis: [c * o.axis[0] - s * o.axis[1], s * o.axis[0] + c * o.axis[1]],
            ..*o
        };
        let (ma, mb) = (moved(&a), moved(&b));
        if sep.abs() > 1e-9 {
            assert_eq!(intersects_obb_obb(&a, &b), intersects_obb_obb(&ma, &mb));
        }
        assert!((distance_obb_obb(&a, &b) - distance_obb_obb(&ma, &mb)).abs() < 1e-9);
        let (m0, m1) = (margins_obb_obb(&a, &b), margins_obb_obb(&ma, &mb));
        assert!((m0.longitudinal_m - m1.longitudinal_m).abs() < 1e-9);
        assert!((m0.lateral_m - m1.lateral_m).abs() < 1e-9);
    }
}
