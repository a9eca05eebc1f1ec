//! Readers on the tiny hand-checkable fixtures (see `scripts/make_tiny_fixtures.py` for what
//! each vehicle does).

use trajrisk_data::highd::{self, HighdFiles};
use trajrisk_data::neighbours::Slot;
use trajrisk_data::ngsim::{self, M_PER_FT};

use crate::{highd_files, testdata};

/// The files of the tiny highD fixture.
fn tiny_highd() -> HighdFiles {
    highd_files(&testdata("highd-tiny"))
}

#[test]
fn discover_finds_a_recording_from_any_of_its_files() {
    let all = highd::discover(&testdata("highd-tiny")).unwrap();
    assert_eq!(all, vec![tiny_highd()]);
    let one = highd::discover(&testdata("highd-tiny/01_tracksMeta.csv")).unwrap();
    assert_eq!(one, all);
}

#[test]
fn highd_boxes_become_centres_in_one_road_frame_per_direction() {
    let (rec, stats) = highd::read_recording(
        &tiny_highd(),
        None,
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    assert_eq!(stats.rows, 78);
    assert_eq!(stats.vehicles, 3);
    assert_eq!(rec.recording_id, 1);
    assert_eq!(rec.frame_rate_hz, 25.0);
    // Both carriageways: markings 4 m apart, y = 0 on the right-hand edge.
    for c in &rec.carriageways {
        assert_eq!(c.markings_y_m, vec![8.0, 4.0, 0.0]);
        assert_eq!(c.lane_centres_y_m, vec![6.0, 2.0]);
    }
    let track = |id| rec.tracks.iter().find(|t| t.track_id == id).unwrap();
    // Vehicle 1, direction 2: corner (10, 21), box 4 x 2 -> centre (12, 22) -> road (12, 28 - 22).
    let t1 = track(1);
    assert_eq!(t1.carriageway, 1);
    assert_eq!((t1.size.length_m, t1.size.width_m), (4.0, 2.0));
    let s = t1.states[0];
    assert!(
        (s.x_m - 12.0).abs() < 1e-9 && (s.y_m - 6.0).abs() < 1e-9,
        "{s:?}"
    );
    assert_eq!((s.vx_mps, s.vy_mps), (20.0, 0.0));
    assert_eq!(t1.lane[0], 0);
    // Vehicle 2 in the right lane of the same carriageway.
    assert_eq!(track(2).lane[0], 1);
    assert!((track(2).states[0].y_m - 2.0).abs() < 1e-9);
    // Vehicle 3, direction 1 (towards -x): centre (202.5, 14) -> road (-202.5, 14 - 8), and its
    // negative image velocity is positive along its own road axis.
    let t3 = track(3);
    assert_eq!(t3.carriageway, 0);
    let s = t3.states[0];
    assert!(
        (s.x_m + 202.5).abs() < 1e-9 && (s.y_m - 6.0).abs() < 1e-9,
        "{s:?}"
    );
    assert_eq!(s.vx_mps, 25.0);
    assert_eq!(t3.lane[0], 0);
    assert!(t3.states[1].x_m > t3.states[0].x_m);
}

#[test]
fn highd_smoothing_option_rederives_velocities_from_positions() {
    let (rec, _) = highd::read_recording(
        &tiny_highd(),
        Some(1.0),
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    let t1 = rec.tracks.iter().find(|t| t.track_id == 1).unwrap();
    // The velocity is derived from the smoothed positions: close to the recorded 20 m/s, but
    // not equal, since the filter's start-up transients (pole 0.78 at 25 Hz) have not died out
    // within this 26-frame track.
    let mid = &t1.states[12];
    assert!((mid.vx_mps - 20.0).abs() < 0.5, "{mid:?}");
    assert_ne!(mid.vx_mps, 20.0);
    assert!(mid.ax_mps2.abs() < 1.0, "{mid:?}");
}

#[test]
fn ngsim_feet_front_and_left_edge_become_metres_centre_and_y_left() {
    // Without smoothing the conversion is exact.
    let recs = ngsim::read_file(
        &testdata("ngsim-tiny/trajectories-tiny.txt"),
        1,
        None,
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    assert_eq!(recs.len(), 1);
    let (rec, stats) = &recs[0];
    assert_eq!(stats.rows, 60);
    assert_eq!(rec.frame_rate_hz, 10.0);
    let t1 = rec.tracks.iter().find(|t| t.track_id == 1).unwrap();
    let s = t1.states[15];
    // Local_Y (front) 100 + 6 * 15 ft; the centre is half a 15 ft length behind it.
    let x = (100.0 + 6.0 * 15.0) * M_PER_FT - 7.5 * M_PER_FT;
    assert!((s.x_m - x).abs() < 1e-9, "{} vs {x}", s.x_m);
    assert!((s.y_m + 6.0 * M_PER_FT).abs() < 1e-9);
    // 6 ft per 0.1 s.
    assert!((s.vx_mps - 60.0 * M_PER_FT).abs() < 1e-9);
    assert!((t1.size.length_m - 15.0 * M_PER_FT).abs() < 1e-12);
    assert_eq!(t1.lane[0], 0);
    let t2 = rec.tracks.iter().find(|t| t.track_id == 2).unwrap();
    assert_eq!(t2.lane[0], 1);
    // Lane centres from the lanes' mean lateral position; lane 1 is right of (below) lane 0.
    let c = &rec.carriageways[0].lane_centres_y_m;
    assert!((c[0] + 6.0 * M_PER_FT).abs() < 1e-9 && (c[1] + 18.0 * M_PER_FT).abs() < 1e-9);
}

#[test]
fn ngsim_csv_export_reads_like_the_raw_file() {
    let raw = ngsim::read_file(
        &testdata("ngsim-tiny/trajectories-tiny.txt"),
        1,
        Some(1.0),
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    let csv = ngsim::read_file(
        &testdata("ngsim-tiny/trajectories-tiny-export.csv.gz"),
        1,
        Some(1.0),
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    assert_eq!(raw.len(), 1);
    assert_eq!(csv.len(), 1);
    assert_eq!(raw[0].0, csv[0].0);
}

#[test]
fn tiny_highd_windows_and_neighbour_slots() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cache");
    let summary = trajrisk_data::prepare::prepare(
        trajrisk_data::prepare::Format::Highd,
        &[testdata("highd-tiny")],
        &out,
        &crate::short_protocol(),
        &trajrisk_data::prepare::NoProgress,
    )
    .unwrap();
    // Frames 1..26, t0 every 5 frames from frame 1; 10 frames of history and of future:
    // t0 = 11 and 16 kept, 1 and 6 lack history, 21 and 26 lack future; per vehicle.
    assert_eq!(summary.windows.total(), 6);
    assert_eq!(summary.dropped.incomplete_history, 6);
    assert_eq!(summary.dropped.incomplete_future, 6);
    assert_eq!(summary.vehicles, 3);
    let cache = trajrisk_data::cache::SampleCache::open(&out).unwrap();
    let ids = cache.vehicle_id().unwrap();
    let t0 = cache.t0_frame().unwrap();
    let i = (0..cache.len())
        .find(|&i| ids[i] == 1 && t0[i] == 11)
        .unwrap();
    // Vehicle 2 drives 20 m ahead in the lane to the right: slot rf, everything else empty.
    let mask = &cache.sv_mask().unwrap()[i * 11..i * 11 + 11];
    let rf = Slot::Rf as usize;
    for (k, &m) in mask.iter().enumerate() {
        assert_eq!(m, if k == rf { 1.0 } else { 0.0 }, "slot {k}");
    }
    assert_eq!(cache.sv_id().unwrap()[i * 11 + rf], 2);
    // sv_hist[i, rf, t0 (last point), :]: relative position (20, -4), zero motion difference.
    let h = 3;
    let o = ((i * 11 + rf) * h + h - 1) * 12;
    let f = &cache.sv_hist().unwrap()[o..o + 12];
    assert_eq!(&f[..4], &[20.0, -4.0, 20.0, 0.0]);
    assert_eq!(&f[6..10], &[20.0, -4.0, 0.0, 0.0]);
    // The OV is at the origin at t0 and its future runs 4 m per 0.2 s step.
    let oh = &cache.ov_hist().unwrap()[(i * h + h - 1) * 6..(i * h + h) * 6];
    assert_eq!(&oh[..3], &[0.0, 0.0, 20.0]);
    let fut = &cache.fut().unwrap()[i * 4..i * 4 + 4];
    assert_eq!(fut, &[4.0, 0.0, 8.0, 0.0]);
    // Vehicle 3 drives alone on the other carriageway.
    let j = (0..cache.len()).find(|&j| ids[j] == 3).unwrap();
    assert!(
        cache.sv_mask().unwrap()[j * 11..j * 11 + 11]
            .iter()
            .all(|&m| m == 0.0)
    );
}

#[test]
fn constant_velocity_has_exactly_zero_error_on_constant_velocity_tracks() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("cache");
    trajrisk_data::prepare::prepare(
        trajrisk_data::prepare::Format::Highd,
        &[testdata("highd-tiny")],
        &out,
        &trajrisk_data::DataConfig {
            future_s: 0.4,
            ..crate::short_protocol()
        },
        &trajrisk_data::prepare::NoProgress,
    )
    .unwrap();
    let cache = trajrisk_data::cache::SampleCache::open(&out).unwrap();
    use trajrisk_data::baseline::{Baseline, score};
    for b in [Baseline::Cv, Baseline::Ca] {
        let m = score(&cache, b, None).unwrap();
        assert_eq!(m.samples, 6);
        assert_eq!(m.ade_m, 0.0, "{b:?}");
        assert_eq!(m.fde_m, 0.0, "{b:?}");
    }
}
