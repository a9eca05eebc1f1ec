//! Recorded vehicle tracks in the road frame, as every reader produces them.

use serde::{Deserialize, Serialize};

use crate::state::{VehicleSize, VehicleState};

/// One carriageway of a recording: the vehicles driving in one direction.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Carriageway {
    /// Dataset-specific direction code (highD `drivingDirection`; 0 for NGSIM).
    pub direction: u8,
    /// Lane centres in the road frame, index 0 = leftmost lane, m.
    pub lane_centres_y_m: Vec<f64>,
    /// Lane markings in the road frame from left to right, m (empty when the dataset has none).
    pub markings_y_m: Vec<f64>,
}

/// A vehicle's recorded track: one state per native frame, contiguous frames only (readers
/// split a track at gaps). Named apart from `trajrisk_risk::track::Track`, a motion sampled
/// on the risk engine's time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordedTrack {
    /// Dataset id of the vehicle within its recording.
    pub track_id: i64,
    /// Index into [`Recording::carriageways`].
    pub carriageway: usize,
    /// Native frame number of `states[0]`.
    pub first_frame: i64,
    /// Box footprint.
    pub size: VehicleSize,
    /// States of the box centre, one per frame from `first_frame`.
    pub states: Vec<VehicleState>,
    /// Lane index per frame, 0 = leftmost lane of the carriageway.
    pub lane: Vec<i16>,
}

impl RecordedTrack {
    /// Native frame number of the last state.
    pub fn last_frame(&self) -> i64 {
        self.first_frame + self.states.len() as i64 - 1
    }

    /// The state at native frame `frame`, if the track covers it.
    pub fn state_at(&self, frame: i64) -> Option<&VehicleState> {
        let k = usize::try_from(frame - self.first_frame).ok()?;
        self.states.get(k)
    }

    /// The lane index at native frame `frame`, if the track covers it.
    pub fn lane_at(&self, frame: i64) -> Option<i16> {
        let k = usize::try_from(frame - self.first_frame).ok()?;
        self.lane.get(k).copied()
    }
}

/// One recording, converted to the road frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Recording {
    /// Recording id (highD `id`; for NGSIM, assigned by the reader).
    pub recording_id: i64,
    /// Native sampling rate, Hz.
    pub frame_rate_hz: f64,
    /// Carriageways, one per driving direction.
    pub carriageways: Vec<Carriageway>,
    /// All tracks; a track split at gaps appears as several tracks with the same `track_id`.
    pub tracks: Vec<RecordedTrack>,
}
