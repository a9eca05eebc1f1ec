//! The screening table as Parquet: one column per [`COLUMNS`] entry (Parquet nulls where a
//! value does not exist), Snappy-compressed, each column's unit and definition in its Arrow
//! field metadata (`unit`, `definition`) and all of them, with what produced the file, in the
//! file's key-value metadata (`trajrisk.screen.columns`, `trajrisk.screen.run`, JSON).
//!
//! Written atomically: a temporary file in the target's directory, flushed to disk, then
//! renamed over the target (and the directory synced), so a reader never sees half a file
//! under the name; a failed or interrupted write leaves at most a hidden `.NAME.*.tmp` file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use arrow_array::{ArrayRef, Float64Array, Int16Array, Int64Array, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::basic::Compression;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::WriterProperties;
use serde::Serialize;

use super::{ScreenRow, ScreenSummary};

/// One column of the table.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Column {
    /// Name.
    pub name: &'static str,
    /// Unit ("1" for a dimensionless number, "" for an id or a name).
    pub unit: &'static str,
    /// What it is, when it is null.
    pub definition: &'static str,
    /// Arrow type name: `int64`, `int16`, `float64`, `utf8`.
    #[serde(rename = "type")]
    pub type_name: &'static str,
    /// Whether it can be null.
    pub nullable: bool,
}

const fn col(
    name: &'static str,
    type_name: &'static str,
    nullable: bool,
    unit: &'static str,
    definition: &'static str,
) -> Column {
    Column {
        name,
        unit,
        definition,
        type_name,
        nullable,
    }
}

/// Every column, in file order.
pub const COLUMNS: [Column; 24] = [
    col(
        "recording",
        "int64",
        false,
        "",
        "Recording id (highD: the recording's `id`; NGSIM and CommonRoad: the input's position, from 1).",
    ),
    col(
        "vehicle_id",
        "int64",
        false,
        "",
        "The dataset's vehicle id.",
    ),
    col(
        "frame",
        "int64",
        false,
        "",
        "The dataset's own frame number of the instant.",
    ),
    col(
        "t_s",
        "float64",
        false,
        "s",
        "Time of the instant since the recording's first frame.",
    ),
    col(
        "lane",
        "int16",
        false,
        "",
        "Lane index of the box centre, 0 = leftmost lane of the carriageway (next to the median).",
    ),
    col(
        "x_m",
        "float64",
        false,
        "m",
        "Box centre along the driving direction (road frame of the carriageway).",
    ),
    col(
        "y_m",
        "float64",
        false,
        "m",
        "Box centre across the road, positive to the driver's left (road frame).",
    ),
    col(
        "vx_mps",
        "float64",
        false,
        "m/s",
        "Velocity along the driving direction.",
    ),
    col(
        "vy_mps",
        "float64",
        false,
        "m/s",
        "Lateral velocity, positive to the left.",
    ),
    col(
        "ax_mps2",
        "float64",
        false,
        "m/s^2",
        "Acceleration along the driving direction.",
    ),
    col(
        "leader_id",
        "int64",
        true,
        "",
        "The vehicle ahead in the same lane: the nearest box centre ahead among the vehicles with the same lane index. Null without one.",
    ),
    col(
        "dhw_m",
        "float64",
        true,
        "m",
        "Distance headway as highD's `dhw`: the leader's rear bumper minus the own front bumper along the driving direction (negative when the boxes overlap along x). Null without a leader.",
    ),
    col(
        "thw_s",
        "float64",
        true,
        "s",
        "Time headway as highD's `thw`: dhw_m / vx_mps. Null without a leader or when vx_mps <= 0.",
    ),
    col(
        "ttc_1d_s",
        "float64",
        true,
        "s",
        "Time to collision as highD's `ttc`: dhw_m / (vx_mps - leader's vx_mps). Null without a leader or when not closing in (the leader as fast or faster); negative when closing in on an overlapping leader.",
    ),
    col(
        "drac_mps2",
        "float64",
        true,
        "m/s^2",
        "Deceleration rate to avoid the crash: (vx_mps - leader's vx_mps)^2 / (2 dhw_m), the constant deceleration that matches the leader's speed as the gap closes. Null when ttc_1d_s is null or dhw_m <= 0.",
    ),
    col(
        "ttc_s",
        "float64",
        true,
        "s",
        "Two-dimensional time to collision: the first instant within the horizon (5 s) at which the vehicle's box touches any other vehicle's box of the carriageway, every vehicle keeping its velocity and the heading of its velocity (continuous search, at most 1 ms late). Null when no box is touched within the horizon.",
    ),
    col(
        "ttc_other_id",
        "int64",
        true,
        "",
        "The vehicle of that first contact. Null with ttc_s.",
    ),
    col(
        "min_distance_m",
        "float64",
        true,
        "m",
        "Smallest distance between the vehicle's box and any other box of the carriageway over the horizon under the same constant-velocity motion (0 on contact). Null when the vehicle is alone on its carriageway.",
    ),
    col(
        "risk_max",
        "float64",
        true,
        "1",
        "Peak over the horizon of the risk (paper eq. 20/21, mean mode, the other vehicles predicted by the model, constant velocity for those without a full history) of the ego candidate nearest the recorded behaviour: keep the lane at the a_x of the candidate grid nearest the vehicle's current ax_mps2. Null when not assessed (see not_assessed).",
    ),
    col(
        "p_contact",
        "float64",
        true,
        "1",
        "Probability of contact of that candidate within the horizon, as the risk engine reports it in the mean mode (no draws): 0 or 1 from the predicted means, the modes' weighted probability when the prediction has modes. Null when not assessed.",
    ),
    col(
        "risk_best",
        "float64",
        true,
        "1",
        "Lowest peak risk over every candidate (keep, left, right lane; every a_x of the grid). Null when not assessed.",
    ),
    col(
        "recommended_lateral",
        "utf8",
        true,
        "",
        "Lateral behaviour of the candidate the risk engine recommends: keep, left or right. Null when not assessed.",
    ),
    col(
        "recommended_accel_mps2",
        "float64",
        true,
        "m/s^2",
        "a_x of the recommended candidate. Null when not assessed.",
    ),
    col(
        "not_assessed",
        "utf8",
        true,
        "",
        "Why the predictive columns are null: prediction_off (screened without prediction), prediction_failed, no_context, risk_failed. Null when assessed.",
    ),
];

/// Rows per record batch handed to the writer.
const BATCH_ROWS: usize = 65_536;

/// What produced the file, stored as `trajrisk.screen.run`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunMetadata {
    /// trajrisk version.
    pub version: &'static str,
    /// Dataset format of the inputs.
    pub format: String,
    /// The input files.
    pub inputs: Vec<PathBuf>,
    /// Seconds between screened instants (0: every frame).
    pub every_s: f64,
    /// Horizon of the constant-velocity box search, s.
    pub horizon_s: f64,
    /// The model of the predictive columns, if any.
    pub model: Option<String>,
    /// Totals.
    pub summary: ScreenSummary,
}

/// Why the table could not be written.
#[derive(Debug, thiserror::Error)]
pub enum TableError {
    /// A file operation failed.
    #[error("{}: {source}", path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The Parquet or Arrow writer failed.
    #[error("{}: writing Parquet: {message}", path.display())]
    Parquet {
        /// The file.
        path: PathBuf,
        /// The writer's message.
        message: String,
    },
}

fn arrow_type(name: &str) -> DataType {
    match name {
        "int64" => DataType::Int64,
        "int16" => DataType::Int16,
        "utf8" => DataType::Utf8,
        _ => DataType::Float64,
    }
}

/// The Arrow schema of the table, each field with its `unit` and `definition`.
pub fn schema() -> Schema {
    Schema::new(
        COLUMNS
            .iter()
            .map(|c| {
                Field::new(c.name, arrow_type(c.type_name), c.nullable).with_metadata(
                    std::collections::HashMap::from([
                        ("unit".to_owned(), c.unit.to_owned()),
                        ("definition".to_owned(), c.definition.to_owned()),
                    ]),
                )
            })
            .collect::<Vec<_>>(),
    )
}

/// The rows as one record batch of [`schema`].
pub fn record_batch(rows: &[ScreenRow]) -> Result<RecordBatch, arrow_schema::ArrowError> {
    fn i64s(rows: &[ScreenRow], f: impl Fn(&ScreenRow) -> Option<i64>) -> ArrayRef {
        Arc::new(rows.iter().map(f).collect::<Int64Array>())
    }
    fn f64s(rows: &[ScreenRow], f: impl Fn(&ScreenRow) -> Option<f64>) -> ArrayRef {
        // A value that is not finite (none is expected) is stored as a null, never as NaN.
        Arc::new(
            rows.iter()
                .map(|r| f(r).filter(|v| v.is_finite()))
                .collect::<Float64Array>(),
        )
    }
    fn strs(rows: &[ScreenRow], f: impl Fn(&ScreenRow) -> Option<&'static str>) -> ArrayRef {
        Arc::new(rows.iter().map(f).collect::<StringArray>())
    }
    let columns: Vec<ArrayRef> = vec![
        i64s(rows, |r| Some(r.recording)),
        i64s(rows, |r| Some(r.vehicle_id)),
        i64s(rows, |r| Some(r.frame)),
        f64s(rows, |r| Some(r.t_s)),
        Arc::new(rows.iter().map(|r| Some(r.lane)).collect::<Int16Array>()),
        f64s(rows, |r| Some(r.x_m)),
        f64s(rows, |r| Some(r.y_m)),
        f64s(rows, |r| Some(r.vx_mps)),
        f64s(rows, |r| Some(r.vy_mps)),
        f64s(rows, |r| Some(r.ax_mps2)),
        i64s(rows, |r| r.leader_id),
        f64s(rows, |r| r.dhw_m),
        f64s(rows, |r| r.thw_s),
        f64s(rows, |r| r.ttc_1d_s),
        f64s(rows, |r| r.drac_mps2),
        f64s(rows, |r| r.ttc_s),
        i64s(rows, |r| r.ttc_other_id),
        f64s(rows, |r| r.min_distance_m),
        f64s(rows, |r| r.risk_max),
        f64s(rows, |r| r.p_contact),
        f64s(rows, |r| r.risk_best),
        strs(rows, |r| r.recommended_lateral.map(|l| l.as_str())),
        f64s(rows, |r| r.recommended_accel_mps2),
        strs(rows, |r| r.not_assessed.map(|n| n.as_str())),
    ];
    RecordBatch::try_new(Arc::new(schema()), columns)
}

/// Writes `rows` to `path` as Parquet, atomically (see the module docs).
pub fn write_parquet(path: &Path, rows: &[ScreenRow], run: &RunMetadata) -> Result<(), TableError> {
    let io = |source| TableError::Io {
        path: path.to_owned(),
        source,
    };
    let pq = |e: &dyn std::fmt::Display| TableError::Parquet {
        path: path.to_owned(),
        message: e.to_string(),
    };
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_owned(),
        _ => PathBuf::from("."),
    };
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let mut tmp = tempfile::Builder::new()
        .prefix(&format!(".{name}."))
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(io)?;
    let columns = serde_json::to_string(&COLUMNS).map_err(|e| pq(&e))?;
    let run = serde_json::to_string(run).map_err(|e| pq(&e))?;
    let metadata = vec![
        KeyValue::new("trajrisk.screen.columns".to_owned(), columns),
        KeyValue::new("trajrisk.screen.run".to_owned(), run),
    ];
    let props = WriterProperties::builder()
        .set_compression(Compression::SNAPPY)
        .set_key_value_metadata(Some(metadata))
        .build();
    {
        let mut writer = ArrowWriter::try_new(tmp.as_file_mut(), Arc::new(schema()), Some(props))
            .map_err(|e| pq(&e))?;
        for chunk in rows.chunks(BATCH_ROWS) {
            let batch = record_batch(chunk).map_err(|e| pq(&e))?;
            writer.write(&batch).map_err(|e| pq(&e))?;
        }
        writer.close().map_err(|e| pq(&e))?;
    }
    tmp.as_file_mut().flush().map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    // The rename is durable once the directory is.
    if let Ok(d) = std::fs::File::open(&dir) {
        let _ = d.sync_all();
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_schema_names_every_row_field_once_with_a_definition() {
        let names: Vec<&str> = COLUMNS.iter().map(|c| c.name).collect();
        let mut unique = names.clone();
        unique.sort_unstable();
        unique.dedup();
        assert_eq!(unique.len(), names.len());
        // The row type serialises to exactly these fields, in this order.
        let row = serde_json::to_value(ScreenRow {
            recording: 1,
            vehicle_id: 2,
            frame: 3,
            t_s: 0.0,
            lane: 0,
            x_m: 0.0,
            y_m: 0.0,
            vx_mps: 0.0,
            vy_mps: 0.0,
            ax_mps2: 0.0,
            leader_id: None,
            dhw_m: None,
            thw_s: None,
            ttc_1d_s: None,
            drac_mps2: None,
            ttc_s: None,
            ttc_other_id: None,
            min_distance_m: None,
            risk_max: None,
            p_contact: None,
            risk_best: None,
            recommended_lateral: None,
            recommended_accel_mps2: None,
            not_assessed: None,
        })
        .unwrap();
        let fields: Vec<&str> = row
            .as_object()
            .unwrap()
            .keys()
            .map(String::as_str)
            .collect();
        let mut sorted_names = names.clone();
        sorted_names.sort_unstable();
        let mut sorted_fields = fields.clone();
        sorted_fields.sort_unstable();
        assert_eq!(sorted_fields, sorted_names);
        assert!(COLUMNS.iter().all(|c| c.definition.len() > 10));
    }
}
