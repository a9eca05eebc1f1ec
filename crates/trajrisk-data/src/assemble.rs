//! Grouping rows into per-vehicle tracks, with the checks every format shares: no duplicate
//! (vehicle, frame) rows, frames increasing within a vehicle, tracks split at gaps.

use std::collections::HashMap;
use std::path::Path;

use trajrisk_core::VehicleState;

use crate::error::{DataError, Result};
use crate::filter::{Butterworth1, derivative};

/// The rows of one vehicle, in file order (frames strictly increasing).
pub(crate) struct TrackRows<T> {
    pub track_id: i64,
    pub first_line: u64,
    pub frames: Vec<i64>,
    pub rows: Vec<T>,
}

impl<T> TrackRows<T> {
    /// Index ranges of runs of consecutive frames.
    pub fn segments(&self) -> Vec<std::ops::Range<usize>> {
        let mut out = Vec::new();
        let mut start = 0;
        for i in 1..=self.frames.len() {
            if i == self.frames.len() || self.frames[i] != self.frames[i - 1] + 1 {
                out.push(start..i);
                start = i;
            }
        }
        out
    }
}

/// Most rows one vehicle may have in one recording: 10^6 frames are 11 hours at highD's
/// 25 Hz (a real track is under a minute), so a file beyond it is hostile or broken and is
/// refused with this limit named, before its rows exhaust the memory.
pub const MAX_ROWS_PER_VEHICLE: usize = 1_000_000;

/// Collects rows per vehicle, keeping first-appearance order of vehicles.
pub(crate) struct Assembler<T> {
    by_id: HashMap<i64, usize>,
    pub tracks: Vec<TrackRows<T>>,
    max_rows_per_vehicle: usize,
}

impl<T> Assembler<T> {
    pub fn new() -> Self {
        Self::with_limit(MAX_ROWS_PER_VEHICLE)
    }

    fn with_limit(max_rows_per_vehicle: usize) -> Self {
        Self {
            by_id: HashMap::new(),
            tracks: Vec::new(),
            max_rows_per_vehicle,
        }
    }

    /// True when some row of vehicle `track_id` was pushed (constant time, so checking every
    /// vehicle of a metadata file stays linear).
    pub fn contains(&self, track_id: i64) -> bool {
        self.by_id.contains_key(&track_id)
    }

    /// Adds a row; `frame_field` names the frame column for error messages.
    pub fn push(
        &mut self,
        path: &Path,
        line: u64,
        frame_field: &str,
        track_id: i64,
        frame: i64,
        row: T,
    ) -> Result<()> {
        let next = self.tracks.len();
        let k = *self.by_id.entry(track_id).or_insert(next);
        if k == next {
            self.tracks.push(TrackRows {
                track_id,
                first_line: line,
                frames: Vec::new(),
                rows: Vec::new(),
            });
        }
        let t = &mut self.tracks[k];
        if let Some(&previous) = t.frames.last() {
            if frame == previous {
                return Err(DataError::DuplicateRow {
                    path: path.to_owned(),
                    line,
                    field: frame_field.to_owned(),
                    track_id,
                    frame,
                });
            }
            if frame < previous {
                return Err(DataError::FrameBackwards {
                    path: path.to_owned(),
                    line,
                    field: frame_field.to_owned(),
                    track_id,
                    frame,
                    previous,
                });
            }
        }
        if t.frames.len() >= self.max_rows_per_vehicle {
            return Err(DataError::InvalidValue {
                path: path.to_owned(),
                line,
                field: frame_field.to_owned(),
                message: format!(
                    "vehicle {track_id} has more than {} rows, the limit per vehicle (MAX_ROWS_PER_VEHICLE)",
                    self.max_rows_per_vehicle
                ),
            });
        }
        t.frames.push(frame);
        t.rows.push(row);
        Ok(())
    }
}

/// Builds states from centre positions: with a filter, positions are smoothed zero-phase and
/// velocities and accelerations derived from the smoothed positions; without one, the
/// recorded derivatives (`recorded`) are used when given, else finite differences.
pub(crate) fn states_from_positions(
    x_m: Vec<f64>,
    y_m: Vec<f64>,
    recorded: Option<&[[f64; 4]]>,
    filter: Option<&Butterworth1>,
    frame_dt_s: f64,
) -> Vec<VehicleState> {
    let (mut x_m, mut y_m) = (x_m, y_m);
    let derivs: Vec<[f64; 4]> = match (filter, recorded) {
        (None, Some(rec)) => rec.to_vec(),
        (filter, _) => {
            if let Some(f) = filter {
                f.filtfilt(&mut x_m);
                f.filtfilt(&mut y_m);
            }
            let vx = derivative(&x_m, frame_dt_s);
            let vy = derivative(&y_m, frame_dt_s);
            let ax = derivative(&vx, frame_dt_s);
            let ay = derivative(&vy, frame_dt_s);
            (0..x_m.len())
                .map(|i| [vx[i], vy[i], ax[i], ay[i]])
                .collect()
        }
    };
    x_m.iter()
        .zip(&y_m)
        .zip(&derivs)
        .map(|((&x, &y), d)| VehicleState {
            x_m: x,
            y_m: y,
            vx_mps: d[0],
            vy_mps: d[1],
            ax_mps2: d[2],
            ay_mps2: d[3],
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vehicle_beyond_the_row_limit_is_refused_naming_it() {
        let mut asm = Assembler::with_limit(100);
        let p = Path::new("t.csv");
        for f in 0..100 {
            asm.push(p, f as u64 + 2, "frame", 7, f, ()).unwrap();
        }
        let err = asm
            .push(p, 102, "frame", 7, 100, ())
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("t.csv: line 102") && err.contains("more than 100 rows"),
            "{err}"
        );
        assert!(asm.contains(7) && !asm.contains(8));
    }
}
