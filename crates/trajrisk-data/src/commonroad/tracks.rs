//! Tracks from an obstacle's states: split at time gaps, converted to the road frame,
//! resampled to the protocol's step when asked, smoothed.

use trajrisk_core::{RecordedTrack, VehicleSize};

use super::lanes::Lanes;
use super::xml::RawState;
use crate::assemble::states_from_positions;
use crate::filter::Butterworth1;

/// Road-frame values of one state: position, velocity and (if recorded) acceleration.
fn to_road(lanes: &Lanes, s: &RawState) -> ([f64; 6], bool, i16) {
    let p = lanes.reference.project(s.xy);
    let rel = s.orientation_rad - p.heading_rad;
    let (sin, cos) = rel.sin_cos();
    let a = s.accel_mps2.unwrap_or(0.0);
    (
        [
            p.s_m,
            p.d_m,
            s.speed_mps * cos,
            s.speed_mps * sin,
            a * cos,
            a * sin,
        ],
        s.accel_mps2.is_some(),
        lanes.lane_at(s.xy, p.d_m),
    )
}

/// Splits an obstacle's states at time gaps, converts them to the road frame, resamples if
/// asked and builds the tracks.
pub(super) fn build_tracks(
    id: i64,
    size: VehicleSize,
    raw: &[RawState],
    lanes: &Lanes,
    frame_s: f64,
    resample_to: Option<f64>,
    filter: Option<&Butterworth1>,
) -> Vec<RecordedTrack> {
    let mut out = Vec::new();
    let mut start = 0;
    for i in 1..=raw.len() {
        if i < raw.len() && raw[i].step == raw[i - 1].step + 1 {
            continue;
        }
        let seg = &raw[start..i];
        start = i;
        let conv: Vec<([f64; 6], bool, i16)> = seg.iter().map(|s| to_road(lanes, s)).collect();
        let times: Vec<f64> = seg.iter().map(|s| s.step as f64 * frame_s).collect();
        let (first_frame, values, lane, out_dt) = match resample_to {
            None => (
                seg[0].step,
                conv.iter().map(|c| c.0).collect::<Vec<_>>(),
                conv.iter().map(|c| c.2).collect::<Vec<_>>(),
                frame_s,
            ),
            Some(step) => {
                let (Some(&t_first), Some(&t_last)) = (times.first(), times.last()) else {
                    continue;
                };
                let k0 = (t_first / step - 1e-9).ceil() as i64;
                let k1 = (t_last / step + 1e-9).floor() as i64;
                if k1 < k0 {
                    continue;
                }
                let mut values = Vec::new();
                let mut lane = Vec::new();
                for k in k0..=k1 {
                    let t = k as f64 * step;
                    let j = times
                        .partition_point(|&x| x <= t)
                        .clamp(1, times.len().max(2) - 1);
                    let j = j.min(times.len() - 1);
                    let (a, b) = if times.len() == 1 { (0, 0) } else { (j - 1, j) };
                    let w = if a == b {
                        0.0
                    } else {
                        ((t - times[a]) / (times[b] - times[a])).clamp(0.0, 1.0)
                    };
                    let mut v = [0.0; 6];
                    for (c, vc) in v.iter_mut().enumerate() {
                        *vc = conv[a].0[c] + w * (conv[b].0[c] - conv[a].0[c]);
                    }
                    values.push(v);
                    lane.push(if w < 0.5 { conv[a].2 } else { conv[b].2 });
                }
                (k0, values, lane, step)
            }
        };
        let x: Vec<f64> = values.iter().map(|v| v[0]).collect();
        let y: Vec<f64> = values.iter().map(|v| v[1]).collect();
        let all_accel = conv.iter().all(|c| c.1);
        let mut recorded: Vec<[f64; 4]> = values.iter().map(|v| [v[2], v[3], v[4], v[5]]).collect();
        if !all_accel {
            let vx: Vec<f64> = recorded.iter().map(|r| r[0]).collect();
            let vy: Vec<f64> = recorded.iter().map(|r| r[1]).collect();
            let ax = crate::filter::derivative(&vx, out_dt);
            let ay = crate::filter::derivative(&vy, out_dt);
            for (k, r) in recorded.iter_mut().enumerate() {
                r[2] = ax[k];
                r[3] = ay[k];
            }
        }
        out.push(RecordedTrack {
            track_id: id,
            carriageway: 0,
            first_frame,
            size,
            states: states_from_positions(x, y, Some(&recorded), filter, out_dt),
            lane,
        });
    }
    out
}
