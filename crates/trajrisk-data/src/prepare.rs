//! `prepare`: building the cache from recordings read by [`crate::read`]: cut samples, assign
//! splits and publish the cache atomically.

use std::path::{Path, PathBuf};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use trajrisk_core::Recording;

use crate::cache::{self, Manifest};
use crate::config::{DataConfig, FrameProtocol, SplitKind};
use crate::error::{DataError, Result};
// Re-exported so callers that prepared caches and read recordings through this module keep
// working; new code should use `crate::read`.
use crate::commonroad;
pub use crate::read::{Format, NoProgress, Progress, ReadUnit, read_recordings};
use crate::samples::{self, DropCounts, OV_FEATURES, RecordingSamples, SV_FEATURES, SampleBuffers};
use crate::split::{BlockSplit, Split, file_group_splits, legacy_split};

/// Windows per split.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SplitCounts {
    pub train: u64,
    pub val: u64,
    pub test: u64,
}

impl SplitCounts {
    fn from_array(c: [u64; 3]) -> Self {
        Self {
            train: c[0],
            val: c[1],
            test: c[2],
        }
    }

    fn add(&mut self, o: &SplitCounts) {
        self.train += o.train;
        self.val += o.val;
        self.test += o.test;
    }

    /// All windows.
    pub fn total(&self) -> u64 {
        self.train + self.val + self.test
    }
}

/// Tracks skipped or split while reading.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct SkippedTracks {
    /// Track pieces too short for a single window.
    pub too_short: u64,
    /// Vehicles whose frames have gaps (split into pieces at the gaps).
    pub with_gaps: u64,
    /// Set-based obstacles skipped (CommonRoad occupancy sets).
    #[serde(default)]
    pub set_based: u64,
    /// Other obstacles skipped (CommonRoad: static, not a rectangle, not a vehicle, driving
    /// against the road).
    #[serde(default)]
    pub other_obstacles: u64,
}

/// What `prepare` did for one recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RecordingSummary {
    pub recording_id: i64,
    pub files: Vec<PathBuf>,
    pub rows: u64,
    pub vehicles: u64,
    pub windows: SplitCounts,
    pub dropped: DropCounts,
    pub skipped_tracks: SkippedTracks,
}

/// What `prepare` did, for the summary table and `--json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub dataset: Format,
    pub out: PathBuf,
    pub recordings: Vec<RecordingSummary>,
    pub rows: u64,
    pub vehicles: u64,
    pub windows: SplitCounts,
    pub dropped: DropCounts,
    pub skipped_tracks: SkippedTracks,
}

/// Reads `inputs`, cuts the samples and writes the cache to `out` (atomically: into a
/// temporary directory beside it, then exchanged with the previous `out` in one step on
/// Linux, or renamed in place where there is no exchange; see [`Swap`]).
pub fn prepare(
    format: Format,
    inputs: &[PathBuf],
    out: &Path,
    config: &DataConfig,
    progress: &dyn Progress,
) -> Result<Summary> {
    config.validate()?;
    check_output(out)?;
    let (units, input_files) = read_recordings(format, inputs, config, progress, true)?;
    let recordings: Vec<&Recording> = units.iter().map(|u| &u.recording).collect();
    let protos = units
        .iter()
        .map(|u| u.protocol(config))
        .collect::<Result<Vec<_>>>()?;
    let file_splits = match config.split.kind {
        SplitKind::FileGroups => {
            let names: Vec<String> = units
                .iter()
                .map(|u| {
                    u.files
                        .first()
                        .map(|f| commonroad::scenario_name(f))
                        .unwrap_or_default()
                })
                .collect();
            Some(file_group_splits(&names, &config.split)?)
        }
        _ => None,
    };
    progress.stage("cutting windows", units.len() as u64);
    let cut = cut_with_protocols(
        &recordings,
        &protos,
        file_splits.as_deref(),
        config,
        progress,
    )?;
    let built: Vec<(RecordingSummary, SampleBuffers)> = units
        .into_iter()
        .zip(cut)
        .map(|(u, s)| {
            let summary = RecordingSummary {
                recording_id: u.recording.recording_id,
                files: u.files,
                rows: u.stats.rows,
                vehicles: u.stats.vehicles,
                windows: SplitCounts::from_array(s.samples.split_counts()),
                dropped: s.dropped,
                skipped_tracks: SkippedTracks {
                    too_short: s.tracks_without_windows,
                    with_gaps: u.stats.vehicles_with_gaps,
                    set_based: u.stats.set_based_skipped,
                    other_obstacles: u.stats.other_skipped,
                },
            };
            (summary, s.samples)
        })
        .collect();

    let mut summary = Summary {
        dataset: format,
        out: out.to_owned(),
        recordings: Vec::new(),
        rows: 0,
        vehicles: 0,
        windows: SplitCounts::default(),
        dropped: DropCounts::default(),
        skipped_tracks: SkippedTracks::default(),
    };
    for (r, _) in &built {
        summary.rows += r.rows;
        summary.vehicles += r.vehicles;
        summary.windows.add(&r.windows);
        summary.dropped.add(&r.dropped);
        summary.skipped_tracks.too_short += r.skipped_tracks.too_short;
        summary.skipped_tracks.with_gaps += r.skipped_tracks.with_gaps;
        summary.skipped_tracks.set_based += r.skipped_tracks.set_based;
        summary.skipped_tracks.other_obstacles += r.skipped_tracks.other_obstacles;
    }
    summary.recordings = built.iter().map(|(r, _)| r.clone()).collect();

    progress.stage("writing cache", 1);
    let parts: Vec<&SampleBuffers> = built.iter().map(|(_, b)| b).collect();
    let mut manifest = Manifest {
        format: cache::FORMAT.to_owned(),
        version: cache::FORMAT_VERSION,
        created_by: format!("trajrisk {}", env!("CARGO_PKG_VERSION")),
        dataset: format.name().to_owned(),
        config: config.clone(),
        samples: summary.windows.total() as usize,
        history_len: config.history_len(),
        future_len: config.future_len(),
        slots: crate::neighbours::SLOTS
            .iter()
            .map(|s| (*s).to_owned())
            .collect(),
        ov_features: OV_FEATURES.iter().map(|s| (*s).to_owned()).collect(),
        sv_features: SV_FEATURES.iter().map(|s| (*s).to_owned()).collect(),
        summary: serde_json::to_value(&summary).unwrap_or_default(),
        inputs: input_files,
        files: Vec::new(),
    };
    publish(out, |tmp| {
        manifest.files = vec![cache::write_samples(
            &tmp.join(cache::SAMPLES_FILE),
            &parts,
        )?];
        let text = serde_json::to_string_pretty(&manifest).map_err(|e| DataError::Cache {
            path: tmp.join(cache::MANIFEST_FILE),
            message: e.to_string(),
        })?;
        write_synced(&tmp.join(cache::MANIFEST_FILE), text.as_bytes())
    })?;
    progress.advance(1);
    Ok(summary)
}

/// Cuts the samples of several recordings and assigns their splits (the time-block split is
/// shuffled over the blocks of all of them together).
pub fn cut_samples(
    recordings: &[&Recording],
    config: &DataConfig,
    progress: &dyn Progress,
) -> Result<Vec<RecordingSamples>> {
    let protos = recordings
        .iter()
        .map(|r| config.protocol(r.frame_rate_hz))
        .collect::<Result<Vec<_>>>()?;
    let file_splits = match config.split.kind {
        SplitKind::FileGroups => Some(file_group_splits(
            &recordings
                .iter()
                .map(|r| r.recording_id.to_string())
                .collect::<Vec<_>>(),
            &config.split,
        )?),
        _ => None,
    };
    cut_with_protocols(
        recordings,
        &protos,
        file_splits.as_deref(),
        config,
        progress,
    )
}

/// [`cut_samples`] with each recording's own protocol (its history smoothing included) and,
/// for the file-group split, each recording's split (`None`: left out).
pub fn cut_with_protocols(
    recordings: &[&Recording],
    protocols: &[FrameProtocol],
    file_splits: Option<&[Option<Split>]>,
    config: &DataConfig,
    progress: &dyn Progress,
) -> Result<Vec<RecordingSamples>> {
    let mut protos = Vec::with_capacity(recordings.len());
    let mut block_counts = Vec::with_capacity(recordings.len());
    for (rec, p) in recordings.iter().zip(protocols) {
        let p = p.clone();
        let (first, last) = frame_range(rec);
        if p.block_frames > 0 {
            block_counts.push((rec.recording_id, (last - first) / p.block_frames + 1));
        }
        protos.push((p, first));
    }
    let blocks = BlockSplit::new(&block_counts, &config.split);
    Ok(recordings
        .par_iter()
        .zip(protos)
        .enumerate()
        .map(|(k, (rec, (proto, rec_first)))| {
            let file_split = file_splits.and_then(|f| f.get(k).copied().flatten());
            let max_id = rec.tracks.iter().map(|t| t.track_id).max().unwrap_or(0);
            let kind = config.split.kind;
            let assign = |first: i64, _t0: i64, last: i64, vehicle_id: i64| match kind {
                SplitKind::TimeBlocks => {
                    let b0 = (first - rec_first) / proto.block_frames;
                    let b1 = (last - rec_first) / proto.block_frames;
                    if b0 == b1 {
                        blocks.get(rec.recording_id, b0)
                    } else {
                        None
                    }
                }
                SplitKind::Legacy => Some(legacy_split(vehicle_id, max_id, &config.split)),
                // Left-out files are cut as if for training, then emptied, so their tracks
                // are not counted as too short and their windows are counted as left out.
                SplitKind::FileGroups => file_split.or(Some(Split::Train)),
            };
            let mut s = samples::build_samples(rec, &proto, &assign);
            if kind == SplitKind::FileGroups && file_split.is_none() {
                s.dropped.shares_vehicles += s.samples.len() as u64;
                s.samples = SampleBuffers::new(s.samples.history_len, s.samples.future_len);
            }
            progress.advance(1);
            s
        })
        .collect())
}

fn frame_range(rec: &Recording) -> (i64, i64) {
    let first = rec.tracks.iter().map(|t| t.first_frame).min().unwrap_or(0);
    let last = rec.tracks.iter().map(|t| t.last_frame()).max().unwrap_or(0);
    (first, last)
}

/// Refuses to replace anything that is not an earlier cache (or an empty directory).
fn check_output(out: &Path) -> Result<()> {
    if !out.exists() {
        return Ok(());
    }
    let refuse = |message: &str| DataError::Cache {
        path: out.to_owned(),
        message: message.to_owned(),
    };
    if !out.is_dir() {
        return Err(refuse(
            "exists and is not a directory; refusing to overwrite it",
        ));
    }
    let is_cache = out.join(cache::MANIFEST_FILE).is_file();
    let is_empty = std::fs::read_dir(out)
        .map_err(|e| DataError::io(out, e))?
        .next()
        .is_none();
    if is_cache || is_empty {
        Ok(())
    } else {
        Err(refuse(
            "exists and is not a trajrisk sample cache; refusing to overwrite it (choose another --out)",
        ))
    }
}

fn write_synced(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    let mut f = std::fs::File::create(path).map_err(|e| DataError::io(path, e))?;
    f.write_all(bytes).map_err(|e| DataError::io(path, e))?;
    f.sync_all().map_err(|e| DataError::io(path, e))
}

/// Writes a directory through `fill` into a temporary sibling of `out`, then swaps it into
/// place, so an interrupted run never leaves a directory that looks complete.
fn publish(out: &Path, fill: impl FnOnce(&Path) -> Result<()>) -> Result<()> {
    let parent = match out.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_owned(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(|e| DataError::io(&parent, e))?;
    let name = out
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_else(|| "cache".to_owned());
    let tmp = parent.join(format!(".{name}.tmp-{}", std::process::id()));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp).map_err(|e| DataError::io(&tmp, e))?;
    }
    std::fs::create_dir(&tmp).map_err(|e| DataError::io(&tmp, e))?;
    if let Err(e) = fill(&tmp) {
        let _ = std::fs::remove_dir_all(&tmp);
        return Err(e);
    }
    if let Ok(f) = std::fs::File::open(cache_samples(&tmp)) {
        let _ = f.sync_all();
    }
    let old = parent.join(format!(".{name}.old-{}", std::process::id()));
    swap_into_place(&tmp, out, &old)?;
    Ok(())
}

/// How [`swap_into_place`] replaced an existing output.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Swap {
    /// There was none: one rename.
    Created,
    /// One atomic exchange of the two directories (Linux `renameat2(RENAME_EXCHANGE)`): at
    /// every instant `out` is either the old or the new directory.
    Exchanged,
    /// The fallback where the file system or kernel has no exchange: `out` renamed aside,
    /// then the new one renamed in; between the two renames there is no `out` (a reader then
    /// finds nothing, never a partial directory).
    TwoRenames,
}

/// Moves the finished directory `tmp` to `out`, replacing an existing `out` (which ends at
/// `old` until it is removed).
pub(crate) fn swap_into_place(tmp: &Path, out: &Path, old: &Path) -> Result<Swap> {
    if !out.exists() {
        std::fs::rename(tmp, out).map_err(|e| DataError::io(out, e))?;
        return Ok(Swap::Created);
    }
    #[cfg(any(target_os = "linux", target_os = "android"))]
    {
        use rustix::fs::{CWD, RenameFlags, renameat_with};
        match renameat_with(CWD, tmp, CWD, out, RenameFlags::EXCHANGE) {
            Ok(()) => {
                // `tmp` now holds the previous output.
                let _ = std::fs::remove_dir_all(tmp);
                return Ok(Swap::Exchanged);
            }
            // No exchange on this file system or kernel: the fallback below.
            Err(e)
                if e == rustix::io::Errno::INVAL
                    || e == rustix::io::Errno::NOSYS
                    || e == rustix::io::Errno::OPNOTSUPP => {}
            Err(e) => return Err(DataError::io(out, e.into())),
        }
    }
    std::fs::rename(out, old).map_err(|e| DataError::io(out, e))?;
    std::fs::rename(tmp, out).map_err(|e| DataError::io(out, e))?;
    let _ = std::fs::remove_dir_all(old);
    Ok(Swap::TwoRenames)
}

fn cache_samples(dir: &Path) -> PathBuf {
    dir.join(cache::SAMPLES_FILE)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Replacing an output many times while another thread looks at it: with the exchange
    /// the output is never missing; the previous versions are gone afterwards.
    #[test]
    fn replacing_the_output_leaves_no_instant_without_it() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("out");
        let write = |d: &Path, v: usize| {
            std::fs::create_dir(d).unwrap();
            std::fs::write(d.join("a"), v.to_string()).unwrap();
        };
        write(&out, 0);
        let stop = std::sync::atomic::AtomicBool::new(false);
        let (missing, looks, swaps) = std::thread::scope(|scope| {
            let watcher = scope.spawn(|| {
                let (mut missing, mut looks) = (0u64, 0u64);
                while !stop.load(std::sync::atomic::Ordering::Relaxed) {
                    looks += 1;
                    if std::fs::read_to_string(out.join("a")).is_err() {
                        missing += 1;
                    }
                }
                (missing, looks)
            });
            let mut swaps = Vec::new();
            for v in 1..=300 {
                let tmp = dir.path().join(format!(".out.tmp-{v}"));
                write(&tmp, v);
                swaps.push(swap_into_place(&tmp, &out, &dir.path().join(".out.old")).unwrap());
            }
            stop.store(true, std::sync::atomic::Ordering::Relaxed);
            let (m, l) = watcher.join().unwrap();
            (m, l, swaps)
        });
        assert!(looks > 0);
        assert_eq!(std::fs::read_to_string(out.join("a")).unwrap(), "300");
        let left: Vec<_> = std::fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(left.len(), 1, "{left:?}");
        #[cfg(any(target_os = "linux", target_os = "android"))]
        {
            assert!(
                swaps.iter().all(|s| *s == Swap::Exchanged),
                "this Linux file system has no RENAME_EXCHANGE: {swaps:?}"
            );
            assert_eq!(missing, 0, "missing in {missing} of {looks} looks");
        }
        let _ = (missing, swaps);
    }
}
