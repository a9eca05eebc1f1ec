//! The local traffic context of an ego vehicle at one frame: who is around, and the model
//! inputs of each of them, for assessing one scene from a recording.

use trajrisk_core::Recording;

use crate::config::FrameProtocol;
use crate::neighbours::{self, Placed};
use crate::samples::{FrameIndex, SampleBuffers, push_window};
use crate::split::Split;

/// Why a scene cannot be built.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ContextError {
    /// The frame is outside the recording.
    #[error("frame {frame} is outside recording {recording} (frames {first}..={last})")]
    FrameOutside {
        recording: i64,
        frame: i64,
        first: i64,
        last: i64,
    },
    /// The ego vehicle does not exist in the recording.
    #[error("vehicle {ego_id} does not exist in recording {recording}")]
    UnknownVehicle { recording: i64, ego_id: i64 },
    /// The ego vehicle exists but not at that frame.
    #[error(
        "vehicle {ego_id} is not in recording {recording} at frame {frame} (it is there at frames {covers})"
    )]
    NotAtFrame {
        recording: i64,
        ego_id: i64,
        frame: i64,
        covers: String,
    },
}

/// The ego and the vehicles around it at `frame` (track indices into the recording).
#[derive(Debug, Clone, PartialEq)]
pub struct LocalContext {
    pub frame: i64,
    pub ego: usize,
    /// The occupants of the ego's 11 lane-adjacency slots, then every other vehicle of the
    /// carriageway within `radius_m` longitudinally, nearest first.
    pub others: Vec<usize>,
    /// Per entry of `others`: the name of its slot ([`neighbours::SLOTS`]), `None` for the
    /// vehicles that are only near.
    pub slots: Vec<Option<&'static str>>,
}

/// Finds the ego's local context.
pub fn local_context(
    rec: &Recording,
    index: &FrameIndex,
    ego_id: i64,
    frame: i64,
    radius_m: f64,
) -> Result<LocalContext, ContextError> {
    let first = rec.tracks.iter().map(|t| t.first_frame).min().unwrap_or(0);
    let last = rec.tracks.iter().map(|t| t.last_frame()).max().unwrap_or(0);
    if frame < first || frame > last {
        return Err(ContextError::FrameOutside {
            recording: rec.recording_id,
            frame,
            first,
            last,
        });
    }
    let pieces: Vec<usize> = (0..rec.tracks.len())
        .filter(|&i| rec.tracks[i].track_id == ego_id)
        .collect();
    if pieces.is_empty() {
        return Err(ContextError::UnknownVehicle {
            recording: rec.recording_id,
            ego_id,
        });
    }
    let Some(&ego) = pieces
        .iter()
        .find(|&&i| rec.tracks[i].state_at(frame).is_some())
    else {
        let covers = pieces
            .iter()
            .map(|&i| {
                format!(
                    "{}..={}",
                    rec.tracks[i].first_frame,
                    rec.tracks[i].last_frame()
                )
            })
            .collect::<Vec<_>>()
            .join(", ");
        return Err(ContextError::NotAtFrame {
            recording: rec.recording_id,
            ego_id,
            frame,
            covers,
        });
    };
    let placed = |i: u32| -> Option<Placed> {
        let t = &rec.tracks[i as usize];
        Some(Placed {
            key: i,
            x_m: t.state_at(frame)?.x_m,
            lane: t.lane_at(frame)?,
            length_m: t.size.length_m,
        })
    };
    let present: Vec<Placed> = index
        .at(rec.tracks[ego].carriageway, frame)
        .iter()
        .filter_map(|&i| placed(i))
        .collect();
    let mut others: Vec<usize> = Vec::new();
    let mut slots: Vec<Option<&'static str>> = Vec::new();
    if let Some(target) = placed(ego as u32) {
        for (name, k) in neighbours::SLOTS
            .iter()
            .zip(neighbours::select(&target, &present))
        {
            if let Some(k) = k {
                others.push(k as usize);
                slots.push(Some(*name));
            }
        }
        let mut near: Vec<(f64, usize)> = present
            .iter()
            .filter(|p| p.key as usize != ego && (p.x_m - target.x_m).abs() <= radius_m)
            .map(|p| ((p.x_m - target.x_m).abs(), p.key as usize))
            .collect();
        near.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        for (_, k) in near {
            if !others.contains(&k) {
                others.push(k);
                slots.push(None);
            }
        }
    }
    Ok(LocalContext {
        frame,
        ego,
        others,
        slots,
    })
}

/// Model inputs of `targets` at `t0`: those with a full history become samples (in order);
/// returns the buffers and, per target, whether it has one.
pub fn target_samples(
    rec: &Recording,
    index: &FrameIndex,
    proto: &FrameProtocol,
    targets: &[usize],
    t0: i64,
) -> (SampleBuffers, Vec<bool>) {
    let hist_frames = proto.history_frames();
    let mut buf = SampleBuffers::new(proto.history_len, proto.future_len);
    let has = targets
        .iter()
        .map(|&k| {
            let t = &rec.tracks[k];
            let ok = t.first_frame <= t0 - hist_frames && t.state_at(t0).is_some();
            if ok {
                push_window(&mut buf, rec, index, proto, k, t0, Split::Test);
            }
            ok
        })
        .collect();
    (buf, has)
}
