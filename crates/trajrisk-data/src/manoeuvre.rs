//! Manoeuvre labels of a window: what the target did laterally and longitudinally.
//!
//! The definitions of the CS-LSTM reference (Deo and Trivedi, 2018), adapted to the paper's
//! window (history `h` seconds before t0, future `f` seconds after it):
//! - **lateral**: `left` when the lane at the last future point is left of the lane at t0, or,
//!   failing that, when the lane at t0 is left of the lane at the first history point; `right`
//!   likewise; otherwise `keep`. The future decides first: a window whose history ends a lane
//!   change and whose future starts one back is labelled by the future. (The reference looks
//!   4 s either side of t0; here the window's own ends, 3 s back and 5 s ahead.) Lanes count
//!   from the leftmost (lane 0), so a smaller lane index is further left.
//! - **longitudinal**: `braking` when the mean speed along the road over the future is below
//!   [`BRAKING_SPEED_RATIO`] times the mean speed over the history (both from positions, the
//!   reference's `v_fut / v_hist < 0.8`), otherwise `normal`.
//!
//! A label that cannot be computed (a track without lanes at one of the three frames, a
//! window without its history or future) is [`UNKNOWN`]; training drops such windows and
//! counts them.

/// Lateral classes, in label order.
pub const LATERAL: [&str; 3] = ["keep", "left", "right"];
/// Longitudinal classes, in label order.
pub const LONGITUDINAL: [&str; 2] = ["normal", "braking"];
/// A label that could not be computed.
pub const UNKNOWN: u8 = u8::MAX;
/// Mean future speed below this fraction of the mean history speed is braking.
pub const BRAKING_SPEED_RATIO: f64 = 0.8;

/// The lateral class from the lanes at the first history point, t0 and the last future point
/// (`None`: no lane known there).
pub fn lateral(first: Option<i16>, t0: Option<i16>, last: Option<i16>) -> u8 {
    let (Some(first), Some(t0), Some(last)) = (first, t0, last) else {
        return UNKNOWN;
    };
    if first < 0 || t0 < 0 || last < 0 {
        return UNKNOWN;
    }
    let class = |from: i16, to: i16| match to.cmp(&from) {
        std::cmp::Ordering::Less => Some(1),
        std::cmp::Ordering::Greater => Some(2),
        std::cmp::Ordering::Equal => None,
    };
    class(t0, last).or_else(|| class(first, t0)).unwrap_or(0)
}

/// The longitudinal class from the distance travelled along the road over the history
/// (`history_m` in `history_s`) and over the future (`future_m` in `future_s`).
pub fn longitudinal(history_m: f64, history_s: f64, future_m: f64, future_s: f64) -> u8 {
    if !(history_m.is_finite() && future_m.is_finite() && history_s > 0.0 && future_s > 0.0) {
        return UNKNOWN;
    }
    let (v_hist, v_fut) = (history_m / history_s, future_m / future_s);
    u8::from(v_fut < BRAKING_SPEED_RATIO * v_hist)
}

/// The mode index of a label pair in the order the network lists its modes: longitudinal
/// major, `lon * 3 + lat`; `None` when either is unknown.
pub fn mode_index(lat: u8, lon: u8) -> Option<usize> {
    (usize::from(lat) < LATERAL.len() && usize::from(lon) < LONGITUDINAL.len())
        .then(|| usize::from(lon) * LATERAL.len() + usize::from(lat))
}

/// The name of mode `index` (`"keep/normal"`, ...), or `None` past the last.
pub fn mode_name(index: usize) -> Option<String> {
    let (lon, lat) = (index / LATERAL.len(), index % LATERAL.len());
    Some(format!("{}/{}", LATERAL[lat], LONGITUDINAL.get(lon)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateral_reads_lane_changes_leftward_as_smaller_lane_indices() {
        // Lane 0 is the leftmost: going from lane 2 to lane 1 is a change to the left.
        assert_eq!(lateral(Some(2), Some(2), Some(1)), 1);
        assert_eq!(lateral(Some(1), Some(1), Some(2)), 2);
        assert_eq!(lateral(Some(1), Some(1), Some(1)), 0);
        // A change in the history only.
        assert_eq!(lateral(Some(2), Some(1), Some(1)), 1);
        assert_eq!(lateral(Some(0), Some(1), Some(1)), 2);
        // The future decides when both changed.
        assert_eq!(lateral(Some(2), Some(1), Some(2)), 2);
        assert_eq!(lateral(None, Some(1), Some(1)), UNKNOWN);
        assert_eq!(lateral(Some(1), Some(-1), Some(1)), UNKNOWN);
    }

    #[test]
    fn braking_is_a_mean_future_speed_under_four_fifths_of_the_history_speed() {
        // 30 m/s over 3 s, then 24.1 m/s over 5 s: ratio 0.803, not braking.
        assert_eq!(longitudinal(90.0, 3.0, 120.5, 5.0), 0);
        // 23.9 m/s: ratio 0.797, braking.
        assert_eq!(longitudinal(90.0, 3.0, 119.5, 5.0), 1);
        assert_eq!(longitudinal(f64::NAN, 3.0, 1.0, 5.0), UNKNOWN);
    }

    #[test]
    fn modes_are_listed_longitudinal_major() {
        assert_eq!(mode_index(0, 0), Some(0));
        assert_eq!(mode_index(2, 0), Some(2));
        assert_eq!(mode_index(1, 1), Some(4));
        assert_eq!(mode_index(UNKNOWN, 0), None);
        assert_eq!(mode_name(4).as_deref(), Some("left/braking"));
        assert_eq!(mode_name(6), None);
    }
}
