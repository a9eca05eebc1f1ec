//! The scene finder on hand-built traffic.

use trajrisk_core::{RecordedTrack, Recording, VehicleSize, VehicleState};
use trajrisk_data::DataConfig;
use trajrisk_data::events::{EventConfig, EventKind, find_events};

use crate::two_lane_recording;

/// A 25 Hz track from frame 0 with x(f), lane(f), at constant speed `v`.
fn track(id: i64, frames: usize, v: f64, x0: f64, lane: impl Fn(usize) -> i16) -> RecordedTrack {
    RecordedTrack {
        track_id: id,
        carriageway: 0,
        first_frame: 0,
        size: VehicleSize::default(),
        states: (0..frames)
            .map(|f| VehicleState {
                x_m: x0 + v * f as f64 / 25.0,
                y_m: 2.0 + 4.0 * f64::from(1 - lane(f)),
                vx_mps: v,
                ..VehicleState::default()
            })
            .collect(),
        lane: (0..frames).map(lane).collect(),
    }
}

/// [`two_lane_recording`] 9 of `tracks`.
fn recording(tracks: Vec<RecordedTrack>) -> Recording {
    two_lane_recording(9, tracks)
}

#[test]
fn finds_a_cut_in_and_places_t0_before_it() {
    // Ego in lane 1 at 30 m/s; vehicle 2 in lane 0, 40 m ahead at 29 m/s, moves into lane 1 at
    // frame 400 (16 s), 24 m ahead (18.8 m bumper to bumper).
    let ego = track(1, 600, 30.0, 0.0, |_| 1);
    let cutter = track(2, 600, 29.0, 40.0, |f| if f < 400 { 0 } else { 1 });
    let rec = recording(vec![ego, cutter]);
    let proto = DataConfig::default().protocol(25.0).unwrap();
    let found = find_events(&rec, &proto, EventKind::CutIn, &EventConfig::default());
    assert_eq!(found.len(), 1, "{found:?}");
    let s = &found[0];
    assert_eq!((s.recording, s.ego_id, s.other_id), (9, 1, 2));
    assert_eq!(s.frame, 400 - 50, "t0 is lead_s = 2 s before the cut-in");
    assert!((s.gap_m - 18.79).abs() < 1e-9, "{}", s.gap_m);
    // The same traffic is not car-following: the leader changes within every window.
    let follow = find_events(
        &rec,
        &proto,
        EventKind::CarFollowing,
        &EventConfig::default(),
    );
    assert!(follow.iter().all(|s| s.frame + 125 < 400), "{follow:?}");
}

#[test]
fn finds_car_following_only_at_similar_speed() {
    let ego = track(1, 400, 30.0, 0.0, |_| 1);
    let leader = track(2, 400, 30.2, 30.0, |_| 1);
    let rec = recording(vec![ego, leader]);
    let proto = DataConfig::default().protocol(25.0).unwrap();
    let found = find_events(
        &rec,
        &proto,
        EventKind::CarFollowing,
        &EventConfig::default(),
    );
    assert_eq!(found.len(), 1);
    assert_eq!(
        (found[0].ego_id, found[0].other_id, found[0].frame),
        (1, 2, 75)
    );
    assert!((found[0].dv_mps + 0.2).abs() < 1e-9);

    let fast = track(2, 400, 35.0, 30.0, |_| 1);
    let rec = recording(vec![track(1, 400, 30.0, 0.0, |_| 1), fast]);
    assert!(
        find_events(
            &rec,
            &proto,
            EventKind::CarFollowing,
            &EventConfig::default()
        )
        .is_empty()
    );
}

#[test]
fn local_context_and_its_errors() {
    use trajrisk_data::context::{ContextError, local_context, target_samples};
    use trajrisk_data::samples::FrameIndex;
    let mut late = track(3, 100, 30.0, 60.0, |_| 0);
    late.first_frame = 200;
    let far = track(4, 400, 30.0, 500.0, |_| 1);
    let rec = recording(vec![
        track(1, 400, 30.0, 0.0, |_| 1),
        track(2, 400, 30.0, 30.0, |_| 1),
        late,
        far,
    ]);
    let index = FrameIndex::new(&rec);
    // Vehicle 4 is the second vehicle ahead: in the ego's slots although 500 m away.
    let ctx = local_context(&rec, &index, 1, 100, 100.0).unwrap();
    assert_eq!((ctx.ego, ctx.others.clone()), (0, vec![1, 3]));
    // At frame 250 vehicle 3 has entered, 180 m behind in the left lane: slot lb.
    let ctx = local_context(&rec, &index, 1, 250, 100.0).unwrap();
    assert_eq!(ctx.others, vec![1, 3, 2]);
    assert_eq!(ctx.slots, vec![Some("ef"), Some("eff"), Some("lb")]);

    assert_eq!(
        local_context(&rec, &index, 1, 5000, 100.0),
        Err(ContextError::FrameOutside {
            recording: 9,
            frame: 5000,
            first: 0,
            last: 399
        })
    );
    assert!(matches!(
        local_context(&rec, &index, 77, 100, 100.0),
        Err(ContextError::UnknownVehicle { ego_id: 77, .. })
    ));
    let err = local_context(&rec, &index, 3, 100, 100.0).unwrap_err();
    assert!(err.to_string().contains("frames 200..=299"), "{err}");

    // Vehicle 3 entered at frame 200: no full 3 s history at frame 250.
    let proto = DataConfig::default().protocol(25.0).unwrap();
    let (buf, has) = target_samples(&rec, &index, &proto, &[1, 2, 3], 250);
    assert_eq!(has, vec![true, false, true]);
    assert_eq!(buf.len(), 2);
}
