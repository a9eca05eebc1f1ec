//! The CommonRoad reader on the hand-made fixtures of `testdata/commonroad/` (see
//! `scripts/make_commonroad_fixtures.py` for the road-frame values they were built from).

use std::path::Path;

use trajrisk_core::Recording;
use trajrisk_data::DataError;
use trajrisk_data::commonroad::read_file;
use trajrisk_data::highd::ReadStats;

use crate::testdata;

fn read(name: &str, smoothing: Option<f64>) -> (Recording, ReadStats) {
    read_file(
        &testdata(&format!("commonroad/{name}")),
        1,
        smoothing,
        0.2,
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap()
}

fn close(a: f64, b: f64, tol: f64) -> bool {
    (a - b).abs() <= tol
}

#[test]
fn straight_road_in_both_layouts_gives_the_hand_computed_road_frame() {
    let (old, old_stats) = read("straight_2018a.xml", None);
    let (new, new_stats) = read("straight_2020a.xml", None);
    assert_eq!(
        old, new,
        "the 2018a and 2020a layouts of the same traffic differ"
    );
    assert_eq!(old_stats, new_stats);
    assert_eq!(old_stats.vehicles, 2);
    assert_eq!(old_stats.set_based_skipped, 1);
    assert_eq!(old_stats.other_skipped, 1, "the static obstacle");
    assert_eq!(old_stats.rows, 42);
    assert!(close(old.frame_rate_hz, 10.0, 1e-12));
    let cw = &old.carriageways[0];
    // Lane 0's centre is the reference line (d = 0); lane 1 is 4 m to its right.
    assert_eq!(cw.lane_centres_y_m.len(), 2);
    assert!(close(cw.lane_centres_y_m[0], 0.0, 1e-9), "{cw:?}");
    assert!(close(cw.lane_centres_y_m[1], -4.0, 1e-9), "{cw:?}");
    let expected_markings = [2.0, -2.0, -6.0];
    for (m, e) in cw.markings_y_m.iter().zip(expected_markings) {
        assert!(close(*m, e, 1e-9), "{cw:?}");
    }

    let v10 = old.tracks.iter().find(|t| t.track_id == 10).unwrap();
    assert_eq!((v10.first_frame, v10.states.len()), (0, 21));
    assert!(close(v10.size.length_m, 4.5, 1e-12) && close(v10.size.width_m, 1.8, 1e-12));
    for (k, s) in v10.states.iter().enumerate() {
        let t = k as f64 * 0.1;
        assert!(close(s.x_m, 40.0 + 10.0 * t, 1e-5), "{k}: {s:?}");
        assert!(close(s.y_m, 0.0, 1e-5), "{k}: {s:?}");
        assert!(
            close(s.vx_mps, 10.0, 1e-5) && close(s.vy_mps, 0.0, 1e-5),
            "{k}: {s:?}"
        );
    }
    // Across the two lanelets of lane 0 (the boundary at s = 50 is crossed at t = 1 s).
    assert!(v10.lane.iter().all(|&l| l == 0), "{:?}", v10.lane);

    // The lane change: d = -4 + 2 t, 15 m/s along the road, 2 m/s to the left.
    let v11 = old.tracks.iter().find(|t| t.track_id == 11).unwrap();
    for (k, s) in v11.states.iter().enumerate() {
        let t = k as f64 * 0.1;
        assert!(close(s.x_m, 20.0 + 15.0 * t, 1e-5), "{k}: {s:?}");
        assert!(close(s.y_m, -4.0 + 2.0 * t, 1e-5), "{k}: {s:?}");
        assert!(
            close(s.vx_mps, 15.0, 1e-5) && close(s.vy_mps, 2.0, 1e-5),
            "{k}: {s:?}"
        );
    }
    // In lane 1 until it crosses the marking at d = -2 (t = 1 s), then in lane 0.
    assert!(v11.lane[..10].iter().all(|&l| l == 1), "{:?}", v11.lane);
    assert!(v11.lane[11..].iter().all(|&l| l == 0), "{:?}", v11.lane);
}

#[test]
fn curved_road_keeps_a_parallel_lane_at_constant_offset() {
    let (rec, stats) = read("curved_2020a.xml", None);
    assert_eq!(stats.vehicles, 1);
    let cw = &rec.carriageways[0];
    assert!(close(cw.lane_centres_y_m[0], 0.0, 0.01), "{cw:?}");
    assert!(close(cw.lane_centres_y_m[1], -4.0, 0.01), "{cw:?}");
    let v = &rec.tracks[0];
    for (k, s) in v.states.iter().enumerate() {
        // On the 96 m circle at theta = 0.2 + 12 t / 96: s = 100 theta along the reference
        // (the 100 m circle of lane 0's centre), d = -4. The reference is a polyline of 1-degree
        // chords: it lies at most 100 (1 - cos 0.5 deg) = 3.8 mm inside the circle, and within
        // a chord a point 4 m inside advances s at 96/100 of the arc's rate, so s is off by at
        // most 4 m x 0.5 deg = 35 mm.
        let theta = 0.2 + 12.0 * k as f64 * 0.1 / 96.0;
        assert!(close(s.x_m, 100.0 * theta, 0.035), "{k}: {s:?}");
        assert!(close(s.y_m, -4.0, 0.005), "{k}: {s:?}");
        assert_eq!(v.lane[k], 1);
        // Moving along its lane: all of the speed is longitudinal (the chord's heading is off
        // the tangent by at most 0.5 degree: 12 m/s x 0.0087 = 0.10 m/s lateral).
        assert!(
            close(s.vx_mps, 12.0, 0.05) && close(s.vy_mps, 0.0, 0.15),
            "{k}: {s:?}"
        );
    }
    // A rotated straight frame would put this track 2-7 m off its lane: the curve is real.
    let first = v.states[0];
    let last = v.states[v.states.len() - 1];
    assert!((first.y_m - last.y_m).abs() < 0.01);
}

#[test]
fn smoothing_keeps_straight_constant_speed_tracks() {
    let (raw, _) = read("straight_2018a.xml", None);
    let (smooth, _) = read("straight_2018a.xml", Some(1.0));
    // A zero-phase filter keeps a ramp once its start-up transients (pole 0.51 at 10 Hz)
    // have decayed; at the ends they stay within a few centimetres.
    for (a, b) in raw.tracks.iter().zip(&smooth.tracks) {
        for (k, (s, t)) in a.states.iter().zip(&b.states).enumerate() {
            let tol = if (8..13).contains(&k) { 2e-3 } else { 0.05 };
            assert!(
                close(s.x_m, t.x_m, tol) && close(s.y_m, t.y_m, tol),
                "{k}: {s:?} {t:?}"
            );
        }
    }
}

#[test]
fn a_step_that_does_not_divide_the_protocol_is_resampled() {
    // 0.1 s files read with a 0.25 s step: resampled to 4 Hz, positions interpolated.
    let path = testdata("commonroad/straight_2018a.xml");
    let (rec, _) = read_file(
        &path,
        1,
        None,
        0.25,
        trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES,
    )
    .unwrap();
    assert!(close(rec.frame_rate_hz, 4.0, 1e-12));
    let v10 = rec.tracks.iter().find(|t| t.track_id == 10).unwrap();
    assert_eq!((v10.first_frame, v10.states.len()), (0, 9));
    for (k, s) in v10.states.iter().enumerate() {
        assert!(
            close(s.x_m, 40.0 + 10.0 * 0.25 * k as f64, 1e-5),
            "{k}: {s:?}"
        );
    }
}

/// Writes `text` into a temporary file and reads it.
fn read_text(text: &str) -> DataError {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("bad.xml");
    std::fs::write(&p, text).unwrap();
    read_file(&p, 1, None, 0.2, trajrisk_data::io::DEFAULT_MAX_INPUT_BYTES).unwrap_err()
}

fn fixture(name: &str) -> String {
    std::fs::read_to_string(testdata(&format!("commonroad/{name}"))).unwrap()
}

/// Asserts that `err` names the file `bad.xml` that [`read_text`] wrote and every one of
/// `parts`.
#[track_caller]
fn assert_names_bad_xml(err: &DataError, parts: &[&str]) {
    let msg = err.to_string();
    assert!(msg.contains("bad.xml"), "{msg}");
    crate::assert_names(&msg, parts);
}

#[test]
fn malformed_xml_names_file_and_position() {
    let text = fixture("straight_2018a.xml");
    let cut = &text[..text.len() / 2];
    let err = read_text(cut);
    assert_names_bad_xml(&err, &["malformed XML"]);
    // A mismatched closing tag is reported where it is.
    let at = text.find("</x>").unwrap();
    let line = text[..at].lines().count() as u64;
    let err = read_text(&text.replacen("</x>", "</y>", 1));
    assert_names_bad_xml(&err, &["malformed XML"]);
    assert!(
        matches!(err, DataError::Xml { line: l, .. } if l == line),
        "{err} (expected line {line})"
    );
}

#[test]
fn missing_state_field_names_the_element_and_line() {
    let text = fixture("straight_2018a.xml");
    // Drop the velocity of the first state of vehicle 10.
    let start = text.find("<velocity>").unwrap();
    let end = text[start..].find("</velocity>").unwrap() + start + "</velocity>".len();
    let line = text[..start].lines().count() as u64;
    let err = read_text(&format!("{}{}", &text[..start], &text[end..]));
    assert_names_bad_xml(&err, &["<state>", "missing `<velocity>`"]);
    assert!(
        matches!(err, DataError::Xml { line: l, .. } if l < line && l + 20 > line),
        "{err}"
    );
}

#[test]
fn time_going_backwards_is_an_error() {
    let text = fixture("straight_2018a.xml");
    let bad = text.replacen("<exact>0.3</exact>", "<exact>0.1</exact>", 1);
    let err = read_text(&bad);
    assert_names_bad_xml(
        &err,
        &["<state>", "goes backwards or repeats", "obstacle 10"],
    );
}

#[test]
fn interval_values_and_unknown_versions_are_errors() {
    let text = fixture("straight_2020a.xml");
    let bad = text.replacen(
        "<velocity>\n          <exact>10.000000</exact>",
        "<velocity>\n          <intervalStart>9</intervalStart><intervalEnd>11</intervalEnd>",
        1,
    );
    assert_ne!(bad, text);
    assert_names_bad_xml(
        &read_text(&bad),
        &["<velocity>", "interval values are not supported"],
    );
    let bad = text.replacen(
        "commonRoadVersion=\"2020a\"",
        "commonRoadVersion=\"1999z\"",
        1,
    );
    assert_names_bad_xml(
        &read_text(&bad),
        &["<commonRoad>", "unknown commonRoadVersion `1999z`"],
    );
    let bad = text.replacen("<exact>3</exact>", "<exact>3.5</exact>", 1);
    assert_names_bad_xml(&read_text(&bad), &["<time>", "not an integer time step"]);
    let bad = text.replacen("<exact>3</exact>", "<exact>1e18</exact>", 1);
    assert_names_bad_xml(&read_text(&bad), &["<time>", "outside 0..="]);
    let bad = text.replacen("timeStepSize=\"0.1\"", "timeStepSize=\"1e-300\"", 1);
    assert_names_bad_xml(&read_text(&bad), &["<commonRoad>", "timeStepSize"]);
}

#[test]
fn a_file_without_lanelets_is_an_error() {
    let err =
        read_text("<commonRoad commonRoadVersion=\"2020a\" timeStepSize=\"0.1\"></commonRoad>");
    assert_names_bad_xml(&err, &["<commonRoad>", "no `<lanelet>`"]);
    let _ = Path::new("");
}

/// The straight fixture with vehicle `id`'s positions after `after_s` moved `dx_m` along the
/// world x axis (its future perturbed, its past untouched).
fn perturbed_after(text: &str, id: i64, after_s: f64, dx_m: f64) -> String {
    let open = format!("<obstacle id=\"{id}\">");
    let start = text.find(&open).unwrap();
    let end = text[start..].find("</obstacle>").unwrap() + start;
    let block: Vec<String> = text[start..end]
        .split("<state>")
        .map(|chunk| {
            let Some(tpos) = chunk.find("<time>") else {
                return chunk.to_owned();
            };
            let e0 = chunk[tpos..].find("<exact>").unwrap() + tpos + "<exact>".len();
            let e1 = chunk[e0..].find("</exact>").unwrap() + e0;
            let t: f64 = chunk[e0..e1].parse().unwrap();
            if t <= after_s + 1e-9 {
                return chunk.to_owned();
            }
            let x0 = chunk.find("<x>").unwrap() + 3;
            let x1 = chunk.find("</x>").unwrap();
            let x: f64 = chunk[x0..x1].parse().unwrap();
            format!("{}{:.6}{}", &chunk[..x0], x + dx_m, &chunk[x1..])
        })
        .collect();
    format!(
        "{}{}{}",
        &text[..start],
        block.join("<state>"),
        &text[end..]
    )
}

/// No history feature depends on a position after t0: perturbing the future of both vehicles
/// after t = 1.0 s changes no history array of the windows with t0 <= 1.0 s in causal mode
/// (the default), while it does with whole-track smoothing (so the check can fail).
#[test]
fn perturbing_the_future_leaves_every_history_array_unchanged() {
    use trajrisk_data::cache::SampleCache;
    use trajrisk_data::config::SmoothingMode;
    use trajrisk_data::prepare::{Format, NoProgress, prepare};

    let text = fixture("straight_2018a.xml");
    let bad = perturbed_after(&perturbed_after(&text, 10, 1.0, 3.0), 11, 1.0, -2.0);
    assert_ne!(bad, text);
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.xml"), dir.path().join("b.xml"));
    std::fs::write(&a, &text).unwrap();
    std::fs::write(&b, &bad).unwrap();
    for mode in [SmoothingMode::Causal, SmoothingMode::WholeTrack] {
        let mut config = crate::short_protocol();
        config.future_s = 1.0;
        config.smoothing.mode = mode;
        let caches: Vec<SampleCache> = [&a, &b]
            .iter()
            .enumerate()
            .map(|(k, input)| {
                let out = dir.path().join(format!("cache-{mode:?}-{k}"));
                prepare(
                    Format::Commonroad,
                    &[(*input).clone()],
                    &out,
                    &config,
                    &NoProgress,
                )
                .unwrap();
                SampleCache::open(&out).unwrap()
            })
            .collect();
        let (ca, cb) = (&caches[0], &caches[1]);
        // t0 = 0.4 .. 1.0 s for 2 vehicles; every history ends at or before 1.0 s.
        assert_eq!(ca.len(), 8);
        assert_eq!(ca.t0_frame().unwrap(), cb.t0_frame().unwrap());
        assert!(ca.t0_frame().unwrap().iter().all(|&f| f <= 10));
        let same = ca.ov_hist().unwrap() == cb.ov_hist().unwrap()
            && ca.sv_hist().unwrap() == cb.sv_hist().unwrap()
            && ca.sv_mask().unwrap() == cb.sv_mask().unwrap()
            && ca.sv_hist_valid().unwrap() == cb.sv_hist_valid().unwrap()
            && ca.sv_id().unwrap() == cb.sv_id().unwrap();
        match mode {
            SmoothingMode::Causal => assert!(same, "a history array changed in causal mode"),
            SmoothingMode::WholeTrack => {
                assert!(!same, "whole-track smoothing should see the future")
            }
        }
        // The futures do change.
        assert_ne!(ca.fut().unwrap(), cb.fut().unwrap());
    }
}
