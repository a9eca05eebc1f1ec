//! The highD reader: `NN_recordingMeta.csv`, `NN_tracksMeta.csv`, `NN_tracks.csv` (plain or
//! `.gz`), 25 Hz, metres.
//!
//! Quirks converted here, once:
//! - `x, y` are the upper-left corner of the axis-aligned box in image coordinates (y grows
//!   downwards); `width` is the length along x, `height` the width. Positions become box centres.
//! - `drivingDirection` 1 drives towards -x (upper lanes), 2 towards +x (lower lanes). Each
//!   direction gets its own road frame: x in the driving direction, y to the driver's left,
//!   with y = 0 on the outermost (right-hand) lane marking, so lane centres are positive.
//!   Direction 2: `x = cx`, `y = y_right - cy`; direction 1: `x = -cx`, `y = cy - y_right`.
//!   Velocities and accelerations flip with the axes.
//! - Lane indices are counted from the leftmost lane (next to the median) by the box centre's
//!   position between the lane markings of `recordingMeta`; lane centres are the midpoints of
//!   consecutive markings.

use std::path::{Path, PathBuf};

use trajrisk_core::{Carriageway, RecordedTrack, Recording, VehicleSize};

use crate::assemble::{Assembler, states_from_positions};
use crate::error::{DataError, Result};
use crate::filter::Butterworth1;
use crate::io::{read_maybe_gz, strip_gz};
use crate::table::Table;

/// The three files of one highD recording.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HighdFiles {
    /// `NN_recordingMeta.csv[.gz]`
    pub recording_meta: PathBuf,
    /// `NN_tracksMeta.csv[.gz]`
    pub tracks_meta: PathBuf,
    /// `NN_tracks.csv[.gz]`
    pub tracks: PathBuf,
}

impl HighdFiles {
    /// All files, for hashing and reporting.
    pub fn all(&self) -> [&Path; 3] {
        [&self.recording_meta, &self.tracks_meta, &self.tracks]
    }
}

/// Finds the recordings under `path`: a directory (every `NN_tracks.csv[.gz]` in it) or any
/// one file of a recording.
pub fn discover(path: &Path) -> Result<Vec<HighdFiles>> {
    let mut prefixes = Vec::new();
    let dir;
    if path.is_dir() {
        dir = path.to_owned();
        let entries = std::fs::read_dir(path).map_err(|e| DataError::io(path, e))?;
        for entry in entries {
            let entry = entry.map_err(|e| DataError::io(path, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            if let Some(prefix) = strip_gz(&name).strip_suffix("_tracks.csv") {
                prefixes.push(prefix.to_owned());
            }
        }
        prefixes.sort();
        if prefixes.is_empty() {
            return Err(DataError::Cache {
                path: path.to_owned(),
                message: "no highD recording (NN_tracks.csv or NN_tracks.csv.gz) in this directory"
                    .to_owned(),
            });
        }
    } else {
        let name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stem = strip_gz(&name);
        let prefix = ["_tracksMeta.csv", "_recordingMeta.csv", "_tracks.csv"]
            .iter()
            .find_map(|suffix| stem.strip_suffix(suffix))
            .ok_or_else(|| DataError::Cache {
                path: path.to_owned(),
                message: "not a highD file (expected NN_tracks.csv, NN_tracksMeta.csv or NN_recordingMeta.csv, optionally .gz)".to_owned(),
            })?;
        prefixes.push(prefix.to_owned());
        dir = path.parent().map(Path::to_owned).unwrap_or_default();
    }
    prefixes
        .iter()
        .map(|p| {
            Ok(HighdFiles {
                recording_meta: find_file(&dir, &format!("{p}_recordingMeta.csv"))?,
                tracks_meta: find_file(&dir, &format!("{p}_tracksMeta.csv"))?,
                tracks: find_file(&dir, &format!("{p}_tracks.csv"))?,
            })
        })
        .collect()
}

fn find_file(dir: &Path, name: &str) -> Result<PathBuf> {
    let plain = dir.join(name);
    if plain.is_file() {
        return Ok(plain);
    }
    let gz = dir.join(format!("{name}.gz"));
    if gz.is_file() {
        return Ok(gz);
    }
    Err(DataError::io(
        plain,
        std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "file not found (neither plain nor .gz)",
        ),
    ))
}

struct RecordingMeta {
    id: i64,
    frame_rate_hz: f64,
    upper_markings: Vec<f64>,
    lower_markings: Vec<f64>,
}

fn read_recording_meta(path: &Path, max_bytes: u64) -> Result<RecordingMeta> {
    let bytes = read_maybe_gz(path, max_bytes)?;
    let mut table = Table::new(path, &bytes)?;
    let cols = table.require(&["id", "frameRate", "upperLaneMarkings", "lowerLaneMarkings"])?;
    let mut meta = None;
    table.for_each(|row| {
        if meta.is_some() {
            return Err(DataError::InvalidValue {
                path: path.to_owned(),
                line: row.line,
                field: "id".to_owned(),
                message: "a recordingMeta file holds exactly one recording".to_owned(),
            });
        }
        let markings = |k: usize| -> Result<Vec<f64>> {
            let text = row.text(&cols, k)?;
            let mut v = text
                .split(';')
                .filter(|s| !s.trim().is_empty())
                .map(|s| {
                    crate::table::parse_f64(path, row.line, cols.names[k], s.trim().as_bytes())
                })
                .collect::<Result<Vec<_>>>()?;
            v.sort_by(f64::total_cmp);
            Ok(v)
        };
        let frame_rate_hz = row.f64(&cols, 1)?;
        if frame_rate_hz <= 0.0 {
            return Err(DataError::InvalidValue {
                path: path.to_owned(),
                line: row.line,
                field: "frameRate".to_owned(),
                message: format!("must be positive, got {frame_rate_hz}"),
            });
        }
        meta = Some(RecordingMeta {
            id: row.i64(&cols, 0)?,
            frame_rate_hz,
            upper_markings: markings(2)?,
            lower_markings: markings(3)?,
        });
        Ok(())
    })?;
    meta.ok_or_else(|| DataError::Empty {
        path: path.to_owned(),
    })
}

struct TrackMeta {
    line: u64,
    size: VehicleSize,
    initial_frame: i64,
    final_frame: i64,
    num_frames: i64,
    direction: u8,
}

fn read_tracks_meta(
    path: &Path,
    max_bytes: u64,
) -> Result<std::collections::HashMap<i64, TrackMeta>> {
    let bytes = read_maybe_gz(path, max_bytes)?;
    let mut table = Table::new(path, &bytes)?;
    let cols = table.require(&[
        "id",
        "width",
        "height",
        "initialFrame",
        "finalFrame",
        "numFrames",
        "drivingDirection",
    ])?;
    let mut out = std::collections::HashMap::new();
    let rows = table.for_each(|row| {
        let id = row.i64(&cols, 0)?;
        let length_m = row.f64(&cols, 1)?;
        let width_m = row.f64(&cols, 2)?;
        for (k, v) in [(1, length_m), (2, width_m)] {
            if v <= 0.0 {
                return Err(DataError::InvalidValue {
                    path: path.to_owned(),
                    line: row.line,
                    field: cols.names[k].to_owned(),
                    message: format!("vehicle size must be positive, got {v}"),
                });
            }
        }
        let direction = row.i64(&cols, 6)?;
        if direction != 1 && direction != 2 {
            return Err(DataError::InvalidValue {
                path: path.to_owned(),
                line: row.line,
                field: "drivingDirection".to_owned(),
                message: format!("must be 1 or 2, got {direction}"),
            });
        }
        let meta = TrackMeta {
            line: row.line,
            size: VehicleSize { length_m, width_m },
            initial_frame: row.i64(&cols, 3)?,
            final_frame: row.i64(&cols, 4)?,
            num_frames: row.i64(&cols, 5)?,
            direction: direction as u8,
        };
        if out.insert(id, meta).is_some() {
            return Err(DataError::InvalidValue {
                path: path.to_owned(),
                line: row.line,
                field: "id".to_owned(),
                message: format!("vehicle {id} is listed twice"),
            });
        }
        Ok(())
    })?;
    if rows == 0 {
        return Err(DataError::Empty {
            path: path.to_owned(),
        });
    }
    Ok(out)
}

/// One row of `tracks.csv`: box corner and size in image coordinates, derivatives.
struct RawRow {
    x: f64,
    y: f64,
    w: f64,
    h: f64,
    d: [f64; 4],
}

/// What reading one recording found, for the summary.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct ReadStats {
    /// Data rows read.
    pub rows: u64,
    /// Distinct vehicles.
    pub vehicles: u64,
    /// Vehicles whose frames have gaps (their tracks are split at the gaps).
    pub vehicles_with_gaps: u64,
    /// Set-based obstacles (occupancy sets instead of a trajectory), skipped (CommonRoad).
    pub set_based_skipped: u64,
    /// Other obstacles skipped: static ones, shapes other than a rectangle, vehicles driving
    /// against the road's direction (CommonRoad).
    pub other_skipped: u64,
}

/// Reads one highD recording into the road frame. `smoothing_cutoff_hz` smooths positions
/// (and re-derives velocities and accelerations) when set; a file of more than
/// `max_input_bytes` (decompressed) is refused.
pub fn read_recording(
    files: &HighdFiles,
    smoothing_cutoff_hz: Option<f64>,
    max_input_bytes: u64,
) -> Result<(Recording, ReadStats)> {
    let rec_meta = read_recording_meta(&files.recording_meta, max_input_bytes)?;
    let tracks_meta = read_tracks_meta(&files.tracks_meta, max_input_bytes)?;
    let path = files.tracks.as_path();
    let bytes = read_maybe_gz(path, max_input_bytes)?;
    let mut table = Table::new(path, &bytes)?;
    let cols = table.require(&[
        "frame",
        "id",
        "x",
        "y",
        "width",
        "height",
        "xVelocity",
        "yVelocity",
        "xAcceleration",
        "yAcceleration",
    ])?;
    let mut asm = Assembler::new();
    let rows = table.for_each(|row| {
        let frame = row.i64(&cols, 0)?;
        let id = row.i64(&cols, 1)?;
        let mut v = [0.0; 8];
        for (k, slot) in v.iter_mut().enumerate() {
            *slot = row.f64(&cols, k + 2)?;
        }
        for k in [2usize, 3] {
            if v[k] <= 0.0 {
                return Err(DataError::InvalidValue {
                    path: path.to_owned(),
                    line: row.line,
                    field: cols.names[k + 2].to_owned(),
                    message: format!("box size must be positive, got {}", v[k]),
                });
            }
        }
        let raw = RawRow {
            x: v[0],
            y: v[1],
            w: v[2],
            h: v[3],
            d: [v[4], v[5], v[6], v[7]],
        };
        asm.push(path, row.line, "frame", id, frame, raw)
    })?;
    if rows == 0 {
        return Err(DataError::Empty {
            path: path.to_owned(),
        });
    }

    // Carriageway 0: direction 1 (upper lanes); carriageway 1: direction 2 (lower lanes).
    let frames = [
        RoadFrame::new(1, &rec_meta.upper_markings),
        RoadFrame::new(2, &rec_meta.lower_markings),
    ];
    let filter = smoothing_cutoff_hz.map(|fc| Butterworth1::new(fc, rec_meta.frame_rate_hz));
    let frame_dt_s = 1.0 / rec_meta.frame_rate_hz;
    let mut stats = ReadStats {
        rows,
        vehicles: asm.tracks.len() as u64,
        vehicles_with_gaps: 0,
        ..ReadStats::default()
    };
    let mut tracks = Vec::with_capacity(asm.tracks.len());
    for t in &asm.tracks {
        let meta = tracks_meta
            .get(&t.track_id)
            .ok_or_else(|| DataError::MetaMismatch {
                path: files.tracks.clone(),
                line: t.first_line,
                field: "id".to_owned(),
                message: format!(
                    "vehicle {} has tracks but no row in {}",
                    t.track_id,
                    files.tracks_meta.display()
                ),
            })?;
        check_meta(files, t, meta)?;
        let carriageway = usize::from(meta.direction - 1);
        let road = &frames[carriageway];
        if road.markings_y_m.len() < 2 {
            return Err(DataError::MetaMismatch {
                path: files.recording_meta.clone(),
                line: 2,
                field: if meta.direction == 1 {
                    "upperLaneMarkings"
                } else {
                    "lowerLaneMarkings"
                }
                .to_owned(),
                message: format!(
                    "vehicle {} drives in direction {} but that carriageway has fewer than two lane markings",
                    t.track_id, meta.direction
                ),
            });
        }
        let segments = t.segments();
        if segments.len() > 1 {
            stats.vehicles_with_gaps += 1;
        }
        for seg in segments {
            let rows = &t.rows[seg.clone()];
            let (x, y): (Vec<f64>, Vec<f64>) = rows
                .iter()
                .map(|r| road.position(r.x + 0.5 * r.w, r.y + 0.5 * r.h))
                .unzip();
            let recorded: Vec<[f64; 4]> = rows.iter().map(|r| road.derivatives(r.d)).collect();
            let states = states_from_positions(x, y, Some(&recorded), filter.as_ref(), frame_dt_s);
            let lane = states.iter().map(|s| road.lane_index(s.y_m)).collect();
            tracks.push(RecordedTrack {
                track_id: t.track_id,
                carriageway,
                first_frame: t.frames[seg.start],
                size: meta.size,
                states,
                lane,
            });
        }
    }
    for (id, meta) in &tracks_meta {
        if !asm.contains(*id) {
            return Err(DataError::MetaMismatch {
                path: files.tracks_meta.clone(),
                line: meta.line,
                field: "id".to_owned(),
                message: format!(
                    "vehicle {id} is listed but has no rows in {}",
                    files.tracks.display()
                ),
            });
        }
    }
    let recording = Recording {
        recording_id: rec_meta.id,
        frame_rate_hz: rec_meta.frame_rate_hz,
        carriageways: frames.iter().map(RoadFrame::carriageway).collect(),
        tracks,
    };
    Ok((recording, stats))
}

fn check_meta(
    files: &HighdFiles,
    t: &crate::assemble::TrackRows<RawRow>,
    meta: &TrackMeta,
) -> Result<()> {
    let mismatch = |field: &str, message: String| DataError::MetaMismatch {
        path: files.tracks_meta.clone(),
        line: meta.line,
        field: field.to_owned(),
        message,
    };
    let first = t.frames.first().copied().unwrap_or_default();
    let last = t.frames.last().copied().unwrap_or_default();
    if meta.initial_frame != first {
        return Err(mismatch(
            "initialFrame",
            format!(
                "vehicle {}: {} but its first row is frame {first}",
                t.track_id, meta.initial_frame
            ),
        ));
    }
    if meta.final_frame != last {
        return Err(mismatch(
            "finalFrame",
            format!(
                "vehicle {}: {} but its last row is frame {last}",
                t.track_id, meta.final_frame
            ),
        ));
    }
    if meta.num_frames != t.frames.len() as i64 {
        return Err(mismatch(
            "numFrames",
            format!(
                "vehicle {}: {} but it has {} rows",
                t.track_id,
                meta.num_frames,
                t.frames.len()
            ),
        ));
    }
    if let Some(r) = t.rows.first()
        && ((r.w - meta.size.length_m).abs() > 0.05 || (r.h - meta.size.width_m).abs() > 0.05)
    {
        return Err(mismatch(
            "width",
            format!(
                "vehicle {}: size {} x {} but its tracks say {} x {}",
                t.track_id, meta.size.length_m, meta.size.width_m, r.w, r.h
            ),
        ));
    }
    Ok(())
}

/// The road frame of one highD carriageway.
#[derive(Debug, Clone)]
struct RoadFrame {
    direction: u8,
    /// Image y of the right-hand edge marking of this carriageway.
    y_right_img_m: f64,
    /// Markings in road y, from left to right (descending).
    markings_y_m: Vec<f64>,
}

impl RoadFrame {
    fn new(direction: u8, markings_img_m: &[f64]) -> Self {
        // Direction 2 drives towards +x with image y down: its left is up (smaller image y),
        // its right edge the largest marking. Direction 1 is mirrored.
        let y_right_img_m = if direction == 2 {
            markings_img_m.last().copied().unwrap_or(0.0)
        } else {
            markings_img_m.first().copied().unwrap_or(0.0)
        };
        let mut frame = Self {
            direction,
            y_right_img_m,
            markings_y_m: Vec::new(),
        };
        let mut m: Vec<f64> = markings_img_m
            .iter()
            .map(|&y| frame.position(0.0, y).1)
            .collect();
        m.sort_by(|a, b| b.total_cmp(a));
        frame.markings_y_m = m;
        frame
    }

    /// Image box centre to road position.
    fn position(&self, cx_img_m: f64, cy_img_m: f64) -> (f64, f64) {
        if self.direction == 2 {
            (cx_img_m, self.y_right_img_m - cy_img_m)
        } else {
            (-cx_img_m, cy_img_m - self.y_right_img_m)
        }
    }

    /// Image (vx, vy, ax, ay) to road derivatives.
    fn derivatives(&self, d: [f64; 4]) -> [f64; 4] {
        if self.direction == 2 {
            [d[0], -d[1], d[2], -d[3]]
        } else {
            [-d[0], d[1], -d[2], d[3]]
        }
    }

    /// Lane index (0 = leftmost) of a road-frame lateral position; positions outside the
    /// markings belong to the nearest lane.
    fn lane_index(&self, y_m: f64) -> i16 {
        let n_lanes = self.markings_y_m.len().saturating_sub(1);
        let k = self.markings_y_m[1..]
            .iter()
            .position(|&right| y_m >= right)
            .unwrap_or(n_lanes.saturating_sub(1));
        k.min(n_lanes.saturating_sub(1)) as i16
    }

    fn carriageway(&self) -> Carriageway {
        Carriageway {
            direction: self.direction,
            lane_centres_y_m: self
                .markings_y_m
                .windows(2)
                .map(|w| 0.5 * (w[0] + w[1]))
                .collect(),
            markings_y_m: self.markings_y_m.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lower_lanes_keep_x_and_flip_y() {
        // Lower carriageway markings at image y 20, 24, 28: right edge at 28.
        let f = RoadFrame::new(2, &[20.0, 24.0, 28.0]);
        assert_eq!(f.position(100.0, 26.0), (100.0, 2.0));
        assert_eq!(
            f.derivatives([30.0, 0.5, 1.0, -0.2]),
            [30.0, -0.5, 1.0, 0.2]
        );
        assert_eq!(f.markings_y_m, vec![8.0, 4.0, 0.0]);
        // The lane next to the median (image y 20..24) is the leftmost, index 0.
        assert_eq!(f.lane_index(f.position(0.0, 22.0).1), 0);
        assert_eq!(f.lane_index(f.position(0.0, 26.0).1), 1);
        assert_eq!(f.carriageway().lane_centres_y_m, vec![6.0, 2.0]);
    }

    #[test]
    fn upper_lanes_flip_x_and_keep_y() {
        // Upper carriageway markings at image y 8, 12, 16: right edge (for drivers towards -x)
        // at 8, the median side at 16.
        let f = RoadFrame::new(1, &[8.0, 12.0, 16.0]);
        assert_eq!(f.position(100.0, 10.0), (-100.0, 2.0));
        assert_eq!(
            f.derivatives([-30.0, 0.5, -1.0, 0.2]),
            [30.0, 0.5, 1.0, 0.2]
        );
        assert_eq!(f.lane_index(f.position(0.0, 14.0).1), 0);
        assert_eq!(f.lane_index(f.position(0.0, 10.0).1), 1);
        // Outside the markings: nearest lane.
        assert_eq!(f.lane_index(f.position(0.0, 30.0).1), 0);
        assert_eq!(f.lane_index(f.position(0.0, 0.0).1), 1);
    }
}
