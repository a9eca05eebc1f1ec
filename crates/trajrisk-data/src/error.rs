//! Typed errors of the data pipeline. Every parse error names the file, the line and the field.

use std::path::PathBuf;

/// Errors from reading recordings or the sample cache.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The file could not be opened or read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file holds no data rows.
    #[error("{path}: the file is empty (no data rows)")]
    Empty { path: PathBuf },
    /// The file (decompressed) is larger than the configured limit.
    #[error(
        "{path}: more than {limit_bytes} bytes (decompressed), the limit `[data] max_input_bytes`"
    )]
    InputTooLarge { path: PathBuf, limit_bytes: u64 },
    /// A required column is missing from the header.
    #[error("{path}: line 1: missing column `{column}`")]
    MissingColumn { path: PathBuf, column: String },
    /// A line could not be split into fields (bad quoting, invalid UTF-8, ...).
    #[error("{path}: line {line}: {message}")]
    Malformed {
        path: PathBuf,
        line: u64,
        message: String,
    },
    /// A line has fewer fields than the header (or the format) requires.
    #[error("{path}: line {line}: truncated line: {got} fields, expected {expected}")]
    Truncated {
        path: PathBuf,
        line: u64,
        expected: usize,
        got: usize,
    },
    /// A field is not a number.
    #[error("{path}: line {line}: field `{field}`: `{value}` is not a number")]
    NotNumeric {
        path: PathBuf,
        line: u64,
        field: String,
        value: String,
    },
    /// A field is NaN or infinite.
    #[error("{path}: line {line}: field `{field}`: `{value}` is not finite")]
    NonFinite {
        path: PathBuf,
        line: u64,
        field: String,
        value: String,
    },
    /// A field holds a value outside its valid range.
    #[error("{path}: line {line}: field `{field}`: {message}")]
    InvalidValue {
        path: PathBuf,
        line: u64,
        field: String,
        message: String,
    },
    /// Two rows for the same vehicle and frame.
    #[error(
        "{path}: line {line}: field `{field}`: duplicate row for vehicle {track_id} at frame {frame}"
    )]
    DuplicateRow {
        path: PathBuf,
        line: u64,
        field: String,
        track_id: i64,
        frame: i64,
    },
    /// A vehicle's frames are not increasing.
    #[error(
        "{path}: line {line}: field `{field}`: frame {frame} of vehicle {track_id} goes backwards (previous row had frame {previous})"
    )]
    FrameBackwards {
        path: PathBuf,
        line: u64,
        field: String,
        track_id: i64,
        frame: i64,
        previous: i64,
    },
    /// Metadata disagree with the tracks.
    #[error("{path}: line {line}: field `{field}`: {message}")]
    MetaMismatch {
        path: PathBuf,
        line: u64,
        field: String,
        message: String,
    },
    /// An XML file is malformed or an element is missing, invalid or unsupported.
    #[error("{path}: line {line}, column {column}: element `<{element}>`: {message}")]
    Xml {
        path: PathBuf,
        line: u64,
        column: u64,
        element: String,
        message: String,
    },
    /// A configuration value is unusable.
    #[error("invalid configuration: `{field}`: {message}")]
    Config { field: String, message: String },
    /// The sample cache is malformed or from another version.
    #[error("{path}: {message}")]
    Cache { path: PathBuf, message: String },
    /// A file of the cache changed since it was written (size or checksum).
    #[error(transparent)]
    Integrity(#[from] crate::artefact::IntegrityError),
}

impl DataError {
    /// Wraps an I/O error with the path it concerns.
    pub fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Self::Io {
            path: path.into(),
            source,
        }
    }
}

/// Result alias of the data crate.
pub type Result<T, E = DataError> = std::result::Result<T, E>;
