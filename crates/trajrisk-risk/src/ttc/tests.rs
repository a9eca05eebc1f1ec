use super::*;
use crate::candidate::{EgoCandidate, Quintic};
use crate::track::OtherMotion;

fn ego(x: f64, v: f64, a: f64, y: f64, target_y: f64, grid: &TimeGrid) -> Track<EgoCandidate> {
    let lat = Quintic::new(y, 0.0, 0.0, target_y, grid.horizon_s());
    Track::new(EgoCandidate::new(x, v, a, lat), 5.21, 2.04, grid, 0.5)
}

fn cv(x: f64, y: f64, vx: f64, vy: f64, grid: &TimeGrid) -> Track<OtherMotion> {
    let m = OtherMotion::ConstantVelocity {
        position_m: [x, y],
        velocity_mps: [vx, vy],
    };
    Track::new(m, 5.21, 2.04, grid, 0.5)
}

#[test]
fn rear_end_ttc_is_gap_over_closing_speed() {
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
    let o = cv(40.0, 2.0, 20.0, 0.0, &grid);
    let (ttc, stats) = time_to_collision_with_stats(&grid, &e, &o, &TtcParams::default());
    let ttc = ttc.unwrap();
    assert!((ttc - 3.479).abs() <= 1e-3, "ttc = {ttc}");
    assert!(
        ttc >= 3.479 - 1e-9,
        "reported time must be a touching instant"
    );
    assert!(stats.samples < 10, "{stats:?}");
}

/// A search started at any sample up to the sub-step of the first contact (as the risk
/// kernel starts it, after its margins proved the earlier sub-steps apart) reports the
/// contact of a search from t0, bit for bit; one that never touches stays `None`.
#[test]
fn a_search_started_before_the_contact_finds_the_same_instant() {
    let grid = TimeGrid::new(0.1, 5.0);
    let pairs = [
        (
            ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid),
            cv(40.0, 2.0, 20.0, 0.0, &grid),
        ),
        (
            ego(0.0, 30.0, 0.0, 2.0, 6.0, &grid),
            cv(15.0, 6.0, 28.0, 0.0, &grid),
        ),
        (
            ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid),
            cv(-30.0, 2.0, 40.0, 0.0, &grid),
        ),
        (
            ego(0.0, 30.0, -3.0, 2.0, 2.0, &grid),
            cv(40.0, 2.0, 20.0, 0.0, &grid),
        ),
    ];
    let params = TtcParams::default();
    let mut contacts = 0;
    for (e, o) in &pairs {
        let from_t0 = time_to_collision(&grid, e, o, &params);
        let last = from_t0.map_or(grid.n_steps() - 1, |t| grid.step_index(t));
        for start in 0..=last {
            let (ttc, _) = time_to_collision_from(&grid, e, o, &params, start);
            assert_eq!(
                ttc.map(f64::to_bits),
                from_t0.map(f64::to_bits),
                "start {start}: {ttc:?} vs {from_t0:?}"
            );
        }
        contacts += usize::from(from_t0.is_some());
    }
    assert_eq!(contacts, 3);
}

#[test]
fn overlap_at_t0_gives_zero() {
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
    let o = cv(3.0, 2.5, 30.0, 0.0, &grid);
    assert_eq!(
        time_to_collision(&grid, &e, &o, &TtcParams::default()),
        Some(0.0)
    );
}

#[test]
fn contact_exactly_at_the_horizon_is_found() {
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
    // Bumpers meet exactly at t = 5 s: gap 50 m closed at 10 m/s.
    let o = cv(55.21, 2.0, 20.0, 0.0, &grid);
    let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
    assert!((ttc - 5.0).abs() <= 1e-3, "ttc = {ttc}");
    // A hair farther: no contact.
    let o = cv(55.22, 2.0, 20.0, 0.0, &grid);
    assert_eq!(
        time_to_collision(&grid, &e, &o, &TtcParams::default()),
        None
    );
}

#[test]
fn pass_through_between_samples_is_found() {
    // A fast crossing vehicle that overlaps the ego only for a few ms, between two 0.1 s
    // samples: a sampled check would miss it.
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 0.0, 0.0, 0.0, 0.0, &grid);
    // Crossing at 100 m/s along y, at x = 0, centre at y = 0 at t = 1.05 s.
    let o = cv(0.0, -105.0, 0.0, 100.0, &grid);
    let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
    // Its box (5.21 long along y) touches the ego (2.04 wide) when the centres are
    // (5.21 + 2.04) / 2 apart in y.
    let expected = 1.05 - (5.21 + 2.04) / 2.0 / 100.0;
    assert!(
        (ttc - expected).abs() <= 1e-3,
        "ttc = {ttc}, expected {expected}"
    );
    for j in 0..grid.len() {
        let sep = crate::obb::separation_obb_obb(&e.obb_at_sample(j), &o.obb_at_sample(j));
        assert!(sep > 0.0, "sample {j} should miss the contact");
    }
}

#[test]
fn parallel_adjacent_lanes_never_collide() {
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 30.0, 0.0, 2.0, 2.0, &grid);
    let o = cv(-20.0, 6.0, 40.0, 0.0, &grid);
    let (ttc, stats) = time_to_collision_with_stats(&grid, &e, &o, &TtcParams::default());
    assert_eq!(ttc, None);
    assert!(stats.samples <= 2, "{stats:?}");
}

#[test]
fn lane_change_into_a_car_is_found_and_matches_dense_sampling() {
    let grid = TimeGrid::new(0.1, 5.0);
    let e = ego(0.0, 30.0, 0.0, 2.0, 6.0, &grid);
    let o = cv(15.0, 6.0, 28.0, 0.0, &grid);
    let ttc = time_to_collision(&grid, &e, &o, &TtcParams::default()).unwrap();
    // Dense reference at 0.1 ms.
    let mut reference = None;
    for k in 0..=50_000 {
        let t = k as f64 * 1e-4;
        let (a, _) = e.pose_at(&grid, t);
        let (b, _) = o.pose_at(&grid, t);
        if crate::obb::intersects_obb_obb(&a, &b) {
            reference = Some(t);
            break;
        }
    }
    let reference = reference.unwrap();
    assert!(
        (ttc - reference).abs() <= 1.1e-3,
        "ttc {ttc} vs {reference}"
    );
}

/// Skipping what the extent bound proves apart changes no result: on random encounters in
/// slow traffic (speeds around the hold speed, where headings may jump and the plain
/// search probes every `tolerance_s`), braking egos and lane changes, the search reports
/// bit for bit what the search without the skips does, with far fewer evaluations.
#[test]
fn skipping_proved_stretches_changes_no_result() {
    let grid = TimeGrid::new(0.1, 5.0);
    let params = TtcParams::default();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut uniform = |lo: f64, hi: f64| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        lo + (hi - lo) * ((state >> 11) as f64 / (1u64 << 53) as f64)
    };
    let (mut hits, mut evals_plain, mut evals_skip) = (0, 0, 0);
    for _ in 0..400 {
        let v0 = uniform(0.0, 3.0);
        let e = ego(0.0, v0, uniform(-5.0, 2.0), uniform(1.0, 3.0), 2.0, &grid);
        // A slow vehicle through jittered positions: its speed crosses the hold speed.
        let (x0, y0) = (uniform(-12.0, 15.0), uniform(0.0, 7.0));
        let v = uniform(0.0, 1.5);
        let knots: Vec<[f64; 2]> = (0..=25)
            .map(|k| {
                let t = 0.2 * k as f64;
                [x0 + v * t + uniform(-0.15, 0.15), y0 + uniform(-0.05, 0.05)]
            })
            .collect();
        let spline = crate::spline::CubicSpline2::new(0.2, &knots, [v, 0.0]).unwrap();
        let o = Track::new(OtherMotion::Spline(spline), 4.5, 1.9, &grid, 0.5);
        let (plain, sp) = search::<_, _, false>(&grid, &e, &o, &params, 0);
        let (skip, ss) = search::<_, _, true>(&grid, &e, &o, &params, 0);
        assert_eq!(skip.map(f64::to_bits), plain.map(f64::to_bits));
        hits += usize::from(plain.is_some());
        (evals_plain, evals_skip) = (evals_plain + sp.evaluations, evals_skip + ss.evaluations);
    }
    assert!((40..360).contains(&hits), "{hits} contacts");
    assert!(
        evals_skip * 2 < evals_plain,
        "{evals_skip} vs {evals_plain}"
    );
}
