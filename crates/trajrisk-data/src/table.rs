//! Header-addressed CSV parsing with errors that name the file, the line and the field.

use std::path::Path;

use crate::error::{DataError, Result};

/// A CSV table in memory whose columns are found by header name (case-insensitive).
pub(crate) struct Table<'a> {
    path: &'a Path,
    reader: csv::Reader<&'a [u8]>,
    headers: Vec<String>,
}

/// Column indices resolved once from the header.
pub(crate) struct Columns {
    pub names: Vec<&'static str>,
    pub index: Vec<usize>,
}

impl<'a> Table<'a> {
    pub fn new(path: &'a Path, bytes: &'a [u8]) -> Result<Self> {
        let mut reader = csv::ReaderBuilder::new()
            .has_headers(true)
            .flexible(true)
            .trim(csv::Trim::All)
            .from_reader(bytes);
        let headers = reader
            .headers()
            .map_err(|e| malformed(path, 1, &e))?
            .iter()
            .map(|h| h.trim_start_matches('\u{feff}').to_owned())
            .collect::<Vec<_>>();
        if headers.iter().all(|h| h.is_empty()) {
            return Err(DataError::Empty {
                path: path.to_owned(),
            });
        }
        Ok(Self {
            path,
            reader,
            headers,
        })
    }

    /// Index of a column, if present.
    pub fn find(&self, name: &str) -> Option<usize> {
        self.headers
            .iter()
            .position(|h| h.eq_ignore_ascii_case(name))
    }

    /// Resolves required columns, failing on the first missing one.
    pub fn require(&self, names: &[&'static str]) -> Result<Columns> {
        let index = names
            .iter()
            .map(|n| {
                self.find(n).ok_or_else(|| DataError::MissingColumn {
                    path: self.path.to_owned(),
                    column: (*n).to_owned(),
                })
            })
            .collect::<Result<Vec<_>>>()?;
        Ok(Columns {
            names: names.to_vec(),
            index,
        })
    }

    /// Visits every data row. Rows shorter than the header are an error.
    pub fn for_each(&mut self, mut visit: impl FnMut(Row<'_>) -> Result<()>) -> Result<u64> {
        let mut record = csv::ByteRecord::new();
        let expected = self.headers.len();
        let mut rows = 0;
        loop {
            match self.reader.read_byte_record(&mut record) {
                Ok(false) => break,
                Ok(true) => {}
                Err(e) => {
                    let line = e.position().map_or(0, |p| p.line());
                    return Err(malformed(self.path, line, &e));
                }
            }
            let line = record.position().map_or(0, |p| p.line());
            if record.len() == 1 && record.get(0).is_some_and(|f| f.is_empty()) {
                continue; // blank line
            }
            if record.len() < expected {
                return Err(DataError::Truncated {
                    path: self.path.to_owned(),
                    line,
                    expected,
                    got: record.len(),
                });
            }
            rows += 1;
            visit(Row {
                path: self.path,
                line,
                fields: &record,
            })?;
        }
        Ok(rows)
    }
}

fn malformed(path: &Path, line: u64, e: &csv::Error) -> DataError {
    DataError::Malformed {
        path: path.to_owned(),
        line,
        message: e.to_string(),
    }
}

/// One data row.
pub(crate) struct Row<'r> {
    pub path: &'r Path,
    pub line: u64,
    fields: &'r csv::ByteRecord,
}

impl Row<'_> {
    fn raw(&self, cols: &Columns, k: usize) -> &[u8] {
        self.fields.get(cols.index[k]).unwrap_or_default()
    }

    /// The k-th required column as text.
    pub fn text(&self, cols: &Columns, k: usize) -> Result<&str> {
        std::str::from_utf8(self.raw(cols, k)).map_err(|_| DataError::InvalidValue {
            path: self.path.to_owned(),
            line: self.line,
            field: cols.names[k].to_owned(),
            message: "not valid UTF-8".to_owned(),
        })
    }

    /// The k-th required column as a finite number.
    pub fn f64(&self, cols: &Columns, k: usize) -> Result<f64> {
        parse_f64(self.path, self.line, cols.names[k], self.raw(cols, k))
    }

    /// The k-th required column as an integer (written as an integer or an integral float).
    pub fn i64(&self, cols: &Columns, k: usize) -> Result<i64> {
        parse_i64(self.path, self.line, cols.names[k], self.raw(cols, k))
    }
}

/// Parses a finite float, naming the field on failure.
pub(crate) fn parse_f64(path: &Path, line: u64, field: &str, raw: &[u8]) -> Result<f64> {
    let text = std::str::from_utf8(raw).unwrap_or("");
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(DataError::NonFinite {
            path: path.to_owned(),
            line,
            field: field.to_owned(),
            value: text.to_owned(),
        }),
        Err(_) => Err(DataError::NotNumeric {
            path: path.to_owned(),
            line,
            field: field.to_owned(),
            value: String::from_utf8_lossy(raw).into_owned(),
        }),
    }
}

/// Parses an integer, accepting integral floats such as `12.0`, naming the field on failure.
pub(crate) fn parse_i64(path: &Path, line: u64, field: &str, raw: &[u8]) -> Result<i64> {
    let text = std::str::from_utf8(raw).unwrap_or("");
    if let Ok(v) = text.parse::<i64>() {
        return Ok(v);
    }
    let v = parse_f64(path, line, field, raw)?;
    if v.fract() == 0.0 && v.abs() < 9.0e15 {
        Ok(v as i64)
    } else {
        Err(DataError::InvalidValue {
            path: path.to_owned(),
            line,
            field: field.to_owned(),
            message: format!("`{text}` is not an integer"),
        })
    }
}
