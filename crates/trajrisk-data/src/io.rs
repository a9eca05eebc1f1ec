//! Reading whole files, plain or gzip-compressed (detected by the gzip magic bytes, so a
//! misnamed file still reads), with a limit on the length of a line.
//!
//! Memory: a file is held whole, decompressed (about its uncompressed size, plus about 100
//! bytes per row once parsed); a line longer than [`MAX_LINE_BYTES`] is refused as soon as it
//! is read, so a file that is one endless line costs that limit, not its size, and a file
//! larger than `[data] max_input_bytes` (default [`DEFAULT_MAX_INPUT_BYTES`]) is refused as
//! soon as that much is read, so a small gzip that expands without bound costs the limit.

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};

use crate::error::{DataError, Result};

/// Longest line any reader accepts, bytes: a highD or NGSIM row is a few hundred bytes, so a
/// longer line is a broken or hostile file (a binary, a missing newline convention).
pub const MAX_LINE_BYTES: usize = 1 << 20;

/// Default of `[data] max_input_bytes`: 4 GiB of decompressed input per file, which a 24 GiB
/// machine holds with its parsed rows (about 100 bytes each) beside it; the largest real
/// recordings (a highD tracks file, an NGSIM export of one location) are well below 1 GiB.
pub const DEFAULT_MAX_INPUT_BYTES: u64 = 4 << 30;

/// Reads a file into memory, decompressing it when it is gzip, refusing more than
/// `max_bytes` (decompressed).
pub fn read_maybe_gz(path: &Path, max_bytes: u64) -> Result<Vec<u8>> {
    let file = std::fs::File::open(path).map_err(|e| DataError::io(path, e))?;
    let mut buffered = BufReader::with_capacity(1 << 16, file);
    let gz = buffered
        .fill_buf()
        .map_err(|e| DataError::io(path, e))?
        .starts_with(&[0x1f, 0x8b]);
    if gz {
        read_limited(
            flate2::read::MultiGzDecoder::new(buffered),
            path,
            MAX_LINE_BYTES,
            max_bytes,
        )
    } else {
        read_limited(buffered, path, MAX_LINE_BYTES, max_bytes)
    }
}

/// Reads `reader` to the end, refusing a line longer than `max_line` bytes and more than
/// `max_bytes` in all (the errors name `path` and the limit, and the line).
pub fn read_limited(
    mut reader: impl Read,
    path: &Path,
    max_line: usize,
    max_bytes: u64,
) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    let mut chunk = vec![0u8; 1 << 16];
    let (mut line_len, mut line_no) = (0usize, 1u64);
    loop {
        let n = match reader.read(&mut chunk) {
            Ok(0) => break,
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => continue,
            Err(e) => return Err(DataError::io(path, e)),
        };
        if out.len() as u64 + n as u64 > max_bytes {
            return Err(DataError::InputTooLarge {
                path: path.to_owned(),
                limit_bytes: max_bytes,
            });
        }
        let mut rest = &chunk[..n];
        loop {
            let (len, newline) = match rest.iter().position(|&b| b == b'\n') {
                Some(k) => (k, true),
                None => (rest.len(), false),
            };
            line_len += len;
            if line_len > max_line {
                return Err(DataError::Malformed {
                    path: path.to_owned(),
                    line: line_no,
                    message: format!(
                        "line longer than {max_line} bytes, the limit (MAX_LINE_BYTES); not a highD or NGSIM file?"
                    ),
                });
            }
            if !newline {
                break;
            }
            line_len = 0;
            line_no += 1;
            rest = &rest[len + 1..];
        }
        out.extend_from_slice(&chunk[..n]);
    }
    Ok(out)
}

/// `path` without a trailing `.gz`, for matching file names of either kind.
pub fn strip_gz(name: &str) -> &str {
    name.strip_suffix(".gz").unwrap_or(name)
}

/// The recording files under `path`: one file as it is, or every file of a directory whose
/// name, without a `.gz`, ends in one of `suffixes` (sorted). An empty directory is an error
/// whose message is `what` (the reader's own words for what it looks for).
pub fn discover_files(path: &Path, suffixes: &[&str], what: &str) -> Result<Vec<PathBuf>> {
    if !path.is_dir() {
        return Ok(vec![path.to_owned()]);
    }
    let mut out = Vec::new();
    for entry in std::fs::read_dir(path).map_err(|e| DataError::io(path, e))? {
        let p = entry.map_err(|e| DataError::io(path, e))?.path();
        let name = p
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let stem = strip_gz(&name);
        if p.is_file() && suffixes.iter().any(|s| stem.ends_with(s)) {
            out.push(p);
        }
    }
    out.sort();
    if out.is_empty() {
        return Err(DataError::Cache {
            path: path.to_owned(),
            message: format!("no {what} in this directory"),
        });
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    #[test]
    fn gz_and_plain_read_the_same() {
        let dir = tempfile::tempdir().unwrap();
        let plain = dir.path().join("a.csv");
        let gz = dir.path().join("a.csv.gz");
        std::fs::write(&plain, b"x,y\n1,2\n").unwrap();
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        enc.write_all(b"x,y\n1,2\n").unwrap();
        std::fs::write(&gz, enc.finish().unwrap()).unwrap();
        assert_eq!(
            read_maybe_gz(&plain, DEFAULT_MAX_INPUT_BYTES).unwrap(),
            read_maybe_gz(&gz, DEFAULT_MAX_INPUT_BYTES).unwrap()
        );
    }

    #[test]
    fn a_2_gb_line_is_refused_after_the_limit_without_reading_it_whole() {
        // A generated stream, nothing written to disk: 2 GiB without a newline after one
        // good line. Refused after MAX_LINE_BYTES, so memory stays at the limit.
        let stream = b"a,b\n".chain(std::io::repeat(b'7').take(2 << 30));
        let err = read_limited(
            stream,
            Path::new("big.csv"),
            MAX_LINE_BYTES,
            DEFAULT_MAX_INPUT_BYTES,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("big.csv: line 2") && err.contains(&MAX_LINE_BYTES.to_string()),
            "{err}"
        );
        // Lines up to the limit pass, across chunk borders.
        let ok = std::io::repeat(b'1')
            .take(100_000)
            .chain(&b"\n"[..])
            .chain(std::io::repeat(b'2').take(100_000));
        assert_eq!(
            read_limited(ok, Path::new("x"), 100_000, DEFAULT_MAX_INPUT_BYTES)
                .unwrap()
                .len(),
            200_001
        );
        let over = std::io::repeat(b'1').take(100_001);
        assert!(read_limited(over, Path::new("x"), 100_000, DEFAULT_MAX_INPUT_BYTES).is_err());
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = read_maybe_gz(
            Path::new("/nonexistent/trajrisk.csv"),
            DEFAULT_MAX_INPUT_BYTES,
        )
        .unwrap_err();
        assert!(err.to_string().contains("/nonexistent/trajrisk.csv"));
    }
}
