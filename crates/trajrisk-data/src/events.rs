//! Finding typical traffic events in a recording, the scenes worth assessing (the paper's
//! Figs. 8-11): car-following and cut-in. An event names an ego and the frame of t0; the risk
//! input built from it is `trajrisk_core::scene::Scene`.
//!
//! - **Car-following**: over the whole window around t0 (history and horizon) the ego keeps its
//!   lane behind the same leader (`ef` slot), at a similar speed and a moderate gap.
//! - **Cut-in**: a vehicle that was in an adjacent lane becomes the ego's leader with a small
//!   gap; t0 is placed `lead_s` before that moment, so the history shows it approaching and the
//!   horizon holds the cut-in.
//!
//! Both require the ego and the vehicle of interest to cover the full window, so that the
//! prediction can be compared with the ground truth.

use serde::{Deserialize, Serialize};
use trajrisk_core::{RecordedTrack, Recording};

use crate::config::FrameProtocol;
use crate::neighbours::{self, Placed, Slot};
use crate::samples::FrameIndex;

/// Kind of event.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventKind {
    CarFollowing,
    CutIn,
}

/// Thresholds of the event finder.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EventConfig {
    /// Car-following: largest mean speed difference to the leader, m/s.
    pub follow_max_dv_mps: f64,
    /// Car-following: largest bumper-to-bumper gap at t0, m.
    pub follow_max_gap_m: f64,
    /// Cut-in: largest bumper-to-bumper gap when the vehicle becomes the leader, m.
    pub cut_in_max_gap_m: f64,
    /// Cut-in: how long the vehicle must have been in the adjacent lane before, s.
    pub cut_in_from_lane_s: f64,
    /// Cut-in: time from t0 to the moment it becomes the leader, s.
    pub lead_s: f64,
}

impl Default for EventConfig {
    fn default() -> Self {
        Self {
            follow_max_dv_mps: 1.5,
            follow_max_gap_m: 60.0,
            cut_in_max_gap_m: 30.0,
            cut_in_from_lane_s: 2.0,
            lead_s: 2.0,
        }
    }
}

/// An event found in a recording: the ego, t0 and the other vehicle it is about.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Event {
    pub recording: i64,
    pub ego_id: i64,
    /// Native frame of t0.
    pub frame: i64,
    pub kind: EventKind,
    /// The leader (car-following) or the cutting-in vehicle.
    pub other_id: i64,
    /// Bumper-to-bumper gap to that vehicle (at t0 for car-following, when it becomes the
    /// leader for a cut-in), m.
    pub gap_m: f64,
    /// Speed of the ego minus that of the other vehicle at t0, m/s.
    pub dv_mps: f64,
}

/// What the search for events reads: the recording, its frame index, the time protocol whose
/// windows an event must cover, and the events' thresholds.
struct Finder<'a> {
    rec: &'a Recording,
    index: FrameIndex,
    proto: &'a FrameProtocol,
    cfg: &'a EventConfig,
}

impl Finder<'_> {
    fn placed(&self, i: u32, frame: i64) -> Option<Placed> {
        let t = self.rec.tracks.get(i as usize)?;
        Some(Placed {
            key: i,
            x_m: t.state_at(frame)?.x_m,
            lane: t.lane_at(frame)?,
            length_m: t.size.length_m,
        })
    }

    /// Track index of the ego's leader (`ef`) at `frame`.
    fn leader(&self, ego: u32, frame: i64) -> Option<u32> {
        let target = self.placed(ego, frame)?;
        let carriageway = self.rec.tracks[ego as usize].carriageway;
        let others: Vec<Placed> = self
            .index
            .at(carriageway, frame)
            .iter()
            .filter_map(|&i| self.placed(i, frame))
            .collect();
        neighbours::select(&target, &others)[Slot::Ef as usize]
    }

    fn gap_m(&self, a: &RecordedTrack, b: &RecordedTrack, frame: i64) -> Option<f64> {
        let (sa, sb) = (a.state_at(frame)?, b.state_at(frame)?);
        Some((sb.x_m - sa.x_m).abs() - 0.5 * (a.size.length_m + b.size.length_m))
    }

    /// Whether `t` is recorded over the whole window of t0 (history and future).
    fn covers_window(&self, t: &RecordedTrack, t0: i64) -> bool {
        covers(
            t,
            t0 - self.proto.history_frames(),
            t0 + self.proto.future_frames(),
        )
    }
}

fn covers(t: &RecordedTrack, first: i64, last: i64) -> bool {
    t.first_frame <= first && t.last_frame() >= last
}

/// Finds the events of `kind` in `rec`, at most one per ego vehicle, best first (car-following:
/// smallest speed difference; cut-in: smallest gap).
pub fn find_events(
    rec: &Recording,
    proto: &FrameProtocol,
    kind: EventKind,
    cfg: &EventConfig,
) -> Vec<Event> {
    let finder = Finder {
        rec,
        index: FrameIndex::new(rec),
        proto,
        cfg,
    };
    let (hist, fut) = (proto.history_frames(), proto.future_frames());
    let mut found = Vec::new();
    let lead = (cfg.lead_s * rec.frame_rate_hz).round() as i64;
    for (ei, ego) in rec.tracks.iter().enumerate() {
        let ei = ei as u32;
        let (first_t0, last_t0) = (ego.first_frame + hist, ego.last_frame() - fut);
        let scene = match kind {
            // t0 on the stride grid, as the samples.
            EventKind::CarFollowing => (first_t0..=last_t0)
                .step_by(proto.stride_frames.max(1) as usize)
                .find_map(|t0| car_following(&finder, ei, t0)),
            // Every frame: the moment a vehicle becomes the leader is not on any grid.
            EventKind::CutIn => {
                let mut previous = finder.leader(ei, first_t0 + lead - 1);
                (first_t0 + lead..=last_t0 + lead).find_map(|tc| {
                    let leader = finder.leader(ei, tc);
                    let changed = leader.is_some() && leader != previous;
                    previous = leader;
                    if changed {
                        cut_in(&finder, ei, tc - lead, tc)
                    } else {
                        None
                    }
                })
            }
        };
        found.extend(scene);
    }
    match kind {
        EventKind::CarFollowing => found.sort_by(|a, b| a.dv_mps.abs().total_cmp(&b.dv_mps.abs())),
        EventKind::CutIn => found.sort_by(|a, b| a.gap_m.total_cmp(&b.gap_m)),
    }
    found
}

/// The car-following event of the ego at `t0`: the same leader and lane over the whole window.
fn car_following(f: &Finder<'_>, ego_i: u32, t0: i64) -> Option<Event> {
    let cfg = f.cfg;
    let ego = &f.rec.tracks[ego_i as usize];
    let lane = ego.lane_at(t0)?;
    let leader_i = f.leader(ego_i, t0)?;
    let leader = &f.rec.tracks[leader_i as usize];
    if !f.covers_window(leader, t0) {
        return None;
    }
    let mut dv_sum = 0.0;
    let mut n = 0.0;
    let mut frame = t0 - f.proto.history_frames();
    while frame <= t0 + f.proto.future_frames() {
        if ego.lane_at(frame)? != lane || f.leader(ego_i, frame)? != leader_i {
            return None;
        }
        dv_sum += ego.state_at(frame)?.vx_mps - leader.state_at(frame)?.vx_mps;
        n += 1.0;
        frame += f.proto.step_frames;
    }
    let gap_m = f.gap_m(ego, leader, t0)?;
    let mean_dv = dv_sum / n;
    (mean_dv.abs() <= cfg.follow_max_dv_mps && gap_m > 0.0 && gap_m <= cfg.follow_max_gap_m)
        .then_some(Event {
            recording: f.rec.recording_id,
            ego_id: ego.track_id,
            frame: t0,
            kind: EventKind::CarFollowing,
            other_id: leader.track_id,
            gap_m,
            dv_mps: mean_dv,
        })
}

/// A cut-in where the ego's leader changes at frame `tc` (t0 = `tc` - lead).
fn cut_in(f: &Finder<'_>, ego_i: u32, t0: i64, tc: i64) -> Option<Event> {
    let cfg = f.cfg;
    let ego = &f.rec.tracks[ego_i as usize];
    let lane = ego.lane_at(t0)?;
    let before = tc - (cfg.cut_in_from_lane_s * f.rec.frame_rate_hz).round() as i64;
    if ego.lane_at(tc)? != lane {
        return None;
    }
    let c_i = f.leader(ego_i, tc)?;
    let c = &f.rec.tracks[c_i as usize];
    if !f.covers_window(c, t0) {
        return None;
    }
    let from = c.lane_at(before)?;
    if (i32::from(from) - i32::from(lane)).abs() != 1 || c.lane_at(tc)? != lane {
        return None;
    }
    let gap_m = f.gap_m(ego, c, tc)?;
    (gap_m > 0.0 && gap_m <= cfg.cut_in_max_gap_m).then(|| Event {
        recording: f.rec.recording_id,
        ego_id: ego.track_id,
        frame: t0,
        kind: EventKind::CutIn,
        other_id: c.track_id,
        gap_m,
        dv_mps: ego.state_at(t0).map_or(0.0, |s| s.vx_mps)
            - c.state_at(t0).map_or(0.0, |s| s.vx_mps),
    })
}
