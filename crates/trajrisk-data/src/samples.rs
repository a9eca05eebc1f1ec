//! Windows and features: the paper's samples cut from one recording.
//!
//! A sample is a target vehicle (OV) at t0: `history_len` points ending at t0 and
//! `future_len` points after it, `step_frames` apart. Candidate t0 run along each track from its
//! first frame in steps of `stride_frames`; a candidate is kept only with full history and
//! full future inside the track (and, for the time-block split, inside one block). Every
//! dropped candidate is counted by reason.
//!
//! Features are in the OV-centred road frame: the road frame translated so that the OV is at the
//! origin at t0. OV: (x, y, vx, vy, ax, ay); each surrounding vehicle (SV): the same six followed
//! by the six differences SV minus OV at the same step.

use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use trajrisk_core::{RecordedTrack, Recording, VehicleState};

use crate::causal::{self, HistorySmoothing};

use crate::config::FrameProtocol;
use crate::manoeuvre;
use crate::neighbours::{self, N_SLOTS, Placed};
use crate::split::Split;

/// Features per OV step.
pub const OV_FEATURES: [&str; 6] = ["x_m", "y_m", "vx_mps", "vy_mps", "ax_mps2", "ay_mps2"];
/// Features per SV step.
pub const SV_FEATURES: [&str; 12] = [
    "x_m", "y_m", "vx_mps", "vy_mps", "ax_mps2", "ay_mps2", "dx_m", "dy_m", "dvx_mps", "dvy_mps",
    "dax_mps2", "day_mps2",
];

/// Why candidate windows were dropped.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct DropCounts {
    /// t0 less than the history length after the track's first frame.
    pub incomplete_history: u64,
    /// t0 less than the horizon before the track's last frame.
    pub incomplete_future: u64,
    /// The window's frames fall into two blocks of the time-block split.
    pub crosses_split_block: u64,
    /// The window's file may share vehicles with a validation or test file (file-group split).
    #[serde(default)]
    pub shares_vehicles: u64,
}

impl DropCounts {
    /// Adds another set of counts.
    pub fn add(&mut self, o: &DropCounts) {
        self.incomplete_history += o.incomplete_history;
        self.incomplete_future += o.incomplete_future;
        self.crosses_split_block += o.crosses_split_block;
        self.shares_vehicles += o.shares_vehicles;
    }
}

/// Sample arrays, row-major, in the cache's layout (see [`crate::cache`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct SampleBuffers {
    /// History points per sample.
    pub history_len: usize,
    /// Future points per sample.
    pub future_len: usize,
    pub ov_hist: Vec<f32>,
    pub sv_hist: Vec<f32>,
    pub sv_mask: Vec<f32>,
    pub sv_hist_valid: Vec<f32>,
    pub sv_id: Vec<i32>,
    pub fut: Vec<f32>,
    pub recording: Vec<i32>,
    pub vehicle_id: Vec<i32>,
    pub t0_frame: Vec<i32>,
    pub split: Vec<u8>,
    /// Manoeuvre labels `[N, 2]`: lateral, longitudinal ([`crate::manoeuvre`]).
    pub manoeuvre: Vec<u8>,
}

impl SampleBuffers {
    /// Empty buffers for the given window lengths.
    pub fn new(history_len: usize, future_len: usize) -> Self {
        Self {
            history_len,
            future_len,
            ..Self::default()
        }
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.split.len()
    }

    /// True when there are no samples.
    pub fn is_empty(&self) -> bool {
        self.split.is_empty()
    }

    /// Appends all samples of `other` (same window lengths).
    pub fn append(&mut self, other: &mut SampleBuffers) {
        debug_assert_eq!(self.history_len, other.history_len);
        self.ov_hist.append(&mut other.ov_hist);
        self.sv_hist.append(&mut other.sv_hist);
        self.sv_mask.append(&mut other.sv_mask);
        self.sv_hist_valid.append(&mut other.sv_hist_valid);
        self.sv_id.append(&mut other.sv_id);
        self.fut.append(&mut other.fut);
        self.recording.append(&mut other.recording);
        self.vehicle_id.append(&mut other.vehicle_id);
        self.t0_frame.append(&mut other.t0_frame);
        self.split.append(&mut other.split);
        self.manoeuvre.append(&mut other.manoeuvre);
    }

    /// Number of samples in each split.
    pub fn split_counts(&self) -> [u64; 3] {
        let mut c = [0u64; 3];
        for &s in &self.split {
            c[usize::from(s).min(2)] += 1;
        }
        c
    }
}

/// Everything cut from one recording.
#[derive(Debug, Clone, PartialEq)]
pub struct RecordingSamples {
    pub samples: SampleBuffers,
    pub dropped: DropCounts,
    /// Tracks too short for a single window.
    pub tracks_without_windows: u64,
}

/// Per-carriageway index of which tracks are present at each frame.
#[derive(Debug)]
pub struct FrameIndex {
    first_frame: i64,
    /// `present[carriageway][frame - first_frame]` = track indices.
    present: Vec<Vec<Vec<u32>>>,
}

impl FrameIndex {
    /// Indexes every track of `rec` by frame.
    pub fn new(rec: &Recording) -> Self {
        let first_frame = rec.tracks.iter().map(|t| t.first_frame).min().unwrap_or(0);
        let last_frame = rec.tracks.iter().map(|t| t.last_frame()).max().unwrap_or(0);
        let n = (last_frame - first_frame + 1).max(0) as usize;
        let mut present = vec![vec![Vec::new(); n]; rec.carriageways.len().max(1)];
        for (i, t) in rec.tracks.iter().enumerate() {
            let lane = &mut present[t.carriageway];
            for f in t.first_frame..=t.last_frame() {
                lane[(f - first_frame) as usize].push(i as u32);
            }
        }
        Self {
            first_frame,
            present,
        }
    }

    /// Indices of the tracks of `carriageway` present at `frame`.
    pub fn at(&self, carriageway: usize, frame: i64) -> &[u32] {
        usize::try_from(frame - self.first_frame)
            .ok()
            .and_then(|k| self.present.get(carriageway)?.get(k))
            .map_or(&[], Vec::as_slice)
    }
}

/// Cuts every kept window of `rec`. `assign(first_frame, t0_frame, last_frame, vehicle_id)`
/// gives a window's split, or `None` when it crosses a split block.
pub fn build_samples(
    rec: &Recording,
    proto: &FrameProtocol,
    assign: &(dyn Fn(i64, i64, i64, i64) -> Option<Split> + Sync),
) -> RecordingSamples {
    let index = FrameIndex::new(rec);
    let hist_frames = proto.history_frames();
    let fut_frames = proto.future_frames();
    let per_track: Vec<(SampleBuffers, DropCounts, bool)> = rec
        .tracks
        .par_iter()
        .enumerate()
        .map(|(ti, track)| {
            let mut buf = SampleBuffers::new(proto.history_len, proto.future_len);
            let mut dropped = DropCounts::default();
            let grid = gcd(proto.stride_frames, proto.train_stride_frames);
            let mut t0 = track.first_frame;
            while t0 <= track.last_frame() {
                let offset = t0 - track.first_frame;
                let on_eval_grid = offset % proto.stride_frames == 0;
                let on_train_grid = offset % proto.train_stride_frames == 0;
                if !on_eval_grid && !on_train_grid {
                    t0 += grid;
                    continue;
                }
                if t0 - hist_frames < track.first_frame {
                    dropped.incomplete_history += 1;
                } else if t0 + fut_frames > track.last_frame() {
                    dropped.incomplete_future += 1;
                } else {
                    match assign(t0 - hist_frames, t0, t0 + fut_frames, track.track_id) {
                        Some(split) if on_train_grid && split == Split::Train => {
                            push_window(&mut buf, rec, &index, proto, ti, t0, split)
                        }
                        Some(split) if on_eval_grid && split != Split::Train => {
                            push_window(&mut buf, rec, &index, proto, ti, t0, split)
                        }
                        Some(_) => {}
                        None => dropped.crosses_split_block += 1,
                    }
                }
                t0 += grid;
            }
            let empty = buf.is_empty();
            (buf, dropped, empty)
        })
        .collect();
    let mut out = RecordingSamples {
        samples: SampleBuffers::new(proto.history_len, proto.future_len),
        dropped: DropCounts::default(),
        tracks_without_windows: 0,
    };
    for (mut buf, dropped, empty) in per_track {
        out.samples.append(&mut buf);
        out.dropped.add(&dropped);
        out.tracks_without_windows += u64::from(empty);
    }
    out
}

fn gcd(a: i64, b: i64) -> i64 {
    if b == 0 { a.max(1) } else { gcd(b, a % b) }
}

/// Appends the sample of track `ov_index` at `t0`: history and future points the track does not
/// cover are zeros (callers that need full windows check coverage first).
pub fn push_window(
    buf: &mut SampleBuffers,
    rec: &Recording,
    index: &FrameIndex,
    proto: &FrameProtocol,
    ov_index: usize,
    t0: i64,
    split: Split,
) {
    let tracks = &rec.tracks;
    let ov = &tracks[ov_index];
    if ov.state_at(t0).is_none() {
        debug_assert!(false, "t0 outside the OV track");
        return;
    }
    let placed = |i: u32| -> Option<Placed> {
        let t = &tracks[i as usize];
        Some(Placed {
            key: i,
            x_m: t.state_at(t0)?.x_m,
            lane: t.lane_at(t0)?,
            length_m: t.size.length_m,
        })
    };
    let Some(target) = placed(ov_index as u32) else {
        return;
    };
    let others: Vec<Placed> = index
        .at(ov.carriageway, t0)
        .iter()
        .filter_map(|&i| placed(i))
        .collect();
    let slots = neighbours::select(&target, &others);

    // History states: as read, or estimated per window from positions at or before t0.
    let hist_frames = proto.history_frames();
    let estimate = |t: &RecordedTrack| -> Option<(i64, Vec<VehicleState>)> {
        match &proto.history {
            HistorySmoothing::AsRead => None,
            HistorySmoothing::Causal(c) => causal::history_states(t, t0, hist_frames, c),
        }
    };
    let causal = matches!(proto.history, HistorySmoothing::Causal(_));
    let lookup = |t: &RecordedTrack,
                  est: &Option<(i64, Vec<VehicleState>)>,
                  f: i64|
     -> Option<VehicleState> {
        if f > t0 {
            return None;
        }
        match est {
            Some((first, states)) => usize::try_from(f - first)
                .ok()
                .and_then(|k| states.get(k).copied()),
            None if causal => None,
            None => t.state_at(f).copied(),
        }
    };
    let ov_est = estimate(ov);
    let Some(ov0) = lookup(ov, &ov_est, t0) else {
        return;
    };
    let relative = |s: &VehicleState| -> [f64; 6] {
        let mut a = s.to_array();
        a[0] -= ov0.x_m;
        a[1] -= ov0.y_m;
        a
    };
    let hist_frame = |h: usize| proto.history_frame(t0, h);
    let ov_hist: Vec<Option<VehicleState>> = (0..proto.history_len)
        .map(|h| lookup(ov, &ov_est, hist_frame(h)))
        .collect();
    for s in &ov_hist {
        let s = s.as_ref().map(relative).unwrap_or_default();
        buf.ov_hist.extend(s.iter().map(|&v| v as f32));
    }
    for slot in slots {
        let sv = slot.map(|i| &tracks[i as usize]);
        buf.sv_mask.push(if sv.is_some() { 1.0 } else { 0.0 });
        buf.sv_id.push(sv.map_or(-1, |t| t.track_id as i32));
        let sv_est = sv.and_then(estimate);
        for (h, o) in ov_hist.iter().enumerate() {
            let f = hist_frame(h);
            let pair = sv.and_then(|t| lookup(t, &sv_est, f)).zip(*o);
            match pair {
                Some((s, o)) => {
                    let a = relative(&s);
                    let (sa, oa) = (s.to_array(), o.to_array());
                    buf.sv_hist.extend(a.iter().map(|&v| v as f32));
                    buf.sv_hist.extend((0..6).map(|k| (sa[k] - oa[k]) as f32));
                    buf.sv_hist_valid.push(1.0);
                }
                None => {
                    buf.sv_hist.extend([0.0f32; 12]);
                    buf.sv_hist_valid.push(0.0);
                }
            }
        }
    }
    // The future ground truth: as read, or (causal mode) smoothed on its own.
    let future = match &proto.history {
        HistorySmoothing::Causal(c) => {
            causal::future_positions(ov, t0, proto.step_frames, proto.future_len, &c.filter)
        }
        HistorySmoothing::AsRead => None,
    };
    let mut last_future_x = None;
    for k in 1..=proto.future_len {
        let p = match &future {
            Some(f) => Some(f[k - 1]),
            None if causal => None,
            None => ov
                .state_at(t0 + k as i64 * proto.step_frames)
                .map(|s| [s.x_m, s.y_m]),
        };
        let p = p.map(|p| [p[0] - ov0.x_m, p[1] - ov0.y_m]);
        last_future_x = p.map(|p| p[0]);
        let p = p.unwrap_or_default();
        buf.fut.push(p[0] as f32);
        buf.fut.push(p[1] as f32);
    }
    let last_frame = t0 + proto.future_frames();
    buf.manoeuvre.push(manoeuvre::lateral(
        ov.lane_at(hist_frame(0)),
        ov.lane_at(t0),
        ov.lane_at(last_frame),
    ));
    buf.manoeuvre.push(match (ov_hist[0], last_future_x) {
        // Distances along the road over each part; the ratio of the mean speeds is the same
        // whatever the unit of the durations, frames here.
        (Some(first), Some(last_x)) => manoeuvre::longitudinal(
            ov0.x_m - first.x_m,
            hist_frames as f64,
            last_x,
            proto.future_frames() as f64,
        ),
        _ => manoeuvre::UNKNOWN,
    });
    buf.recording.push(rec.recording_id as i32);
    buf.vehicle_id.push(ov.track_id as i32);
    buf.t0_frame.push(t0 as i32);
    buf.split.push(split as u8);
    debug_assert_eq!(buf.sv_mask.len(), buf.split.len() * N_SLOTS);
    debug_assert_eq!(buf.manoeuvre.len(), buf.split.len() * 2);
}
