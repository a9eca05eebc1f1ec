//! The manoeuvre labels of recorded windows agree with what the target then did: a window
//! labelled left ends left of where it started, braking windows slow down.

use trajrisk_data::DataConfig;
use trajrisk_data::prepare::{Format, NoProgress, cut_samples};
use trajrisk_data::read::read_recordings;

use crate::testdata;

#[test]
fn labels_of_the_highd_sample_match_the_future_motion() {
    let config = DataConfig::default();
    let (units, _) = read_recordings(
        Format::Highd,
        &[testdata("highd-sample")],
        &config,
        &NoProgress,
        false,
    )
    .unwrap();
    let refs: Vec<_> = units.iter().map(|u| &u.recording).collect();
    let parts = cut_samples(&refs, &config, &NoProgress).unwrap();
    let (mut counts, mut y_end, mut speed_ratio) = ([[0usize; 2]; 3], [0.0f64; 3], [0.0f64; 2]);
    let mut n = 0;
    for part in &parts {
        let s = &part.samples;
        let (h, f) = (s.history_len, s.future_len);
        for i in 0..s.len() {
            let (lat, lon) = (s.manoeuvre[2 * i], s.manoeuvre[2 * i + 1]);
            assert!(lat < 3 && lon < 2, "sample {i}: labels {lat}, {lon}");
            counts[usize::from(lat)][usize::from(lon)] += 1;
            // Positions relative to the target at t0.
            let last = &s.fut[(i * f + f - 1) * 2..][..2];
            let first_x = f64::from(s.ov_hist[i * h * 6]);
            y_end[usize::from(lat)] += f64::from(last[1]);
            let ratio = (f64::from(last[0]) / 5.0) / (-first_x / 3.0);
            speed_ratio[usize::from(lon)] += ratio;
            n += 1;
        }
    }
    assert!(n > 500, "{n} windows");
    let count = |lat: usize| (counts[lat][0] + counts[lat][1]) as f64;
    assert!(count(1) > 0.0 && count(2) > 0.0, "{counts:?}");
    // Left is +y in the road frame; keep stays within a fraction of a lane.
    assert!(
        y_end[1] / count(1) > 1.0,
        "left ends at {}",
        y_end[1] / count(1)
    );
    assert!(
        y_end[2] / count(2) < -1.0,
        "right ends at {}",
        y_end[2] / count(2)
    );
    assert!(
        (y_end[0] / count(0)).abs() < 0.3,
        "keep ends at {}",
        y_end[0] / count(0)
    );
    let braking: usize = counts.iter().map(|c| c[1]).sum();
    let normal: usize = counts.iter().map(|c| c[0]).sum();
    assert!(speed_ratio[0] / normal as f64 >= 0.8);
    if braking > 0 {
        assert!(speed_ratio[1] / (braking as f64) < 0.8);
    }
    eprintln!("labels (lat x lon): {counts:?}");
}
