//! Weights and checkpoints as safetensors, written atomically (temp file, fsync, rename,
//! fsync of the directory).
//!
//! `model.safetensors` holds the parameters under PyTorch `state_dict` names and shapes (F32,
//! little-endian), loadable with `safetensors.torch.load_file` into the reference model of
//! `scripts/reference_model.py`. A checkpoint adds Adam's moments as
//! `adam.exp_avg.<name>` / `adam.exp_avg_sq.<name>` (torch's names) and the training state
//! (epoch, Adam step, shuffling RNG position, early-stopping state) as JSON metadata.

use std::collections::HashMap;
use std::fs::{self, File};
use std::io::Write;
use std::path::Path;

use safetensors::tensor::{Dtype, SafeTensors, TensorView};

use crate::error::ModelError;
use crate::params::TensorSpec;

/// Writes `bytes` to `path` atomically: a reader sees the old file or the new one, never a
/// partial one, even if the process is killed or the machine loses power mid-write.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), ModelError> {
    let tmp = path.with_extension(format!(
        "{}.tmp",
        path.extension().and_then(|e| e.to_str()).unwrap_or("")
    ));
    let written = File::create(&tmp).and_then(|mut file| {
        file.write_all(bytes)?;
        file.sync_all()
    });
    if let Err(e) = written {
        // A full disk: leave the previous file as it was and no half-written temporary.
        let _ = fs::remove_file(&tmp);
        return Err(ModelError::io(&tmp, e));
    }
    fs::rename(&tmp, path).map_err(|e| ModelError::io(path, e))?;
    if let Some(dir) = path.parent() {
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        // Persist the rename itself; opening a directory for fsync is fine on Unix.
        if let Ok(d) = File::open(dir) {
            d.sync_all().map_err(|e| ModelError::io(dir, e))?;
        }
    }
    Ok(())
}

fn to_le_bytes(values: &[f32]) -> Vec<u8> {
    values.iter().flat_map(|v| v.to_le_bytes()).collect()
}

fn st_err(path: &Path, e: impl std::fmt::Display) -> ModelError {
    ModelError::Safetensors {
        path: path.to_owned(),
        message: e.to_string(),
    }
}

/// Flat buffers saved under a name prefix, each laid out by `specs`.
#[derive(Debug, Clone, Copy)]
pub struct NamedBuffer<'a> {
    /// Prefix of every tensor name (`""` for the parameters).
    pub prefix: &'a str,
    /// The flat buffer.
    pub flat: &'a [f32],
}

/// Serialises flat buffers as named tensors plus string metadata, atomically.
pub fn save(
    path: &Path,
    specs: &[TensorSpec],
    buffers: &[NamedBuffer<'_>],
    metadata: HashMap<String, String>,
) -> Result<(), ModelError> {
    write_atomic(path, &serialize(path, specs, buffers, metadata)?)
}

/// Serialises flat buffers as named tensors plus string metadata into safetensors bytes with
/// a canonical header (equal content, equal bytes). `path` is only for error messages.
pub fn serialize(
    path: &Path,
    specs: &[TensorSpec],
    buffers: &[NamedBuffer<'_>],
    metadata: HashMap<String, String>,
) -> Result<Vec<u8>, ModelError> {
    let mut owned: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
    for buf in buffers {
        for spec in specs {
            let data = &buf.flat[spec.offset..spec.offset + spec.len()];
            owned.push((
                format!("{}{}", buf.prefix, spec.name),
                spec.shape.clone(),
                to_le_bytes(data),
            ));
        }
    }
    let mut views = Vec::with_capacity(owned.len());
    for (name, shape, bytes) in &owned {
        views.push((
            name.clone(),
            TensorView::new(Dtype::F32, shape.clone(), bytes).map_err(|e| st_err(path, e))?,
        ));
    }
    let mut bytes =
        safetensors::tensor::serialize(views, Some(metadata)).map_err(|e| st_err(path, e))?;
    trajrisk_data::artefact::canonicalize_safetensors(&mut bytes);
    Ok(bytes)
}

/// A loaded safetensors file.
#[derive(Debug)]
pub struct Loaded {
    bytes: Vec<u8>,
    path: std::path::PathBuf,
}

impl Loaded {
    /// Reads a file.
    pub fn read(path: &Path) -> Result<Self, ModelError> {
        let bytes = fs::read(path).map_err(|e| ModelError::io(path, e))?;
        Self::from_bytes(bytes, path)
    }

    /// Parses bytes already in memory (an embedded file); `path` names them in errors.
    pub fn from_bytes(bytes: Vec<u8>, path: &Path) -> Result<Self, ModelError> {
        SafeTensors::deserialize(&bytes).map_err(|e| st_err(path, e))?;
        Ok(Self {
            bytes,
            path: path.to_owned(),
        })
    }

    /// Refuses tensors that `specs` under `prefixes` do not name (weights of another
    /// configuration or a file from another program).
    pub fn check_no_extra(
        &self,
        specs: &[TensorSpec],
        prefixes: &[&str],
    ) -> Result<(), ModelError> {
        let st = SafeTensors::deserialize(&self.bytes).map_err(|e| st_err(&self.path, e))?;
        let expected: std::collections::HashSet<String> = prefixes
            .iter()
            .flat_map(|p| specs.iter().map(move |s| format!("{p}{}", s.name)))
            .collect();
        let mut extra: Vec<String> = st
            .names()
            .into_iter()
            .filter(|n| !expected.contains(*n))
            .map(str::to_owned)
            .collect();
        extra.sort();
        match extra.first() {
            None => Ok(()),
            Some(name) => Err(ModelError::Tensor {
                path: self.path.clone(),
                name: name.clone(),
                problem: format!(
                    "not a tensor of this model ({} unexpected in all; weights of another configuration?)",
                    extra.len()
                ),
            }),
        }
    }

    /// The string metadata.
    pub fn metadata(&self) -> Result<HashMap<String, String>, ModelError> {
        let (_, meta) =
            SafeTensors::read_metadata(&self.bytes).map_err(|e| st_err(&self.path, e))?;
        Ok(meta.metadata().clone().unwrap_or_default())
    }

    /// Fills a flat buffer from the tensors `prefix + spec.name`, checking dtype and shape.
    pub fn fill(
        &self,
        specs: &[TensorSpec],
        prefix: &str,
        flat: &mut [f32],
    ) -> Result<(), ModelError> {
        let st = SafeTensors::deserialize(&self.bytes).map_err(|e| st_err(&self.path, e))?;
        for spec in specs {
            let name = format!("{prefix}{}", spec.name);
            let problem = |p: String| ModelError::Tensor {
                path: self.path.clone(),
                name: name.clone(),
                problem: p,
            };
            let view = st.tensor(&name).map_err(|e| problem(e.to_string()))?;
            if view.dtype() != Dtype::F32 {
                return Err(problem(format!("dtype {:?}, expected F32", view.dtype())));
            }
            if view.shape() != spec.shape.as_slice() {
                return Err(problem(format!(
                    "shape {:?}, expected {:?}",
                    view.shape(),
                    spec.shape
                )));
            }
            let dst = &mut flat[spec.offset..spec.offset + spec.len()];
            for (d, chunk) in dst.iter_mut().zip(view.data().chunks_exact(4)) {
                *d = f32::from_le_bytes([chunk[0], chunk[1], chunk[2], chunk[3]]);
            }
            // A NaN or infinite weight would turn every prediction into NaN metrics.
            if let Some(k) = dst.iter().position(|v| !v.is_finite()) {
                return Err(problem(format!(
                    "element {k} is {}, not a finite number",
                    dst[k]
                )));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::params::{Init, ParamLayout};

    #[test]
    fn round_trip_with_metadata_and_shape_check() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("w.safetensors");
        let mut layout = ParamLayout::default();
        layout.add("a.weight", &[2, 3], Init::Uniform { bound: 1.0 });
        layout.add("a.bias", &[2], Init::Uniform { bound: 1.0 });
        let flat: Vec<f32> = (0..8).map(|i| i as f32 * 0.5 - 1.0).collect();
        let moments: Vec<f32> = (0..8).map(|i| i as f32).collect();
        let meta = HashMap::from([("k".to_owned(), "v".to_owned())]);
        save(
            &path,
            layout.specs(),
            &[
                NamedBuffer {
                    prefix: "",
                    flat: &flat,
                },
                NamedBuffer {
                    prefix: "m.",
                    flat: &moments,
                },
            ],
            meta,
        )
        .unwrap();
        assert!(!dir.path().join("w.safetensors.tmp").exists());
        let loaded = Loaded::read(&path).unwrap();
        assert_eq!(loaded.metadata().unwrap()["k"], "v");
        let mut back = vec![0.0; 8];
        loaded.fill(layout.specs(), "", &mut back).unwrap();
        assert_eq!(back, flat);
        loaded.fill(layout.specs(), "m.", &mut back).unwrap();
        assert_eq!(back, moments);
        let mut other = ParamLayout::default();
        other.add("a.weight", &[3, 2], Init::Uniform { bound: 1.0 });
        let err = loaded.fill(other.specs(), "", &mut back).unwrap_err();
        assert!(err.to_string().contains("shape"), "{err}");
    }
}
