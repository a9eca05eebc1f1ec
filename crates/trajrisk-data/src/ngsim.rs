//! The NGSIM US-101 / I-80 reader (10 Hz, feet): the classic 18-column whitespace file and the
//! public CSV export (header line, extra columns such as `Location`), detected from the first
//! line. Plain or `.gz`.
//!
//! Quirks converted here, once:
//! - feet to metres;
//! - `Local_Y` is the front of the vehicle along the direction of travel: `x = Local_Y - length/2`;
//! - `Local_X` is the lateral position from the left edge of the section: `y = -Local_X`, so y
//!   increases to the left as everywhere in trajrisk (lane centres are negative);
//! - `Lane_ID` 1 is the leftmost lane: lane index = `Lane_ID - 1`;
//! - recorded `v_Vel`/`v_Acc` are noisy speeds along the path and are not used: positions are
//!   smoothed (first-order Butterworth, zero phase, 1 Hz by default) and velocities and
//!   accelerations derived from them;
//! - the CSV export mixes locations and 15-minute periods whose vehicle and frame numbers
//!   restart: rows are grouped into recordings by `Location` and by the period's time origin
//!   `Global_Time - 100 ms x Frame_ID`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use trajrisk_core::{Carriageway, RecordedTrack, Recording, VehicleSize};

use crate::assemble::{Assembler, states_from_positions};
use crate::error::{DataError, Result};
use crate::filter::Butterworth1;
use crate::highd::ReadStats;
use crate::io::read_maybe_gz;
use crate::table::{Columns, Table, parse_f64, parse_i64};

/// Metres per foot.
pub const M_PER_FT: f64 = 0.3048;
/// NGSIM's sampling rate, Hz.
pub const NGSIM_FRAME_RATE_HZ: f64 = 10.0;

/// The columns of the classic whitespace format, in order.
pub const RAW_COLUMNS: [&str; 18] = [
    "Vehicle_ID",
    "Frame_ID",
    "Total_Frames",
    "Global_Time",
    "Local_X",
    "Local_Y",
    "Global_X",
    "Global_Y",
    "v_Length",
    "v_Width",
    "v_Class",
    "v_Vel",
    "v_Acc",
    "Lane_ID",
    "Preceding",
    "Following",
    "Space_Headway",
    "Time_Headway",
];

/// Finds the trajectory files under `path`: a directory (every `*.txt`, `*.csv` and their
/// `.gz` in it, sorted) or one file.
pub fn discover(path: &Path) -> Result<Vec<PathBuf>> {
    crate::io::discover_files(
        path,
        &[".txt", ".csv"],
        "NGSIM trajectory file (*.txt, *.csv, optionally .gz)",
    )
}

/// One row in metres, before smoothing.
struct RawRow {
    front_m: f64,
    lateral_m: f64,
    length_m: f64,
    width_m: f64,
    lane_index: i16,
}

/// Rows per location, then per period origin (s).
type Groups = BTreeMap<String, BTreeMap<i64, Group>>;

/// Rows of one recording (a location and period) while reading.
struct Group {
    asm: Assembler<RawRow>,
    rows: u64,
}

/// Reads one NGSIM file; the CSV export may hold several recordings. Recording ids are
/// `first_recording_id`, `first_recording_id + 1`, ... in order of (location, period). A file
/// of more than `max_input_bytes` (decompressed) is refused.
pub fn read_file(
    path: &Path,
    first_recording_id: i64,
    smoothing_cutoff_hz: Option<f64>,
    max_input_bytes: u64,
) -> Result<Vec<(Recording, ReadStats)>> {
    let bytes = read_maybe_gz(path, max_input_bytes)?;
    let first_line = bytes
        .split(|&b| b == b'\n')
        .find(|l| !l.iter().all(u8::is_ascii_whitespace))
        .ok_or_else(|| DataError::Empty {
            path: path.to_owned(),
        })?;
    let has_header = first_line.iter().any(u8::is_ascii_alphabetic);
    let mut groups: Groups = BTreeMap::new();
    if has_header {
        read_csv(path, &bytes, &mut groups)?;
    } else {
        read_whitespace(path, &bytes, &mut groups)?;
    }
    if groups.is_empty() {
        return Err(DataError::Empty {
            path: path.to_owned(),
        });
    }
    let filter = smoothing_cutoff_hz.map(|fc| Butterworth1::new(fc, NGSIM_FRAME_RATE_HZ));
    groups
        .into_values()
        .flat_map(BTreeMap::into_values)
        .enumerate()
        .map(|(k, g)| {
            Ok(build_recording(
                first_recording_id + k as i64,
                g,
                filter.as_ref(),
            ))
        })
        .collect()
}

/// One row as the file spells it (feet, NGSIM's names), either layout.
struct FileRow<'a> {
    location: &'a str,
    vehicle_id: i64,
    frame: i64,
    global_time_ms: i64,
    local_x_ft: f64,
    local_y_ft: f64,
    length_ft: f64,
    width_ft: f64,
    lane_id: i64,
}

/// Checks the row at `line` of `path` and adds it to its recording's group.
fn push_row(path: &Path, line: u64, groups: &mut Groups, row: FileRow<'_>) -> Result<()> {
    let FileRow {
        location,
        vehicle_id,
        frame,
        global_time_ms,
        local_x_ft,
        local_y_ft,
        length_ft,
        width_ft,
        lane_id,
    } = row;
    let invalid = |field: &str, message: String| DataError::InvalidValue {
        path: path.to_owned(),
        line,
        field: field.to_owned(),
        message,
    };
    if length_ft <= 0.0 {
        return Err(invalid(
            "v_Length",
            format!("must be positive, got {length_ft}"),
        ));
    }
    if width_ft <= 0.0 {
        return Err(invalid(
            "v_Width",
            format!("must be positive, got {width_ft}"),
        ));
    }
    if !(1..=i64::from(i16::MAX)).contains(&lane_id) {
        return Err(invalid(
            "Lane_ID",
            format!("must be 1 or more, got {lane_id}"),
        ));
    }
    // The period's time origin, rounded to whole seconds against jitter in Global_Time.
    let origin_s = (global_time_ms - 100 * frame).div_euclid(1000);
    if !groups.contains_key(location) {
        groups.insert(location.to_owned(), BTreeMap::new());
    }
    let group = groups
        .get_mut(location)
        .ok_or_else(|| invalid("Location", "internal: group missing".to_owned()))?
        .entry(origin_s)
        .or_insert_with(|| Group {
            asm: Assembler::new(),
            rows: 0,
        });
    group.rows += 1;
    group.asm.push(
        path,
        line,
        "Frame_ID",
        vehicle_id,
        frame,
        RawRow {
            front_m: local_y_ft * M_PER_FT,
            lateral_m: local_x_ft * M_PER_FT,
            length_m: length_ft * M_PER_FT,
            width_m: width_ft * M_PER_FT,
            lane_index: (lane_id - 1) as i16,
        },
    )
}

fn read_whitespace(path: &Path, bytes: &[u8], groups: &mut Groups) -> Result<()> {
    let mut fields: Vec<&[u8]> = Vec::with_capacity(18);
    for (i, line) in bytes.split(|&b| b == b'\n').enumerate() {
        let line_no = i as u64 + 1;
        fields.clear();
        fields.extend(
            line.split(|b| b.is_ascii_whitespace())
                .filter(|f| !f.is_empty()),
        );
        if fields.is_empty() {
            continue;
        }
        if fields.len() < RAW_COLUMNS.len() {
            return Err(DataError::Truncated {
                path: path.to_owned(),
                line: line_no,
                expected: RAW_COLUMNS.len(),
                got: fields.len(),
            });
        }
        let f = |k: usize| parse_f64(path, line_no, RAW_COLUMNS[k], fields[k]);
        let int = |k: usize| parse_i64(path, line_no, RAW_COLUMNS[k], fields[k]);
        // The raw layout's columns: RAW_COLUMNS.
        let row = FileRow {
            location: "",
            vehicle_id: int(0)?,
            frame: int(1)?,
            global_time_ms: int(3)?,
            local_x_ft: f(4)?,
            local_y_ft: f(5)?,
            length_ft: f(8)?,
            width_ft: f(9)?,
            lane_id: int(13)?,
        };
        push_row(path, line_no, groups, row)?;
    }
    Ok(())
}

fn read_csv(path: &Path, bytes: &[u8], groups: &mut Groups) -> Result<()> {
    let mut table = Table::new(path, bytes)?;
    let cols = table.require(&[
        "Vehicle_ID",
        "Frame_ID",
        "Global_Time",
        "Local_X",
        "Local_Y",
        "v_Length",
        "v_Width",
        "Lane_ID",
    ])?;
    let location = table.find("Location").map(|index| Columns {
        names: vec!["Location"],
        index: vec![index],
    });
    table.for_each(|row| {
        let loc = match &location {
            Some(c) => row.text(c, 0)?,
            None => "",
        };
        let file_row = FileRow {
            location: loc,
            vehicle_id: row.i64(&cols, 0)?,
            frame: row.i64(&cols, 1)?,
            global_time_ms: row.i64(&cols, 2)?,
            local_x_ft: row.f64(&cols, 3)?,
            local_y_ft: row.f64(&cols, 4)?,
            length_ft: row.f64(&cols, 5)?,
            width_ft: row.f64(&cols, 6)?,
            lane_id: row.i64(&cols, 7)?,
        };
        push_row(path, row.line, groups, file_row)
    })?;
    Ok(())
}

fn build_recording(
    recording_id: i64,
    group: Group,
    filter: Option<&Butterworth1>,
) -> (Recording, ReadStats) {
    let frame_dt_s = 1.0 / NGSIM_FRAME_RATE_HZ;
    let mut stats = ReadStats {
        rows: group.rows,
        vehicles: group.asm.tracks.len() as u64,
        vehicles_with_gaps: 0,
        ..ReadStats::default()
    };
    let mut tracks = Vec::new();
    let mut lane_sum: BTreeMap<i16, (f64, usize)> = BTreeMap::new();
    for t in &group.asm.tracks {
        let segments = t.segments();
        if segments.len() > 1 {
            stats.vehicles_with_gaps += 1;
        }
        // NGSIM sizes are per row but constant per vehicle; use the first row's.
        let Some(first) = t.rows.first() else {
            continue;
        };
        let size = VehicleSize {
            length_m: first.length_m,
            width_m: first.width_m,
        };
        for seg in segments {
            let rows = &t.rows[seg.clone()];
            let x: Vec<f64> = rows.iter().map(|r| r.front_m - 0.5 * r.length_m).collect();
            let y: Vec<f64> = rows.iter().map(|r| -r.lateral_m).collect();
            for r in rows {
                let e = lane_sum.entry(r.lane_index).or_insert((0.0, 0));
                e.0 += -r.lateral_m;
                e.1 += 1;
            }
            tracks.push(RecordedTrack {
                track_id: t.track_id,
                carriageway: 0,
                first_frame: t.frames[seg.start],
                size,
                states: states_from_positions(x, y, None, filter, frame_dt_s),
                lane: rows.iter().map(|r| r.lane_index).collect(),
            });
        }
    }
    let n_lanes = lane_sum.keys().next_back().map_or(0, |&k| k as usize + 1);
    // Lane centres: the mean lateral position of the rows recorded in each lane (NGSIM has no
    // marking positions); lanes never seen get the neighbour's centre minus a 3.66 m lane.
    let mut centres = vec![f64::NAN; n_lanes];
    for (&k, &(sum, n)) in &lane_sum {
        centres[k as usize] = sum / n as f64;
    }
    for k in 0..n_lanes {
        if centres[k].is_nan() {
            centres[k] = if k == 0 {
                0.0
            } else {
                centres[k - 1] - 12.0 * M_PER_FT
            };
        }
    }
    let recording = Recording {
        recording_id,
        frame_rate_hz: NGSIM_FRAME_RATE_HZ,
        carriageways: vec![Carriageway {
            direction: 0,
            lane_centres_y_m: centres,
            markings_y_m: Vec::new(),
        }],
        tracks,
    };
    (recording, stats)
}
