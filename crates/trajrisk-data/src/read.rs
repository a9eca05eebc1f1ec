//! Reading recordings: resolving input paths into per-recording jobs and reading them in
//! parallel into [`Recording`]s in the road frame. Used by `prepare` (building the cache) and by
//! everything that works on recorded scenes (`scenes`, `assess`, the demo).

use std::path::PathBuf;

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use trajrisk_core::Recording;

use crate::cache::InputFile;
use crate::config::{DataConfig, FrameProtocol, SmoothingMode};
use crate::error::{DataError, Result};
use crate::highd::{self, ReadStats};
use crate::{commonroad, ngsim};

/// Dataset format of the inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Format {
    Highd,
    Ngsim,
    /// CommonRoad XML scenarios (2017a/2018a and 2020a+ layouts), one recording per file.
    Commonroad,
}

impl Format {
    /// The dataset name recorded in a cache's manifest.
    pub fn name(self) -> &'static str {
        match self {
            Format::Highd => "highd",
            Format::Ngsim => "ngsim",
            Format::Commonroad => "commonroad",
        }
    }
}

/// Receives progress of a long job (the CLI draws a bar; tests ignore it).
pub trait Progress: Sync {
    /// A new stage with `total` units of work.
    fn stage(&self, name: &str, total: u64);
    /// `n` more units of the current stage are done.
    fn advance(&self, n: u64);
}

/// Progress that goes nowhere.
#[derive(Debug, Clone, Copy, Default)]
pub struct NoProgress;

impl Progress for NoProgress {
    fn stage(&self, _: &str, _: u64) {}
    fn advance(&self, _: u64) {}
}

/// One recording as read, with what reading found and the files it came from.
#[derive(Debug)]
pub struct ReadUnit {
    pub recording: Recording,
    pub stats: ReadStats,
    pub files: Vec<PathBuf>,
    /// Read raw for causal smoothing: windows must estimate their histories
    /// ([`ReadUnit::protocol`] says how).
    pub causal: bool,
}

impl ReadUnit {
    /// The protocol of this recording: `config`'s, with the causal history estimator when the
    /// recording was read raw for it. Every user of the recording's windows (the cache, the
    /// online `assess`) goes through it, so both see the same history states.
    pub fn protocol(&self, config: &DataConfig) -> Result<FrameProtocol> {
        let mut p = config.protocol(self.recording.frame_rate_hz)?;
        if self.causal {
            p.history = config.causal_history(&self.recording);
        }
        Ok(p)
    }
}

/// Why [`choose_recording`] could not pick one recording.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum RecordingChoice {
    /// The requested id is not among the recordings read.
    #[error("recording {0} is not among the inputs")]
    NotFound(i64),
    /// Several recordings were read and none was requested; their ids.
    #[error("the input holds {} recordings ({})", .0.len(), join_ids(.0))]
    Ambiguous(Vec<i64>),
}

fn join_ids(ids: &[i64]) -> String {
    ids.iter()
        .map(i64::to_string)
        .collect::<Vec<_>>()
        .join(", ")
}

/// The index in `units` of recording `id`, or of the only recording when `id` is `None`.
pub fn choose_recording(units: &[ReadUnit], id: Option<i64>) -> Result<usize, RecordingChoice> {
    match id {
        Some(id) => units
            .iter()
            .position(|u| u.recording.recording_id == id)
            .ok_or(RecordingChoice::NotFound(id)),
        None if units.len() == 1 => Ok(0),
        None => Err(RecordingChoice::Ambiguous(
            units.iter().map(|u| u.recording.recording_id).collect(),
        )),
    }
}

/// Resolves the input paths into read jobs: one per highD recording or NGSIM file.
fn resolve(format: Format, inputs: &[PathBuf]) -> Result<Vec<Vec<PathBuf>>> {
    let mut jobs: Vec<Vec<PathBuf>> = Vec::new();
    for input in inputs {
        if !input.exists() {
            return Err(DataError::io(
                input,
                std::io::Error::new(std::io::ErrorKind::NotFound, "input not found"),
            ));
        }
        match format {
            Format::Highd => {
                for f in highd::discover(input)? {
                    jobs.push(f.all().iter().map(|p| p.to_path_buf()).collect());
                }
            }
            Format::Ngsim => jobs.extend(ngsim::discover(input)?.into_iter().map(|p| vec![p])),
            Format::Commonroad => {
                jobs.extend(commonroad::discover(input)?.into_iter().map(|p| vec![p]))
            }
        }
    }
    jobs.sort();
    jobs.dedup();
    Ok(jobs)
}

fn read_job(format: Format, files: &[PathBuf], config: &DataConfig) -> Result<Vec<ReadUnit>> {
    let smoothed = match format {
        Format::Highd => config.smoothing.highd,
        Format::Ngsim => config.smoothing.ngsim,
        Format::Commonroad => config.smoothing.commonroad,
    };
    // In causal mode the reader keeps raw positions; each window estimates its history.
    let causal = smoothed && config.smoothing.mode == SmoothingMode::Causal;
    let cutoff = (smoothed && !causal).then_some(config.smoothing.cutoff_hz);
    let unit = |recording, stats| ReadUnit {
        recording,
        stats,
        files: files.to_vec(),
        causal,
    };
    match format {
        Format::Highd => {
            let hf = highd::HighdFiles {
                recording_meta: files[0].clone(),
                tracks_meta: files[1].clone(),
                tracks: files[2].clone(),
            };
            let (recording, stats) = highd::read_recording(&hf, cutoff, config.max_input_bytes)?;
            Ok(vec![unit(recording, stats)])
        }
        Format::Ngsim => {
            let recs = ngsim::read_file(&files[0], 0, cutoff, config.max_input_bytes)?;
            Ok(recs.into_iter().map(|(r, s)| unit(r, s)).collect())
        }
        Format::Commonroad => {
            let (recording, stats) =
                commonroad::read_file(&files[0], 0, cutoff, config.step_s, config.max_input_bytes)?;
            Ok(vec![unit(recording, stats)])
        }
    }
}

/// Reads every recording under `inputs` in parallel (a highD recording or an NGSIM file per
/// task), checking that recording ids are unique; with `hash`, also the size and SHA-256 of
/// every input file.
pub fn read_recordings(
    format: Format,
    inputs: &[PathBuf],
    config: &DataConfig,
    progress: &dyn Progress,
    hash: bool,
) -> Result<(Vec<ReadUnit>, Vec<InputFile>)> {
    let jobs = resolve(format, inputs)?;
    progress.stage("reading", jobs.len() as u64);
    let read: Vec<(Vec<ReadUnit>, Vec<InputFile>)> = jobs
        .par_iter()
        .map(|files| {
            let units = read_job(format, files, config)?;
            let hashes = if hash {
                files
                    .iter()
                    .map(|f| InputFile::hash(f))
                    .collect::<Result<Vec<_>>>()?
            } else {
                Vec::new()
            };
            progress.advance(1);
            Ok((units, hashes))
        })
        .collect::<Result<Vec<_>>>()?;
    let mut units = Vec::new();
    let mut input_files = Vec::new();
    for (u, h) in read {
        units.extend(u);
        input_files.extend(h);
    }
    if matches!(format, Format::Ngsim | Format::Commonroad) {
        // NGSIM and CommonRoad have no recording ids: number recordings in input order.
        for (k, u) in units.iter_mut().enumerate() {
            u.recording.recording_id = k as i64 + 1;
        }
    }
    let mut seen = std::collections::HashSet::new();
    for u in &units {
        if !seen.insert(u.recording.recording_id) {
            return Err(DataError::InvalidValue {
                path: u.files[0].clone(),
                line: 2,
                field: "id".to_owned(),
                message: format!(
                    "recording id {} appears twice among the inputs",
                    u.recording.recording_id
                ),
            });
        }
    }

    Ok((units, input_files))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit(id: i64) -> ReadUnit {
        ReadUnit {
            recording: Recording {
                recording_id: id,
                frame_rate_hz: 25.0,
                carriageways: Vec::new(),
                tracks: Vec::new(),
            },
            stats: ReadStats::default(),
            files: Vec::new(),
            causal: false,
        }
    }

    #[test]
    fn a_recording_is_chosen_by_id_or_as_the_only_one() {
        let two = [unit(3), unit(7)];
        assert_eq!(choose_recording(&two, Some(7)), Ok(1));
        assert_eq!(
            choose_recording(&two, Some(5)).unwrap_err().to_string(),
            "recording 5 is not among the inputs"
        );
        assert_eq!(
            choose_recording(&two, None).unwrap_err().to_string(),
            "the input holds 2 recordings (3, 7)"
        );
        assert_eq!(choose_recording(&two[..1], None), Ok(0));
    }
}
