//! Reading whole files, plain or gzip-compressed (detected by the gzip magic bytes, so a
//! misnamed file still reads).

use std::io::Read;
use std::path::Path;

use crate::error::{DataError, Result};

/// Reads a file into memory, decompressing it when it is gzip.
pub fn read_maybe_gz(path: &Path) -> Result<Vec<u8>> {
    let raw = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
    if raw.starts_with(&[0x1f, 0x8b]) {
        let mut out = Vec::with_capacity(raw.len() * 6);
        flate2::read::MultiGzDecoder::new(raw.as_slice())
            .read_to_end(&mut out)
            .map_err(|e| DataError::io(path, e))?;
        Ok(out)
    } else {
        Ok(raw)
    }
}

/// `path` without a trailing `.gz`, for matching file names of either kind.
pub fn strip_gz(name: &str) -> &str {
    name.strip_suffix(".gz").unwrap_or(name)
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
        assert_eq!(read_maybe_gz(&plain).unwrap(), read_maybe_gz(&gz).unwrap());
    }

    #[test]
    fn missing_file_names_the_path() {
        let err = read_maybe_gz(Path::new("/nonexistent/trajrisk.csv")).unwrap_err();
        assert!(err.to_string().contains("/nonexistent/trajrisk.csv"));
    }
}
