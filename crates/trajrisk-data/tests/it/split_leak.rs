//! The default time-block split is leak-free: no window of one split shares a frame with a
//! window of another split of the same recording.

use proptest::prelude::*;
use trajrisk_core::{RecordedTrack, Recording, VehicleSize, VehicleState};
use trajrisk_data::config::{DataConfig, SplitConfig};
use trajrisk_data::prepare::{NoProgress, cut_samples};

use crate::two_lane_recording;

/// A recording of straight constant-speed tracks with the given (first frame, length) each.
fn recording(id: i64, tracks: &[(i64, usize)]) -> Recording {
    two_lane_recording(
        id,
        tracks
            .iter()
            .enumerate()
            .map(|(k, &(first_frame, len))| RecordedTrack {
                track_id: k as i64 + 1,
                carriageway: 0,
                first_frame,
                size: VehicleSize::default(),
                states: (0..len)
                    .map(|i| VehicleState {
                        x_m: k as f64 * 7.0 + i as f64,
                        y_m: 2.0 + 4.0 * (k % 2) as f64,
                        vx_mps: 25.0,
                        ..VehicleState::default()
                    })
                    .collect(),
                lane: vec![(k % 2) as i16; len],
            })
            .collect(),
    )
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 24, rng_seed: proptest::test_runner::RngSeed::Fixed(7), ..ProptestConfig::default() })]

    #[test]
    fn no_frame_is_shared_across_splits(
        seed in 0u64..1000,
        block_s in 10.0f64..40.0,
        tracks in prop::collection::vec((0i64..3000, 200usize..1500), 5..25),
    ) {
        let config = DataConfig {
            split: SplitConfig { seed, block_s: block_s.round(), ..SplitConfig::default() },
            ..DataConfig::default()
        };
        let recs = [recording(1, &tracks), recording(2, &tracks[..tracks.len() / 2])];
        let refs: Vec<&Recording> = recs.iter().collect();
        let cut = cut_samples(&refs, &config, &NoProgress).unwrap();
        let (hist, fut) = (75, 125); // frames at 25 Hz
        for s in &cut {
            let b = &s.samples;
            // Frames covered by each split, per recording.
            let mut covered: [std::collections::BTreeSet<i64>; 3] = Default::default();
            for i in 0..b.len() {
                let t0 = i64::from(b.t0_frame[i]);
                covered[usize::from(b.split[i])].extend(t0 - hist..=t0 + fut);
            }
            for a in 0..3 {
                for c in a + 1..3 {
                    prop_assert!(covered[a].is_disjoint(&covered[c]), "splits {a} and {c} share frames");
                }
            }
        }
    }
}

#[test]
fn denser_training_stride_keeps_evaluation_windows_unchanged() {
    let tracks: Vec<(i64, usize)> = (0..12).map(|k| (k * 137, 900 + 40 * k as usize)).collect();
    let rec = recording(1, &tracks);
    let paper = DataConfig::default();
    let dense = DataConfig {
        train_stride_s: Some(0.2),
        ..DataConfig::default()
    };
    let a = cut_samples(&[&rec], &paper, &NoProgress)
        .unwrap()
        .remove(0)
        .samples;
    let b = cut_samples(&[&rec], &dense, &NoProgress)
        .unwrap()
        .remove(0)
        .samples;
    let eval = |s: &trajrisk_data::samples::SampleBuffers| -> Vec<(i32, i32, u8)> {
        (0..s.len())
            .filter(|&i| s.split[i] != 0)
            .map(|i| (s.vehicle_id[i], s.t0_frame[i], s.split[i]))
            .collect()
    };
    assert_eq!(eval(&a), eval(&b));
    let [ta, _, _] = a.split_counts();
    let [tb, _, _] = b.split_counts();
    assert!(tb > 4 * ta && tb <= 5 * ta, "train windows {ta} -> {tb}");
}
