//! Integrity of the artefacts trajrisk writes and reads back (sample caches, run directories):
//! a fast checksum of every file, recorded when the artefact is written and checked when it is
//! opened, so bit rot or a partial copy is an error naming the file instead of garbage results;
//! and safetensors headers in a canonical key order, so equal content gives equal bytes.
//!
//! The checksum is xxh3-128 (`xxhash-rust`): not cryptographic (it detects accidents, not
//! tampering; the manifest's SHA-256 of the inputs is for provenance), but about as fast as
//! reading memory, so checking a cache on every open costs little next to using it.

use std::io::Read;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

/// Name of the checksum algorithm, as recorded.
pub const CHECKSUM_ALGORITHM: &str = "xxh3-128";

/// A file of an artefact, identified by size and checksum.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FileChecksum {
    /// File name inside the artefact's directory.
    pub name: String,
    /// Size, bytes.
    pub bytes: u64,
    /// xxh3-128 of the whole content, 32 lowercase hex digits.
    pub xxh3_128: String,
}

/// What is wrong with a file of an artefact.
#[derive(Debug, thiserror::Error)]
pub enum IntegrityError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file has another size than when it was written.
    #[error(
        "{path}: {actual} bytes, but {recorded_in} recorded {expected} when it was written (cut short or extended since; a partial copy?)"
    )]
    Size {
        path: PathBuf,
        recorded_in: String,
        expected: u64,
        actual: u64,
    },
    /// The file's content changed since it was written.
    #[error(
        "{path}: content changed since it was written ({CHECKSUM_ALGORITHM} {actual}, {recorded_in} recorded {expected}): bit rot or a bad copy; write it again"
    )]
    Checksum {
        path: PathBuf,
        recorded_in: String,
        expected: String,
        actual: String,
    },
    /// A file the record lists is missing, or one the artefact needs is not listed.
    #[error("{path}: {message}")]
    Record { path: PathBuf, message: String },
}

/// The xxh3-128 of `bytes`, as recorded.
pub fn checksum(bytes: &[u8]) -> String {
    format!("{:032x}", xxhash_rust::xxh3::xxh3_128(bytes))
}

impl FileChecksum {
    /// The record of `bytes` under `name`.
    pub fn of_bytes(name: &str, bytes: &[u8]) -> Self {
        Self {
            name: name.to_owned(),
            bytes: bytes.len() as u64,
            xxh3_128: checksum(bytes),
        }
    }

    /// The record of file `name` in `dir`, read in chunks (the file may be large).
    pub fn of_file(dir: &Path, name: &str) -> Result<Self, IntegrityError> {
        let path = dir.join(name);
        let io = |source| IntegrityError::Io {
            path: path.clone(),
            source,
        };
        let mut file = std::fs::File::open(&path).map_err(io)?;
        let mut hasher = xxhash_rust::xxh3::Xxh3::new();
        let mut buf = vec![0u8; 1 << 20];
        let mut bytes = 0u64;
        loop {
            let n = file.read(&mut buf).map_err(io)?;
            if n == 0 {
                break;
            }
            hasher.update(&buf[..n]);
            bytes += n as u64;
        }
        Ok(Self {
            name: name.to_owned(),
            bytes,
            xxh3_128: format!("{:032x}", hasher.digest128()),
        })
    }

    /// Checks that the file at `path` has the recorded size (cheap, before reading it).
    pub fn check_size(&self, path: &Path, recorded_in: &Path) -> Result<(), IntegrityError> {
        let actual = std::fs::metadata(path)
            .map_err(|source| IntegrityError::Io {
                path: path.to_owned(),
                source,
            })?
            .len();
        if actual != self.bytes {
            return Err(IntegrityError::Size {
                path: path.to_owned(),
                recorded_in: recorded_in.display().to_string(),
                expected: self.bytes,
                actual,
            });
        }
        Ok(())
    }

    /// Checks `bytes`, the content of the file at `path`, against the record.
    pub fn verify_bytes(
        &self,
        path: &Path,
        recorded_in: &Path,
        bytes: &[u8],
    ) -> Result<(), IntegrityError> {
        if bytes.len() as u64 != self.bytes {
            return Err(IntegrityError::Size {
                path: path.to_owned(),
                recorded_in: recorded_in.display().to_string(),
                expected: self.bytes,
                actual: bytes.len() as u64,
            });
        }
        let actual = checksum(bytes);
        if actual != self.xxh3_128 {
            return Err(IntegrityError::Checksum {
                path: path.to_owned(),
                recorded_in: recorded_in.display().to_string(),
                expected: self.xxh3_128.clone(),
                actual,
            });
        }
        Ok(())
    }

    /// Checks the file `self.name` in `dir` against the record (reading it in chunks).
    pub fn verify_file(&self, dir: &Path, recorded_in: &Path) -> Result<(), IntegrityError> {
        let path = dir.join(&self.name);
        self.check_size(&path, recorded_in)?;
        let now = Self::of_file(dir, &self.name)?;
        if now.bytes != self.bytes {
            return Err(IntegrityError::Size {
                path,
                recorded_in: recorded_in.display().to_string(),
                expected: self.bytes,
                actual: now.bytes,
            });
        }
        if now.xxh3_128 != self.xxh3_128 {
            return Err(IntegrityError::Checksum {
                path,
                recorded_in: recorded_in.display().to_string(),
                expected: self.xxh3_128.clone(),
                actual: now.xxh3_128,
            });
        }
        Ok(())
    }
}

/// Finds the record of `name` in `records`, or says that it is missing from `recorded_in`.
pub fn find<'a>(
    records: &'a [FileChecksum],
    name: &str,
    recorded_in: &Path,
) -> Result<&'a FileChecksum, IntegrityError> {
    records
        .iter()
        .find(|r| r.name == name)
        .ok_or_else(|| IntegrityError::Record {
            path: recorded_in.to_owned(),
            message: format!("no checksum recorded for `{name}`"),
        })
}

/// The header of a safetensors file rewritten with its JSON keys sorted, padded with spaces to
/// the original length (so every data offset stays valid). The `safetensors` crate writes the
/// `__metadata__` map in `HashMap` order, which changes from run to run; this makes equal
/// content give equal bytes. `None` when the header is not JSON (then the file is left as is).
fn canonical_header(header: &[u8]) -> Option<Vec<u8>> {
    // serde_json's map is a BTreeMap (no `preserve_order`), so this sorts every object's keys.
    let value: serde_json::Value = serde_json::from_slice(header).ok()?;
    let mut out = serde_json::to_vec(&value).ok()?;
    if out.len() > header.len() {
        return None;
    }
    out.resize(header.len(), b' ');
    Some(out)
}

/// Puts the header of the safetensors file in `bytes` into canonical key order, in place.
pub fn canonicalize_safetensors(bytes: &mut [u8]) {
    let Some(len) = bytes
        .get(..8)
        .and_then(|b| <[u8; 8]>::try_from(b).ok())
        .map(u64::from_le_bytes)
        .and_then(|n| usize::try_from(n).ok())
    else {
        return;
    };
    if let Some(header) = bytes.get_mut(8..8usize.saturating_add(len))
        && let Some(canon) = canonical_header(header)
    {
        header.copy_from_slice(&canon);
    }
}

/// Puts the header of the safetensors file at `path` into canonical key order, in place (the
/// data section, which may be large, is not touched).
pub fn canonicalize_safetensors_file(path: &Path) -> std::io::Result<()> {
    use std::io::{Seek, SeekFrom, Write};
    let mut file = std::fs::OpenOptions::new()
        .read(true)
        .write(true)
        .open(path)?;
    let mut len = [0u8; 8];
    file.read_exact(&mut len)?;
    let len = usize::try_from(u64::from_le_bytes(len)).map_err(std::io::Error::other)?;
    let mut header = vec![0u8; len];
    file.read_exact(&mut header)?;
    if let Some(canon) = canonical_header(&header) {
        file.seek(SeekFrom::Start(8))?;
        file.write_all(&canon)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checksum_of_file_equals_checksum_of_bytes_and_detects_one_flipped_bit() {
        let dir = tempfile::tempdir().unwrap();
        // Larger than the 1 MiB read buffer, so the streaming path is exercised.
        let bytes: Vec<u8> = (0..3_000_000u32).map(|i| (i * 7 % 251) as u8).collect();
        std::fs::write(dir.path().join("f"), &bytes).unwrap();
        let rec = FileChecksum::of_file(dir.path(), "f").unwrap();
        assert_eq!(rec, FileChecksum::of_bytes("f", &bytes));
        let manifest = dir.path().join("manifest.json");
        rec.verify_file(dir.path(), &manifest).unwrap();
        let mut flipped = bytes.clone();
        flipped[1_234_567] ^= 0x10;
        std::fs::write(dir.path().join("f"), &flipped).unwrap();
        let err = rec.verify_file(dir.path(), &manifest).unwrap_err();
        assert!(matches!(err, IntegrityError::Checksum { .. }), "{err}");
        std::fs::write(dir.path().join("f"), &bytes[..100]).unwrap();
        let err = rec
            .verify_file(dir.path(), &manifest)
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("100 bytes") && err.contains("3000000"),
            "{err}"
        );
    }

    #[test]
    fn canonical_header_sorts_keys_and_keeps_the_length() {
        let a = br#"{"b":"1","a":{"y":2,"x":[1,2]}}    "#;
        let b = br#"{"a":{"x":[1,2],"y":2},"b":"1"}    "#;
        assert_eq!(canonical_header(a), canonical_header(b));
        assert_eq!(canonical_header(a).unwrap().len(), a.len());
        assert_eq!(canonical_header(b"not json"), None);
    }
}
