//! The on-disk sample cache: a directory with `samples.safetensors` (the arrays, little-endian,
//! memory-mappable, loadable with Python's `safetensors` package as it is) and `manifest.json`
//! (resolved configuration, counts, input files with sizes and SHA-256 hashes, and the size and
//! xxh3-128 checksum of `samples.safetensors`, checked on every open; see [`crate::artefact`]).
//!
//! Tensors, for N samples, H history points, F future points, 11 SV slots
//! (order [`crate::neighbours::SLOTS`]):
//!
//! | name | dtype | shape | content |
//! |---|---|---|---|
//! | `ov_hist` | F32 | [N, H, 6] | OV (x, y, vx, vy, ax, ay), OV-centred road frame |
//! | `sv_hist` | F32 | [N, 11, H, 12] | SV's six, then SV minus OV; zeros where absent |
//! | `sv_mask` | F32 | [N, 11] | 1 where the slot is occupied at t0 |
//! | `sv_hist_valid` | F32 | [N, 11, H] | 1 where the SV was observed at that step |
//! | `sv_id` | I32 | [N, 11] | vehicle id in each slot, -1 when empty |
//! | `fut` | F32 | [N, F, 2] | OV future positions (x, y) |
//! | `recording` | I32 | [N] | recording id |
//! | `vehicle_id` | I32 | [N] | OV vehicle id |
//! | `t0_frame` | I32 | [N] | native frame of t0 |
//! | `split` | U8 | [N] | 0 train, 1 val, 2 test |
//! | `manoeuvre` | U8 | [N, 2] | lateral (0 keep, 1 left, 2 right), longitudinal (0 normal, 1 braking), 255 unknown ([`crate::manoeuvre`]); absent from caches written before the labels existed |

use std::borrow::Cow;
use std::collections::HashMap;
use std::path::{Path, PathBuf};

use safetensors::tensor::{Dtype, View};
use serde::{Deserialize, Serialize};
use trajrisk_core::TimeProtocol;

use crate::artefact::{self, FileChecksum};
use crate::error::{DataError, Result};
use crate::samples::{OV_FEATURES, SV_FEATURES, SampleBuffers};
use crate::split::Split;

/// File name of the arrays inside a cache directory.
pub const SAMPLES_FILE: &str = "samples.safetensors";
/// File name of the manifest inside a cache directory.
pub const MANIFEST_FILE: &str = "manifest.json";
/// Identifies the manifest format.
pub const FORMAT: &str = "trajrisk-sample-cache";
/// Version of the cache layout; bumped on any incompatible change (2: checksums of the files).
pub const FORMAT_VERSION: u32 = 2;

#[cfg(target_endian = "big")]
compile_error!("the sample cache is written by reinterpreting native f32/i32 as little-endian");

/// The manifest stored beside the arrays.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// Always [`FORMAT`].
    pub format: String,
    /// Layout version, [`FORMAT_VERSION`].
    pub version: u32,
    /// Program that wrote it.
    pub created_by: String,
    /// Dataset format of the inputs (`highd` or `ngsim`).
    pub dataset: String,
    /// Resolved data configuration.
    pub config: crate::config::DataConfig,
    /// Number of samples.
    pub samples: usize,
    /// History points per sample.
    pub history_len: usize,
    /// Future points per sample.
    pub future_len: usize,
    /// Slot names of the SV axis.
    pub slots: Vec<String>,
    /// OV feature names.
    pub ov_features: Vec<String>,
    /// SV feature names.
    pub sv_features: Vec<String>,
    /// Free-form summary written by `prepare` (counts per split, dropped windows, ...).
    pub summary: serde_json::Value,
    /// Input files.
    pub inputs: Vec<InputFile>,
    /// Size and checksum of each file of the cache besides the manifest, checked on open.
    pub files: Vec<FileChecksum>,
}

impl Manifest {
    /// The time protocol of the cache's samples: its step and its history and future lengths
    /// (what a model trained on it records, and what a model scoring it must have).
    pub fn protocol(&self) -> TimeProtocol {
        TimeProtocol {
            step_s: self.config.step_s,
            history_len: self.history_len,
            future_len: self.future_len,
        }
    }
}

/// One input file, identified by size and hash.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputFile {
    pub path: PathBuf,
    pub bytes: u64,
    pub sha256: String,
}

impl InputFile {
    /// Reads the file's size and SHA-256.
    pub fn hash(path: &Path) -> Result<Self> {
        use sha2::Digest;
        let bytes = std::fs::read(path).map_err(|e| DataError::io(path, e))?;
        let digest = sha2::Sha256::digest(&bytes);
        let sha256 = digest.iter().map(|b| format!("{b:02x}")).collect();
        Ok(Self {
            path: path.to_owned(),
            bytes: bytes.len() as u64,
            sha256,
        })
    }
}

/// A tensor view over one or more chunks, written back to back.
struct Chunked<'a> {
    dtype: Dtype,
    shape: Vec<usize>,
    chunks: Vec<&'a [u8]>,
}

impl View for Chunked<'_> {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        match self.chunks.as_slice() {
            [one] => Cow::Borrowed(one),
            many => Cow::Owned(many.concat()),
        }
    }
    fn data_len(&self) -> usize {
        self.chunks.iter().map(|c| c.len()).sum()
    }
}

/// Writes the cache arrays of `parts` (concatenated in order) to `path`, with a canonical
/// header (the same samples give the same bytes), and returns the file's size and checksum
/// for the manifest.
pub fn write_samples(path: &Path, parts: &[&SampleBuffers]) -> Result<FileChecksum> {
    let n: usize = parts.iter().map(|p| p.len()).sum();
    let (h, f) = parts
        .first()
        .map_or((0, 0), |p| (p.history_len, p.future_len));
    let s = crate::neighbours::N_SLOTS;
    fn chunks<'a, T: bytemuck::Pod>(
        parts: &[&'a SampleBuffers],
        get: impl Fn(&'a SampleBuffers) -> &'a [T],
    ) -> Vec<&'a [u8]> {
        parts.iter().map(|p| bytemuck::cast_slice(get(p))).collect()
    }
    let tensors = vec![
        (
            "ov_hist",
            Dtype::F32,
            vec![n, h, OV_FEATURES.len()],
            chunks(parts, |p| &p.ov_hist),
        ),
        (
            "sv_hist",
            Dtype::F32,
            vec![n, s, h, SV_FEATURES.len()],
            chunks(parts, |p| &p.sv_hist),
        ),
        (
            "sv_mask",
            Dtype::F32,
            vec![n, s],
            chunks(parts, |p| &p.sv_mask),
        ),
        (
            "sv_hist_valid",
            Dtype::F32,
            vec![n, s, h],
            chunks(parts, |p| &p.sv_hist_valid),
        ),
        ("sv_id", Dtype::I32, vec![n, s], chunks(parts, |p| &p.sv_id)),
        ("fut", Dtype::F32, vec![n, f, 2], chunks(parts, |p| &p.fut)),
        (
            "recording",
            Dtype::I32,
            vec![n],
            chunks(parts, |p| &p.recording),
        ),
        (
            "vehicle_id",
            Dtype::I32,
            vec![n],
            chunks(parts, |p| &p.vehicle_id),
        ),
        (
            "t0_frame",
            Dtype::I32,
            vec![n],
            chunks(parts, |p| &p.t0_frame),
        ),
        ("split", Dtype::U8, vec![n], chunks(parts, |p| &p.split)),
        (
            "manoeuvre",
            Dtype::U8,
            vec![n, 2],
            chunks(parts, |p| &p.manoeuvre),
        ),
    ];
    let views = tensors
        .into_iter()
        .map(|(name, dtype, shape, chunks)| {
            (
                name.to_owned(),
                Chunked {
                    dtype,
                    shape,
                    chunks,
                },
            )
        })
        .collect::<Vec<_>>();
    let mut info = HashMap::new();
    info.insert("format".to_owned(), FORMAT.to_owned());
    info.insert("version".to_owned(), FORMAT_VERSION.to_string());
    safetensors::serialize_to_file(views, Some(info), path).map_err(|e| DataError::Cache {
        path: path.to_owned(),
        message: format!("writing safetensors: {e}"),
    })?;
    artefact::canonicalize_safetensors_file(path).map_err(|e| DataError::io(path, e))?;
    let name = path.file_name().map_or_else(
        || SAMPLES_FILE.to_owned(),
        |n| n.to_string_lossy().into_owned(),
    );
    let dir = path.parent().unwrap_or(Path::new("."));
    Ok(FileChecksum::of_file(dir, &name)?)
}

/// A memory-mapped sample cache.
#[derive(Debug)]
pub struct SampleCache {
    dir: PathBuf,
    manifest: Manifest,
    map: memmap2::Mmap,
    tensors: HashMap<String, (Dtype, Vec<usize>, std::ops::Range<usize>)>,
}

impl SampleCache {
    /// Opens a cache directory written by `trajrisk prepare`, checking the manifest and every
    /// tensor's dtype and shape.
    pub fn open(dir: &Path) -> Result<Self> {
        let manifest_path = dir.join(MANIFEST_FILE);
        let text = std::fs::read_to_string(&manifest_path)
            .map_err(|e| DataError::io(&manifest_path, e))?;
        let manifest = parse_manifest(&manifest_path, &text)?;
        let path = dir.join(SAMPLES_FILE);
        let record = artefact::find(&manifest.files, SAMPLES_FILE, &manifest_path)?;
        // The size first: a cut-short copy is named as such before anything is mapped.
        record.check_size(&path, &manifest_path)?;
        let file = std::fs::File::open(&path).map_err(|e| DataError::io(&path, e))?;
        let map = map_readonly(&file).map_err(|e| DataError::io(&path, e))?;
        record.verify_bytes(&path, &manifest_path, &map)?;
        let (header_len, meta) =
            safetensors::SafeTensors::read_metadata(&map).map_err(|e| DataError::Cache {
                path: path.clone(),
                message: format!("not a safetensors file: {e}"),
            })?;
        let base = 8 + header_len;
        let tensors = meta
            .tensors()
            .into_iter()
            .map(|(name, info)| {
                let (b, e) = info.data_offsets;
                (name, (info.dtype, info.shape.clone(), base + b..base + e))
            })
            .collect();
        let cache = Self {
            dir: dir.to_owned(),
            manifest,
            map,
            tensors,
        };
        cache.check_shapes()?;
        cache.check_values()?;
        Ok(cache)
    }

    /// Refuses values no `prepare` writes: a non-finite feature or target, a split code other
    /// than 0, 1, 2 (a cache whose checksum matches can only hold them if it was written by
    /// something else).
    fn check_values(&self) -> Result<()> {
        for name in ["ov_hist", "sv_hist", "sv_mask", "sv_hist_valid", "fut"] {
            if let Some(k) = self.f32s(name)?.iter().position(|v| !v.is_finite()) {
                return Err(self.error(format!(
                    "tensor `{name}`: element {k} is not finite; run `trajrisk prepare` again"
                )));
            }
        }
        if let Some(k) = self.split_codes()?.iter().position(|&c| c > 2) {
            return Err(self.error(format!("tensor `split`: element {k} is not 0, 1 or 2")));
        }
        if let Some(labels) = self.manoeuvre()? {
            let classes = [
                crate::manoeuvre::LATERAL.len(),
                crate::manoeuvre::LONGITUDINAL.len(),
            ];
            if let Some(k) = labels.iter().enumerate().position(|(k, &c)| {
                c != crate::manoeuvre::UNKNOWN && usize::from(c) >= classes[k % 2]
            }) {
                return Err(self.error(format!(
                    "tensor `manoeuvre`: element {k} is {}, not a class or 255",
                    labels[k]
                )));
            }
        }
        Ok(())
    }

    fn check_shapes(&self) -> Result<()> {
        let (n, h, f, s) = (
            self.manifest.samples,
            self.manifest.history_len,
            self.manifest.future_len,
            crate::neighbours::N_SLOTS,
        );
        let expected: [(&str, Dtype, Vec<usize>); 10] = [
            ("ov_hist", Dtype::F32, vec![n, h, OV_FEATURES.len()]),
            ("sv_hist", Dtype::F32, vec![n, s, h, SV_FEATURES.len()]),
            ("sv_mask", Dtype::F32, vec![n, s]),
            ("sv_hist_valid", Dtype::F32, vec![n, s, h]),
            ("sv_id", Dtype::I32, vec![n, s]),
            ("fut", Dtype::F32, vec![n, f, 2]),
            ("recording", Dtype::I32, vec![n]),
            ("vehicle_id", Dtype::I32, vec![n]),
            ("t0_frame", Dtype::I32, vec![n]),
            ("split", Dtype::U8, vec![n]),
        ];
        for (name, dtype, shape) in expected {
            match self.tensors.get(name) {
                Some((d, sh, _)) if *d == dtype && *sh == shape => {}
                Some((d, sh, _)) => {
                    return Err(self.error(format!(
                        "tensor `{name}` is {d:?} {sh:?}, expected {dtype:?} {shape:?}"
                    )));
                }
                None => return Err(self.error(format!("tensor `{name}` is missing"))),
            }
        }
        match self.tensors.get("manoeuvre") {
            Some((d, sh, _)) if *d != Dtype::U8 || *sh != [n, 2] => Err(self.error(format!(
                "tensor `manoeuvre` is {d:?} {sh:?}, expected U8 [{n}, 2]"
            ))),
            _ => Ok(()),
        }
    }

    fn error(&self, message: String) -> DataError {
        DataError::Cache {
            path: self.dir.join(SAMPLES_FILE),
            message,
        }
    }

    fn bytes(&self, name: &str) -> Result<&[u8]> {
        let (_, _, range) = self
            .tensors
            .get(name)
            .ok_or_else(|| self.error(format!("tensor `{name}` is missing")))?;
        self.map
            .get(range.clone())
            .ok_or_else(|| self.error(format!("tensor `{name}` lies beyond the end of the file")))
    }

    fn f32s(&self, name: &str) -> Result<&[f32]> {
        bytemuck::try_cast_slice(self.bytes(name)?)
            .map_err(|e| self.error(format!("tensor `{name}`: {e}")))
    }

    fn i32s(&self, name: &str) -> Result<&[i32]> {
        bytemuck::try_cast_slice(self.bytes(name)?)
            .map_err(|e| self.error(format!("tensor `{name}`: {e}")))
    }

    /// The cache directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }
    /// The manifest.
    pub fn manifest(&self) -> &Manifest {
        &self.manifest
    }
    /// The samples' time protocol (see [`Manifest::protocol`]).
    pub fn protocol(&self) -> TimeProtocol {
        self.manifest.protocol()
    }
    /// Number of samples.
    pub fn len(&self) -> usize {
        self.manifest.samples
    }
    /// True when the cache holds no sample.
    pub fn is_empty(&self) -> bool {
        self.manifest.samples == 0
    }
    /// `ov_hist` [N, H, 6].
    pub fn ov_hist(&self) -> Result<&[f32]> {
        self.f32s("ov_hist")
    }
    /// `sv_hist` [N, 11, H, 12].
    pub fn sv_hist(&self) -> Result<&[f32]> {
        self.f32s("sv_hist")
    }
    /// `sv_mask` [N, 11].
    pub fn sv_mask(&self) -> Result<&[f32]> {
        self.f32s("sv_mask")
    }
    /// `sv_hist_valid` [N, 11, H].
    pub fn sv_hist_valid(&self) -> Result<&[f32]> {
        self.f32s("sv_hist_valid")
    }
    /// `sv_id` [N, 11].
    pub fn sv_id(&self) -> Result<&[i32]> {
        self.i32s("sv_id")
    }
    /// `fut` [N, F, 2].
    pub fn fut(&self) -> Result<&[f32]> {
        self.f32s("fut")
    }
    /// `recording` [N].
    pub fn recording(&self) -> Result<&[i32]> {
        self.i32s("recording")
    }
    /// `vehicle_id` [N].
    pub fn vehicle_id(&self) -> Result<&[i32]> {
        self.i32s("vehicle_id")
    }
    /// `t0_frame` [N].
    pub fn t0_frame(&self) -> Result<&[i32]> {
        self.i32s("t0_frame")
    }
    /// `split` [N] as stored (0 train, 1 val, 2 test).
    pub fn split_codes(&self) -> Result<&[u8]> {
        self.bytes("split")
    }

    /// `manoeuvre` [N, 2] (lateral, longitudinal), or `None` for a cache written before the
    /// labels existed.
    pub fn manoeuvre(&self) -> Result<Option<&[u8]>> {
        if self.tensors.contains_key("manoeuvre") {
            self.bytes("manoeuvre").map(Some)
        } else {
            Ok(None)
        }
    }

    /// Indices of the samples in `split` (all samples for `None`), ascending.
    pub fn indices(&self, split: Option<Split>) -> Result<Vec<usize>> {
        let codes = self.split_codes()?;
        Ok(codes
            .iter()
            .enumerate()
            .filter(|&(_, &c)| split.is_none_or(|s| c == s as u8))
            .map(|(i, _)| i)
            .collect())
    }
}

/// Parses a manifest: its format and version first, so a cache of another version is named as
/// such rather than as a missing field.
fn parse_manifest(path: &Path, text: &str) -> Result<Manifest> {
    let not_manifest = |e: serde_json::Error| DataError::Cache {
        path: path.to_owned(),
        message: format!("not a trajrisk manifest: {e}"),
    };
    #[derive(Deserialize)]
    struct Head {
        format: String,
        version: u32,
    }
    let head: Head = serde_json::from_str(text).map_err(not_manifest)?;
    if head.format != FORMAT || head.version != FORMAT_VERSION {
        return Err(DataError::Cache {
            path: path.to_owned(),
            message: format!(
                "cache format {} v{} is not {FORMAT} v{FORMAT_VERSION}; run `trajrisk prepare` again",
                head.format, head.version
            ),
        });
    }
    let manifest: Manifest = serde_json::from_str(text).map_err(not_manifest)?;
    // Far beyond any dataset (2^31 windows would be terabytes; the sample indices are i32),
    // so no shape arithmetic downstream can overflow.
    let sizes = [
        ("samples", manifest.samples, MAX_SAMPLES),
        ("history_len", manifest.history_len, MAX_SEQUENCE_LEN),
        ("future_len", manifest.future_len, MAX_SEQUENCE_LEN),
    ];
    for (field, v, limit) in sizes {
        if v > limit {
            return Err(DataError::Cache {
                path: path.to_owned(),
                message: format!("`{field}` = {v} is beyond the limit of {limit}"),
            });
        }
    }
    Ok(manifest)
}

/// Largest sample count a manifest may state.
pub const MAX_SAMPLES: usize = i32::MAX as usize;
/// Largest history or future length (points) a manifest may state.
pub const MAX_SEQUENCE_LEN: usize = 1 << 16;

/// Maps a file read-only.
#[allow(unsafe_code)]
fn map_readonly(file: &std::fs::File) -> std::io::Result<memmap2::Mmap> {
    // SAFETY: the cache is written once into a temporary directory and renamed into place;
    // nothing in trajrisk modifies a published cache. A user truncating the file while it is
    // mapped could fault the process, which is the documented caveat of every mmap reader
    // (numpy, safetensors, PyTorch) and accepted here for zero-copy training.
    unsafe { memmap2::Mmap::map(file) }
}
